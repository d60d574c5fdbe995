//! The six-coordinate machine of docs/model.md §8: static start on the supports, located lift-off, the ledger with supports, off-centre strikes, its scene keys, and its dynamics against MuJoCo.

use koparka_model::{CHASSIS_BODY, SUPPORT_NAMES};
use koparka_sim::tree::TreeDynamics;
use koparka_sim::{self as sim, Observer, Sample, SupportEvent, SupportEventKind};
use koparka_testkit::*;
use nalgebra::{SVector, Vector3};

const KICK: &str = "vujic2017_kick.toml";

/// The whole machine's weight: every body of the tree.
fn weight(model: &koparka_model::Model) -> f64 {
    model.machine.tree.bodies().iter().map(|b| b.mass_kg).sum::<f64>() * model.sim.gravity_m_per_s2
}

fn supports(s: &Sample) -> [f64; 4] {
    s.base.expect("a machine on an undercarriage").supports.map(|x| x.force_n)
}

#[test]
fn the_static_start_carries_the_weight_sinks_and_rolls_towards_the_boom() {
    for (swing, rolls) in [(90.0, true), (0.0, false)] {
        let swing_set = format!("machine.platform.swing_deg={swing}");
        // On tyres, the swing axis through O1: the symmetric machine whose pitch (or roll) is zero.
        let sets = ["pose.phidot_rad_per_s=[0.0, 0.0, 0.0]", "simulation.duration_s=0.001", ON_TYRES[0], THROUGH_O1, &swing_set];
        let model = load(KICK, &sets);
        let out = run(&model);
        let f = supports(&out.initial);
        // Vertical balance: the four supports carry the whole machine.
        let total: f64 = f.iter().sum();
        assert!((total - weight(&model)).abs() < 1e-9 * weight(&model), "swing {swing}: supports carry {total} N of {} N", weight(&model));
        let [heave, roll, pitch] = out.initial.base.unwrap().q;
        assert!(heave < 0.0, "swing {swing}: the machine sinks on its tyres ({heave} m)");
        let law = model.machine.base.as_ref().unwrap().law();
        // Each pressing support's force is its spring's at its sinking: f = −c y.
        for (k, s) in out.initial.base.unwrap().supports.iter().enumerate() {
            assert!((s.force_n + law.stiffness_n_per_m * s.height_m).abs() < 1e-6 * s.force_n.abs().max(1.0), "{}", SUPPORT_NAMES[k]);
        }
        if rolls {
            // The boom on the left (−z): the left supports carry more, and the machine rolls onto them.
            assert!(f[0] > f[1] && f[2] > f[3], "{f:?}");
            assert!(roll < -1e-3, "roll {roll}");
            assert!(pitch.abs() < 1e-12, "the hinge axes are along the roll axis: no pitch ({pitch})");
        } else {
            // The boom ahead (+x): the front supports carry more, and it pitches forward (about +z, nose down).
            assert!(f[0] > f[2] && f[1] > f[3], "{f:?}");
            assert!(pitch < -1e-3, "pitch {pitch}");
            assert!(roll.abs() < 1e-12, "no roll ({roll})");
        }
        // Every support presses at these working angles, and the summary says none is lifted.
        let summary = koparka_scene::summary::Summary::new(KICK, &model, &out);
        assert!(summary.supports.iter().all(|s| !s.lifted_at_start), "{:?}", summary.supports);
        // The static start is at rest: nothing moves in the first millisecond but round-off.
        let c = &out.coordinates;
        assert!(c.iter().all(|c| c.rate_max - c.rate_min < 1e-6), "{c:?}");
    }
}

/// Collects the support events with the state at each.
#[derive(Default)]
struct Events(Vec<(SupportEvent, Sample)>);
impl Observer for Events {
    fn support(&mut self, e: &SupportEvent, at: &Sample) {
        self.0.push((e.clone(), *at));
    }
}

fn support_events(model: &koparka_model::Model) -> Vec<(SupportEvent, Sample)> {
    let mut ev = Events::default();
    sim::run(model, &mut ev).unwrap();
    ev.0
}

