//! `report.md`: generated from the [`MetricSet`]'s columns, so a new metric appears without an
//! edit here.

use std::collections::BTreeMap;

use serde_json::Value;

use super::{slowdown_key, MethodSummary, RunResult, SlowdownReport, SuiteReport};
use crate::metrics::encounter::{ENCOUNTER_METRICS, ENCOUNTER_TYPES, PER_ENCOUNTER_KEY};
use crate::metrics::rh_share::PER_ENTRY_KEY;
use crate::metrics::{CellFormat, MetricSet, NormZones, Table};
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
        if Some(k) == r.cpu_slowdowns.first() {
            s.push_str(&table_one_notes(&r.zones));
        } else {
            s.push('\n');
        }
        s.push_str(&per_entry_table(&at.methods));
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
        s.push_str(&format!("\n## Per encounter type{kk}\n\n"));
        s.push_str(&per_encounter_table(&at.methods));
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
        s.push_str(&format!("## Passing per scenario{kk}\n\n"));
        s.push_str(&passing_per_scenario_table(at));
        s.push_str(&per_side_table(metrics, at));
    }
    if !r.ablation.is_empty() {
        s.push_str(&ablation_section(r, metrics));
    }
    if let Some(t) = &r.tuning {
        s.push_str(&t.render());
    }
    for (name, sub) in &r.suites {
        s.push_str(&format!("## Suite `{name}`{}\n\n", if sub.description.is_empty() { String::new() } else { format!(": {}", sub.description) }));
        s.push_str(&format!(
            "Suite directory `{}`, {} scenarios, {} runs per scenario and method, K = {}; {} failed run(s). Full report: [{}/report.md]({}/report.md).\n\n",
            sub.suite_dir,
            sub.scenarios.len(),
            sub.runs_per_scenario,
            sub.cpu_slowdowns.iter().map(|k| slowdown_key(*k)).collect::<Vec<_>>().join(", "),
            sub.failed_runs,
            sub.results_dir,
            sub.results_dir
        ));
        for k in &sub.cpu_slowdowns {
            let Some(at) = sub.by_slowdown.get(&slowdown_key(*k)) else { continue };
            s.push_str(&format!("### Table I, K = {}\n\n", slowdown_key(*k)));
            s.push_str(&table(metrics, Table::TableI, &["Method"], &method_rows(&at.methods)));
            s.push('\n');
            s.push_str(&per_entry_table(&at.methods));            s.push_str(&per_side_table(metrics, at));
        }
        if let Some(at) = first_k(&sub.cpu_slowdowns, &sub.by_slowdown) {
            s.push_str("### Per encounter type (first K)\n\n");
            s.push_str(&per_encounter_table(&at.methods));
            s.push('\n');
            s.push_str("### Passing per scenario (first K)\n\n");
            s.push_str(&passing_per_scenario_table(at));
        }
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
         a region counts when the other vessel stays in it longer than dt = ",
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

/// Table I per placement side of the other vessel (scenarios with a `side` key: a balanced
/// suite's base scenarios and their mirror images), or nothing when no scenario has a side.
fn per_side_table(metrics: &MetricSet, at: &SlowdownReport) -> String {
    if at.per_side.is_empty() {
        return String::new();
    }
    let rows: Vec<(Vec<String>, &MethodSummary)> =
        at.per_side.iter().flat_map(|(side, per)| per.iter().map(move |(m, v)| (vec![side.clone(), m.clone()], v))).collect();
    format!(
        "Table I per mirror side (the side the other vessel keeps to in its own frame; each scenario and its mirror image are on opposite sides):\n\n{}\n",
        table(metrics, Table::TableI, &["Other vessel's side", "Method"], &rows)
    )
}

fn first_k<'a>(ks: &[f64], by: &'a BTreeMap<String, SlowdownReport>) -> Option<&'a SlowdownReport> {
    ks.first().and_then(|k| by.get(&slowdown_key(*k)))
}

