//! Reliability of a planner in closed loop (issue 9): fallbacks and their streaks, stale-plan
//! and zero-thrust ticks, failure reasons, stuck runs, and the measured plan times beside the
//! deterministic results. One type per metric.

use serde_json::Value;

use canal_planner::{CommandSource, ControlStatus};

use super::metric::{agg, AgentRun, CellFormat, Column, Metric, MetricError, MetricSet, Table};

/// A run is stuck when its vessel gains less than [`STUCK_MIN_PROGRESS`] of progress along its
/// path over this long [s, simulated] while its goal is not reached.
pub const STUCK_WINDOW: f64 = 20.0;

/// See [`STUCK_WINDOW`] [m].
pub const STUCK_MIN_PROGRESS: f64 = 1.0;

pub(super) fn push_reliability_metrics(s: &mut MetricSet) -> Result<(), MetricError> {
    s.push(FallbackTicks)?
        .push(LongestFallbackStreak)?
        .push(StalePlanTicks)?
        .push(ZeroThrustTicks)?
        .push(Stuck)?
        .push(FailureReasons)?
        .push(PlanMs { key: "plan_ms_p50", q: 0.5 })?
        .push(PlanMs { key: "plan_ms_p99", q: 0.99 })?
        .push(PlanMs { key: "plan_ms_max", q: 1.0 })?;
    Ok(())
}

const REL: &[Table] = &[Table::Reliability, Table::AllMetrics];
const REL_SCENARIO: &[Table] = &[Table::Reliability, Table::AllMetrics, Table::PerScenario];

/// Control periods whose command was a fallback (a stale plan or zero thrust); total.
pub struct FallbackTicks;
impl Metric for FallbackTicks {
    fn key(&self) -> &str {
        "fallback_ticks"
    }
    fn description(&self) -> &str {
        "fallback ticks: control periods whose command did not come from a plan solved in that period (stale plan or zero thrust), total"
    }
    fn agent_value(&self, run: &AgentRun<'_>) -> Value {
        Value::from(run.controls().filter(|c| c.source.is_fallback()).count())
    }
    fn aggregate(&self, v: &[&Value]) -> Option<Value> {
        Some(agg::sum_counts(v))
    }
    fn column(&self) -> Option<Column> {
        Some(Column::new("fallback ticks", REL_SCENARIO, CellFormat::Count))
    }
}

/// Longest run of consecutive fallback periods; the largest over runs.
pub struct LongestFallbackStreak;
impl Metric for LongestFallbackStreak {
    fn key(&self) -> &str {
        "longest_fallback_streak"
    }
    fn description(&self) -> &str {
        "longest fallback streak: most consecutive fallback periods of one vessel, largest over runs"
    }
    fn agent_value(&self, run: &AgentRun<'_>) -> Value {
        let (mut best, mut cur) = (0usize, 0usize);
        for c in run.controls() {
            cur = if c.source.is_fallback() { cur + 1 } else { 0 };
            best = best.max(cur);
        }
        Value::from(best)
    }
    fn aggregate(&self, v: &[&Value]) -> Option<Value> {
        Some(agg::max_count(v))
    }
    fn column(&self) -> Option<Column> {
        Some(Column::new("longest fallback streak", REL, CellFormat::Count))
    }
}

/// Periods on the stale remainder of an earlier plan; total.
pub struct StalePlanTicks;
impl Metric for StalePlanTicks {
    fn key(&self) -> &str {
        "stale_plan_ticks"
    }
    fn description(&self) -> &str {
        "stale-plan ticks: fallback periods that executed the remainder of the last feasible plan, total"
    }
    fn agent_value(&self, run: &AgentRun<'_>) -> Value {
        Value::from(run.controls().filter(|c| matches!(c.source, CommandSource::StalePlan { .. })).count())
    }
    fn aggregate(&self, v: &[&Value]) -> Option<Value> {
        Some(agg::sum_counts(v))
    }
    fn column(&self) -> Option<Column> {
        Some(Column::new("stale-plan ticks", REL, CellFormat::Count))
    }
}

/// Periods with zero thrust because no usable plan existed; total.
pub struct ZeroThrustTicks;
impl Metric for ZeroThrustTicks {
    fn key(&self) -> &str {
        "zero_thrust_ticks"
    }
    fn description(&self) -> &str {
        "zero-thrust ticks: fallback periods with zero thrust (no usable plan), total"
    }
    fn agent_value(&self, run: &AgentRun<'_>) -> Value {
        Value::from(run.controls().filter(|c| c.source == CommandSource::ZeroThrust).count())
    }
    fn aggregate(&self, v: &[&Value]) -> Option<Value> {
        Some(agg::sum_counts(v))
    }
    fn column(&self) -> Option<Column> {
        Some(Column::new("zero-thrust ticks", REL, CellFormat::Count))
    }
}

