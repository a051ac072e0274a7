//! The clock behind `max_time` and the timing report: a trait the integrator implements
//! (a firmware reads its timer), with `std::time::Instant` as the default under `std`.

/// A monotonic clock.
pub trait Clock {
    /// Seconds since a fixed origin of this clock, or `None` when there is no clock (then
    /// the timing report stays zero and `max_time` is refused).
    fn now(&self) -> Option<f64>;
}

/// No clock: timing fields stay zero, `max_time` is refused by `validate`.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoClock;

impl Clock for NoClock {
    #[inline]
    fn now(&self) -> Option<f64> {
        None
    }
}

/// `std::time::Instant`, counted from the clock's creation.
#[cfg(feature = "std")]
#[derive(Debug, Clone, Copy)]
pub struct StdClock(std::time::Instant);

#[cfg(feature = "std")]
impl Default for StdClock {
    fn default() -> Self {
        StdClock(std::time::Instant::now())
    }
}

#[cfg(feature = "std")]
impl Clock for StdClock {
    #[inline]
    fn now(&self) -> Option<f64> {
        Some(self.0.elapsed().as_secs_f64())
    }
}

/// The clock of [`SqpSolver`](super::SqpSolver): [`StdClock`] with `std`, else [`NoClock`].
#[cfg(feature = "std")]
pub type DefaultClock = StdClock;
/// The clock of [`SqpSolver`](super::SqpSolver): [`StdClock`] with `std`, else [`NoClock`].
#[cfg(not(feature = "std"))]
pub type DefaultClock = NoClock;

/// A start time read from a clock.
#[derive(Clone, Copy)]
pub(crate) struct Stopwatch(Option<f64>);

impl Stopwatch {
    #[inline]
    pub(crate) fn start<C: Clock>(c: &C) -> Self {
        Stopwatch(c.now())
    }
    /// Seconds since `start` (0 without a clock).
    #[inline]
    pub(crate) fn seconds<C: Clock>(&self, c: &C) -> f64 {
        match (self.0, c.now()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }
}