/// What Table I's RH columns mean, which reading is the headline and why, how violations are
/// counted, and why the paper's figures are not like for like (issue 15.6).
fn table_one_notes(zones: &NormZones) -> String {
    let counting = match zones.counting {
        crate::metrics::Counting::PerEncounter => "at most one violation per (other vessel, rule) per encounter, its rule set decided at the closest point of approach",
        crate::metrics::Counting::PerEntry => "one violation per entry into a region",
    };
    let cap = zones.max_gap.map_or("without a range cap".to_string(), |g| format!("capped at {g} m of open water beyond the two hulls' contact distance along each axis"));
    format!(
        "\n% RH violations: out of all violations (left and right-handed) of a run, the percentage of right-handed ones, under three readings. \
         **Headline: the mean over the runs that have violations.** The paper's caption says the percentage \"is calculated for each run\" and \"shows the mean over all runs\"; \
         a run without violations has no such percentage (0 of 0), so the per-run mean the caption describes exists only over the runs with violations. \
         \"All runs\" counts a violation-free run as 0 % (this project's earlier reading, which dilutes the share by the violation-free runs); \
         \"pooled\" is all right-handed violations over all violations (runs with many violations weigh more). \
         Violations: SA-CADRL regions scaled to the two hulls, {cap}, {counting}; the paper's counting (unbounded regions, one violation per entry) is in the next table. \
         % Collisions: runs in which the ego footprint overlapped another vessel's ellipse or an occupied map cell.\n\n\
         Runs per method: the paper's collision percentages, 1.23 % (RA-MPCC) and 36.36 % (BFS+NMPC), are not multiples of 1/80 = 1.25 %: \
         1.23 % is 1 of 81 runs (or 2 of 162 or 163) and 36.36 % is 4/11 (a multiple of 11 runs), so the paper did not score 80 runs per method \
         (8 scenarios x 10 runs), and probably not the same number for every method. This table's run counts are in its `runs` column; \
         the comparison with the paper's Table I is therefore not like for like.\n\n"
    )
}

fn pct(v: Option<&Value>) -> String {
    CellFormat::Fixed(2).cell(v)
}

/// Table I under the paper's per-entry counting (the [`PER_ENTRY_KEY`] metric).
fn per_entry_table(methods: &BTreeMap<String, MethodSummary>) -> String {
    if !methods.values().any(|m| m.get(PER_ENTRY_KEY).is_some()) {
        return String::new();
    }
    let mut s = String::from(
        "Under the paper's counting (regions without the range cap, one violation per entry):\n\n\
         | Method | % RH (runs with violations) | % RH (all runs) | % RH (pooled) | violation-free runs | RH violations | LH violations |\n|---|---:|---:|---:|---:|---:|---:|\n",
    );
    for (m, v) in methods {
        let Some(p) = v.get(PER_ENTRY_KEY) else { continue };
        s.push_str(&format!(
            "| {m} | {} | {} | {} | {} | {} | {} |\n",
            pct(p.get("rh_violation_pct_runs_with_violations")),
            pct(p.get("rh_violation_pct")),
            pct(p.get("rh_violation_pct_pooled")),
            CellFormat::Count.cell(p.get("violation_free_runs")),
            CellFormat::Count.cell(p.get("rh_violations")),
            CellFormat::Count.cell(p.get("lh_violations"))
        ));
    }
    s.push('\n');
    s
}

/// The encounter types that occurred in `v` (the [`PER_ENCOUNTER_KEY`] metric): (type, its
/// entry, number of encounters > 0).
fn encounters_of(v: &MethodSummary) -> impl Iterator<Item = (&'static str, &Value, u64)> {
    let pe = v.get(PER_ENCOUNTER_KEY);
    ENCOUNTER_TYPES.iter().filter_map(move |kind| {
        let e = &pe?[*kind];
        let n = e["encounters"].as_u64().unwrap_or(0);
        (n > 0).then_some((*kind, e, n))
    })
}

/// "port / starboard" and "ahead / astern" counts of one per-encounter entry.
fn passing_cells(e: &Value) -> (String, String) {
    (format!("{} / {}", e["passing_side"]["port"], e["passing_side"]["starboard"]), format!("{} / {}", e["passing_order"]["ahead"], e["passing_order"]["astern"]))
}

