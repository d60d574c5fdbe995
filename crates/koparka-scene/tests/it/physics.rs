//! Physics checked against hand-derived cases and invariants: restitution, kinetic energy at impacts, the energy ledger, convergence, static balance.

use koparka_sim as sim;
use koparka_testkit::*;

/// A rigid pendulum: one link on a free hinge, no gravity, spinning at ω into a wall through the pivot.
fn pendulum(k: f64, omega: f64, wall_deg: f64) -> String {
    let (s, c) = wall_deg.to_radians().sin_cos();
    format!(
        r#"
title = "pendulum"
[simulation]
duration_s = 0.5
dt_s = 1e-4
gravity_m_per_s2 = 0.0
start = "rigid"
[machine]
bucket_width_m = 0.5
[[machine.links]]
name = "rod"
length_m = 2.0
mass_kg = 30.0
inertia_kg_m2 = 10.0
com_m = 0.8
[pose]
q_deg = [0.0]
phidot_rad_per_s = [{omega}]
[[obstacle]]
name = "wall"
shape = "half_space"
point_m = [0.0, 0.0, 0.0]
normal = [{s}, {c_neg}, 0.0]
[contact]
restitution = {k}
"#,
        c_neg = -c
    )
}

#[test]
fn rigid_pendulum_rebounds_with_minus_k_omega_and_the_hand_impulse() {
    let (k, omega, wall) = (0.7, 2.0, 30.0);
    let out = run(&inline(&pendulum(k, omega, wall)).unwrap());
    assert_eq!(out.impacts.len(), 1, "one strike");
    let e = &out.impacts[0];
    // The wall is met when θ = 30°, at t = θ/ω exactly (no gravity, free hinge).
    let t_hand = wall.to_radians() / omega;
    assert!((e.t_s - t_hand).abs() < 1e-9, "impact at {} s, by hand {t_hand} s", e.t_s);
    // ω⁺ = −k ω⁻.
    assert!((e.qd_after[0] + k * e.qd_before[0]).abs() < 1e-12, "{:?} → {:?}", e.qd_before, e.qd_after);
    assert!((e.qd_before[0] - omega).abs() < 1e-12);
    // Impulse by hand: P = (1 + k) I_O ω / l with I_O = B + m c².
    let i_o = 10.0 + 30.0 * 0.8 * 0.8;
    let p_hand = (1.0 + k) * i_o * omega / 2.0;
    assert!((e.impulse_n_s - p_hand).abs() < 1e-9 * p_hand, "impulse {} vs {p_hand}", e.impulse_n_s);
    let lost_hand = 0.5 * (1.0 - k * k) * i_o * omega * omega;
    assert!((e.energy_lost_j - lost_hand).abs() < 1e-9 * lost_hand);
    assert!((e.effective_mass_kg - i_o / 4.0).abs() < 1e-12 * i_o);
    // After the strike it spins back at kω until the run ends.
    assert!((out.last.qd[0] + k * omega).abs() < 1e-12);
}

#[test]
fn every_impact_in_every_scene_obeys_newton_and_never_gains_energy() {
    let mut checked = 0;
    for path in bundled_scenes() {
        let name = path.file_name().unwrap().to_str().unwrap().to_string();
        for k in [None, Some(1.0)] {
            let sets: Vec<String> = k.map(|k| format!("contact.restitution={k}")).into_iter().collect();
            let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
            let model = load(&name, &sets);
            let out = run(&model);
            // The second paper's kick strikes nothing; every scene with an obstacle strikes it.
            assert!(!out.impacts.is_empty() || model.obstacles.is_empty(), "{name}: every bundled scene with an obstacle has an impact");
            for e in &out.impacts {
                let vn = e.vn_before_m_per_s;
                assert!(vn < 0.0, "{name}: approaching at impact");
                assert!(e.gap_m.abs() < 1e-9, "{name}: contact located to |gap| = {} m", e.gap_m);
                assert!(
                    (e.vn_after_m_per_s + e.restitution * vn).abs() <= 1e-9 * vn.abs(),
                    "{name}: v_n {vn} → {} with k = {}",
                    e.vn_after_m_per_s,
                    e.restitution
                );
                let ke = e.kinetic_before_j;
                assert!(e.kinetic_after_j <= ke * (1.0 + 1e-13), "{name}: kinetic energy rose at the impact");
                // The kinetic energy drop is the impact map's ½(1 − k²) m_eff v_n².
                assert!((ke - e.kinetic_after_j - e.energy_lost_j).abs() < 1e-9 * ke, "{name}");
                if e.restitution == 1.0 {
                    assert!((e.kinetic_after_j - ke).abs() < 1e-12 * ke, "{name}: k = 1 keeps kinetic energy");
                }
                checked += 1;
            }
        }
    }
    assert!(checked >= 10, "checked {checked} impacts");
}

