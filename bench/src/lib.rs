//! The `canal-bench-v1` benchmark (`shared/reference/bench_problem.md`): one fixed RA-MPCC
//! closed loop, timed with our converged SQP, our real-time iteration (RTI) and CasADi+IPOPT.
//!
//! # Protocol
//! * Plant: the hand-written Roboat model ([`vessel::rk4_step`], one RK4 step of 0.2 s per
//!   control period, no noise), 200 control steps at 5 Hz from `[0, -1.5, 0, 1, 0, 0, 0]`.
//! * Each step the solver gets the measured state with theta reset to its projection on the
//!   straight path y = -1.5 (theta = x), and stage k = 0..N sees the obstacles (constant
//!   velocity) at t + k tau, the two canal walls and the path; f_0 is held for 0.2 s.
//! * The first solve starts from the zero-input rollout of the measured state; every later one
//!   from the previous solution (and multipliers) shifted by 0.2 s / tau = 0.4 intervals
//!   ([`SqpSolver::shift_fraction`], linear interpolation, last stage repeated).
//! * (a) converged SQP with [`SqpSettings::default`] (exact Hessian, merit line search, KKT
//!   tolerance 1e-6, at most 100 iterations); (b) RTI ([`SqpSettings::real_time`]: one QP and a
//!   full step per control period) in **its own** closed loop, so its states differ from (a);
//!   (c) CasADi+IPOPT replaying the sequence of measured states and parameters of (a)
//!   (`python -m codegen ipopt-replay`, settings in `codegen/ipopt.py`): the first solve from
//!   the same rollout, later ones warm-started from IPOPT's own shifted previous solution.
//!
//! # Measures
//! * Solve time: wall time of one `solve` / `rti_step` call ([`Instant`] around it; problem
//!   update and analysis are outside), and IPOPT's `nlpsol` call (Python `perf_counter`).
//!   Median (mean of the two middle values for an even count), p90 (nearest rank), max.
//! * Failures: SQP status other than `Converged`, RTI status other than `RealTimeIteration`,
//!   IPOPT `success == false` (IPOPT counts "Solved To Acceptable Level" as a success).
//! * Active constraints: in a solve's predicted trajectory a constraint is active when it is
//!   within [`ACTIVE_TOL`] of its bound (or beyond it): ellipse rows h >= 1, wall rows h <= 0
//!   on stages 1..N, thrusts |f| <= 6 on stages 0..N-1, u, v, r bounds on stages 1..N.
//!   Fractions are over converged solves (SQP, IPOPT) or all solves (RTI).
//! * Clearance to obstacle i: min over the control instants t_j (j = 0..steps, the plant
//!   states) and the three footprint discs of (signed distance from the disc centre to the
//!   obstacle's own ellipse with semi-axes a_o, b_o) - r_disc; < 0 is a collision. The
//!   constraint measure is the smallest ellipse row value dx^2/(a_o + r_disc + delta)^2 +
//!   dy^2/(b_o + r_disc + delta)^2 over the same samples (>= 1: outside the inflated ellipse).
//!   Wall clearance: min over samples and discs of 3.25 - |y_disc| - r_disc.

#![deny(missing_docs)]

pub mod planner_bench;
pub mod qp_reference;

/// The generated `canal_bench_v1` solver (this crate's build script, `models/canal_bench_v1.py`).
pub mod solvers {
    include!(concat!(env!("OUT_DIR"), "/solvers.rs"));

    /// Where this crate's build script wrote the generated manifest and C kernels (its
    /// `OUT_DIR`), for the C exporter.
    pub const GENERATED_DIR: &str = env!("OUT_DIR");
}

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use mpc_runtime::qp::{OcpQp, QpSettings};
use mpc_runtime::sqp::{OcpProblem, SqpError, SqpMode, SqpReport, SqpSettings, SqpSolver, SqpStatus};
use mpc_runtime::{KernelError, OcpKernels};
use serde::{Deserialize, Serialize};

use canal_planner::geometry::point_ellipse_signed_distance;
use crate::solvers::canal_bench_v1::{self as cb, Kernels, Params};
use canal_planner::vessel;

/// Benchmark name, as on the command line.
pub const BENCH_NAME: &str = "canal-bench-v1";
/// Control period [s] (5 Hz).
pub const CONTROL_PERIOD: f64 = 0.2;
/// Control steps of the full run (40 s).
pub const STEPS: usize = 200;
/// Distance to a bound under which a constraint counts as active.
pub const ACTIVE_TOL: f64 = 1e-4;
/// Ego initial state [x, y, psi, u, v, r, theta].
pub const EGO_START: [f64; cb::NX] = [0.0, -1.5, 0.0, 1.0, 0.0, 0.0, 0.0];
/// y of the keep-starboard lane (the path).
pub const LANE_Y: f64 = -1.5;
/// Half-width of the canal: walls at y = +-3.25.
pub const WALL_Y: f64 = 3.25;
/// Reference surge speed [m/s].
pub const U_REF: f64 = 1.2;
/// Thrust bound [N].
pub const F_MAX: f64 = 6.0;
/// Model file of the IPOPT reference, relative to the repository root.
pub const MODEL_FILE: &str = "models/canal_bench_v1.py";

/// One obstacle of the run, moving at constant velocity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Obstacle {
    /// Description.
    pub name: &'static str,
    /// Position at t = 0 [m].
    pub start: [f64; 2],
    /// Heading phi_o [rad].
    pub heading: f64,
    /// Speed along the heading [m/s].
    pub speed: f64,
    /// Semi-axis along the heading [m].
    pub a: f64,
    /// Semi-axis across the heading [m].
    pub b: f64,
    /// Priority flag (J_RoW on).
    pub priority: f64,
}

impl Obstacle {
    /// Centre at time t [s].
    pub fn position(&self, t: f64) -> [f64; 2] {
        let (s, c) = self.heading.sin_cos();
        [self.start[0] + self.speed * c * t, self.start[1] + self.speed * s * t]
    }
}

/// The two obstacles: slot 0 is overtaken, slot 1 comes head-on.
pub const OBSTACLES: [Obstacle; 2] = [
    Obstacle { name: "obstacle 1 (overtaken)", start: [12.0, -1.5], heading: 0.0, speed: 0.1, a: 2.5, b: 1.0, priority: 0.0 },
    Obstacle { name: "obstacle 2 (head-on)", start: [70.0, -1.0], heading: std::f64::consts::PI, speed: 1.0, a: 3.0, b: 1.25, priority: 0.0 },
];

/// Stage constraint rows of the model (`ellipse[obs=i,disc=j]` at `3 i + j`, then
/// `halfplane[w,disc=j]` at `6 + 3 w + j`); checked against the model's names in [`check_model`].
const ELLIPSE_ROW: usize = 0;
const WALL_ROW: usize = 6;
/// Half-plane slot of the starboard (south, y = -3.25) wall.
const STARBOARD_WALL: usize = 1;

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchOptions {
    /// Control steps (the benchmark is [`STEPS`]; fewer for smoke tests).
    pub steps: usize,
    /// Run the RTI closed loop (b).
    pub run_rti: bool,
    /// Replay the SQP run through CasADi+IPOPT (c).
    pub run_ipopt: bool,
    /// Solve the QPs of the SQP run again with ours and HPIPM ([`qp_reference`]).
    pub run_hpipm: bool,
    /// Python interpreter with CasADi; `None` searches as the build does (see [`find_python`]).
    pub python: Option<PathBuf>,
    /// Repository root (holds `codegen/` and `models/`); `None` is this crate's source tree.
    pub repo_root: Option<PathBuf>,
    /// Show a progress bar on stderr.
    pub progress: bool,
    /// Include the per-step figures (times, iterations, statuses) in the result.
    pub trace: bool,
    /// Settings of the converged SQP (mode must be `Converged`).
    pub sqp_settings: SqpSettings,
    /// Settings of the RTI run (mode must be `RealTimeIteration`).
    pub rti_settings: SqpSettings,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            steps: STEPS,
            run_rti: true,
            run_ipopt: true,
            run_hpipm: true,
            python: None,
            repo_root: None,
            progress: false,
            trace: true,
            sqp_settings: SqpSettings::default(),
            rti_settings: SqpSettings::real_time(),
        }
    }
}