#[test]
fn lift_off_is_located_inside_the_step_where_the_force_reaches_zero() {
    let events = support_events(&load(KICK, &["simulation.duration_s=0.3"]));
    let (first, at) = events.iter().find(|(e, _)| e.kind == SupportEventKind::LiftOff).expect("the kick lifts the wheels");
    let k = SUPPORT_NAMES.iter().position(|n| *n == first.support).unwrap();
    let s = at.base.unwrap().supports[k];
    // The pressing branch's force at the located instant: zero to within the root finder's tolerance (c × 1e-12 m).
    assert!(s.pressing_n.abs() < 1e-5, "force at lift-off {} N", s.pressing_n);
    assert!(first.t_s > 0.0 && (first.t_s / 1e-5).fract().abs() > 1e-6, "inside a step, not on its end: t = {}", first.t_s);
    // Both supports of the left side lift: a pair lift-off, reported at that instant; the mass
    // centre is still inside the polygon, so it is not a tipping.
    assert!(
        events.iter().any(|(e, _)| e.kind == SupportEventKind::PairLiftOff && e.support == "left"),
        "{:?}",
        events.iter().map(|e| &e.0).collect::<Vec<_>>()
    );
    assert!(!events.iter().any(|(e, _)| e.kind == SupportEventKind::Tipping), "it has not tipped by 0.3 s");
    // The instant converges in dt: halving the step moves it by far less than 1e-8 s.
    let fine = support_events(&load(KICK, &["simulation.duration_s=0.3", "simulation.dt_s=5e-6"]));
    let t_fine = fine.iter().find(|(e, _)| e.kind == SupportEventKind::LiftOff && e.support == first.support).unwrap().0.t_s;
    assert!((t_fine - first.t_s).abs() < 1e-8, "lift-off at {} s with dt 1e-5, {t_fine} s with 5e-6", first.t_s);
}

#[test]
fn undamped_the_ledger_closes_through_lift_off_and_touch_down() {
    let sets = [
        ON_TYRES[0],
        "machine.undercarriage.tyres.damping_n_s_per_m=0",
        "machine.links.0.cylinder.damping_n_s_per_m=0",
        "machine.links.1.cylinder.damping_n_s_per_m=0",
        "machine.links.2.cylinder.damping_n_s_per_m=0",
        "simulation.duration_s=0.5",
    ];
    let model = load(KICK, &sets);
    let mut ev = Events::default();
    let out = sim::run(&model, &mut ev).unwrap();
    assert!(ev.0.iter().any(|(e, _)| e.kind == SupportEventKind::LiftOff), "wheels lift in the run");
    assert!(ev.0.iter().any(|(e, _)| e.kind == SupportEventKind::TouchDown), "and come down again");
    assert!(out.relative_ledger_error() < 1e-8, "ledger error {:e} relative", out.relative_ledger_error());
    assert!(out.last.ledger.support_loss_j.abs() < 1e-6, "nothing lost without dampers: {}", out.last.ledger.support_loss_j);
    // Damped, the supports lose energy, and the ledger still closes.
    let damped = run(&load(KICK, &[ON_TYRES[0], "simulation.duration_s=0.5"]));
    assert!(damped.last.ledger.support_loss_j > 1.0);
    assert!(damped.relative_ledger_error() < 1e-8, "{:e}", damped.relative_ledger_error());
}

#[test]
fn a_strike_off_the_edges_centre_pitches_the_machine_and_a_head_on_one_does_not() {
    let pitch_range = |name: &str| {
        let out = run(&load(name, &[]));
        assert_eq!(out.impacts.len(), 1, "{name}");
        let e = &out.impacts[0];
        // The jump of every coordinate's rate is reported, the undercarriage's first.
        assert_eq!(e.coordinate_rate_jump.len(), 6);
        (out.coordinates[2].max - out.coordinates[2].min, e.coordinate_rate_jump[1], e.coordinate_rate_jump[2])
    };
    let (head_on, roll_jump, pitch_jump) = pitch_range("wheeled_case_a_boulder.toml");
    assert!(head_on < 1e-12, "head-on in the plane of the links: no pitch ({head_on} rad)");
    assert!(roll_jump.abs() > 1e-3 && pitch_jump.abs() < 1e-12, "it rolls ({roll_jump}), it does not pitch ({pitch_jump})");
    let (off, _, pitch_jump) = pitch_range("wheeled_off_centre_boulder.toml");
    assert!(off > 1e-4, "off-centre: it pitches ({off} rad)");
    assert!(pitch_jump.abs() > 1e-3, "{pitch_jump}");
}