#[test]
fn energy_ledger_closes_in_every_scene() {
    for path in bundled_scenes() {
        let name = path.file_name().unwrap().to_str().unwrap();
        let out = run(&load(name, &[]));
        assert!(out.ledger_scale_j > 1.0, "{name}: energy in play");
        assert!(out.relative_ledger_error() < 1e-6, "{name}: ledger error {:e} of {} J", out.max_ledger_error_j, out.ledger_scale_j);
    }
}

#[test]
fn energy_ledger_closes_for_case_a_with_the_linearized_law_too() {
    let out = run(&load("krajewski2012_case_a.toml", &["machine.cylinder_law=linearized"]));
    assert!(out.relative_ledger_error() < 1e-6, "{:e}", out.relative_ledger_error());
    // Dampers only take energy out.
    assert!(out.last.ledger.damper_loss_j > 0.0);
}

#[test]
fn halving_the_default_step_moves_the_impact_by_less_than_1e_8_s() {
    let t: Vec<f64> = ["1e-5", "5e-6"]
        .iter()
        .map(|dt| run(&load("krajewski2012_case_a.toml", &[&format!("simulation.dt_s={dt}")])).impacts[0].t_s)
        .collect();
    assert!((t[0] - t[1]).abs() < 1e-8, "impact time moves by {:e} s", (t[0] - t[1]).abs());
}

#[test]
fn post_impact_response_converges_at_fourth_order() {
    // Steps coarse enough that the error stands well above round-off, still in RK4's asymptotic range.
    let dts = [4e-4, 2e-4, 1e-4];
    let outs: Vec<_> = dts
        .iter()
        .map(|dt| {
            let (out, samples) = run_samples(&load("krajewski2012_case_a.toml", &[&format!("simulation.dt_s={dt}")]));
            // The state at t = 0.04 s, well after the impact, a grid point of every step size.
            let later = samples.iter().find(|s| (s.t_s - 0.04).abs() < 1e-12).copied().expect("sample at 0.04 s");
            (out, later)
        })
        .collect();
    for link in 0..3 {
        let jump: Vec<f64> = outs.iter().map(|(o, _)| o.impacts[0].phidot_jump()[link]).collect();
        let later: Vec<f64> = outs.iter().map(|(_, s)| s.phidot(link)).collect();
        for (what, x) in [("jump", &jump), ("φ̇ at 0.04 s", &later)] {
            let (e1, e2) = ((x[0] - x[1]).abs(), (x[1] - x[2]).abs());
            let ratio = e1 / e2;
            // 2⁴ = 16 for a fourth-order method; allow for the next term.
            assert!(ratio > 11.0 && ratio < 22.0, "link {link} {what}: errors {e1:e}, {e2:e}, ratio {ratio}");
        }
    }
}

#[test]
fn released_without_drive_the_machine_stays_put() {
    let text = case_a_machine_only().replace("duration_s = 0.1", "duration_s = 1.0");
    let model = inline(&text).unwrap();
    let (_, samples) = run_samples(&model);
    let q0 = samples[0].q;
    let drift = samples.iter().flat_map(|s| (0..3).map(move |i| (s.q[i] - q0[i]).abs())).fold(0.0, f64::max);
    assert!(samples.last().unwrap().t_s > 0.999);
    assert!(drift < 1e-9, "drift {drift:e} rad over 1 s");
    // Deflected, not rigid: gravity loads every cylinder.
    for i in 0..3 {
        assert!(samples[0].phi(i).abs() > 1e-7, "link {i} deflects under gravity");
    }
}

#[test]
fn static_deflection_of_one_cylinder_matches_the_hand_formula() {
    // One link along +x, its cylinder from (0, −1) on the chassis to (1, 0) on the link:
    // at q = 0, L = √2 and L' = 1/√2. Gravity's torque m g c must be met by K δ L'.
    let (m, c, k) = (100.0, 1.0, 1e8);
    let text = format!(
        r#"
[simulation]
duration_s = 0.01
[machine]
bucket_width_m = 0.5
[[machine.links]]
name = "boom"
length_m = 2.0
mass_kg = {m}
inertia_kg_m2 = 5.0
com_m = {c}
[machine.links.cylinder]
parent_point_m = [0.0, -1.0]
child_point_m = [1.0, 0.0]
stiffness_n_per_m = {k}
damping_n_s_per_m = 1e4
[pose]
q_deg = [0.0]
"#
    );
    let model = inline(&text).unwrap();
    let q = sim::static_pose(&model, &[0.0]).unwrap();
    let torque = m * 9.81 * c;
    let lp = 1.0 / 2f64.sqrt();
    let phi_hand = -torque / (k * lp * lp);
    assert!((q[0] - phi_hand).abs() < 1e-3 * phi_hand.abs(), "φ = {} vs {phi_hand} by hand", q[0]);
    let (out, _) = run_samples(&model);
    let f = out.initial.cylinders[0].force_n;
    // Exactly, at the balance: F L'(q) = −m g c cos q.
    let f_hand = -torque * q[0].cos() / out_lprime(q[0]);
    assert!((f - f_hand).abs() < 1e-6 * f_hand.abs(), "F = {f} vs {f_hand}");
    assert!(f < 0.0, "the cylinder is compressed: it holds the link up");
}