impl BenchOptions {
    /// Checks the step count and both settings.
    pub fn validate(&self) -> Result<(), BenchError> {
        if self.steps == 0 {
            return Err(BenchError::InvalidOptions("steps must be >= 1"));
        }
        if self.sqp_settings.mode != SqpMode::Converged {
            return Err(BenchError::InvalidOptions("sqp_settings.mode must be Converged"));
        }
        if self.rti_settings.mode != SqpMode::RealTimeIteration {
            return Err(BenchError::InvalidOptions("rti_settings.mode must be RealTimeIteration"));
        }
        self.sqp_settings.validate()?;
        self.rti_settings.validate()?;
        Ok(())
    }

    fn root(&self) -> PathBuf {
        self.repo_root.clone().unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).parent().map(Path::to_path_buf).unwrap_or_default())
    }
}

/// A hard failure of the benchmark (solver non-convergence is counted, not an error).
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// Bad options.
    #[error("invalid bench options: {0}")]
    InvalidOptions(&'static str),
    /// The SQP rejected its settings or the problem.
    #[error("SQP: {0}")]
    Sqp(#[from] SqpError),
    /// A kernel evaluation failed outside the solver (rollout, analysis).
    #[error("kernel: {0}")]
    Kernel(KernelError),
    /// The generated model does not have the layout this benchmark assumes.
    #[error("model canal_bench_v1: {0}")]
    Model(String),
    /// No Python with CasADi.
    #[error("no Python with CasADi for the IPOPT reference: {0}")]
    PythonNotFound(String),
    /// The IPOPT tool failed or wrote something unexpected.
    #[error("IPOPT reference: {0}")]
    Ipopt(String),
    /// The HPIPM tool failed or wrote something unexpected.
    #[error("HPIPM reference: {0}")]
    Hpipm(String),
    /// File I/O.
    #[error("{path}: {source}")]
    Io {
        /// File or directory.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
}

impl From<KernelError> for BenchError {
    fn from(e: KernelError) -> Self {
        BenchError::Kernel(e)
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> BenchError + '_ {
    move |source| BenchError::Io { path: path.to_path_buf(), source }
}

/// Checks the constraint-row layout the analysis relies on.
pub fn check_model() -> Result<(), BenchError> {
    let info = &cb::INFO;
    let expect = |rows: &[mpc_runtime::ConstraintSpec], what: &str| -> Result<(), BenchError> {
        for i in 0..2 {
            for j in 0..3 {
                let (e, w) = (&rows[ELLIPSE_ROW + 3 * i + j], &rows[WALL_ROW + 3 * i + j]);
                if e.name != format!("ellipse[obs={i},disc={j}]") || w.name != format!("halfplane[w={i},disc={j}]") {
                    return Err(BenchError::Model(format!("unexpected {what} row names {} / {}", e.name, w.name)));
                }
            }
        }
        Ok(())
    };
    if info.stage_constraints.len() != 12 || info.terminal_constraints.len() != 12 {
        return Err(BenchError::Model("expected 12 stage and 12 terminal constraint rows".into()));
    }
    expect(info.stage_constraints, "stage")?;
    expect(info.terminal_constraints, "terminal")
}

/// Parameters of stage k (0..=N) for the solve at time t: path, weights and regulation
/// parameters of the spec, obstacles at t + k tau, the two walls.
pub fn stage_params(t: f64, k: usize) -> Params {
    let tk = t + k as f64 * cb::TAU;
    let [o1, o2] = OBSTACLES.map(|o| (o, o.position(tk)));
    Params {
        // straight path x_p(s) = s, y_p = -1.5, s = theta - theta_start
        ax: 0.0,
        bx: 0.0,
        cx: 1.0,
        dx: 0.0,
        ay: 0.0,
        by: 0.0,
        cy: 0.0,
        dy: LANE_Y,
        theta_start: 0.0,
        q_c: 1.0,
        q_l: 2.0,
        q_v: 12.0,
        q_f: 0.05,
        q_s: 1.0,
        u_ref: U_REF,
        q_ho: 23.0,
        q_row: 29.0,
        ho_c: 2.0,
        ho_d: 2.8,
        ho_g: 2.0,
        ho_h: 4.8,
        row_e: 33.6,
        row_f: 14.4,
        delta: 0.2,
        obs_x: [o1.1[0], o2.1[0]],
        obs_y: [o1.1[1], o2.1[1]],
        obs_phi: [o1.0.heading, o2.0.heading],
        obs_a: [o1.0.a, o2.0.a],
        obs_b: [o1.0.b, o2.0.b],
        obs_priority: [o1.0.priority, o2.0.priority],
        // port wall n = (0, 1), starboard wall n = (0, -1), both beta = 3.25
        hp_nx: [0.0, 0.0],
        hp_ny: [1.0, -1.0],
        hp_beta: [WALL_Y, WALL_Y],
    }
}

/// All stage parameters of the solve at time t, stage after stage ((N+1) x NP).
pub fn params_at(t: f64) -> Result<Vec<f64>, BenchError> {
    let mut p = vec![0.0; (cb::N + 1) * cb::NP];
    for k in 0..=cb::N {
        stage_params(t, k).write_to(&mut p[k * cb::NP..(k + 1) * cb::NP])?;
    }
    Ok(p)
}

/// The measured state handed to the solver: the plant state with theta reset to its
/// projection on the path (theta = x on the straight path).
pub fn measured_state(z: &vessel::State) -> [f64; cb::NX] {
    let mut m = [0.0; cb::NX];
    m.copy_from_slice(z.as_slice());
    m[cb::state::THETA] = z[cb::state::X];
    m
}

/// One solve's problem data: measured state and parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// Time of the solve [s].
    pub time: f64,
    /// Measured state x̂_0.
    pub x0: [f64; cb::NX],
    /// Stage parameters ((N+1) x NP).
    pub params: Vec<f64>,
}

impl Snapshot {
    /// The problem of this snapshot (model bounds, these x̂_0 and parameters).
    pub fn problem(&self) -> Result<OcpProblem, BenchError> {
        let mut problem = OcpProblem::new(&cb::INFO)?;
        self.write_to(&mut problem)?;
        Ok(problem)
    }
    /// Writes x̂_0 and the parameters into `problem`.
    pub fn write_to(&self, problem: &mut OcpProblem) -> Result<(), BenchError> {
        problem.set_x0(&self.x0)?;
        for k in 0..=cb::N {
            problem.set_params(k, &self.params[k * cb::NP..(k + 1) * cb::NP])?;
        }
        Ok(())
    }
}

/// The zero-input rollout from x̂_0 with the snapshot's parameters: (states, inputs).
pub fn zero_input_rollout(snapshot: &Snapshot) -> Result<(Vec<f64>, Vec<f64>), BenchError> {
    let mut kernels = Kernels::new();
    let (nx, n) = (cb::NX, cb::N);
    let mut xs = vec![0.0; (n + 1) * nx];
    xs[..nx].copy_from_slice(&snapshot.x0);
    let u = [0.0; cb::NU];
    for k in 0..n {
        let (done, rest) = xs.split_at_mut((k + 1) * nx);
        kernels.dynamics(&done[k * nx..], &u, &snapshot.params[k * cb::NP..(k + 1) * cb::NP], &mut rest[..nx], None)?;
    }
    Ok((xs, vec![0.0; n * cb::NU]))
}

/// Which constraints are active in one predicted trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct ActiveSet {
    /// Some ellipse row of obstacle slot i (any disc, any stage 1..N).
    pub obstacle: [bool; 2],
    /// Some half-plane row of wall slot w (0 port, 1 starboard).
    pub wall: [bool; 2],
    /// Some thrust at its bound.
    pub thrust: bool,
    /// Some u, v or r bound.
    pub state_bound: bool,
}

/// Active constraints of the trajectory (xs, us) (flat, stage after stage) under `params`.
pub fn active_set(kernels: &mut Kernels, xs: &[f64], us: &[f64], params: &[f64]) -> Result<ActiveSet, BenchError> {
    let (nx, nu, np, n) = (cb::NX, cb::NU, cb::NP, cb::N);
    let mut act = ActiveSet::default();
    let mut h = [0.0; cb::NH];
    for k in 1..=n {
        let (x, p) = (&xs[k * nx..(k + 1) * nx], &params[k * np..(k + 1) * np]);
        if k < n {
            kernels.stage_constraints(x, &us[k * nu..(k + 1) * nu], p, &mut h, None)?;
        } else {
            kernels.terminal_constraints(x, p, &mut h, None)?;
        }
        for i in 0..2 {
            for j in 0..3 {
                act.obstacle[i] |= h[ELLIPSE_ROW + 3 * i + j] - 1.0 <= ACTIVE_TOL;
                act.wall[i] |= -h[WALL_ROW + 3 * i + j] <= ACTIVE_TOL;
            }
        }
        for b in cb::INFO.state_bounds {
            let v = x[b.index];
            act.state_bound |= v - b.lb <= ACTIVE_TOL || b.ub - v <= ACTIVE_TOL;
        }
    }
    act.thrust = us.iter().any(|f| F_MAX - f.abs() <= ACTIVE_TOL);
    Ok(act)
}

/// Objective sum_k l(x_k, u_k, p_k) + l_N(x_N, p_N) of the trajectory (xs, us) (flat).
pub fn trajectory_objective(kernels: &mut Kernels, xs: &[f64], us: &[f64], params: &[f64]) -> Result<f64, BenchError> {
    let (nx, nu, np, n) = (cb::NX, cb::NU, cb::NP, cb::N);
    let mut j = kernels.terminal_cost(&xs[n * nx..], &params[n * np..], None)?;
    for k in 0..n {
        j += kernels.stage_cost(&xs[k * nx..(k + 1) * nx], &us[k * nu..(k + 1) * nu], &params[k * np..(k + 1) * np], None)?;
    }
    Ok(j)
}

/// One control step of a closed loop.
#[derive(Debug, Clone)]
pub struct StepRecord {
    /// Problem data of the solve.
    pub snapshot: Snapshot,
    /// Guess the solve started from: states ((N+1) x NX), inputs (N x NU).
    pub guess: (Vec<f64>, Vec<f64>),
    /// Returned iterate: states, inputs.
    pub solution: (Vec<f64>, Vec<f64>),
    /// Wall time of the solve call [ms].
    pub wall_ms: f64,
    /// The solver's report (`None` after a hard error).
    pub report: Option<SqpReport>,
    /// Hard error of the solve, if any (the step then applies zero thrust).
    pub error: Option<String>,
    /// Input applied to the plant for 0.2 s.
    pub applied: [f64; cb::NU],
    /// Active constraints of the returned iterate.
    pub active: ActiveSet,
    /// Whether the solve counts as successful (converged / RTI step done).
    pub success: bool,
    /// Objective of the returned iterate, evaluated by the kernels (for RTI the report's
    /// objective is that of the linearisation point, before the step).
    pub objective: f64,
    /// The last QP the solve solved and its settings ([`SqpSolver::qp`]), for the QP reference;
    /// `None` after a hard error or when the loop was run without `keep_qps`.
    pub qp: Option<(OcpQp, QpSettings)>,
}

/// A closed-loop run of one of our solvers.
#[derive(Debug, Clone)]
pub struct ClosedLoop {
    /// Steps in order.
    pub steps: Vec<StepRecord>,
    /// Plant states at t_j = j * 0.2 s, j = 0..=steps.
    pub plant: Vec<vessel::State>,
}

/// Runs the closed loop of the protocol for `steps` control steps with `settings`
/// (converged SQP or RTI); `progress` shows a bar with this label. With `keep_qps` every step
/// keeps a copy of its last QP ([`StepRecord::qp`]) for the QP reference; without it nothing is
/// copied or allocated between the solves beyond the step's own record.
pub fn closed_loop(settings: SqpSettings, steps: usize, progress: Option<&str>, keep_qps: bool) -> Result<ClosedLoop, BenchError> {
    check_model()?;
    let mut solver = SqpSolver::new(Kernels::new(), settings)?;
    let mut analysis = Kernels::new();
    let mut problem = OcpProblem::new(&cb::INFO)?;
    let success_status = if settings.mode == SqpMode::Converged { SqpStatus::Converged } else { SqpStatus::RealTimeIteration };
    let bar = progress_bar(steps, progress);
    let mut z = vessel::State::from_column_slice(&EGO_START);
    let mut plant = vec![z];
    let mut records = Vec::with_capacity(steps);
    let mut need_rollout = true;
    for step in 0..steps {
        let t = step as f64 * CONTROL_PERIOD;
        let snapshot = Snapshot { time: t, x0: measured_state(&z), params: params_at(t)? };
        snapshot.write_to(&mut problem)?;
        if need_rollout {
            solver.set_initial_guess_rollout(&problem, &[0.0; cb::NU])?;
        } else {
            // previous solution and multipliers, one control period later (0.4 intervals)
            solver.shift_fraction(CONTROL_PERIOD / cb::TAU)?;
        }
        let start = Instant::now();
        let outcome = solver.solve(&problem).copied();
        let wall_ms = start.elapsed().as_secs_f64() * 1e3;
        let guess = {
            let (gx, gu) = solver.last_initial_guess();
            (gx.to_vec(), gu.to_vec())
        };
        let solution = (solver.states().to_vec(), solver.inputs().to_vec());
        let qp = (keep_qps && outcome.is_ok()).then(|| (solver.qp(), solver.last_qp_settings()));
        let (report, error, applied) = match outcome {
            Ok(rep) => {
                let mut f = [0.0; cb::NU];
                f.copy_from_slice(solver.u(0));
                (Some(rep), None, f)
            }
            Err(e) => (None, Some(e.to_string()), [0.0; cb::NU]),
        };
        // after a hard error the iterate is stale: restart from a rollout
        need_rollout = error.is_some();
        let success = report.is_some_and(|r| r.status == success_status);
        let active = active_set(&mut analysis, &solution.0, &solution.1, &snapshot.params)?;
        let objective = trajectory_objective(&mut analysis, &solution.0, &solution.1, &snapshot.params)?;
        z = vessel::rk4_step(&z, &vessel::Input::from_column_slice(&applied), CONTROL_PERIOD);
        plant.push(z);
        records.push(StepRecord { snapshot, guess, solution, wall_ms, report, error, applied, active, success, objective, qp });
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(ClosedLoop { steps: records, plant })
}

fn progress_bar(steps: usize, label: Option<&str>) -> ProgressBar {
    match label {
        None => ProgressBar::hidden(),
        Some(label) => {
            let bar = ProgressBar::new(steps as u64);
            if let Ok(style) = ProgressStyle::with_template("{prefix:>6} [{bar:40}] {pos}/{len} {elapsed}") {
                bar.set_style(style.progress_chars("=> "));
            }
            bar.set_prefix(label.to_string());
            bar
        }
    }
}

// ---- IPOPT reference --------------------------------------------------------------------

/// CasADi version of `python`, or why it cannot be used.
fn probe_casadi(python: &Path) -> Result<String, String> {
    let out = Command::new(python)
        .args(["-c", "import casadi, sys; sys.stdout.write(casadi.__version__)"])
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .output()
        .map_err(|e| format!("does not run ({e})"))?;
    if out.status.success() {
        Ok(String::from_utf8_lossy(&out.stdout).trim().to_string())
    } else {
        Err("cannot import casadi".to_string())
    }
}

/// The interpreter the build generated the solvers with: `solver_gen::find_python`'s choice
/// (`$MPC_CODEGEN_PYTHON`, else `python3`, else the private `<target>/codegen-venv`), recorded
/// by `bench/build.rs`. The benchmark never searches on its own.
pub const BUILD_PYTHON: &str = env!("CANAL_BENCH_PYTHON");

/// The Python for the IPOPT reference: `explicit` (`--python`) if given, else the interpreter
/// the build used ([`BUILD_PYTHON`]). Returns it with its CasADi version, or why it cannot be
/// used.
pub fn find_python(explicit: Option<&Path>) -> Result<(PathBuf, String), BenchError> {
    let (python, origin) = match explicit {
        Some(p) => (p.to_path_buf(), "--python"),
        None => (PathBuf::from(BUILD_PYTHON), "the interpreter the build used"),
    };
    match probe_casadi(&python) {
        Ok(version) => Ok((python, version)),
        Err(why) => Err(BenchError::PythonNotFound(format!(
            "{} ({origin}): {why}. Rebuild (`cargo build --release` finds or bootstraps the interpreter, \
             honouring $MPC_CODEGEN_PYTHON) or pass --python naming a Python with the pinned CasADi (README: Python for the build)",
            python.display()
        ))),
    }
}

/// One IPOPT solve as written by `codegen/ipopt.py`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct IpoptSolve {
    /// IPOPT return status.
    pub status: String,
    /// IPOPT's success flag.
    pub success: bool,
    /// IPOPT iterations.
    pub iterations: i64,
    /// Objective.
    pub objective: f64,
    /// Wall time of the `nlpsol` call [ms].
    pub solve_ms: f64,
    /// IPOPT's own `t_wall_total` [ms].
    pub ipopt_wall_ms: f64,
    /// States, (N+1) rows of NX.
    pub x: Vec<Vec<f64>>,
    /// Inputs, N rows of NU.
    pub u: Vec<Vec<f64>>,
}

impl IpoptSolve {
    /// States, flat stage after stage.
    pub fn states(&self) -> Vec<f64> {
        self.x.concat()
    }
    /// Inputs, flat stage after stage.
    pub fn inputs(&self) -> Vec<f64> {
        self.u.concat()
    }
}

#[derive(Debug, Deserialize)]
struct IpoptOutput {
    casadi_version: String,
    settings: BTreeMap<String, serde_json::Value>,
    snapshots: Vec<IpoptSolve>,
}

/// Runs `python -m codegen ipopt-solve|ipopt-replay` from the repository root.
#[derive(Debug, Clone)]
pub struct IpoptReference {
    /// Interpreter.
    pub python: PathBuf,
    /// CasADi version of the interpreter.
    pub casadi_version: String,
    /// Repository root.
    pub repo_root: PathBuf,
    /// IPOPT options of the last call, as reported by the tool.
    pub settings: BTreeMap<String, serde_json::Value>,
}

fn rows(flat: &[f64], width: usize) -> Vec<Vec<f64>> {
    flat.chunks(width).map(<[f64]>::to_vec).collect()
}

impl IpoptReference {
    /// Finds Python (see [`find_python`]) and checks the repository holds the model.
    pub fn new(python: Option<&Path>, repo_root: &Path) -> Result<Self, BenchError> {
        let model = repo_root.join(MODEL_FILE);
        if !model.is_file() {
            return Err(BenchError::Ipopt(format!("{} not found (repo_root must hold codegen/ and models/)", model.display())));
        }
        let (python, casadi_version) = find_python(python)?;
        Ok(IpoptReference { python, casadi_version, repo_root: repo_root.to_path_buf(), settings: BTreeMap::new() })
    }

    /// Solves `snapshots` in order: the first from `init` (states, inputs, flat), later ones
    /// warm-started by the tool from its previous solution shifted by 0.2 s.
    pub fn replay(&mut self, snapshots: &[Snapshot], init: (&[f64], &[f64])) -> Result<Vec<IpoptSolve>, BenchError> {
        self.run("ipopt-replay", snapshots, init)
    }

    /// Solves one snapshot cold from `init` (`ipopt-solve`).
    pub fn solve(&mut self, snapshot: &Snapshot, init: (&[f64], &[f64])) -> Result<IpoptSolve, BenchError> {
        let mut out = self.run("ipopt-solve", std::slice::from_ref(snapshot), init)?;
        out.pop().ok_or_else(|| BenchError::Ipopt("ipopt-solve returned no solution".into()))
    }

    fn run(&mut self, command: &str, snapshots: &[Snapshot], init: (&[f64], &[f64])) -> Result<Vec<IpoptSolve>, BenchError> {
        let input = serde_json::json!({
            "control_period": CONTROL_PERIOD,
            "init": { "x": rows(init.0, cb::NX), "u": rows(init.1, cb::NU) },
            "snapshots": snapshots.iter().map(|s| serde_json::json!({
                "x0": s.x0.to_vec(),
                "params": rows(&s.params, cb::NP),
            })).collect::<Vec<_>>(),
        });
        let text = run_codegen_tool(&self.python, &self.repo_root, &[command, "--model", MODEL_FILE], &input, BenchError::Ipopt)?;
        let parsed = serde_json::from_str::<IpoptOutput>(&text).map_err(|e| BenchError::Ipopt(format!("`{command}` output: {e}")))?;
        if parsed.snapshots.len() != snapshots.len() {
            return Err(BenchError::Ipopt(format!("{} solutions for {} snapshots", parsed.snapshots.len(), snapshots.len())));
        }
        for (i, s) in parsed.snapshots.iter().enumerate() {
            if s.x.len() != cb::N + 1 || s.x.iter().any(|r| r.len() != cb::NX) || s.u.len() != cb::N || s.u.iter().any(|r| r.len() != cb::NU) {
                return Err(BenchError::Ipopt(format!("snapshot {i}: trajectory of unexpected shape")));
            }
        }
        self.casadi_version = parsed.casadi_version;
        self.settings = parsed.settings;
        Ok(parsed.snapshots)
    }
}

/// Runs `python -m codegen <args> --input IN --output OUT` from `repo_root` on `input` (written
/// as JSON to a scratch directory, removed afterwards) and returns what the tool wrote to OUT;
/// `tool_err` wraps a failure to start, a failed run (with its stderr) or a missing output.
fn run_codegen_tool(python: &Path, repo_root: &Path, args: &[&str], input: &serde_json::Value, tool_err: fn(String) -> BenchError) -> Result<String, BenchError> {
    let dir = scratch_dir()?;
    let result = (|| {
        let (inp, outp) = (dir.join("in.json"), dir.join("out.json"));
        std::fs::write(&inp, input.to_string()).map_err(io_err(&inp))?;
        let out = Command::new(python)
            .args(["-m", "codegen"])
            .args(args)
            .arg("--input")
            .arg(&inp)
            .arg("--output")
            .arg(&outp)
            .current_dir(repo_root)
            .env("PYTHONDONTWRITEBYTECODE", "1")
            .output()
            .map_err(|e| tool_err(format!("cannot start {}: {e}", python.display())))?;
        if !out.status.success() {
            return Err(tool_err(format!("`{} -m codegen {}` failed ({}): {}", python.display(), args.join(" "), out.status, String::from_utf8_lossy(&out.stderr).trim())));
        }
        std::fs::read_to_string(&outp).map_err(io_err(&outp))
    })();
    let _ = std::fs::remove_dir_all(&dir);
    result
}

fn scratch_dir() -> Result<PathBuf, BenchError> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!("canal-bench-{}-{}", std::process::id(), COUNTER.fetch_add(1, Ordering::Relaxed)));
    std::fs::create_dir_all(&dir).map_err(io_err(&dir))?;
    Ok(dir)
}

