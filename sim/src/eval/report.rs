//! `report.md`: generated from the [`MetricSet`]'s columns, so a new metric appears without an
//! edit here.

use std::collections::BTreeMap;

use super::{slowdown_key, MethodSummary, RunResult, SuiteReport};
use crate::metrics::{MetricSet, Table};
use crate::scenario::Scenario;
use crate::stats;

/// One markdown table: `labels` columns, then the metric columns of `table`, then `runs` and
/// `failed runs`; one row per (label cells, summary).
fn table(metrics: &MetricSet, table: Table, labels: &[&str], rows: &[(Vec<String>, &MethodSummary)]) -> String {
    let cols = metrics.columns(table);
    let mut s = String::new();
    let headers: Vec<String> = labels.iter().map(|l| l.to_string()).chain(cols.iter().map(|(_, c)| c.header.clone())).chain(["runs".into(), "failed runs".into()]).collect();
    s.push_str(&format!("| {} |\n", headers.join(" | ")));
    let align: Vec<&str> = labels.iter().map(|_| "---").chain(cols.iter().map(|_| "---:")).chain(["---:", "---:"]).collect();
    s.push_str(&format!("|{}|\n", align.join("|")));
    for (label, summary) in rows {
        let cells: Vec<String> = label
            .iter()
            .cloned()
            .chain(cols.iter().map(|(key, c)| c.format.cell(summary.get(key))))
            .chain([summary.runs.to_string(), summary.failed_runs.to_string()])
            .collect();
        s.push_str(&format!("| {} |\n", cells.join(" | ")));
    }
    s
}

fn method_rows(methods: &BTreeMap<String, MethodSummary>) -> Vec<(Vec<String>, &MethodSummary)> {
    methods.iter().map(|(m, v)| (vec![m.clone()], v)).collect()
}

/// Markdown report of a suite.
pub fn render_report(r: &SuiteReport, scenarios: &[Scenario], metrics: &MetricSet) -> String {
    let mut s = String::new();
    s.push_str(&format!("# Evaluation report: suite `{}`\n\n", r.suite));
    let ks: Vec<String> = r.cpu_slowdowns.iter().map(|k| slowdown_key(*k)).collect();
    s.push_str(&format!(
        "Suite directory `{}`, {} scenarios, {} runs per scenario and method (seeded variation, base seed {}), planner-computer slowdown K = {}{}.\n\n",
        r.suite_dir,
        r.scenarios.len(),
        r.runs_per_scenario,
        r.seed,
        ks.join(", "),
        if r.wall_clock_limit { "; plans were also stopped at the wall-clock limit, so these results depend on the host's speed and load" } else { " (deterministic budgets: the results do not depend on the host)" }
    ));
    let failed = r.failed_runs();
    if failed > 0 || !r.scenario_errors.is_empty() {
        s.push_str(&format!(
            "**Warning: {failed} run(s) failed and {} scenario file(s) could not be loaded; failed runs are excluded from every metric (see \"Runs that failed\").**\n\n",
            r.scenario_errors.len()
        ));
    }
    let multi_k = r.cpu_slowdowns.len() > 1;
    for k in &r.cpu_slowdowns {
        let key = slowdown_key(*k);
        let Some(at) = r.by_slowdown.get(&key) else { continue };
        let kk = if multi_k || *k != 1.0 { format!(" (K = {key})") } else { String::new() };
        s.push_str(&format!("## Table I{kk}\n\n"));
        s.push_str(&table(metrics, Table::TableI, &["Method"], &method_rows(&at.methods)));
        s.push_str(
            "\nOut of all violations (left and right-handed) of a run, the percentage of right-handed ones; the table shows the mean over all runs \
             (a run without violations counts 0 %). % Collisions: runs in which the ego footprint overlapped another vessel's ellipse or an occupied map cell.\n\n",
        );
        s.push_str(&format!("## Reliability{kk}\n\n"));
        s.push_str(&table(metrics, Table::Reliability, &["Method"], &method_rows(&at.methods)));
        s.push_str("\nPlan times (ms) are measured wall time, reported beside the deterministic results; they are not an input of the simulation.\n\n");
    }
    for k in &r.cpu_slowdowns {
        let key = slowdown_key(*k);
        let Some(at) = r.by_slowdown.get(&key) else { continue };
        let kk = if multi_k || *k != 1.0 { format!(" (K = {key})") } else { String::new() };
        s.push_str(&format!("## All metrics per method{kk}\n\n"));
        s.push_str(&table(metrics, Table::AllMetrics, &["Method"], &method_rows(&at.methods)));
        s.push_str(&format!("\n## Per scenario{kk}\n\n"));
        let rows: Vec<(Vec<String>, &MethodSummary)> = at
            .per_scenario
            .iter()
            .flat_map(|(sc, per)| {
                let enc = scenarios.iter().find(|x| x.name() == sc).map_or(String::new(), |x| x.spec.encounter.clone());
                per.iter().map(move |(m, v)| (vec![sc.clone(), enc.clone(), m.clone()], v))
            })
            .collect();
        s.push_str(&table(metrics, Table::PerScenario, &["Scenario", "encounter", "Method"], &rows));
        s.push('\n');
    }
    let failed_runs: Vec<&RunResult> = r.runs.iter().filter(|x| x.failed()).collect();
    if !failed_runs.is_empty() || !r.scenario_errors.is_empty() {
        s.push_str("## Runs that failed\n\n");
        for e in &r.scenario_errors {
            s.push_str(&format!("- scenario file {} not evaluated: {}\n", e.file, e.error));
        }
        for e in failed_runs {
            let why = e.error.as_deref().or(e.diverged.as_deref()).unwrap_or("");
            s.push_str(&format!("- {} / {} / K = {} / run {}: {}\n", e.scenario, e.method, slowdown_key(e.cpu_slowdown), e.run_index, why));
        }
        s.push('\n');
    }
    let wall: Vec<f64> = r.runs.iter().map(|x| x.wall_s).collect();
    let simt: f64 = r.runs.iter().map(|x| x.sim_time).sum();
    s.push_str(&format!(
        "## Timing\n\n{} runs, {:.0} s simulated in total, wall time per run median {:.2} s (max {:.2} s).\n",
        r.runs.len(),
        simt,
        stats::or_zero(stats::median(&wall)),
        wall.iter().cloned().fold(0.0, f64::max)
    ));
    if !r.figures.is_empty() {
        s.push_str("\n## Figures\n\n");
        for f in &r.figures {
            s.push_str(&format!("- [{f}]({f})\n"));
        }
    }
    s.push_str(
        "\n## Definitions\n\nViolation regions: SA-CADRL norm rectangles scaled to the two hulls, see `scenarios/README.md` and `sim/src/metrics/mod.rs`; \
         a violation is an entry into a region lasting longer than dt = ",
    );
    s.push_str(&format!(
        "{} s. Run files: `runs/*.json` (format in `scenarios/README.md`; deterministic, no wall time), their measured times in `timing/*.json`. \
         A failed run (setup error, panic, or a simulation that diverged to a non-finite or implausible state) is excluded from every metric and counted under failed runs.\n\n",
        r.zones.min_duration
    ));
    for m in metrics.iter() {
        s.push_str(&format!("- `{}`: {}\n", m.key(), m.description()));
    }
    s
}
