//! Answers that say what is true: each misleading answer a hostile tester found, asked again.

use koparka_testkit::*;

#[test]
fn a_release_always_follows_a_reported_hold() {
    // k = 0.99 and no rest speed: the strikes never come below it, and the contact ends up held
    // by a graze with no impulse; that start of the hold is reported like any strike's.
    let model = load("rock_push_all.toml", &["contact.restitution=0.99", "contact.rest_speed_m_per_s=0"]);
    let out = run(&model);
    assert!(!out.releases.is_empty(), "the drive reverses and the contact lets go");
    for r in &out.releases {
        let began = out.impacts.iter().rfind(|e| e.t_s <= r.t_s && e.obstacle == r.obstacle);
        assert!(began.is_some_and(|e| e.holds), "the release at {} s follows the start of its hold", r.t_s);
    }
    for e in out.impacts.iter().filter(|e| e.impulse_n_s == 0.0) {
        assert!(e.holds && e.vn_before_m_per_s >= 0.0 && e.effective_mass_kg > 0.0, "a graze that starts a hold: {e:?}");
    }
}

/// A closed cube mesh of half-size `h` round `centre`, wound so that its faces look out.
fn cube_obj(centre: [f64; 3], h: f64) -> String {
    let mut s = String::new();
    for i in 0..8 {
        let sign = |bit: usize| if i & bit != 0 { 1.0 } else { -1.0 };
        s.push_str(&format!("v {} {} {}\n", centre[0] + h * sign(1), centre[1] + h * sign(2), centre[2] + h * sign(4)));
    }
    // Vertex i has x from bit 0, y from bit 1, z from bit 2 (1-based in OBJ); each face counter-clockwise seen from outside.
    for f in [[1, 3, 4, 2], [5, 6, 8, 7], [1, 2, 6, 5], [3, 7, 8, 4], [1, 5, 7, 3], [2, 4, 8, 6]] {
        s.push_str(&format!("f {} {} {}\nf {} {} {}\n", f[0], f[1], f[2], f[0], f[2], f[3]));
    }
    s
}

#[test]
fn an_edge_that_starts_inside_any_obstacle_is_refused_whatever_its_size() {
    let dir = tempdir("inside");
    let case_a = load("krajewski2012_case_a.toml", &[]);
    let k = case_a.impact_pose.as_ref().unwrap().edge_m;
    std::fs::write(dir.join("cube.obj"), cube_obj(k, 3.0)).unwrap();
    let base = case_a_machine_only();
    for obstacle in [
        "shape = \"mesh\"\nfile = \"cube.obj\"\npoint_m = [0, 0, 0]".to_string(),
        format!("shape = \"cuboid\"\nhalf_extents_m = [3, 3, 3]\npoint_m = [{}, {}, {}]", k[0], k[1], k[2]),
    ] {
        let text = format!("{base}[[obstacle]]\nname = \"big\"\n{obstacle}\n");
        std::fs::write(dir.join("inside.toml"), &text).unwrap();
        let err = koparka_scene::load(&dir.join("inside.toml"), &[]).unwrap_err().to_string();
        assert!(err.contains("starts") && err.contains("inside obstacle `big`"), "{obstacle}: {err}");
        // The depth is said in a unit that shows it: the edge is about 3 m deep in.
        assert!(err.contains(" m inside"), "{err}");
    }
}

#[test]
fn a_cylinder_whose_ends_coincide_is_named_not_a_nan() {
    let text = std::fs::read_to_string(scenes_dir().join("krajewski2012_case_a.toml")).unwrap().replacen(
        "parent_point_m = [0.218668040691, -0.934764295414]\nchild_point_m = [2.34, 0.0]",
        "parent_point_m = [0.0, 0.0]\nchild_point_m = [0.0, 0.0]",
        1,
    );
    let err = inline(&text).unwrap_err().to_string();
    assert!(!err.contains("NaN"), "{err}");
    assert!(err.contains("boom") && err.contains("no length") && err.contains("attachment points coincide"), "{err}");
}

#[test]
fn a_paper_figures_duration_out_of_range_names_the_option() {
    let dir = tempdir("figures-duration");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_koparka"))
        .args(["paper-figures", "--duration", "1e9", "--out", dir.join("f").to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("--duration 1e9") && !err.contains(".toml:"), "{err}");
    assert!(!dir.join("f").exists(), "nothing made for a refused command");
}

#[test]
fn a_huge_value_is_quoted_compactly_in_the_error() {
    let err = koparka_scene::load(&scenes_dir().join("krajewski2012_case_a.toml"), &overrides(&["machine.links[0].mass_kg=-1e300"]))
        .unwrap_err()
        .to_string();
    assert!(err.contains("-1e300") && err.len() < 600, "{err}");
}

#[test]
fn a_cause_already_in_the_message_is_not_said_again() {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_koparka")).args(["info", "/nonexistent/never.mcap"]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(err.matches("os error 2").count(), 1, "{err}");
}