// ---- statistics -------------------------------------------------------------------------

/// Timing and convergence figures of one solver over the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SolverStats {
    /// Solves.
    pub solves: usize,
    /// Median solve time [ms].
    pub median_ms: f64,
    /// 90th percentile (nearest rank) [ms].
    pub p90_ms: f64,
    /// Largest solve time [ms].
    pub max_ms: f64,
    /// Mean solve time [ms].
    pub mean_ms: f64,
    /// Mean iterations per solve (SQP iterations, 1 for RTI, IPOPT iterations).
    pub mean_iterations: f64,
    /// Largest iteration count.
    pub max_iterations: usize,
    /// Unsuccessful solves (see the module docs).
    pub failures: usize,
    /// Objective of the first solve's returned trajectory (for RTI: after its one step).
    pub first_objective: f64,
    /// Count of each final status.
    pub statuses: BTreeMap<String, usize>,
}

pub use canal_sim::stats::percentiles;

fn solver_stats(times: &[f64], iterations: &[usize], failures: usize, first_objective: f64, statuses: BTreeMap<String, usize>) -> SolverStats {
    let (median_ms, p90_ms, max_ms) = percentiles(times);
    let n = times.len().max(1) as f64;
    SolverStats {
        solves: times.len(),
        median_ms,
        p90_ms,
        max_ms,
        mean_ms: times.iter().sum::<f64>() / n,
        mean_iterations: iterations.iter().sum::<usize>() as f64 / n,
        max_iterations: iterations.iter().copied().max().unwrap_or(0),
        failures,
        first_objective,
        statuses,
    }
}