#[test]
fn a_support_lifted_at_the_start_is_named() {
    // The platform turned to 135°, the linkage out over the rear left wheel: the front right one
    // carries nothing at rest, and the machine stands on the other three.
    let sets =
        ["pose.phidot_rad_per_s=[0.0, 0.0, 0.0]", "simulation.duration_s=0.001", "machine.platform.swing_deg=135", ON_TYRES[0], THROUGH_O1];
    let model = load(KICK, &sets);
    let out = run(&model);
    let summary = koparka_scene::summary::Summary::new(KICK, &model, &out);
    let lifted: Vec<&str> = summary.supports.iter().filter(|s| s.lifted_at_start).map(|s| s.name.as_str()).collect();
    assert_eq!(lifted, ["front_right"], "{:?}", supports(&out.initial));
    assert!(summary.to_text(&model).contains("LIFTED at the start (the machine stands on the others): front_right"));
    let f = supports(&out.initial);
    assert_eq!(f[1], 0.0);
    assert!(out.initial.base.unwrap().supports[1].height_m >= 0.0, "a lifted support is off the ground");
    let total: f64 = f.iter().sum();
    assert!((total - weight(&model)).abs() < 1e-9 * weight(&model), "the other three carry it all");
}

#[test]
fn set_reaches_every_new_key() {
    let model = load(
        KICK,
        &[
            "machine.platform.swing_deg=30",
            "machine.undercarriage.supports=stabilizers",
            "machine.undercarriage.tyres.damping_n_s_per_m=0",
            "machine.undercarriage.com_height_m=1.1",
            "machine.links.0.inertia_3d_kg_m2=[600, 5600, 5600]",
        ],
    );
    let b = model.machine.base.as_ref().unwrap();
    assert!((b.platform.swing_rad - 30f64.to_radians()).abs() < 1e-15);
    assert_eq!(b.law().stiffness_n_per_m, 2.0e7, "stabilizers' law in use");
    assert_eq!(b.undercarriage.tyres.damping_n_s_per_m, 0.0);
    assert_eq!(b.undercarriage.com_height_m, 1.1);
    assert_eq!(model.machine.links[0].inertia_3d_kg_m2, Some([600.0, 5600.0, 5600.0]));
}

#[test]
fn bad_undercarriage_values_are_refused_by_name() {
    let text = std::fs::read_to_string(scenes_dir().join(KICK)).unwrap();
    let cases = [
        ("mass_kg = 8500", "mass_kg = -1", "machine.undercarriage.mass_kg"),
        ("supports = \"stabilizers\"", "supports = \"wheels\"", "supports"),
        ("spacing_m = [2.6, 2.4]", "spacing_m = [2.6, 0]", "machine.undercarriage.tyres.spacing_m"),
        ("inertia_kg_m2 = [6000, 9000, 8000]", "inertia_kg_m2 = [6000, 90000, 8000]", "machine.platform.inertia_kg_m2"),
        ("swing_deg = 90", "swing_deg = nan", "machine.platform.swing_rad"),
    ];
    for (from, to, key) in cases {
        assert!(text.contains(from), "{from}");
        let e = inline(&text.replacen(from, to, 1)).expect_err(to).to_string();
        assert!(e.contains(key), "{to}: {e}");
    }
    let no_platform = text.split("[machine.platform]").next().unwrap().to_string() + &text[text.find("[[machine.links]]").unwrap()..];
    let e = inline(&no_platform).expect_err("no platform").to_string();
    assert!(e.contains("[machine.platform]"), "{e}");
    let e = inline(&text.replace("stabilizers = {", "#")).expect_err("no stabilizers' law").to_string();
    assert!(e.contains("machine.undercarriage.stabilizers"), "{e}");
    // A kind given without its contour is refused by its key.
    let e = inline(&text.replacen(", spacing_m = [3.0, 3.6]", "", 1)).expect_err("no stabilizers' contour").to_string();
    assert!(e.contains("machine.undercarriage.stabilizers") && e.contains("spacing_m"), "{e}");
}

