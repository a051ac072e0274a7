//! `ra-mpcc`: the command line of the planner application.
//!
//! * `evaluate`: the paper's simulation study (Table I, figures) into `results/`;
//!   `evaluate --shard i/n` runs one slice of it, `merge` combines the slices;
//! * `run <scenario.toml> --method m`: one run with a short summary;
//! * `bench canal-bench-v1 --json file`: the solver benchmark against CasADi + IPOPT;
//! * `bench planner --json file`: the RA-MPCC planner's plan times on the paper suite;
//! * `export <model> --out dir`: a generated solver as a self-contained C library;
//! * `replay RUN.json --out page.html`: the interactive HTML replay of a run file;
//! * `maps --out dir`: write the canal occupancy grids as ROS map_server files;
//! * `tune --suite scenarios/tuning --param h --values ...`: the deterministic tuning
//!   procedure of a planner parameter on a tuning suite (JSON of the grid and the choice).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use canal_sim::eval::{self, EvalOptions};
use canal_sim::{canal_maps, methods, replay};

#[derive(Parser)]
#[command(name = "ra-mpcc", version, about = "Regulations-aware MPCC for autonomous surface vessels in urban canals")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the evaluation plan (sim/src/eval/plan.rs): every method on the top-level suite
    /// (`scenarios/paper`) at every K, every test suite of `scenarios/*/suite.toml`, and the
    /// ablation variants on the top-level suite at the first K; write report.md, metrics.json,
    /// run files and figures.
    Evaluate {
        /// The top-level suite (Table I of the paper).
        #[arg(long, default_value = "scenarios/paper")]
        suite: PathBuf,
        /// Where the other test suites are found: every sub-folder with a `suite.toml` whose
        /// role is "test".
        #[arg(long, default_value = "scenarios")]
        suites_root: PathBuf,
        /// Evaluate the top-level suite only (no other test suite).
        #[arg(long, alias = "no-multi")]
        no_suites: bool,
        /// Do not run the ablation variants on the top-level suite.
        #[arg(long)]
        no_ablations: bool,
        /// Seeded runs per scenario and method (default: a suite's `runs`, else 10); given,
        /// it applies to every suite.
        #[arg(long)]
        runs: Option<usize>,
        /// Methods, comma separated (default: a suite's `methods`, else
        /// ra-mpcc,lmpcc,bfs-nmpc); given, they apply to every suite.
        #[arg(long, value_delimiter = ',')]
        methods: Option<Vec<String>>,
        /// Output directory: must not exist or be empty (see --force). The results appear there
        /// complete or not at all; an interrupted evaluation leaves `.<name>.incomplete-<pid>/`.
        /// Default: `results`, with --shard i/n `results-shard-<i>-of-<n>`.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace the contents of an existing results folder.
        #[arg(long)]
        force: bool,
        /// Base seed of the variations.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Worker threads (default: one per core).
        #[arg(long)]
        threads: Option<usize>,
        /// Do not draw figures.
        #[arg(long)]
        no_plots: bool,
        /// Emulate planner computers this many times slower than the reference machine (the
        /// deterministic per-plan budget is divided by K), comma separated: `1,4` evaluates
        /// everything at K = 1 and at K = 4 and reports both.
        #[arg(long, value_delimiter = ',', default_value = "1,4")]
        cpu_slowdown: Vec<f64>,
        /// Also stop each plan at the planner's wall-clock limit, as on a boat (the results then
        /// depend on the host's speed and load).
        #[arg(long)]
        wall_clock_limit: bool,
        /// Run only shard i of n (1-based: 1/4 .. 4/4) of the work, balanced by expected cost,
        /// and write a shard result for `merge` (see sim/src/eval/shard.rs and deploy/).
        #[arg(long, value_parser = parse_shard)]
        shard: Option<canal_sim::eval::shard::ShardSpec>,
    },
    /// Combine the shard results of `evaluate --shard 1/n .. n/n` into the results one
    /// unsharded `evaluate` writes (report.md, metrics.json, run files, figures).
    Merge {
        /// Results folder to write (must not exist or be empty, see --force).
        #[arg(long)]
        out: PathBuf,
        /// Replace the contents of an existing results folder.
        #[arg(long)]
        force: bool,
        /// The shard result folders, every shard of the evaluation once, in any order.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
    },
    /// Run one scenario once and print a summary.
    Run {
        /// Scenario file.
        scenario: PathBuf,
        /// Method (default: the scenario's `ego.method`).
        #[arg(long)]
        method: Option<String>,
        /// Trajectory figure to write.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Run file (JSON trajectory) to write.
        #[arg(long)]
        run_file: Option<PathBuf>,
        /// Seed of the variation.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Index of the seeded variation.
        #[arg(long, default_value_t = 0)]
        run_index: usize,
        /// Planner computer slowdown (see `evaluate --cpu-slowdown`).
        #[arg(long, default_value_t = 1.0)]
        cpu_slowdown: f64,
        /// Also stop each plan at the planner's wall-clock limit.
        #[arg(long)]
        wall_clock_limit: bool,
    },
    /// Time the solvers: `canal-bench-v1` (the fixed closed loop: our converged SQP, our RTI,
    /// and CasADi + IPOPT replaying the same sequence) or `planner` (the RA-MPCC planner's
    /// plans of the paper suite, regenerated deterministically and replayed).
    Bench {
        /// Benchmark name: `canal-bench-v1` or `planner`.
        name: String,
        /// Write the results as JSON to this file.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Control steps (the benchmark is 200).
        #[arg(long, default_value_t = canal_bench::STEPS)]
        steps: usize,
        /// Skip the IPOPT replay.
        #[arg(long)]
        no_ipopt: bool,
        /// Skip the QP reference (our QP solver and HPIPM on the SQP run's QPs).
        #[arg(long)]
        no_hpipm: bool,
        /// `planner`: the suite whose plans are replayed.
        #[arg(long, default_value = "scenarios/paper")]
        suite: PathBuf,
        /// `planner`: planner computer slowdown of the recording and replay (deterministic budget).
        #[arg(long, default_value_t = 1.0)]
        cpu_slowdown: f64,
        /// `planner`: print the SQP iteration log of every plan that reaches the budget.
        #[arg(long)]
        trace_over_budget: bool,
    },
    /// Export a generated solver as a self-contained C library for firmware (header, a
    /// `no_std` static library without allocator, kernels, Makefile, example).
    Export {
        /// Model name (file stem or display name, e.g. `canal-bench-v1`).
        model: String,
        /// Output folder (created; must be empty or a previous export).
        #[arg(long)]
        out: PathBuf,
    },
    /// Write the interactive HTML replay of a run file (self-contained; `evaluate` writes one
    /// beside every run file).
    Replay {
        /// Run file (`runs/*.json` of an evaluation, or `run --run-file`).
        run_file: PathBuf,
        /// Page to write (default: the run file with `.html`).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Tune a planner parameter on a tuning suite (role = "tuning"): run the suite for every
    /// candidate value and choose, per method, by the stated objective and tie rule (see
    /// sim/src/tuning.rs); writes the grid, every run and the choices as JSON and says whether
    /// the planner defaults equal the choices (they are not changed).
    Tune {
        /// Tuning suite (its suite.toml must say role = "tuning").
        #[arg(long, default_value = "scenarios/tuning")]
        suite: PathBuf,
        /// Parameter: h (J_HO lateral spread, both MPC methods), q_row or q_ho.
        #[arg(long, default_value = "h")]
        param: String,
        /// Candidate values, comma separated (ties: the paper's value, else the closest to it).
        #[arg(long, value_delimiter = ',', default_value = "0.5,0.75,1,1.25,1.5,2,3,4.8")]
        values: Vec<f64>,
        /// Methods tuned, comma separated: ra-mpcc, lmpcc, each on its own runs (default: the suite's).
        #[arg(long, value_delimiter = ',')]
        methods: Option<Vec<String>>,
        /// Runs per scenario (default: the suite's).
        #[arg(long)]
        runs: Option<usize>,
        /// Base seed of the variations.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Worker threads (default: one per core).
        #[arg(long)]
        threads: Option<usize>,
        /// JSON file to write.
        #[arg(long, default_value = "results/tuning.json")]
        out: PathBuf,
    },
    /// Write the canal maps (ROS map_server YAML + PGM).
    Maps {
        /// Output directory.
        #[arg(long, default_value = "results/maps")]
        out: PathBuf,
        /// Replace map files that exist already (without it nothing is overwritten).
        #[arg(long)]
        force: bool,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<(), Box<dyn std::error::Error>> {
    match cli.command {
        Command::Evaluate { suite, suites_root, no_suites, no_ablations, runs, methods: method_names, out, force, seed, threads, no_plots, cpu_slowdown, wall_clock_limit, shard } => {
            let registry = methods::registry();
            let started = std::time::Instant::now();
            let out = out.unwrap_or_else(|| match shard {
                Some(s) => PathBuf::from(format!("results-shard-{}-of-{}", s.index, s.count)),
                None => PathBuf::from("results"),
            });
            let base = EvalOptions {
                suite_dir: suite.clone(),
                seed,
                plots: !no_plots,
                threads,
                compute: canal_sim::ComputeModel { wall_clock_limit, ..Default::default() },
                cpu_slowdowns: cpu_slowdown,
                ..EvalOptions::default()
            };
            base.validate()?;
            let request = eval::PlanRequest { top_suite: suite, suites_root: (!no_suites).then_some(suites_root), ablations: !no_ablations, methods: method_names, runs, base };
            let mut plan = eval::EvalPlan::build(&request)?;
            if let Some(spec) = shard {
                plan.shard(spec, &eval::shard::CostModel::default())?;
            }
            let (out, reports) = eval::run_plan(&plan, &registry, &out, force)?;
            let mut failures = 0;
            for ((sub, report), entry) in reports.iter().zip(&plan.suites) {
                if !sub.is_empty() {
                    println!("suite {} in {sub}/{}:", report.suite, if entry.description.is_empty() { String::new() } else { format!(" ({})", entry.description) });
                }
                print!("{}", shard_line(&entry.options, report).unwrap_or_else(|| table_one(report)));
                failures += report.failed_runs() + report.scenario_errors.len();
            }
            if let Some(spec) = shard {
                // A shard's failed runs are data for `merge` (which reports them and fails like
                // evaluate); failing here would only make a scheduler retry a deterministic run.
                println!("wrote shard {spec} to {} (wall time {:.0} s; {failures} failed run(s) or scenario file(s), reported by merge)", out.display(), started.elapsed().as_secs_f64());
                return Ok(());
            }
            println!("wrote {} (wall time {:.0} s)", out.join("report.md").display(), started.elapsed().as_secs_f64());
            if failures > 0 {
                return Err(format!("{failures} run(s) or scenario file(s) failed; they are listed under \"Runs that failed\" in the report").into());
            }
        }
        Command::Merge { out, force, shards } => {
            let reports = eval::shard::merge(&shards, &out, force, &canal_sim::metrics::standard_metrics())?;
            let mut failures = 0;
            for (sub, report) in &reports {
                if !sub.is_empty() {
                    println!("suite in {sub}/:");
                }
                print!("{}", table_one(report));
                failures += report.failed_runs() + report.scenario_errors.len();
            }
            println!("merged {} shard(s) into {}", shards.len(), out.join("report.md").display());
            if failures > 0 {
                return Err(format!("{failures} run(s) or scenario file(s) failed; they are listed under \"Runs that failed\" in the report").into());
            }
        }
        Command::Run { scenario, method, plot, run_file, seed, run_index, cpu_slowdown, wall_clock_limit } => {
            let registry = methods::registry();
            let compute = compute_model(cpu_slowdown, wall_clock_limit)?;
            let summary = eval::run_single(&scenario, method.as_deref(), &registry, seed, run_index, plot.as_deref(), run_file.as_deref(), compute)?;
            println!("{summary}");
            if let Some(d) = &summary.diverged {
                return Err(format!("the run failed: {d}").into());
            }
        }
        Command::Bench { name, json, steps, no_ipopt, no_hpipm, suite, cpu_slowdown, trace_over_budget } => {
            if name == "planner" {
                let opts = canal_bench::planner_bench::PlannerBenchOptions { suite_dir: suite, compute: compute_model(cpu_slowdown, false)?, trace_over_budget, ..Default::default() };
                let result = canal_bench::planner_bench::run_planner_bench(&opts)?;
                print!("{result}");
                if let Some(path) = json {
                    std::fs::write(&path, result.to_json()).map_err(|e| format!("{}: {e}", path.display()))?;
                    println!("wrote {}", path.display());
                }
                return Ok(());
            }
            if name != "canal-bench-v1" && name != "canal_bench_v1" {
                return Err(format!("unknown benchmark `{name}` (available: canal-bench-v1, planner)").into());
            }
            let opts = canal_bench::BenchOptions { steps, run_ipopt: !no_ipopt, run_hpipm: !no_hpipm, progress: true, ..Default::default() };
            let result = canal_bench::run_canal_bench(&opts)?;
            print!("{result}");
            if let Some(path) = json {
                std::fs::write(&path, result.to_json()).map_err(|e| format!("{}: {e}", path.display()))?;
                println!("wrote {}", path.display());
            }
        }
        Command::Export { model, out } => {
            let mut request = solver_gen::export::ExportRequest::new(
                &model,
                ra_mpcc::generated_dir_of(&model).unwrap_or(ra_mpcc::solvers::GENERATED_DIR),
                concat!(env!("CARGO_MANIFEST_DIR"), "/runtime"),
                &out,
            );
            request.example = export_example(&model);
            let s = solver_gen::export::export_model(&request)?;
            println!(
                "exported {} ({}) to {}\n  header {}\n  library {} ({:.1} KB, no_std), solver memory block {} bytes (alignment {})\n  link with: lib/lib{}_solver.a build/lib{}_kernels.a {}\n  build the example: make -C {} run",
                s.display_name,
                s.model,
                s.out_dir.display(),
                s.header.display(),
                s.solver_library.display(),
                s.library_bytes as f64 / 1e3,
                s.memory_size,
                s.memory_align,
                s.model,
                s.model,
                s.native_libs,
                s.out_dir.display()
            );
        }
        Command::Replay { run_file, out } => {
            let record = replay::read_run_file(&run_file)?;
            let map = replay::load_run_map(&record)?;
            let out = out.unwrap_or_else(|| run_file.with_extension("html"));
            let bytes = replay::write_replay(&record, &map, &out)?;
            println!("wrote {} ({:.0} kB)", out.display(), bytes as f64 / 1e3);
        }
        Command::Tune { suite, param, values, methods, runs, seed, threads, out } => {
            let opts = canal_sim::tuning::TuneOptions { suite_dir: suite, param: param.parse()?, values, methods, runs, seed, threads };
            let result = canal_sim::tuning::tune(&opts)?;
            canal_sim::tuning::write_result(&result, &out)?;
            println!("{result}\nwrote {}", out.display());
        }
        Command::Maps { out, force } => {
            for p in canal_maps::generate_maps(&out, force)? {
                println!("wrote {}", p.display());
            }
        }
    }
    Ok(())
}

fn parse_shard(s: &str) -> Result<canal_sim::eval::shard::ShardSpec, String> {
    s.parse().map_err(|e: canal_sim::eval::shard::ShardError| e.to_string())
}

/// What a shard ran (its summaries cover a slice only, so no table), or None without --shard.
fn shard_line(opts: &EvalOptions, report: &eval::SuiteReport) -> Option<String> {
    let a = opts.shard.as_ref()?;
    let (mine, all) = a.costs();
    Some(format!(
        "shard {} of suite {}: {} of {} runs, expected cost {:.0} of {:.0} ({:.1} %)\n",
        a.spec,
        report.suite,
        report.runs.len(),
        a.plan.len(),
        mine,
        all,
        if all > 0.0 { 100.0 * mine / all } else { 0.0 }
    ))
}

fn compute_model(cpu_slowdown: f64, wall_clock_limit: bool) -> Result<canal_sim::ComputeModel, String> {
    if !(cpu_slowdown.is_finite() && cpu_slowdown >= 1.0) {
        return Err(format!("--cpu-slowdown must be a finite number >= 1 (got {cpu_slowdown})"));
    }
    Ok(canal_sim::ComputeModel { cpu_slowdown, wall_clock_limit })
}

/// Table I of the paper (the RH share under its three readings, the headline first: the mean
/// over the runs with violations; NaN: no run had violations) and the reliability headline,
/// per K, from a suite report.
fn table_one(r: &eval::SuiteReport) -> String {
    let mut s = String::new();
    for k in &r.cpu_slowdowns {
        let Some(at) = r.by_slowdown.get(&eval::slowdown_key(*k)) else { continue };
        s.push_str(&format!(
            "K = {k}\n{:<16} {:>6} {:>14} {:>10} {:>10} {:>12} {:>7} {:>9} {:>9} {:>7} {:>7} {:>11}\n",
            "method", "runs", "% RH w/ viol.", "% RH all", "% RH pool", "% collision", "% goal", "failures", "fallback", "stuck", "failed", "plan ms p99"
        ));
        for (name, m) in &at.methods {
            let n = |key: &str| m.number(key).unwrap_or(f64::NAN);
            s.push_str(&format!(
                "{:<16} {:>6} {:>14.2} {:>10.2} {:>10.2} {:>12.2} {:>7.1} {:>9} {:>9} {:>7} {:>7} {:>11.1}\n",
                name,
                m.runs,
                n("rh_violation_pct_runs_with_violations"),
                n("rh_violation_pct"),
                n("rh_violation_pct_pooled"),
                n("collision_pct"),
                n("goal_reached_pct"),
                n("solver_failures"),
                n("fallback_ticks"),
                n("stuck_runs"),
                m.failed_runs,
                n("plan_ms_p99")
            ));
        }
    }
    s
}

/// The application's example program for an exported model (the exporter itself is generic):
/// canal-bench-v1 gets the first snapshot of its benchmark.
fn export_example(model: &str) -> Option<solver_gen::export::ExampleProgram> {
    matches!(model, "canal-bench-v1" | "canal_bench_v1").then(|| solver_gen::export::ExampleProgram {
        template: CANAL_BENCH_EXAMPLE.to_string(),
        description: "solves the first canal-bench-v1 snapshot and prints status, iterations, objective, u_0".into(),
    })
}

/// `example.c` of the canal-bench-v1 export.
const CANAL_BENCH_EXAMPLE: &str = include_str!("export_examples/canal_bench_v1.c");