/// Whether a vessel stalled (see [`STUCK_WINDOW`]): some window of [`STUCK_WINDOW`] seconds,
/// before the goal, over which its progress grew by less than [`STUCK_MIN_PROGRESS`].
pub fn is_stuck(progress: &[(f64, f64)]) -> bool {
    let mut j = 0;
    for (i, &(t0, p0)) in progress.iter().enumerate() {
        j = j.max(i);
        while j < progress.len() && progress[j].0 < t0 + STUCK_WINDOW - 1e-9 {
            j += 1;
        }
        let Some(&(_, p1)) = progress.get(j) else { return false };
        if p1 - p0 < STUCK_MIN_PROGRESS {
            return true;
        }
    }
    false
}

/// Stuck runs (see [`is_stuck`]); count.
pub struct Stuck;
impl Metric for Stuck {
    fn key(&self) -> &str {
        "stuck_runs"
    }
    fn agent_key(&self) -> Option<&str> {
        Some("stuck")
    }
    fn description(&self) -> &str {
        "stuck runs: runs in which the vessel gained less than 1 m of progress along its path over 20 s (simulated) while its goal was not reached"
    }
    fn agent_value(&self, run: &AgentRun<'_>) -> Value {
        Value::from(is_stuck(run.progress()))
    }
    fn aggregate(&self, v: &[&Value]) -> Option<Value> {
        Some(agg::count_true(v))
    }
    fn column(&self) -> Option<Column> {
        Some(Column::new("stuck runs", REL_SCENARIO, CellFormat::Count))
    }
}

/// The reason of a failed control period as a category: the status kind and its message with
/// every number replaced by `#` (so `MaxTime after 7 iterations` and `... after 9 ...` count
/// as one reason). None for [`ControlStatus::Ok`].
pub fn failure_reason(status: &ControlStatus) -> Option<String> {
    let (kind, message) = match status {
        ControlStatus::Ok => return None,
        ControlStatus::SolverFailure(m) => ("solver_failure", m),
        ControlStatus::InvalidState(m) => ("invalid_state", m),
    };
    let mut out = String::with_capacity(message.len());
    let mut chars = message.chars().peekable();
    let mut prev_alnum = false;
    while let Some(c) = chars.next() {
        let starts_number = c.is_ascii_digit() || (matches!(c, '-' | '+' | '.') && chars.peek().is_some_and(|n| n.is_ascii_digit()));
        if starts_number && !prev_alnum {
            while chars.peek().is_some_and(|n| n.is_ascii_alphanumeric() || matches!(n, '.' | '-' | '+')) {
                chars.next();
            }
            out.push('#');
            prev_alnum = true;
        } else {
            out.push(c);
            prev_alnum = c.is_alphanumeric() || c == '_';
        }
    }
    Some(format!("{kind}: {}", out.trim()))
}

/// Failed control periods counted per reason ([`failure_reason`]).
pub struct FailureReasons;
impl Metric for FailureReasons {
    fn key(&self) -> &str {
        "failure_reasons"
    }
    fn description(&self) -> &str {
        "failure reasons: failed control periods per reason (status and message, numbers replaced by #)"
    }
    fn agent_value(&self, run: &AgentRun<'_>) -> Value {
        let mut m = serde_json::Map::new();
        for r in run.controls().filter_map(|c| failure_reason(&c.status)) {
            let n = m.get(&r).and_then(Value::as_u64).unwrap_or(0);
            m.insert(r, Value::from(n + 1));
        }
        Value::Object(m)
    }
    fn aggregate(&self, v: &[&Value]) -> Option<Value> {
        Some(agg::merge_counts(v))
    }
    fn column(&self) -> Option<Column> {
        Some(Column::new("failure reasons", &[Table::AllMetrics], CellFormat::Counts))
    }
}

/// A percentile of the measured plan (controller) times, per run and pooled over all plans
/// of a method (wall clock: reported beside the deterministic results, never an input).
pub struct PlanMs {
    /// `plan_ms_p50`, `plan_ms_p99`, `plan_ms_max`.
    pub key: &'static str,
    /// Nearest-rank quantile (1 = max).
    pub q: f64,
}
impl Metric for PlanMs {
    fn key(&self) -> &str {
        self.key
    }
    fn description(&self) -> &str {
        "plan ms p50 / p99 / max: measured wall time of the controller calls, nearest-rank percentiles over all plans of the method"
    }
    fn agent_value(&self, run: &AgentRun<'_>) -> Value {
        Value::from(run.controls().map(|c| c.solve_ms).collect::<Vec<f64>>())
    }
    fn agent_entry(&self, value: &Value) -> Value {
        Value::from(crate::stats::or_zero(crate::stats::percentile(&agg::pooled(&[value]), self.q)))
    }
    fn aggregate(&self, v: &[&Value]) -> Option<Value> {
        Some(Value::from(crate::stats::or_zero(crate::stats::percentile(&agg::pooled(v), self.q))))
    }
    fn column(&self) -> Option<Column> {
        let header = match self.key {
            "plan_ms_p50" => "plan ms p50",
            "plan_ms_p99" => "plan ms p99",
            _ => "plan ms max",
        };
        Some(Column::new(header, REL, CellFormat::Fixed(1)))
    }
    fn is_timing(&self) -> bool {
        true
    }
}