#[test]
fn the_swing_axis_carries_the_platform_and_a_kick_across_an_axis_ahead_of_o1_pitches_the_machine() {
    let run_with = |axis: &str| {
        let sets = ["machine.undercarriage.supports=tyres", "simulation.duration_s=0.05", axis];
        let model = load(KICK, &sets);
        let out = run(&model);
        (model, out)
    };
    let (through, out_through) = run_with("machine.platform.swing_axis_m=[0, 0]");
    let (ahead, out_ahead) = run_with("machine.platform.swing_axis_m=[0.35, 0]");
    // The platform frame's origin on the axis at O1's height, so its mass centre and the boom pin move with it.
    let frame = |m: &koparka_model::Model| m.machine.base.as_ref().unwrap().platform_frame();
    assert_eq!(frame(&through).translation.vector, Vector3::zeros());
    assert_eq!(frame(&ahead).translation.vector, Vector3::new(0.35, 0.0, 0.0));
    let pin = |m: &koparka_model::Model| m.machine.base.as_ref().unwrap().linkage_frame().translation.vector;
    assert!((pin(&ahead) - pin(&through) - Vector3::new(0.35, 0.0, 0.0)).norm() < 1e-15, "the boom pin moves with the axis");
    // Swung across (90°) through O1 the kick rolls the machine and pitch stays zero by symmetry;
    // with the axis 0.35 m ahead of O1 the linkage's weight and the kick pitch it too.
    let pitch = |o: &koparka_sim::RunOutput| (o.coordinates[2].start, o.coordinates[2].max - o.coordinates[2].min);
    let (start, range) = pitch(&out_through);
    assert!(start.abs() < 1e-12 && range < 1e-12, "through O1: no pitch ({start}, range {range})");
    let (start, range) = pitch(&out_ahead);
    assert!(start.abs() > 1e-4 && range > 1e-5, "ahead of O1: it pitches (static {start} rad, range {range} rad)");
}

#[test]
fn the_old_support_spacing_is_refused_with_the_keys_that_took_its_place() {
    let text = std::fs::read_to_string(scenes_dir().join(KICK)).unwrap();
    let old = text.replacen("supports = ", "support_spacing_m = [2.6, 2.4]\nsupports = ", 1);
    let e = inline(&old).expect_err("support_spacing_m is gone").to_string();
    let line = old.lines().position(|l| l.starts_with("support_spacing_m")).unwrap() + 1;
    assert!(e.contains(&format!("inline-test.toml:{line}:")), "file, line and column: {e}");
    assert!(e.contains("machine.undercarriage.support_spacing_m"), "{e}");
    assert!(e.contains("tyres.spacing_m") && e.contains("stabilizers.spacing_m"), "names both new keys: {e}");
}

#[test]
fn each_kind_of_support_stands_on_its_own_contour() {
    let tyres = load(KICK, &["machine.undercarriage.supports=tyres"]);
    let stabilizers = load(KICK, &["machine.undercarriage.supports=stabilizers"]);
    let points = |m: &koparka_model::Model| m.machine.base.as_ref().unwrap().support_points();
    assert_eq!(points(&tyres)[1], [1.3, -0.95, 1.2], "front right wheel at (a/2, −h1, b/2) of 2.6 × 2.4 m");
    assert_eq!(points(&stabilizers)[1], [1.5, -0.95, 1.8], "front right pad at (a/2, −h1, b/2) of 3.0 × 3.6 m");
}

