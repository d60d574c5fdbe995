//! Torsion springs as a joint's actuator (docs/model.md §8): their equivalence with the cylinders they stand for, their ledger, their checks.

use koparka_sim::Sample;
use koparka_testkit::*;

/// The second paper's experiment on case a's machine: static start, no drive, the boom given a
/// deflection rate of 0.5 rad/s, 0.1 s.
fn free_boom() -> String {
    case_a_machine_only().replace("[pose.impact]", "[pose]\nphidot_rad_per_s = [0.5, 0.0, 0.0]\n\n[pose.impact]")
}

/// `text` with each link's cylinder table replaced by a torsion spring of stiffness and damping `springs[i]`.
fn with_torsion_springs(text: &str, springs: &[(f64, f64)]) -> String {
    let mut out = String::new();
    let mut link = 0;
    let mut skipping = false;
    for line in text.lines() {
        if line.trim_start().starts_with('[') {
            skipping = line.trim() == "[machine.links.cylinder]";
            if skipping {
                let (k, c) = springs[link];
                out.push_str(&format!("[machine.links.torsion_spring]\nstiffness_n_m_per_rad = {k:e}\ndamping_n_m_s_per_rad = {c:e}\n"));
                link += 1;
            }
        }
        if !skipping {
            out.push_str(line);
            out.push('\n');
        }
    }
    assert_eq!(link, springs.len(), "every link's cylinder replaced");
    out
}

/// `K L'(a)²`, `C L'(a)²` of each link's cylinder at the working angles `a` (L' by central differences).
fn equivalent_springs(model: &koparka_model::Model, a: &[f64]) -> Vec<(f64, f64)> {
    let h = 1e-6;
    (0..a.len())
        .map(|i| {
            let at = |d: f64| {
                let mut q = a.to_vec();
                q[i] += d;
                koparka_sim::cylinder_lengths(model, &q).unwrap()[i].unwrap()
            };
            let lp = (at(h) - at(-h)) / (2.0 * h);
            let c = model.machine.links[i].cylinder.unwrap();
            (c.stiffness_n_per_m * lp * lp, c.damping_n_s_per_m * lp * lp)
        })
        .collect()
}

fn phi(samples: &[Sample], i: usize) -> Vec<f64> {
    samples.iter().map(|s| s.phi(i)).collect()
}

#[test]
fn a_cylinder_replaced_by_its_equivalent_spring_is_its_linearized_law() {
    let sets = |f: &str| (0..3).map(|i| format!("machine.links[{i}].torsion_spring.{f}")).collect::<Vec<_>>();
    let from: Vec<String> = sets("from_cylinder=true");
    let from: Vec<&str> = from.iter().map(String::as_str).collect();
    let a = run_samples(&load("krajewski2012_case_a.toml", &from));
    let b = run_samples(&load("krajewski2012_case_a.toml", &["machine.cylinder_law=linearized"]));
    assert_eq!(a.0, b.0, "the same run to the last bit");
    assert_eq!(a.0.impacts.len(), 1);
}

#[test]
fn constant_torsion_springs_stand_for_the_cylinders_for_small_deflections() {
    let cylinders = inline(&free_boom()).unwrap();
    let a0: Vec<f64> = cylinders.drive.iter().map(|d| d.a0_rad).collect();
    let springs = equivalent_springs(&cylinders, &a0);
    let torsion = inline(&with_torsion_springs(&free_boom(), &springs)).unwrap();
    assert!(torsion.machine.links.iter().all(|l| l.cylinder.is_none() && l.torsion_spring.is_some()));
    let linear = inline(&free_boom()).map(|mut m| {
        m.machine.cylinder_law = koparka_model::CylinderLaw::Linearized;
        m
    });
    let (_, s_t) = run_samples(&torsion);
    let (_, s_l) = run_samples(&linear.unwrap());
    let (out_c, s_c) = run_samples(&cylinders);
    assert_eq!(s_t.len(), s_c.len());
    for i in 0..3 {
        let (t, l, c) = (phi(&s_t, i), phi(&s_l, i), phi(&s_c, i));
        let peak = c.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(peak > 1e-5, "link {i} deflects ({peak:e} rad)");
        // Without a drive the linearized cylinder is this spring exactly: equal to the springs' round-off and the
        // central difference's error in L'.
        let d_l = t.iter().zip(&l).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(d_l < 1e-6 * peak, "link {i}: spring vs linearized cylinder differ by {d_l:e} of a peak {peak:e} rad");
        // Against the exact cylinder, the difference is second order in the deflection: small here.
        let d_c = t.iter().zip(&c).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(d_c < 0.02 * peak, "link {i}: spring vs exact cylinder differ by {d_c:e} of a peak {peak:e} rad");
    }
    assert!(out_c.relative_ledger_error() < 1e-10);
}

#[test]
fn undamped_torsion_springs_conserve_energy() {
    let cylinders = inline(&free_boom()).unwrap();
    let a0: Vec<f64> = cylinders.drive.iter().map(|d| d.a0_rad).collect();
    let springs: Vec<(f64, f64)> = equivalent_springs(&cylinders, &a0).into_iter().map(|(k, _)| (k, 0.0)).collect();
    let model = inline(&with_torsion_springs(&free_boom(), &springs)).unwrap();
    let (out, samples) = run_samples(&model);
    let last = samples.last().unwrap().ledger;
    assert_eq!(last.damper_loss_j, 0.0);
    assert!(last.kinetic_j > 1.0 && last.spring_j > 0.0, "energy moves between motion and the springs");
    assert!(out.relative_ledger_error() < 1e-10, "ledger error {:e} of the energy in play", out.relative_ledger_error());
}

