//! The paper's three cases show what docs/model.md §7 says the paper reports; the drive pushing into a rock builds force without tunnelling.

use koparka_sim::collision::{Edge, EdgePlace};
use koparka_sim::{self as sim, ImpactEvent};
use koparka_testkit::*;

fn first_impact(case: &str, sets: &[&str]) -> ImpactEvent {
    let out = run(&load(&format!("krajewski2012_case_{case}.toml"), sets));
    assert_eq!(out.impacts.len(), 1, "case {case}: one strike (strikes = first)");
    out.impacts[0].clone()
}

#[test]
fn head_on_face_passes_through_the_deflected_edge_and_is_met_after_the_approach() {
    for case in ["a", "b", "c"] {
        let model = load(&format!("krajewski2012_case_{case}.toml"), &[]);
        let imp = model.impact_pose.clone().expect("given at impact");
        assert!((imp.t_s - 0.0087).abs() < 1e-15);
        // The working angles reach the impact pose after the approach time.
        let a = model.working_angles(imp.t_s);
        for (x, y) in a.iter().zip(&imp.a_rad) {
            assert!((x - y).abs() < 1e-14, "case {case}");
        }
        // The statically deflected edge there lies on the face, and the face opposes its motion.
        let q = sim::static_pose(&model, &imp.a_rad).unwrap();
        let (edge, jac) = sim::edge_at(&model, &q).unwrap();
        let gap = Edge::new(&model.machine).gap(&EdgePlace { middle_m: edge, axis: [0.0, 0.0, 1.0] }, &model.obstacles[0]).unwrap();
        assert!(gap.abs() < 1e-9, "case {case}: gap {gap:e} at the impact pose");
        let rates: Vec<f64> = model.drive.iter().map(|d| d.rate(imp.t_s)).collect();
        let v = jac.iter().zip(&rates).fold([0.0; 3], |v, (j, r)| [v[0] + j[0] * r, v[1] + j[1] * r, v[2] + j[2] * r]);
        let n = imp.head_on_normal;
        let cos = (n[0] * v[0] + n[1] * v[1] + n[2] * v[2]) / v[0].hypot(v[1]).hypot(v[2]);
        assert!((cos + 1.0).abs() < 1e-12, "case {case}: normal against the edge's velocity");
        // The dynamic run meets it within a few microseconds of the approach time.
        let e = first_impact(case, &[]);
        assert!((e.t_s - 0.0087).abs() < 1e-4, "case {case}: impact at {} s", e.t_s);
    }
}

#[test]
fn cases_a_and_b_give_the_same_bucket_response() {
    let (a, b) = (first_impact("a", &[]), first_impact("b", &[]));
    let (ja, jb) = (a.phidot_jump()[2], b.phidot_jump()[2]);
    assert!(ja > 1.0, "the bucket's deflection rate jumps");
    assert!((ja - jb).abs() < 0.02 * ja, "bucket jumps {ja} and {jb}");
}

#[test]
fn bucket_response_dies_out_within_about_30_ms_in_cases_a_and_b() {
    for case in ["a", "b"] {
        let (out, samples) = run_samples(&load(&format!("krajewski2012_case_{case}.toml"), &[]));
        let t0 = out.impacts[0].t_s;
        let peak = samples.iter().filter(|s| s.t_s > t0).map(|s| s.phidot(2).abs()).fold(0.0, f64::max);
        let late = samples.iter().filter(|s| s.t_s > t0 + 0.03).map(|s| s.phidot(2).abs()).fold(0.0, f64::max);
        assert!(late < 0.1 * peak, "case {case}: bucket φ̇ {late} after 30 ms, peak {peak}");
    }
}

#[test]
fn case_c_gives_a_smaller_bucket_and_a_larger_arm_jump() {
    let (a, c) = (first_impact("a", &[]).phidot_jump(), first_impact("c", &[]).phidot_jump());
    assert!(c[2].abs() < a[2].abs(), "bucket: c {} vs a {}", c[2], a[2]);
    assert!(c[1].abs() > a[1].abs(), "arm: c {} vs a {}", c[1], a[1]);
}

#[test]
fn every_jump_scales_as_one_plus_k() {
    for case in ["a", "b", "c"] {
        let per_unit: Vec<Vec<f64>> = [0.6, 0.8, 1.0]
            .iter()
            .map(|k| {
                let e = first_impact(case, &[&format!("contact.restitution={k}")]);
                e.phidot_jump().iter().map(|j| j / (1.0 + k)).collect()
            })
            .collect();
        for i in 0..3 {
            let x = per_unit[0][i];
            for p in &per_unit[1..] {
                assert!((p[i] - x).abs() <= 1e-9 * x.abs().max(1e-12), "case {case} link {i}: {per_unit:?}");
            }
        }
    }
}

#[test]
fn drive_pushing_into_a_rock_builds_force_without_tunnelling_then_lets_go() {
    let model = load("rock_push_all.toml", &[]);
    let (out, samples) = run_samples(&model);
    let strikes = &out.impacts;
    assert!(strikes.len() >= 3, "repeated strikes before the contact holds: {}", strikes.len());
    for w in strikes.windows(2) {
        assert!(w[1].vn_before_m_per_s.abs() < w[0].vn_before_m_per_s.abs(), "strikes grow weaker");
    }
    let last = strikes.last().unwrap();
    assert!(last.holds && last.restitution == 0.0, "the last strike, below the rest speed, is plastic and holds");
    assert!(last.vn_before_m_per_s.abs() < model.contact.rest_speed_m_per_s);
    let edge = Edge::new(&model.machine);
    let held: Vec<_> = samples.iter().filter(|s| s.holds > 0).collect();
    assert!(held.len() > 1000, "holds for a while");
    for s in &samples {
        assert!(s.contact_force_n >= 0.0, "the contact never pulls");
        let gap = edge.gap(&EdgePlace { middle_m: s.edge_m, axis: [0.0, 0.0, 1.0] }, &model.obstacles[0]).unwrap();
        assert!(gap > -1e-6, "no tunnelling: gap {gap:e} m at t = {}", s.t_s);
    }
    // While the drive pushes on (until 0.1 s), the contact force and the arm cylinder's force build up.
    let at = |t: f64| held.iter().find(|s| s.t_s >= t).copied().unwrap();
    let (early, late) = (at(last.t_s + 0.005), at(0.1));
    assert!(late.contact_force_n > 2.0 * early.contact_force_n, "contact force {} → {}", early.contact_force_n, late.contact_force_n);
    assert!(late.cylinders[1].force_n.abs() > 2.0 * early.cylinders[1].force_n.abs());
    // The drive reverses; the contact lets go and the edge leaves.
    assert_eq!(out.releases.len(), 1, "released once");
    let after = samples.iter().filter(|s| s.t_s > out.releases[0].t_s + 0.01);
    assert!(after.clone().count() > 0);
    for s in after {
        assert_eq!(s.holds, 0);
        assert!(edge.gap(&EdgePlace { middle_m: s.edge_m, axis: [0.0, 0.0, 1.0] }, &model.obstacles[0]).unwrap() > 0.0);
    }
    assert!(out.relative_ledger_error() < 1e-6);
}