fn loop_stats(run: &ClosedLoop) -> SolverStats {
    let times: Vec<f64> = run.steps.iter().map(|s| s.wall_ms).collect();
    let iters: Vec<usize> = run.steps.iter().map(|s| s.report.map_or(0, |r| r.iterations)).collect();
    let mut statuses = BTreeMap::new();
    for s in &run.steps {
        let key = s.report.map_or_else(|| "Error".to_string(), |r| format!("{:?}", r.status));
        *statuses.entry(key).or_insert(0) += 1;
    }
    let failures = run.steps.iter().filter(|s| !s.success).count();
    let first = run.steps.first().map_or(f64::NAN, |s| s.objective);
    solver_stats(&times, &iters, failures, first, statuses)
}

/// Fractions of solves with each kind of active constraint.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ActiveFractions {
    /// Solves counted (converged ones; all for RTI).
    pub solves_counted: usize,
    /// Any obstacle ellipse (spec: 66 %).
    pub obstacle_ellipse: f64,
    /// Per obstacle slot.
    pub per_obstacle: [f64; 2],
    /// Any wall.
    pub wall: f64,
    /// The starboard wall together with the obstacle-2 ellipse (spec: 6.5 %).
    pub starboard_wall_and_obstacle_2: f64,
    /// A thrust bound (spec: 3.5 %).
    pub thrust_bound: f64,
    /// A u, v or r bound (spec: never).
    pub state_bound: f64,
}