#[test]
fn a_torsion_spring_is_checked_like_any_other_key() {
    let cases = [
        ("[machine.links.torsion_spring]\nfrom_cylinder = true\nstiffness_n_m_per_rad = 1e6\n", "not both"),
        ("[machine.links.torsion_spring]\nstiffness_n_m_per_rad = 1e6\n", "cylinder or by a torsion spring"),
        ("[machine.links.torsion_spring]\ndamping_n_m_s_per_rad = 1e3\n", "needs stiffness_n_m_per_rad"),
    ];
    for (table, want) in cases {
        // After the boom's cylinder table, so the boom has both.
        let text =
            case_a_machine_only().replacen("[[machine.links]]\nname = \"arm\"", &format!("{table}\n[[machine.links]]\nname = \"arm\""), 1);
        let err = inline(&text).unwrap_err().to_string();
        assert!(err.contains(want) && err.contains("machine.links[0].torsion_spring"), "{want}: {err}");
    }
    let springs = [(-1.0, 0.0), (1e6, 0.0), (1e6, 0.0)];
    let err = inline(&with_torsion_springs(&free_boom(), &springs)).unwrap_err().to_string();
    assert!(err.contains("machine.links[0].torsion_spring.stiffness_n_m_per_rad") && err.contains("greater than 0"), "{err}");
}

/// Case a with the bucket's cylinder taken from the boom instead of the arm, its first end where
/// the arm's attachment is at the impact working angles: it spans the arm and bucket joints.
fn bucket_cylinder_on_the_boom(sets: &[&str]) -> koparka_model::Model {
    let case_a = load("krajewski2012_case_a.toml", &[]);
    let q2 = case_a.impact_pose.as_ref().unwrap().a_rad[1];
    let (l1, g) = (case_a.machine.links[0].length_m, case_a.machine.links[2].cylinder.unwrap().parent_point_m);
    let (s, c) = q2.sin_cos();
    let on_boom = [l1 + c * g[0] - s * g[1], s * g[0] + c * g[1]];
    let text = std::fs::read_to_string(scenes_dir().join("krajewski2012_case_a.toml")).unwrap().replace(
        "parent_point_m = [0.248651573072, 0.625932016914]",
        &format!("parent_body = \"boom\"\nparent_point_m = [{:?}, {:?}]", on_boom[0], on_boom[1]),
    );
    koparka_scene::from_source(&koparka_scene::Source::file(&text, &scenes_dir().join("inline-test.toml")), &overrides(sets)).unwrap()
}

#[test]
fn a_cylinder_across_several_joints_loads_each_and_keeps_the_ledger() {
    let model = bucket_cylinder_on_the_boom(&[]);
    assert!(model.machine.cylinder_spans(2) && !model.machine.cylinder_spans(1));
    let (out, samples) = run_samples(&model);
    assert_eq!(out.impacts.len(), 1);
    assert!(out.relative_ledger_error() < 1e-9, "ledger error {:e}", out.relative_ledger_error());
    // Its length is the distance between its ends where the tree puts them.
    let s = &samples[samples.len() / 2];
    let lengths = koparka_sim::cylinder_lengths(&model, &s.q[..3]).unwrap();
    assert!((s.cylinders[2].length_m - lengths[2].unwrap()).abs() < 1e-12);
    // It differs from case a (the arm's joint now carries the bucket cylinder too), and the two
    // cores agree on it.
    let plain = run(&load("krajewski2012_case_a.toml", &[]));
    assert!((out.impacts[0].qd_after[1] - plain.impacts[0].qd_after[1]).abs() > 1e-6);
    let tree = run(&bucket_cylinder_on_the_boom(&["simulation.dynamics=tree"]));
    let (a, b) = (&out.impacts[0], &tree.impacts[0]);
    assert!((a.t_s - b.t_s).abs() < 1e-12 && (a.impulse_n_s - b.impulse_n_s).abs() < 1e-9 * a.impulse_n_s);
    for i in 0..3 {
        assert!((out.phidot_max[i] - tree.phidot_max[i]).abs() < 1e-9 * (1.0 + out.phidot_max[i].abs()));
    }
}

#[test]
fn undamped_cylinders_across_several_joints_conserve_energy() {
    // No drive, no damping anywhere, the boom set swinging: only gravity, the springs and motion.
    let text =
        free_boom().replace("parent_point_m = [0.248651573072, 0.625932016914]", "parent_body = \"chassis\"\nparent_point_m = [3.1, -3.0]");
    let text =
        text.lines().map(|l| if l.starts_with("damping_n_s_per_m") { "damping_n_s_per_m = 0" } else { l }).collect::<Vec<_>>().join("\n");
    let model = inline(&text).unwrap();
    assert!(model.machine.cylinder_spans(2));
    let (out, samples) = run_samples(&model);
    assert!(samples.iter().any(|s| s.ledger.kinetic_j > 10.0));
    assert!(out.relative_ledger_error() < 1e-10, "ledger error {:e}", out.relative_ledger_error());
}

#[test]
fn a_cylinder_end_on_a_body_that_is_not_nearer_the_chassis_is_refused() {
    let text = std::fs::read_to_string(scenes_dir().join("krajewski2012_case_a.toml"))
        .unwrap()
        .replace("parent_point_m = [0.248651573072, 0.625932016914]", "parent_body = \"bucket\"\nparent_point_m = [0.2, 0.6]");
    let err = inline(&text).unwrap_err().to_string();
    assert!(err.contains("machine.links[2].cylinder.parent_body") && err.contains("chassis"), "{err}");
}