/// A deterministic stream of numbers in [−1, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// Writes the six-coordinate machine's tree with our mass matrix, bias and point Jacobians at 24
/// random states for `tests/mujoco_tree.py` (MuJoCo builds the same tree from it and compares to
/// 1e-10 of each matrix's largest entry), and runs that check wherever MuJoCo is installed; on CI
/// (`CI` set) it must be.
#[test]
fn mass_matrix_bias_and_jacobians_agree_with_mujoco() {
    let model = load(KICK, &[]);
    let tree = &model.machine.tree;
    let dynamics = TreeDynamics::<6>::new(tree, Vector3::new(0.0, -9.81, 0.0)).unwrap();
    let json_vec = |v: &Vector3<f64>| serde_json::json!([v.x, v.y, v.z]);
    let bodies: Vec<serde_json::Value> = tree
        .bodies()
        .iter()
        .map(|b| {
            let (t, r) = (b.placement.translation.vector, b.placement.rotation);
            let i = b.inertia_kg_m2;
            serde_json::json!({
                "name": b.name,
                "parent": b.parent,
                "translation_m": json_vec(&t),
                "quaternion_wxyz": [r.w, r.i, r.j, r.k],
                "joint": match b.kind { koparka_model::tree::JointKind::Revolute => "revolute", koparka_model::tree::JointKind::Prismatic => "prismatic" },
                "axis": json_vec(&b.axis.into_inner()),
                "mass_kg": b.mass_kg,
                "com_m": json_vec(&b.com_m),
                "inertia_kg_m2": [[i[(0, 0)], i[(0, 1)], i[(0, 2)]], [i[(1, 0)], i[(1, 1)], i[(1, 2)]], [i[(2, 0)], i[(2, 1)], i[(2, 2)]]],
            })
        })
        .collect();
    // The edge's middle on the bucket, each support on the undercarriage, a point on the boom.
    let base = model.machine.base.as_ref().unwrap();
    let mut points: Vec<(usize, Vector3<f64>)> = vec![(model.machine.edge_body(), model.machine.edge_in_body().translation.vector)];
    points.extend(base.support_points().iter().map(|p| (CHASSIS_BODY, Vector3::from(*p))));
    points.push((model.machine.link_body(0), Vector3::new(2.0, 0.3, 0.1)));
    let mut rng = Lcg(2017);
    let q_static = sim::static_pose(&model, &model.working_angles(0.0)).unwrap();
    let states: Vec<serde_json::Value> = (0..24)
        .map(|_| {
            let q = SVector::<f64, 6>::from_fn(|j, _| q_static[j] + if j == 0 { 0.05 } else { 0.3 } * rng.next());
            let qd = SVector::<f64, 6>::from_fn(|_, _| 2.0 * rng.next());
            let k = dynamics.kinematics(&q);
            let m = dynamics.mass_matrix(&k);
            let h = dynamics.bias(&k, &qd);
            let (world, jac): (Vec<_>, Vec<_>) = points
                .iter()
                .map(|(body, p)| {
                    let w = k.point(*body, p);
                    let j = dynamics.point_jacobian(&k, *body, &w);
                    (
                        serde_json::json!([w.x, w.y, w.z]),
                        serde_json::json!((0..3).map(|r| j.iter().map(|c| c[r]).collect::<Vec<_>>()).collect::<Vec<_>>()),
                    )
                })
                .unzip();
            serde_json::json!({
                "q": q.as_slice(),
                "qdot": qd.as_slice(),
                "mass_matrix": (0..6).map(|r| (0..6).map(|c| m[(r, c)]).collect::<Vec<_>>()).collect::<Vec<_>>(),
                "bias": h.as_slice(),
                "point_world_m": world,
                "jacobians": jac,
            })
        })
        .collect();
    let doc = serde_json::json!({
        "gravity_m_per_s2": [0.0, -9.81, 0.0],
        "bodies": bodies,
        "points": points.iter().map(|(b, p)| serde_json::json!({"body": b, "point_m": json_vec(p)})).collect::<Vec<_>>(),
        "states": states,
    });
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("six_coordinates.json");
    std::fs::write(&path, serde_json::to_string_pretty(&doc).unwrap()).unwrap();
    write_rate_tree(&model, doc, &q_static);
    let has_mujoco = std::process::Command::new("python3").args(["-c", "import mujoco"]).output().is_ok_and(|o| o.status.success());
    if !has_mujoco {
        assert!(std::env::var_os("CI").is_none(), "CI installs PyPI mujoco for this check (.ci/run)");
        eprintln!("MuJoCo is not installed here: wrote {} for tests/mujoco_tree.py, not checked", path.display());
        return;
    }
    let script = koparka_testkit::root().join("tests/mujoco_tree.py");
    let out = std::process::Command::new("python3").arg(&script).arg("check").arg(&path).arg("--tol").arg("1e-10").output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "MuJoCo disagrees:\n{text}");
    assert!(text.contains("24"), "every state checked:\n{text}");
}

/// The same tree for MuJoCo's step rate (`benches/mujoco_compare.py`): each cylinder as its
/// linearized spring and damper about its joint, `K L'(a)²`, `C L'(a)²` at the working angles
/// (docs/model.md §8), and the four supports; from the static start.
fn write_rate_tree(model: &koparka_model::Model, mut doc: serde_json::Value, q_static: &[f64]) {
    let a = model.working_angles(0.0);
    let base = model.machine.base_dof();
    for (i, link) in model.machine.links.iter().enumerate() {
        let Some(c) = link.cylinder else { continue };
        let length = |x: f64| {
            let mut q = a.clone();
            q[i] = x;
            sim::cylinder_lengths(model, &q).unwrap()[i].unwrap()
        };
        let h = 1e-6;
        let d1 = (length(a[i] + h) - length(a[i] - h)) / (2.0 * h);
        doc["bodies"][base + i]["spring"] = serde_json::json!({
            "stiffness": c.stiffness_n_per_m * d1 * d1,
            "damping": c.damping_n_s_per_m * d1 * d1,
            "reference": a[i],
        });
    }
    let b = model.machine.base.as_ref().unwrap();
    let law = b.law();
    doc["supports"] = b
        .support_points()
        .iter()
        .map(|p| serde_json::json!({"body": CHASSIS_BODY, "point_m": p, "stiffness": law.stiffness_n_per_m, "damping": law.damping_n_s_per_m}))
        .collect();
    doc["states"] = serde_json::json!([{"q": q_static, "qdot": [0.0, 0.0, 0.0, 0.5, 0.0, 0.0]}]);
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("six_coordinates_rate.json");
    std::fs::write(&path, serde_json::to_string_pretty(&doc).unwrap()).unwrap();
}