/// The per-encounter metrics (the [`PER_ENCOUNTER_KEY`] metric): one row per method and
/// encounter type that occurred, `min / median` per metric, passing side and order counts.
fn per_encounter_table(methods: &BTreeMap<String, MethodSummary>) -> String {
    let mut s = format!(
        "| Method | encounter | n | {} | passed port / starboard | ego ahead / astern |\n|---|---|---:|{}---:|---:|\n",
        ENCOUNTER_METRICS.iter().map(|k| format!("{k} min / median")).collect::<Vec<_>>().join(" | "),
        "---:|".repeat(ENCOUNTER_METRICS.len())
    );
    let mut rows = 0;
    for (m, v) in methods {
        for (kind, e, n) in encounters_of(v) {
            rows += 1;
            let cells: Vec<String> = ENCOUNTER_METRICS.iter().map(|k| format!("{} / {}", CellFormat::Fixed(2).cell(e[k].get("min")), CellFormat::Fixed(2).cell(e[k].get("median")))).collect();
            let (side, order) = passing_cells(e);
            s.push_str(&format!("| {m} | {kind} | {n} | {} | {side} | {order} |\n", cells.join(" | ")));
        }
    }
    if rows == 0 {
        return "No encounters.\n".into();
    }
    s.push_str(
        "\nEncounter type: the planner's situation class of the other vessel when first classified in the encounter (within 60 m); clearance at the closest point of approach (footprint to ellipse) [m]; \
         action onset [s before the CPA]: first departure from the unobstructed plan (heading more than 5 deg off the path tangent, or speed below 90 % of the reference); \
         largest heading change [deg] and speed loss [%] up to the CPA; time alongside [s] when overtaking; side: where the other vessel was at the CPA; order: whether the ego was ahead of it (definitions in `sim/src/metrics/encounter.rs`).\n",
    );
    s
}

/// Per scenario and method, how the ego passed each encounter type: the passing side and order
/// counts of the per-encounter metrics (where the methods differ by what the rules ask, e.g.
/// astern of a priority vessel, this is where it shows, scenario by scenario).
fn passing_per_scenario_table(at: &SlowdownReport) -> String {
    let mut s = String::from("| Scenario | Method | encounter | n | passed port / starboard | ego ahead / astern |\n|---|---|---|---:|---:|---:|\n");
    let mut rows = 0;
    for (sc, per) in &at.per_scenario {
        for (m, v) in per {
            for (kind, e, n) in encounters_of(v) {
                rows += 1;
                let (side, order) = passing_cells(e);
                s.push_str(&format!("| {sc} | {m} | {kind} | {n} | {side} | {order} |\n"));
            }
        }
    }
    if rows == 0 {
        return "No encounters.\n\n".into();
    }
    s.push_str("\nSide: where the other vessel was at the closest point of approach; order: whether the ego was ahead of it then (per-encounter metrics, `sim/src/metrics/encounter.rs`).\n\n");
    s
}

/// Table I of the ablation variants beside the methods they vary, at the first K.
fn ablation_section(r: &SuiteReport, metrics: &MetricSet) -> String {
    let mut s = String::from("## Ablations (first K)\n\n");
    s.push_str("The same planner code with one setting changed (registered in `sim/src/methods.rs`), on this suite at the first K only:\n\n");
    let base = first_k(&r.cpu_slowdowns, &r.by_slowdown).map_or(&r.methods, |a| &a.methods);
    for (group, methods) in &r.ablation {
        s.push_str(&format!("### `{group}`\n\n"));
        let mut rows: Vec<(Vec<String>, &MethodSummary)> = Vec::new();
        for m in methods.keys() {
            if let Some(a) = crate::methods::ablation(m) {
                if let Some(b) = base.get(a.base.name()) {
                    if !rows.iter().any(|(l, _)| l[0] == a.base.name()) {
                        rows.push((vec![a.base.name().to_string(), "planner default".into()], b));
                    }
                }
            }
        }
        for (m, v) in methods {
            let change = crate::methods::ablation(m).map_or(String::new(), |a| a.change.to_string());
            rows.push((vec![m.clone(), change], v));
        }
        s.push_str(&table(metrics, Table::TableI, &["Method", "change"], &rows));
        s.push('\n');
        let both: BTreeMap<String, MethodSummary> = rows.iter().map(|(l, v)| (l[0].clone(), (*v).clone())).collect();
        s.push_str(&per_entry_table(&both));
    }
    s
}