fn active_fractions<'a>(sets: impl Iterator<Item = &'a ActiveSet>) -> ActiveFractions {
    let sets: Vec<&ActiveSet> = sets.collect();
    let n = sets.len();
    let frac = |f: &dyn Fn(&ActiveSet) -> bool| if n == 0 { f64::NAN } else { sets.iter().filter(|s| f(s)).count() as f64 / n as f64 };
    ActiveFractions {
        solves_counted: n,
        obstacle_ellipse: frac(&|s| s.obstacle[0] || s.obstacle[1]),
        per_obstacle: [frac(&|s| s.obstacle[0]), frac(&|s| s.obstacle[1])],
        wall: frac(&|s| s.wall[0] || s.wall[1]),
        starboard_wall_and_obstacle_2: frac(&|s| s.wall[STARBOARD_WALL] && s.obstacle[1]),
        thrust_bound: frac(&|s| s.thrust),
        state_bound: frac(&|s| s.state_bound),
    }
}

/// Safety and tracking of a closed loop (measures defined in the module docs).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClosedLoopMetrics {
    /// Min footprint clearance to each obstacle's ellipse [m] (< 0: collision).
    pub min_clearance_m: [f64; 2],
    /// Time of that minimum [s].
    pub min_clearance_time_s: [f64; 2],
    /// Smallest ellipse constraint value per obstacle (>= 1: outside the inflated ellipse).
    pub min_ellipse_value: [f64; 2],
    /// Min footprint clearance to the walls [m].
    pub min_wall_clearance_m: f64,
    /// Largest |y - (-1.5)| of the hull centre [m].
    pub max_lane_deviation_m: f64,
    /// x of the hull centre at the end [m].
    pub final_x_m: f64,
    /// Sum over the steps of the stage cost l(x̂_0, f_0) of the applied input (comparable
    /// between runs of equal length).
    pub closed_loop_cost: f64,
}

fn closed_loop_metrics(run: &ClosedLoop) -> Result<ClosedLoopMetrics, BenchError> {
    let mut m = ClosedLoopMetrics {
        min_clearance_m: [f64::INFINITY; 2],
        min_clearance_time_s: [0.0; 2],
        min_ellipse_value: [f64::INFINITY; 2],
        min_wall_clearance_m: f64::INFINITY,
        max_lane_deviation_m: 0.0,
        final_x_m: run.plant.last().map_or(f64::NAN, |z| z[0]),
        closed_loop_cost: 0.0,
    };
    let delta = stage_params(0.0, 0).delta;
    for (j, z) in run.plant.iter().enumerate() {
        let t = j as f64 * CONTROL_PERIOD;
        let discs = vessel::disc_centres(z[0], z[1], z[2]);
        for (i, o) in OBSTACLES.iter().enumerate() {
            let c = o.position(t);
            let (s, co) = o.heading.sin_cos();
            let (alpha, beta) = (o.a + vessel::R_DISC + delta, o.b + vessel::R_DISC + delta);
            for p in &discs {
                let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
                let (lx, ly) = (co * dx + s * dy, -s * dx + co * dy);
                let clearance = point_ellipse_signed_distance(o.a, o.b, lx, ly) - vessel::R_DISC;
                if clearance < m.min_clearance_m[i] {
                    m.min_clearance_m[i] = clearance;
                    m.min_clearance_time_s[i] = t;
                }
                m.min_ellipse_value[i] = m.min_ellipse_value[i].min((lx / alpha).powi(2) + (ly / beta).powi(2));
            }
        }
        for p in &discs {
            m.min_wall_clearance_m = m.min_wall_clearance_m.min(WALL_Y - p[1].abs() - vessel::R_DISC);
        }
        m.max_lane_deviation_m = m.max_lane_deviation_m.max((z[1] - LANE_Y).abs());
    }
    let mut kernels = Kernels::new();
    for s in &run.steps {
        m.closed_loop_cost += kernels.stage_cost(&s.snapshot.x0, &s.applied, &s.snapshot.params[..cb::NP], None)?;
    }
    Ok(m)
}

/// Where the converged SQP's time goes (means per solve).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SqpBreakdown {
    /// Kernel evaluations and QP assembly [ms].
    pub kernels_ms: f64,
    /// QP solves [ms].
    pub qp_ms: f64,
    /// Line search [ms].
    pub line_search_ms: f64,
    /// Rest of the solve call (bookkeeping, residuals outside the phases) [ms].
    pub other_ms: f64,
    /// Whole solve call as timed by the solver [ms].
    pub total_ms: f64,
    /// Interior-point iterations per SQP iteration.
    pub qp_iterations_per_sqp_iteration: f64,
    /// Interior-point iterations per solve.
    pub qp_iterations_per_solve: f64,
    /// Total QP time over total interior-point iterations of the run [µs].
    pub qp_us_per_ipm_iteration: f64,
}