/// L'(q) for the hand-check geometry: r = (cos q, sin q + 1), L' = r·r'/|r|.
fn out_lprime(q: f64) -> f64 {
    let (s, c) = q.sin_cos();
    let r = [c, s + 1.0];
    let rp = [-s, c];
    (r[0] * rp[0] + r[1] * rp[1]) / (r[0].hypot(r[1]))
}

#[test]
fn both_cylinder_laws_agree_to_first_order_in_case_a() {
    let exact = run(&load("krajewski2012_case_a.toml", &[]));
    let lin = run(&load("krajewski2012_case_a.toml", &["machine.cylinder_law=linearized"]));
    let (je, jl) = (exact.impacts[0].phidot_jump(), lin.impacts[0].phidot_jump());
    let scale = je.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for i in 0..3 {
        // Deflections are ~1e-4 rad, so the laws differ at that relative order.
        assert!((je[i] - jl[i]).abs() < 1e-3 * scale, "link {i}: {} vs {}", je[i], jl[i]);
    }
    assert!(je != jl, "the two laws are different computations");
}

#[test]
fn case_a_cylinder_lengths_at_the_impact_pose() {
    let model = load("krajewski2012_case_a.toml", &[]);
    let a = &model.impact_pose.as_ref().unwrap().a_rad;
    let l = sim::cylinder_lengths(&model, a).unwrap();
    for (got, want) in l.iter().zip([1.924, 2.251, 1.972]) {
        assert!((got.unwrap() - want).abs() < 5e-4, "{l:?}");
    }
}

#[test]
fn a_blown_up_state_names_the_time_and_the_quantity() {
    // A step far beyond the stiff cylinders' stability limit.
    let model = load("krajewski2012_case_a.toml", &["simulation.dt_s=0.01", "simulation.duration_s=2"]);
    let err = sim::run(&model, &mut koparka_sim::NoObserver).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, sim::SimError::NonFinite { .. }), "{msg}");
    assert!(msg.contains("t = ") && msg.contains("link `"), "{msg}");
}

