//! The general kinematic-tree core against the planar fast path and against the summaries every bundled scene gave before the tree existed.

use koparka_scene::summary::Summary;
use koparka_testkit::*;
use serde_json::Value;

/// Each scene's summary (JSON) as the planar-only program printed it, before the kinematic tree,
/// made with `koparka run <scene> --summary` at commit 8c90fe3.
fn reference(stem: &str) -> Value {
    let path = koparka_testkit::root().join("tests/data/summaries").join(format!("{stem}.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

fn summary(stem: &str, sets: &[&str]) -> Value {
    let model = load(&format!("{stem}.toml"), sets);
    let out = run(&model);
    serde_json::to_value(Summary::new(&format!("{stem}.toml"), &model, &out)).unwrap()
}

/// Walks two summaries side by side, checking every number; returns how many were compared.
/// Numbers agree to 1e-9 relative or 1e-12 absolute; any other energy also to 1e-12 of the energy
/// in play (a bounce's loss shrinks fourfold each time, and the seventh's is round-off of the
/// first's); the ledger's own error and the holding contact's drift work, which are round-off,
/// to 1e-9 of the energy in play; the located gap, a tolerance's leftover, only in staying below
/// the 1e-9 m it is located to.
fn compare(path: &str, got: &Value, want: &Value, energy_scale: f64, problems: &mut Vec<String>) -> usize {
    match (got, want) {
        (Value::Object(g), Value::Object(w)) => {
            let keys: Vec<&String> =
                w.keys().filter(|k| !matches!(k.as_str(), "scene" | "recording" | "pictures" | "pictures_not_drawn")).collect();
            let mut n = 0;
            for k in keys {
                match g.get(k) {
                    Some(gv) => n += compare(&format!("{path}.{k}"), gv, &w[k], energy_scale, problems),
                    None => problems.push(format!("{path}.{k} missing")),
                }
            }
            n
        }
        (Value::Array(g), Value::Array(w)) => {
            if g.len() != w.len() {
                problems.push(format!("{path}: {} values, want {}", g.len(), w.len()));
                return 0;
            }
            g.iter().zip(w).enumerate().map(|(i, (a, b))| compare(&format!("{path}[{i}]"), a, b, energy_scale, problems)).sum()
        }
        (Value::Number(g), Value::Number(w)) => {
            let (g, w) = (g.as_f64().unwrap(), w.as_f64().unwrap());
            let ok = if path.ends_with(".gap_m") {
                g.abs() < 1e-9 && w.abs() < 1e-9
            } else if path.contains("max_ledger_error") || path.ends_with("contact_work_j") {
                (g - w).abs() <= 1e-9 * energy_scale
            } else if path.ends_with("_j") {
                (g - w).abs() <= 1e-9 * w.abs() || (g - w).abs() <= 1e-12 * energy_scale
            } else {
                (g - w).abs() <= 1e-9 * w.abs() || (g - w).abs() <= 1e-12
            };
            if !ok {
                problems.push(format!("{path}: {g:e}, want {w:e} (differs by {:e})", g - w));
            }
            1
        }
        (g, w) => {
            if g != w {
                problems.push(format!("{path}: {g}, want {w}"));
            }
            0
        }
    }
}

fn energy_scale(s: &Value) -> f64 {
    let e = &s["energy"];
    ["kinetic_final_j", "spring_final_j", "damper_loss_j", "impact_loss_j", "drive_work_j"]
        .iter()
        .map(|k| e[k].as_f64().unwrap_or(0.0).abs())
        .fold(1.0, f64::max)
}

#[test]
fn every_bundled_scene_gives_the_summary_it_gave_before_the_tree_on_both_cores() {
    let mut compared = 0;
    for path in bundled_scenes() {
        let stem = path.file_stem().unwrap().to_str().unwrap().to_string();
        // A machine on an undercarriage or on oil columns came after the tree (and only the tree
        // steps the first): no summary from before. The oil's scenes are held planar against tree in `hydraulic`.
        let model = load(&format!("{stem}.toml"), &[]);
        if model.machine.base.is_some() || model.machine.any_hydraulic() {
            continue;
        }
        let want = reference(&stem);
        for (core, sets) in [("planar", vec![]), ("tree", vec!["simulation.dynamics=tree"])] {
            let got = summary(&stem, &sets);
            let mut problems = Vec::new();
            let n = compare("", &got, &want, energy_scale(&want), &mut problems);
            assert!(problems.is_empty(), "{stem} on the {core} core:\n{}", problems.join("\n"));
            // Impact times, impulses, jumps, extremes and the ledger: dozens of numbers, not none.
            assert!(n > 30, "{stem}: only {n} numbers compared");
            compared += n;
            // The ledger closes on either core.
            let rel = got["energy"]["max_ledger_error_relative"].as_f64().unwrap();
            assert!(rel < 1e-8, "{stem} on the {core} core: ledger error {rel:e} of the energy in play");
        }
    }
    assert!(compared > 300, "{compared} numbers compared over the bundled scenes");
}

#[test]
fn the_cores_agree_on_every_state_of_a_run() {
    // Beyond the summary: every sample of case a under `strikes = all` (strikes, then a hold).
    let (_, planar) = run_samples(&load("krajewski2012_case_a.toml", &["contact.strikes=all", "simulation.duration_s=0.05"]));
    let (_, tree) =
        run_samples(&load("krajewski2012_case_a.toml", &["contact.strikes=all", "simulation.duration_s=0.05", "simulation.dynamics=tree"]));
    assert_eq!(planar.len(), tree.len());
    assert!(planar.iter().any(|s| s.holds > 0), "the run holds, so the hold's constraint is compared too");
    for (a, b) in planar.iter().zip(&tree) {
        assert_eq!(a.t_s, b.t_s);
        for i in 0..3 {
            assert!((a.q[i] - b.q[i]).abs() < 1e-10, "q at {}: {} vs {}", a.t_s, a.q[i], b.q[i]);
            assert!((a.qd[i] - b.qd[i]).abs() < 1e-7 * (1.0 + a.qd[i].abs()), "q̇ at {}", a.t_s);
        }
        for k in 0..3 {
            assert!((a.edge_m[k] - b.edge_m[k]).abs() < 1e-10);
        }
        assert!((a.ledger.kinetic_j - b.ledger.kinetic_j).abs() < 1e-7 * (1.0 + a.ledger.kinetic_j));
    }
}