fn sqp_breakdown(run: &ClosedLoop) -> SqpBreakdown {
    let reps: Vec<&SqpReport> = run.steps.iter().filter_map(|s| s.report.as_ref()).collect();
    let n = reps.len().max(1) as f64;
    let mean = |f: &dyn Fn(&SqpReport) -> f64| reps.iter().map(|r| f(r)).sum::<f64>() / n * 1e3;
    let (k, q, l, t) = (mean(&|r| r.timing.kernels), mean(&|r| r.timing.qp), mean(&|r| r.timing.line_search), mean(&|r| r.timing.total));
    let qp_it: usize = reps.iter().map(|r| r.qp_iterations).sum();
    let sqp_it: usize = reps.iter().map(|r| r.iterations).sum();
    SqpBreakdown {
        kernels_ms: k,
        qp_ms: q,
        line_search_ms: l,
        other_ms: t - k - q - l,
        total_ms: t,
        qp_iterations_per_sqp_iteration: qp_it as f64 / sqp_it.max(1) as f64,
        qp_iterations_per_solve: qp_it as f64 / n,
        qp_us_per_ipm_iteration: qp_us_per_ipm_iteration(&reps),
    }
}

/// Total QP time over total interior-point iterations [µs] (0 without iterations).
fn qp_us_per_ipm_iteration(reps: &[&SqpReport]) -> f64 {
    let qp_s: f64 = reps.iter().map(|r| r.timing.qp).sum();
    let it: usize = reps.iter().map(|r| r.qp_iterations).sum();
    if it == 0 {
        0.0
    } else {
        qp_s * 1e6 / it as f64
    }
}

/// RTI latency split (means per step).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RtiBreakdown {
    /// Preparation phase (linearise, build the QP) [ms].
    pub prepare_ms: f64,
    /// Feedback phase (QP solve, step) [ms]: the latency after the measurement arrives.
    pub feedback_ms: f64,
    /// Median feedback phase [ms].
    pub feedback_median_ms: f64,
    /// Interior-point iterations per step.
    pub qp_iterations_per_step: f64,
    /// Total QP time over total interior-point iterations of the RTI run [µs].
    pub qp_us_per_ipm_iteration: f64,
    /// Median KKT stationarity residual at the linearisation points.
    pub median_res_stat: f64,
    /// Largest constraint violation (equality or inequality) at the linearisation points.
    pub max_res_constraints: f64,
}

fn rti_breakdown(run: &ClosedLoop) -> RtiBreakdown {
    let reps: Vec<&SqpReport> = run.steps.iter().filter_map(|s| s.report.as_ref()).collect();
    let n = reps.len().max(1) as f64;
    let fb: Vec<f64> = reps.iter().map(|r| r.timing.feedback * 1e3).collect();
    let stat: Vec<f64> = reps.iter().map(|r| r.res_stat).collect();
    RtiBreakdown {
        prepare_ms: reps.iter().map(|r| r.timing.prepare).sum::<f64>() / n * 1e3,
        feedback_ms: fb.iter().sum::<f64>() / n,
        feedback_median_ms: percentiles(&fb).0,
        qp_iterations_per_step: reps.iter().map(|r| r.qp_iterations).sum::<usize>() as f64 / n,
        qp_us_per_ipm_iteration: qp_us_per_ipm_iteration(&reps),
        median_res_stat: percentiles(&stat).0,
        max_res_constraints: reps.iter().map(|r| r.res_eq.max(r.res_ineq)).fold(0.0, f64::max),
    }
}

/// How IPOPT's solutions compare with the SQP's on the same snapshots.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Agreement {
    /// Snapshots where both converged.
    pub both_converged: usize,
    /// Of those, snapshots with max |x_sqp - x_ipopt| < [`SAME_MINIMUM_TOL`] (same local minimum).
    pub same_minimum: usize,
    /// Of those, the largest relative objective difference.
    pub max_rel_objective_diff_same_minimum: f64,
    /// Relative objective difference of the first solve.
    pub first_rel_objective_diff: f64,
    /// Largest state difference of the first solve.
    pub first_max_state_diff: f64,
}

/// Max state difference under which two solutions count as the same local minimum.
pub const SAME_MINIMUM_TOL: f64 = 1e-3;

/// Largest absolute difference of two equally long slices.
pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// |a - b| / max(|a|, |b|, 1e-12).
pub fn rel_diff(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1e-12)
}

/// The machine and conditions of the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Machine {
    /// CPU model (from /proc/cpuinfo where available).
    pub cpu: String,
    /// Logical CPUs available to this process.
    pub logical_cpus: usize,
    /// OS and architecture.
    pub os: String,
    /// Build profile of this binary (`release` or `debug`).
    pub profile: &'static str,
    /// Widest vector instruction set the solver was compiled for (`avx512f`, `avx2`, `avx`,
    /// `sse2`, `scalar`): host builds target the build machine's CPU (`.cargo/config.toml`).
    /// `avx512f` says the compiler may use it; LLVM's cost model still prefers 256-bit vectors
    /// on most such CPUs, and the solver's explicit four-lane kernels are 256 bits wide.
    pub vector_isa: &'static str,
    /// 1-minute load average before and after the run (other processes share the machine).
    pub load_average: [Option<f64>; 2],
    /// Unix time of the start [s].
    pub unix_time: u64,
    /// How the figures were taken.
    pub conditions: String,
}

/// The widest vector extension this build may use (it is compiled with the runtime's flags).
fn vector_isa() -> &'static str {
    if cfg!(target_feature = "avx512f") {
        "avx512f"
    } else if cfg!(target_feature = "avx2") {
        "avx2"
    } else if cfg!(target_feature = "avx") {
        "avx"
    } else if cfg!(target_feature = "sse2") {
        "sse2"
    } else {
        "scalar"
    }
}

fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg").ok()?.split_whitespace().next()?.parse().ok()
}

fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("model name")).and_then(|l| l.split(':').nth(1)).map(|s| s.trim().to_string()))
        .unwrap_or_else(|| "unknown".into())
}

/// Per-step figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trace {
    /// SQP solve times [ms].
    pub sqp_ms: Vec<f64>,
    /// SQP iterations.
    pub sqp_iterations: Vec<usize>,
    /// SQP statuses.
    pub sqp_status: Vec<String>,
    /// SQP objectives.
    pub sqp_objective: Vec<f64>,
    /// RTI step times [ms] (empty without RTI).
    pub rti_ms: Vec<f64>,
    /// IPOPT solve times [ms] (empty without IPOPT).
    pub ipopt_ms: Vec<f64>,
    /// IPOPT iterations.
    pub ipopt_iterations: Vec<i64>,
    /// IPOPT objectives.
    pub ipopt_objective: Vec<f64>,
}

/// IPOPT part of the result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IpoptPart {
    /// Timing and convergence.
    pub stats: SolverStats,
    /// Median of IPOPT's own `t_wall_total` [ms].
    pub ipopt_internal_median_ms: f64,
    /// Active constraints of its converged solutions (same measure as the SQP's).
    pub active: ActiveFractions,
    /// Agreement with the SQP.
    pub agreement: Agreement,
    /// Interpreter used.
    pub python: String,
    /// CasADi version.
    pub casadi_version: String,
    /// IPOPT options reported by the tool.
    pub settings: BTreeMap<String, serde_json::Value>,
}

