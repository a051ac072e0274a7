//! The committed scenario suites are what the generator writes, they load, and each paper
//! scenario's global path forces an interaction with the other vessel.
//!
//! Regenerate with `RA_MPCC_REGENERATE_SUITES=1 cargo test -p ra-mpcc --test scenario_suite`.

use std::path::Path;

use canal_sim::canal_maps;
use canal_sim::scenario::{load_suite, OtherMotion};

fn scenarios_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

#[test]
fn committed_suites_match_the_generator() {
    let dir = scenarios_dir();
    if std::env::var("RA_MPCC_REGENERATE_SUITES").is_ok() {
        canal_maps::write_scenario_suites(&dir).unwrap();
    }
    for suite in ["paper", "multi"] {
        for f in canal_sim::scenario::suite_files(&dir.join(suite)).unwrap() {
            let name = f.file_name().unwrap().to_string_lossy().to_string();
            let expected = canal_maps::scenario_suite_text(suite, &name).unwrap_or_else(|| panic!("{suite}/{name} is not a generated file"));
            let actual = std::fs::read_to_string(&f).unwrap();
            assert_eq!(actual, expected, "{suite}/{name} is stale: regenerate (see this file's docs)");
        }
    }
}

#[test]
fn paper_suite_has_two_of_each_encounter_and_forces_interaction() {
    let suite = load_suite(&scenarios_dir().join("paper")).unwrap();
    assert_eq!(suite.len(), 8);
    for enc in ["head_on", "overtaking", "crossing_starboard", "crossing_port"] {
        assert_eq!(suite.iter().filter(|s| s.spec.encounter == enc).count(), 2, "{enc}");
    }
    for s in &suite {
        assert_eq!(s.others.len(), 1, "{}", s.name());
        let OtherMotion::Track(track) = &s.others[0].motion else { panic!("{}: expected a recorded track", s.name()) };
        // Time-parametrised closeness: the ego moving along its path at u_ref vs the track.
        let w = &s.spec.ego.waypoints;
        let path_len: f64 = w.windows(2).map(|p| (p[1][0] - p[0][0]).hypot(p[1][1] - p[0][1])).sum();
        let mut min_d = f64::INFINITY;
        let mut t = 0.0;
        while t * s.spec.ego.reference_speed < path_len {
            let mut d = t * s.spec.ego.reference_speed;
            let mut p = w[w.len() - 1];
            for seg in w.windows(2) {
                let l = (seg[1][0] - seg[0][0]).hypot(seg[1][1] - seg[0][1]);
                if d <= l {
                    p = [seg[0][0] + (seg[1][0] - seg[0][0]) * d / l, seg[0][1] + (seg[1][1] - seg[0][1]) * d / l];
                    break;
                }
                d -= l;
            }
            if let Some(o) = track.sample(t) {
                min_d = min_d.min((o.x - p[0]).hypot(o.y - p[1]));
            }
            t += 0.5;
        }
        let contact = s.others[0].length / 2.0 + 0.45;
        assert!(min_d < contact + 2.0, "{}: ego path and track never come closer than {min_d:.1} m", s.name());
    }
}

#[test]
fn multi_suite_loads_with_controlled_roboats() {
    let suite = load_suite(&scenarios_dir().join("multi")).unwrap();
    let mut counts: Vec<(String, usize)> = suite.iter().map(|s| (s.name().to_string(), s.controlled_count())).collect();
    counts.sort();
    assert_eq!(
        counts,
        vec![("four_roboats_junction".into(), 4), ("two_roboats_crossing".into(), 2), ("two_roboats_head_on".into(), 2)]
    );
    for s in &suite {
        assert_eq!(s.methods_needed("ra-mpcc"), vec!["ra-mpcc".to_string()]);
    }
}