#[test]
fn a_convex_polyhedron_and_an_stl_mesh_are_struck_like_any_other_obstacle() {
    // Case a's machine, with a wedge of rock (convex hull of six points) and, separately, an STL
    // triangle placed where the head-on face would be.
    let base = case_a_machine_only().replace("duration_s = 0.1", "duration_s = 0.03");
    let model = load("krajewski2012_case_a.toml", &[]);
    let imp = model.impact_pose.clone().unwrap();
    let (k, n) = (imp.edge_m, imp.head_on_normal);
    // A point a little behind the face, and two directions along it (one in the plane, one along z).
    let behind = |d: f64| [k[0] - n[0] * d, k[1] - n[1] * d];
    let along = [-n[1], n[0]];
    let mut points = Vec::new();
    for (d, s) in [(0.0, 1.0), (0.0, -1.0), (0.6, 1.0), (0.6, -1.0)] {
        for z in [-1.0, 1.0] {
            let p = behind(d);
            points.push(format!("[{}, {}, {z}]", p[0] + s * along[0], p[1] + s * along[1]));
        }
    }
    let drives = "[drive.boom]\nt_s = [0.0]\nrate_rad_per_s = [0.2]\n[drive.arm]\nt_s = [0.0]\nrate_rad_per_s = [-0.5]\n[drive.bucket]\nt_s = [0.0]\nrate_rad_per_s = [-1.0]\n";
    let convex = format!(
        "{base}{drives}[[obstacle]]\nname = \"wedge\"\nshape = \"convex\"\npoint_m = [0, 0, 0]\npoints_m = [{}]\n",
        points.join(", ")
    );
    // The same face as one STL triangle pair, written to a temporary folder beside a copy of the scene.
    let dir = std::env::temp_dir().join(format!("koparka-stl-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let corner = |s: f64, z: f64| format!("vertex {} {} {z}\n", k[0] + s * along[0], k[1] + s * along[1]);
    let facet = |a: String, b: String, c: String| format!("facet normal 0 0 0\nouter loop\n{a}{b}{c}endloop\nendfacet\n");
    // Wound so that the face's outside looks along the head-on normal.
    let stl = format!(
        "solid face\n{}{}endsolid face\n",
        facet(corner(-1.0, -1.0), corner(1.0, -1.0), corner(1.0, 1.0)),
        facet(corner(-1.0, -1.0), corner(1.0, 1.0), corner(-1.0, 1.0))
    );
    std::fs::write(dir.join("face.stl"), stl).unwrap();
    let mesh_scene = format!("{base}{drives}[[obstacle]]\nname = \"face\"\nshape = \"mesh\"\nfile = \"face.stl\"\npoint_m = [0, 0, 0]\n");
    std::fs::write(dir.join("face.toml"), &mesh_scene).unwrap();
    let face = koparka_scene::load(&dir.join("face.toml"), &[]).unwrap();
    let head_on = run(&load("krajewski2012_case_a.toml", &["simulation.duration_s=0.03"])).impacts[0].clone();
    for model in [inline(&convex).unwrap(), face] {
        let out = run(&model);
        assert_eq!(out.impacts.len(), 1, "{}: one strike", model.obstacles[0].name);
        let e = &out.impacts[0];
        // The same face as the head-on half-space: the same strike, to the located gap.
        assert!((e.t_s - head_on.t_s).abs() < 1e-8, "{}: {} vs {}", model.obstacles[0].name, e.t_s, head_on.t_s);
        assert!((e.impulse_n_s - head_on.impulse_n_s).abs() < 1e-6 * head_on.impulse_n_s);
        assert!((e.vn_after_m_per_s + 0.8 * e.vn_before_m_per_s).abs() < 1e-9 * e.vn_before_m_per_s.abs());
    }
}

/// The summary's extremes are tallied inside the run from every step's right-hand side; they must
/// be exactly what every step's sample gives, and a run that builds no sample must total the same.
#[test]
fn the_summary_extremes_are_every_steps_samples_extremes() {
    let models = [
        load("krajewski2012_case_a.toml", &["contact.strikes=all", "simulation.duration_s=0.05"]),
        load("wheeled_case_a_boulder.toml", &["simulation.duration_s=0.05"]),
    ];
    assert!(models[1].machine.base.is_some(), "the wheeled scene stands on its supports");
    for model in models {
        let (out, samples) = run_samples(&model);
        assert!(out.steps > 1000, "{}: {} steps", model.name, out.steps);
        assert_eq!(samples.len() as u64, out.steps + 1, "{}: the start and every step", model.name);
        assert_eq!(out.supports.len(), if model.machine.base.is_some() { 4 } else { 0 }, "{}: supports", model.name);
        assert_eq!(run(&model), out, "{}: the totals do not depend on what the observer wants", model.name);
        let lo_hi = |v: &mut dyn Iterator<Item = f64>| v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
        for i in 0..model.n_links() {
            assert_eq!(lo_hi(&mut samples.iter().map(|s| s.phidot(i))), (out.phidot_min[i], out.phidot_max[i]), "{}: link {i}", model.name);
            let force = samples.iter().map(|s| s.cylinders[i].force_n.abs()).fold(0.0, f64::max);
            assert_eq!(force, out.force_max_n[i], "{}: link {i}'s force", model.name);
        }
        for (j, c) in out.coordinates.iter().enumerate() {
            assert_eq!(lo_hi(&mut samples.iter().map(|s| s.coordinates()[j])), (c.min, c.max), "{}: coordinate {j}", model.name);
            assert_eq!(lo_hi(&mut samples.iter().map(|s| s.coordinate_rates()[j])), (c.rate_min, c.rate_max), "{}: rate {j}", model.name);
        }
        for (k, st) in out.supports.iter().enumerate() {
            let force = samples.iter().map(|s| s.base.map_or(0.0, |b| b.supports[k].force_n)).fold(0.0, f64::max);
            assert_eq!(force, st.force_max_n, "{}: support {k}", model.name);
        }
        let initial = samples[0].ledger.total_j();
        let error = samples.iter().map(|s| (s.ledger.total_j() - initial).abs()).fold(0.0, f64::max);
        let scale = samples.iter().map(|s| s.ledger.scale_j()).fold(0.0, f64::max);
        assert_eq!((error, scale), (out.max_ledger_error_j, out.ledger_scale_j), "{}: the ledger", model.name);
    }
}