/// Everything the benchmark measured; serialises to the `--json` output.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchResult {
    /// `canal-bench-v1`.
    pub bench: &'static str,
    /// Control steps.
    pub steps: usize,
    /// Control period [s].
    pub control_period_s: f64,
    /// (a) converged SQP.
    pub sqp: SolverStats,
    /// (b) RTI in its own closed loop.
    pub rti: Option<SolverStats>,
    /// (c) IPOPT replaying (a)'s snapshots.
    pub ipopt: Option<SolverStats>,
    /// Median IPOPT time over median SQP time.
    pub ratio_ipopt_over_sqp: Option<f64>,
    /// Median IPOPT time over median RTI step time (same run).
    pub ratio_ipopt_over_rti: Option<f64>,
    /// Total QP time over total interior-point iterations of the converged SQP run [µs]
    /// (the RTI run's is in `rti_breakdown`).
    pub qp_us_per_ipm_iteration: f64,
    /// Closed-loop safety of (a).
    pub sqp_closed_loop: ClosedLoopMetrics,
    /// Closed-loop safety of (b).
    pub rti_closed_loop: Option<ClosedLoopMetrics>,
    /// Active constraints of (a)'s converged solves.
    pub sqp_active: ActiveFractions,
    /// Active constraints of (b)'s predictions (all steps).
    pub rti_active: Option<ActiveFractions>,
    /// Where (a)'s time goes.
    pub sqp_breakdown: SqpBreakdown,
    /// (b)'s latency split.
    pub rti_breakdown: Option<RtiBreakdown>,
    /// IPOPT details.
    pub ipopt_details: Option<IpoptPart>,
    /// Our QP solver and HPIPM on the QPs of (a) ([`qp_reference`]).
    pub qp_reference: Option<qp_reference::QpReference>,
    /// Settings of (a).
    pub sqp_settings: SqpSettings,
    /// Settings of (b).
    pub rti_settings: SqpSettings,
    /// Machine and conditions.
    pub machine: Machine,
    /// Per-step figures (when requested).
    pub trace: Option<Trace>,
}