/// The kick on tyres, as the issue found it: the run that tips (`wheeled_tipping.toml`'s machine).
const ON_TYRES: [&str; 1] = ["machine.undercarriage.supports=tyres"];
/// The swing axis through O1, where the kick scene's is 0.35 m ahead of it.
const THROUGH_O1: &str = "machine.platform.swing_axis_m=[0, 0]";

#[test]
fn the_kick_on_tyres_tips_over_its_left_line_at_an_instant_located_inside_the_step() {
    let events = support_events(&load(KICK, &[ON_TYRES[0], "simulation.duration_s=2"]));
    let (tip, at) = events.iter().find(|(e, _)| e.kind == SupportEventKind::Tipping).expect("the kick on tyres tips the machine");
    let until = format!("simulation.duration_s={}", tip.t_s + 0.01);
    let sets = [ON_TYRES[0], until.as_str()];
    eprintln!("the kick on tyres tips over the {} line at t = {} s", tip.support, tip.t_s);
    // The boom is on the left (−z): the right wheels lift and the mass centre leaves over the left line.
    assert_eq!(tip.support, "left");
    let right_off = events.iter().find(|(e, _)| e.kind == SupportEventKind::PairLiftOff && e.support == "right").expect("right wheels up");
    assert!(right_off.0.t_s < tip.t_s, "the right wheels lift ({} s) before it tips ({} s)", right_off.0.t_s, tip.t_s);
    let b = at.base.unwrap();
    assert!(b.margins_m[2].abs() < 1e-9, "the left margin at the located instant: {} m", b.margins_m[2]);
    assert!(b.margins_m.iter().enumerate().all(|(k, m)| k == 2 || *m > 0.0), "inside every other line: {:?}", b.margins_m);
    assert!((tip.t_s / 1e-5).fract().abs() > 1e-6, "inside a step, not on its end: t = {}", tip.t_s);
    // The instant converges in dt.
    let fine = support_events(&load(KICK, &[sets[0], sets[1], "simulation.dt_s=5e-6"]));
    let t_fine = fine.iter().find(|(e, _)| e.kind == SupportEventKind::Tipping).unwrap().0.t_s;
    assert!((t_fine - tip.t_s).abs() < 1e-8, "tipping at {} s with dt 1e-5, {t_fine} s with 5e-6", tip.t_s);
    // Each located once: not again at the instant it was located at.
    assert_eq!(events.iter().filter(|(e, _)| e.kind == SupportEventKind::Tipping).count(), 1);
    // The summary says so in its first lines, and in its JSON.
    let model = load(KICK, &sets);
    let out = run(&model);
    let summary = koparka_scene::summary::Summary::new(KICK, &model, &out);
    let st = summary.stability.as_ref().unwrap();
    assert!(st.tipped && st.tipped_line.as_deref() == Some("left") && st.tipped_at_s == Some(tip.t_s), "{st:?}");
    assert!(st.start_margin_m.left > 0.1 && st.start_margin_m.left < 0.3, "the left tyres carry most of it: {st:?}");
    assert!(st.min_margin_m < 0.0 && st.min_line == "left", "{st:?}");
    let text = summary.to_text(&model);
    let second = text.lines().nth(1).unwrap();
    assert!(second.contains("TIPPED") && second.contains("left tipping line"), "{text}");
    let json = serde_json::to_value(&summary).unwrap();
    for key in ["start_margin_m", "min_margin_m", "min_line", "min_at_s", "tipped", "tipped_at_s"] {
        assert!(json["stability"].get(key).is_some(), "stability.{key} in the JSON");
    }
    assert!(json["stability"]["start_margin_m"]["front"].is_number());
    let expect: koparka_scene::summary::expect::Expect =
        serde_json::from_value(serde_json::json!({"quantity": "stability.min_margin_m", "above": 0.0})).unwrap();
    assert!(expect.broken_by(&summary).is_some(), "an expectation on the margin sees it tip");
}

#[test]
fn the_margins_are_the_mass_centres_distance_to_each_line_by_a_second_reckoning() {
    // The sample's margins (the mass centre from the tree's first moments) against the picture's
    // (from every body's pose), and against the rectangle at the start with the boom ahead: there
    // the machine is symmetric left to right.
    let model = load(KICK, &[ON_TYRES[0], "simulation.duration_s=0.2"]);
    let (_, samples) = run_samples(&model);
    for s in samples.iter().step_by(200) {
        let record = koparka_sim::StateRecord::from_sample(s, 0, model.sim.dt_s, 0.0);
        let frame = koparka_record::frame::Frame::from_state(&model, &record, None).unwrap();
        let b = frame.base.unwrap();
        for k in 0..4 {
            assert!((b.margins_m[k] - s.base.unwrap().margins_m[k]).abs() < 1e-12, "t = {}: {:?} vs {:?}", s.t_s, b.margins_m, s.base);
            assert_eq!(record.stability_margin_m[k], s.base.unwrap().margins_m[k]);
        }
    }
    // The boom ahead: no roll, the polygon a rectangle along the world's axes (pitched, its front
    // sunk), each margin a difference of coordinates.
    let ahead =
        load(KICK, &[ON_TYRES[0], "machine.platform.swing_deg=0", "pose.phidot_rad_per_s=[0, 0, 0]", "simulation.duration_s=0.001"]);
    let out = run(&ahead);
    let m = out.stability.unwrap().start_margins_m;
    let record = koparka_sim::StateRecord::from_sample(&out.initial, 0, ahead.sim.dt_s, 0.0);
    let frame = koparka_record::frame::Frame::from_state(&ahead, &record, None).unwrap();
    let p: Vec<[f64; 3]> = frame.base.unwrap().supports.iter().map(|s| s.point_m).collect();
    let c = out.initial.base.unwrap().mass_centre_m;
    let want = [p[0][0] - c[0], c[0] - p[2][0], c[2] - p[0][2], p[1][2] - c[2]];
    for k in 0..4 {
        assert!((m[k] - want[k]).abs() < 1e-12, "{m:?} vs {want:?}");
    }
    assert!((m[2] - m[3]).abs() < 1e-9 && (m[2] - 1.2).abs() < 1e-3, "left and right alike, b/2 = 1.2 m: {m:?}");
}

#[test]
fn the_kick_on_stabilizers_stands_and_a_fixed_chassis_has_no_stability() {
    let model = load(KICK, &["machine.undercarriage.supports=stabilizers", "simulation.duration_s=1"]);
    let out = run(&model);
    let st = out.stability.unwrap();
    assert!(st.tipped.is_none() && st.min_margin_m > 0.3, "{st:?}");
    assert!(!out.support_events.iter().any(|e| e.kind == SupportEventKind::Tipping));
    let case_a = load("krajewski2012_case_a.toml", &["simulation.duration_s=0.01"]);
    let out = run(&case_a);
    assert!(out.stability.is_none());
    let json = serde_json::to_value(koparka_scene::summary::Summary::new("a", &case_a, &out)).unwrap();
    assert!(json.get("stability").is_none(), "no stability on a fixed chassis");
}

#[test]
fn a_machine_that_cannot_stand_is_refused_with_its_smallest_margin_and_line() {
    // The platform's mass moved out over the boom's side, 3 m along the manipulator: its mass
    // centre is outside the left wheel line, and no balance on the tyres exists.
    let text = std::fs::read_to_string(scenes_dir().join(KICK)).unwrap();
    let heavy = text.replacen("supports = \"stabilizers\"", "supports = \"tyres\"", 1).replacen(
        "com_m = [-0.9, 0.8, 0.0]",
        "com_m = [3.0, 0.8, 0.0]",
        1,
    );
    let e = inline(&heavy).expect_err("it cannot stand").to_string();
    assert!(e.contains("tips over") && e.contains("outside its left tipping line"), "{e}");
    assert!(e.contains("smallest margin -"), "the margin, negative: {e}");
}