impl BenchResult {
    /// Pretty JSON.
    pub fn to_json(&self) -> String {
        // plain data with string keys: serialisation cannot fail
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}

/// Runs the benchmark (module docs): (a) converged SQP, (b) RTI, (c) IPOPT replay.
pub fn run_canal_bench(opts: &BenchOptions) -> Result<BenchResult, BenchError> {
    opts.validate()?;
    check_model()?;
    let unix_time = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let load_start = load_average();
    // find Python first so a missing interpreter fails before minutes of solving
    let mut ipopt_ref = if opts.run_ipopt { Some(IpoptReference::new(opts.python.as_deref(), &opts.root())?) } else { None };
    // the interpreter the IPOPT reference found, else the same search
    let hpipm_python = match (opts.run_hpipm, &ipopt_ref) {
        (false, _) => None,
        (true, Some(r)) => Some(r.python.clone()),
        (true, None) => Some(find_python(opts.python.as_deref())?.0),
    };

    // the QPs are copied out only for the QP reference, which solves them again after the loops
    let sqp_run = closed_loop(opts.sqp_settings, opts.steps, opts.progress.then_some("SQP"), opts.run_hpipm)?;
    let rti_run = if opts.run_rti { Some(closed_loop(opts.rti_settings, opts.steps, opts.progress.then_some("RTI"), opts.run_hpipm)?) } else { None };

    let sqp = loop_stats(&sqp_run);
    let ipopt = match ipopt_ref.as_mut() {
        None => None,
        Some(reference) => {
            if opts.progress {
                eprintln!("IPOPT: replaying {} snapshots through CasADi ...", opts.steps);
            }
            let snaps: Vec<Snapshot> = sqp_run.steps.iter().map(|s| s.snapshot.clone()).collect();
            let (gx, gu) = &sqp_run.steps[0].guess;
            let sols = reference.replay(&snaps, (gx, gu))?;
            Some(ipopt_part(reference, &sqp_run, &sols)?)
        }
    };

    let qp_ref = match hpipm_python {
        None => None,
        Some(python) => {
            if opts.progress {
                eprintln!("QP reference: our QP solver and HPIPM on the QPs of the SQP run ...");
            }
            Some(qp_reference::qp_reference(&python, &opts.root(), &sqp_run, rti_run.as_ref())?)
        }
    };

    let trace = opts.trace.then(|| Trace {
        sqp_ms: sqp_run.steps.iter().map(|s| s.wall_ms).collect(),
        sqp_iterations: sqp_run.steps.iter().map(|s| s.report.map_or(0, |r| r.iterations)).collect(),
        sqp_status: sqp_run.steps.iter().map(|s| s.report.map_or_else(|| "Error".into(), |r| format!("{:?}", r.status))).collect(),
        sqp_objective: sqp_run.steps.iter().map(|s| s.objective).collect(),
        rti_ms: rti_run.as_ref().map_or_else(Vec::new, |r| r.steps.iter().map(|s| s.wall_ms).collect()),
        ipopt_ms: ipopt.as_ref().map_or_else(Vec::new, |p| p.1.iter().map(|s| s.solve_ms).collect()),
        ipopt_iterations: ipopt.as_ref().map_or_else(Vec::new, |p| p.1.iter().map(|s| s.iterations).collect()),
        ipopt_objective: ipopt.as_ref().map_or_else(Vec::new, |p| p.1.iter().map(|s| s.objective).collect()),
    });
    let ipopt_details = ipopt.map(|p| p.0);
    let ipopt_stats = ipopt_details.as_ref().map(|p| p.stats.clone());
    let rti = rti_run.as_ref().map(loop_stats);
    let sqp_breakdown = sqp_breakdown(&sqp_run);
    let result = BenchResult {
        bench: BENCH_NAME,
        steps: opts.steps,
        control_period_s: CONTROL_PERIOD,
        ratio_ipopt_over_sqp: ipopt_stats.as_ref().map(|i| i.median_ms / sqp.median_ms),
        ratio_ipopt_over_rti: ipopt_stats.as_ref().zip(rti.as_ref()).map(|(i, r)| i.median_ms / r.median_ms),
        qp_us_per_ipm_iteration: sqp_breakdown.qp_us_per_ipm_iteration,
        sqp,
        rti,
        ipopt: ipopt_stats,
        sqp_closed_loop: closed_loop_metrics(&sqp_run)?,
        rti_closed_loop: rti_run.as_ref().map(closed_loop_metrics).transpose()?,
        sqp_active: active_fractions(sqp_run.steps.iter().filter(|s| s.success).map(|s| &s.active)),
        rti_active: rti_run.as_ref().map(|r| active_fractions(r.steps.iter().map(|s| &s.active))),
        sqp_breakdown,
        rti_breakdown: rti_run.as_ref().map(rti_breakdown),
        ipopt_details,
        qp_reference: qp_ref,
        sqp_settings: opts.sqp_settings,
        rti_settings: opts.rti_settings,
        machine: Machine {
            cpu: cpu_model(),
            logical_cpus: std::thread::available_parallelism().map_or(1, |n| n.get()),
            os: format!("{} {}", std::env::consts::OS, std::env::consts::ARCH),
            profile: if cfg!(debug_assertions) { "debug" } else { "release" },
            vector_isa: vector_isa(),
            load_average: [load_start, load_average()],
            unix_time,
            conditions: "one thread, runs in sequence (SQP, RTI, then IPOPT in a Python subprocess); \
                         SQP/RTI: std::time::Instant around each solve call; IPOPT: time.perf_counter \
                         around the nlpsol call (CasADi SX virtual machine, no JIT, MUMPS)"
                .into(),
        },
        trace,
    };
    Ok(result)
}

fn ipopt_part(reference: &IpoptReference, sqp_run: &ClosedLoop, sols: &[IpoptSolve]) -> Result<(IpoptPart, Vec<IpoptSolve>), BenchError> {
    let times: Vec<f64> = sols.iter().map(|s| s.solve_ms).collect();
    let iters: Vec<usize> = sols.iter().map(|s| s.iterations.max(0) as usize).collect();
    let mut statuses = BTreeMap::new();
    for s in sols {
        *statuses.entry(s.status.clone()).or_insert(0) += 1;
    }
    let failures = sols.iter().filter(|s| !s.success).count();
    let stats = solver_stats(&times, &iters, failures, sols.first().map_or(f64::NAN, |s| s.objective), statuses);
    let internal: Vec<f64> = sols.iter().map(|s| s.ipopt_wall_ms).collect();

    let mut kernels = Kernels::new();
    let mut sets = Vec::new();
    let mut agreement = Agreement {
        both_converged: 0,
        same_minimum: 0,
        max_rel_objective_diff_same_minimum: 0.0,
        first_rel_objective_diff: f64::NAN,
        first_max_state_diff: f64::NAN,
    };
    for (i, (sol, step)) in sols.iter().zip(&sqp_run.steps).enumerate() {
        let (xs, us) = (sol.states(), sol.inputs());
        if sol.success {
            sets.push(active_set(&mut kernels, &xs, &us, &step.snapshot.params)?);
        }
        let dx = max_abs_diff(&xs, &step.solution.0);
        let dj = rel_diff(step.objective, sol.objective);
        if i == 0 {
            agreement.first_rel_objective_diff = dj;
            agreement.first_max_state_diff = dx;
        }
        if sol.success && step.success {
            agreement.both_converged += 1;
            if dx < SAME_MINIMUM_TOL {
                agreement.same_minimum += 1;
                agreement.max_rel_objective_diff_same_minimum = agreement.max_rel_objective_diff_same_minimum.max(dj);
            }
        }
    }
    let part = IpoptPart {
        stats,
        ipopt_internal_median_ms: percentiles(&internal).0,
        active: active_fractions(sets.iter()),
        agreement,
        python: reference.python.display().to_string(),
        casadi_version: reference.casadi_version.clone(),
        settings: reference.settings.clone(),
    };
    Ok((part, sols.to_vec()))
}

// ---- table ------------------------------------------------------------------------------

fn pct(v: f64) -> String {
    if v.is_nan() {
        "-".into()
    } else {
        format!("{:.1} %", 100.0 * v)
    }
}

impl fmt::Display for BenchResult {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{} closed loop: {} steps at {:.0} Hz ({} build, {} code, {}, {} CPUs, load {:?})",
            self.bench,
            self.steps,
            1.0 / self.control_period_s,
            self.machine.profile,
            self.machine.vector_isa,
            self.machine.cpu,
            self.machine.logical_cpus,
            self.machine.load_average
        )?;
        writeln!(f, "{:<28} {:>9} {:>9} {:>9} {:>8} {:>8} {:>14}", "solver", "median ms", "p90 ms", "max ms", "mean it", "failures", "first obj")?;
        let mut row = |name: &str, s: &SolverStats| {
            writeln!(f, "{:<28} {:>9.3} {:>9.3} {:>9.3} {:>8.2} {:>8} {:>14.8}", name, s.median_ms, s.p90_ms, s.max_ms, s.mean_iterations, s.failures, s.first_objective)
        };
        row("SQP (converged)", &self.sqp)?;
        if let Some(r) = &self.rti {
            row("RTI (own closed loop)", r)?;
        }
        if let Some(i) = &self.ipopt {
            row("IPOPT (replay of SQP run)", i)?;
        }
        if let Some(r) = self.ratio_ipopt_over_sqp {
            writeln!(f, "IPOPT / SQP median time: {r:.1}x")?;
        }
        if let Some(r) = self.ratio_ipopt_over_rti {
            writeln!(f, "IPOPT / RTI median time: {r:.1}x")?;
        }
        let b = &self.sqp_breakdown;
        writeln!(f, "SQP time per solve: kernels {:.3} ms, QP {:.3} ms, line search {:.3} ms, other {:.3} ms; {:.1} QP iterations per SQP iteration, {:.1} us per QP iteration", b.kernels_ms, b.qp_ms, b.line_search_ms, b.other_ms, b.qp_iterations_per_sqp_iteration, b.qp_us_per_ipm_iteration)?;
        if let Some(r) = &self.rti_breakdown {
            writeln!(f, "RTI per step: prepare {:.3} ms, feedback {:.3} ms (median {:.3}), {:.1} QP iterations, {:.1} us per QP iteration", r.prepare_ms, r.feedback_ms, r.feedback_median_ms, r.qp_iterations_per_step, r.qp_us_per_ipm_iteration)?;
        }
        writeln!(f, "{:<28} {:>10} {:>10} {:>14} {:>10} {:>10}", "active (spec)", "ellipse", "", "wall+obs2", "thrust", "u,v,r")?;
        writeln!(f, "{:<28} {:>10} {:>10} {:>14} {:>10} {:>10}", "  spec", "66 %", "", "6.5 %", "3.5 %", "0 %")?;
        let mut act = |name: &str, a: &ActiveFractions| {
            writeln!(f, "{:<28} {:>10} {:>10} {:>14} {:>10} {:>10}", name, pct(a.obstacle_ellipse), format!("n={}", a.solves_counted), pct(a.starboard_wall_and_obstacle_2), pct(a.thrust_bound), pct(a.state_bound))
        };
        act("  SQP", &self.sqp_active)?;
        if let Some(a) = &self.rti_active {
            act("  RTI", a)?;
        }
        if let Some(a) = self.ipopt_details.as_ref().map(|p| &p.active) {
            act("  IPOPT", a)?;
        }
        let mut cl = |name: &str, m: &ClosedLoopMetrics| {
            writeln!(f, "{name} closed loop: clearance obs1 {:.3} m (t={:.1} s), obs2 {:.3} m (t={:.1} s), walls {:.3} m; min ellipse value {:.4} / {:.4}; final x {:.2} m, cost {:.2}", m.min_clearance_m[0], m.min_clearance_time_s[0], m.min_clearance_m[1], m.min_clearance_time_s[1], m.min_wall_clearance_m, m.min_ellipse_value[0], m.min_ellipse_value[1], m.final_x_m, m.closed_loop_cost)
        };
        cl("SQP", &self.sqp_closed_loop)?;
        if let Some(m) = &self.rti_closed_loop {
            cl("RTI", m)?;
        }
        if let Some(p) = &self.ipopt_details {
            let a = &p.agreement;
            writeln!(f, "IPOPT vs SQP: {} both converged, {} same minimum (max state diff < {}), max rel objective diff there {:.2e}; first solve: rel obj diff {:.2e}, max state diff {:.2e}", a.both_converged, a.same_minimum, SAME_MINIMUM_TOL, a.max_rel_objective_diff_same_minimum, a.first_rel_objective_diff, a.first_max_state_diff)?;
        }
        if let Some(q) = &self.qp_reference {
            for (name, set) in &q.sets {
                let o = &set.ours;
                writeln!(
                    f,
                    "QP reference, {name} ({} QPs, cold, median of {}): ours {:.1} us per IPM iteration ({:.1} marginal + {:.0} per solve), {:.1} iterations, median {:.0} us, {} solved",
                    set.qps, set.repeats, o.us_per_ipm_iteration, o.marginal_us_per_ipm_iteration, o.per_solve_us, o.iterations_per_qp, o.median_solve_us, o.solved
                )?;
                for (mode, h) in &set.hpipm {
                    let r = set.ratio_ours_over_hpipm_per_ipm_iteration.get(mode).copied().unwrap_or(f64::NAN);
                    let rm = set.ratio_ours_over_hpipm_median_solve.get(mode).copied().unwrap_or(f64::NAN);
                    writeln!(
                        f,
                        "  HPIPM {mode:<8} {:.1} us per IPM iteration ({:.1} marginal + {:.0} per solve), {:.1} iterations, median {:.0} us, {} solved, same objective {}/{} ({} within the duality gap); ours/HPIPM {r:.2}x per iteration, {rm:.2}x median solve",
                        h.us_per_ipm_iteration, h.marginal_us_per_ipm_iteration, h.per_solve_us, h.iterations_per_qp, h.median_solve_us, h.solved, h.same_objective, set.qps, h.same_within_duality_gap
                    )?;
                }
            }
            if let Some(t) = q.hpipm_build.get("blasfeo_target") {
                writeln!(f, "  (HPIPM of CasADi {}, BLASFEO target {t})", q.hpipm_build.get("casadi_version").map_or("?", String::as_str))?;
            }
        }
        Ok(())
    }
}
