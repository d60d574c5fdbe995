//! Broken scenes: each gets its own error naming the place (line and key) and the fix, and none panics.

use koparka_scene as scene;
use koparka_testkit::*;

fn case_a() -> String {
    std::fs::read_to_string(scenes_dir().join("krajewski2012_case_a.toml")).unwrap()
}

/// One-based line of the first line containing `needle`.
fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).unwrap_or_else(|| panic!("`{needle}` not in the scene")) + 1
}

struct Case {
    what: &'static str,
    from: &'static str,
    to: &'static str,
    message: &'static str,
    key: &'static str,
    /// The error points at a line `to` wrote (otherwise at some line, but for a missing section).
    located: bool,
}

const CASES: &[Case] = &[
    Case { what: "syntax", from: "mass_kg = 4200", to: "mass_kg = = 4200", message: "", key: "", located: true },
    Case {
        what: "unknown key",
        from: "mass_kg = 4200",
        to: "mass_kgg = 4200",
        message: "unknown field `mass_kgg`",
        key: "",
        located: true,
    },
    Case {
        what: "wrong type",
        from: "mass_kg = 4200",
        to: "mass_kg = \"heavy\"",
        message: "invalid type",
        key: "machine.links[0].mass_kg",
        located: true,
    },
    Case {
        what: "negative mass",
        from: "mass_kg = 1950",
        to: "mass_kg = -1950",
        message: "greater than 0",
        key: "machine.links[1].mass_kg",
        located: true,
    },
    Case {
        what: "not finite",
        from: "length_m = 2.70",
        to: "length_m = nan",
        message: "finite",
        key: "machine.links[1].length_m",
        located: true,
    },
    Case {
        what: "restitution",
        from: "restitution = 0.8",
        to: "restitution = 1.5",
        message: "between 0 and 1",
        key: "contact.restitution",
        located: true,
    },
    Case {
        what: "unreachable",
        from: "edge_m = [1.2, -4.0]",
        to: "edge_m = [20.0, -4.0]",
        message: "reach only",
        key: "pose.impact.edge_m",
        located: true,
    },
    Case {
        what: "unknown enum",
        from: "strikes = \"first\"",
        to: "strikes = \"sometimes\"",
        message: "unknown variant `sometimes`",
        key: "contact.strikes",
        located: true,
    },
    Case {
        what: "drive on no link",
        from: "[drive.boom]",
        to: "[drive.stick]",
        message: "no link `stick`",
        key: "drive.stick",
        located: true,
    },
    Case {
        what: "keyframes mismatch",
        from: "rate_rad_per_s = [0.2]",
        to: "rate_rad_per_s = [0.2, 0.3]",
        message: "same number",
        key: "drive.boom.rate_rad_per_s",
        located: true,
    },
    Case {
        what: "degrees and radians",
        from: "com_angle_rad = 0.242",
        to: "com_angle_rad = 0.242\ncom_angle_deg = 13.9",
        message: "not both",
        key: "machine.links[0].com_angle_deg",
        located: true,
    },
    Case {
        what: "step longer than run",
        from: "dt_s = 1e-5",
        to: "dt_s = 0.5",
        message: "longer than the run",
        key: "simulation.dt_s",
        located: true,
    },
    Case {
        what: "edge too thick",
        from: "edge_radius_m = 0.005",
        to: "edge_radius_m = 0.7",
        message: "less than half",
        key: "machine.edge_radius_m",
        located: true,
    },
    Case {
        what: "cuboid without size",
        from: "shape = \"half_space\"",
        to: "shape = \"cuboid\"",
        message: "needs `half_extents_m`",
        key: "obstacle[0].half_extents_m",
        located: false,
    },
    Case {
        what: "key of another shape",
        from: "placement = \"head_on\"",
        to: "placement = \"head_on\"\nradius_m = 0.3",
        message: "takes no `radius_m`",
        key: "obstacle[0].radius_m",
        located: true,
    },
    Case {
        what: "missing mesh file",
        from: "shape = \"half_space\"\nplacement = \"head_on\"",
        to: "shape = \"mesh\"\nfile = \"no-such.obj\"\npoint_m = [0, 0, 0]",
        message: "cannot read mesh file",
        key: "obstacle[0].file",
        located: true,
    },
    Case {
        what: "head-on mesh",
        from: "shape = \"half_space\"\nplacement = \"head_on\"",
        to: "shape = \"mesh\"\nfile = \"trench.obj\"\nplacement = \"head_on\"",
        message: "head-on placement is for",
        key: "obstacle[0].placement",
        located: true,
    },
    Case {
        what: "starts inside",
        from: "shape = \"half_space\"\nplacement = \"head_on\"",
        to: "shape = \"ball\"\nradius_m = 2.0\npoint_m = [1.2, -4.5, 0.0]",
        message: "starts",
        key: "obstacle[0]",
        located: false,
    },
    Case {
        what: "picture name",
        from: "[contact]",
        to: "[[picture]]\nname = \"a b\"\n[contact]",
        message: "letters, digits",
        key: "picture[0].name",
        located: true,
    },
    Case {
        what: "picture time",
        from: "[contact]",
        to: "[[picture]]\nname = \"late\"\nat = 5.0\n[contact]",
        message: "not within the run",
        key: "picture[0].at",
        located: true,
    },
    Case {
        what: "picture word",
        from: "[contact]",
        to: "[[picture]]\nname = \"p\"\nat = \"later\"\n[contact]",
        message: "give \"impact\"",
        key: "picture[0].at",
        located: true,
    },
    Case {
        what: "orbit keys on side",
        from: "[contact]",
        to: "[[picture]]\nname = \"p\"\nazimuth_deg = 30\n[contact]",
        message: "are for camera = \"orbit\"",
        key: "picture[0].camera",
        located: false,
    },
    Case {
        what: "picture size",
        from: "[contact]",
        to: "[[picture]]\nname = \"p\"\nsize = [0, 10]\n[contact]",
        message: "pixels a side",
        key: "picture[0].size",
        located: true,
    },
    Case {
        what: "pose twice",
        from: "[pose.impact]",
        to: "[pose]\nq_deg = [0, 0, 0]\n[pose.impact]",
        message: "not both",
        key: "pose",
        located: true,
    },
    Case { what: "missing section", from: "[simulation]", to: "[simulations]", message: "", key: "", located: false },
    Case {
        what: "unknown table",
        from: "[machine.links.cylinder]\n# B",
        to: "[machine.links.nothing]\n# B",
        message: "unknown field `nothing`",
        key: "",
        located: true,
    },
];

#[test]
fn each_broken_scene_gets_its_own_located_error() {
    let base = case_a();
    for c in CASES {
        assert!(base.contains(c.from), "{}: `{}` not in case a", c.what, c.from);
        let text = base.replacen(c.from, c.to, 1);
        let err = inline(&text).err().unwrap_or_else(|| panic!("{}: accepted", c.what));
        let msg = err.to_string();
        assert!(msg.contains("inline-test.toml"), "{}: names the file: {msg}", c.what);
        assert!(msg.contains(c.message), "{}: `{}` not in: {msg}", c.what, c.message);
        let p = &err.problems()[0];
        if !c.key.is_empty() {
            assert_eq!(p.key, c.key, "{}: {msg}", c.what);
        }
        if c.what != "missing section" {
            assert!(p.line_col.is_some(), "{}: no line in {msg}", c.what);
        }
        if c.located {
            // The reported line is one of the lines the change wrote.
            let (line, col) = p.line_col.unwrap_or_else(|| panic!("{}: no line in {msg}", c.what));
            let first = line_of(&text, c.to.lines().next().unwrap());
            let block = first..first + c.to.lines().count();
            assert!(block.contains(&line), "{}: line {line}, expected one of {block:?}: {msg}", c.what);
            assert!(col >= 1);
            assert!(msg.contains(&format!(":{line}:")), "{}: {msg}", c.what);
        }
    }
}

#[test]
fn a_free_hinge_cannot_start_static() {
    // Remove the boom's cylinder table and its drive: the boom becomes a free hinge.
    let text = case_a();
    let start = text.find("[machine.links.cylinder]\n# B = e1").unwrap();
    let end = text[start..].find("[[machine.links]]").unwrap() + start;
    let text = format!("{}{}", &text[..start], &text[end..]).replacen("[drive.boom]\nt_s = [0.0]\nrate_rad_per_s = [0.2]\n", "", 1);
    let msg = inline(&text).unwrap_err().to_string();
    assert!(msg.contains("link `boom` has no cylinder") && msg.contains("start = \"rigid\""), "{msg}");
}

#[test]
fn many_problems_are_reported_together() {
    let text = case_a().replacen("mass_kg = 4200", "mass_kg = -1", 1).replacen("inertia_kg_m2 = 1500", "inertia_kg_m2 = 0", 1);
    let err = inline(&text).unwrap_err();
    assert_eq!(err.problems().len(), 2, "{err}");
    assert!(err.to_string().contains("2 problems"));
}

#[test]
fn overrides_are_typed_and_blamed() {
    let path = scenes_dir().join("krajewski2012_case_a.toml");
    let err = scene::load(&path, &overrides(&["contact.restitution=2"])).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("--set contact.restitution=2") && msg.contains("between 0 and 1"), "{msg}");
    let err = scene::load(&path, &overrides(&["contact.strikes=sometimes"])).unwrap_err().to_string();
    assert!(err.contains("--set contact.strikes=sometimes") && err.contains("unknown variant"), "{err}");
    let err = scene::load(&path, &overrides(&["machine.links[7].mass_kg=1"])).unwrap_err().to_string();
    assert!(err.contains("past the end"), "{err}");
    let model = scene::load(&path, &overrides(&["pose.impact.bucket_angle_deg=-150", "contact.strikes=all"])).unwrap();
    assert_eq!(model.contact.strikes, koparka_model::Strikes::All);
    assert!("no-equals-sign".parse::<scene::Override>().is_err());
}

#[test]
fn garbage_and_truncated_files_never_panic() {
    let base = case_a();
    // Every prefix of the file at line boundaries, and some byte noise.
    let mut cut = 0;
    for (i, _) in base.match_indices('\n') {
        cut += 1;
        let _ = inline(&base[..i]);
    }
    assert!(cut > 50);
    for junk in ["", "\u{0}\u{1}", "[[[", "title = 5", "[simulation]\nduration_s = 1e400", "[machine]\nlinks = 3"] {
        assert!(inline(junk).is_err(), "{junk:?} accepted");
    }
    let missing = scene::load(&scenes_dir().join("no-such-scene.toml"), &[]).unwrap_err().to_string();
    assert!(missing.contains("cannot read scene file") && missing.contains("no-such-scene.toml"), "{missing}");
}

#[test]
fn a_set_value_is_one_toml_value() {
    let e = "contact.restitution=0.5\n[machine]\nbucket_width_m=2".parse::<scene::Override>().unwrap_err();
    assert!(e.contains("not one TOML value"), "{e}");
    assert!("contact.restitution=0.5\nsimulation.dt_s=1".parse::<scene::Override>().is_err());
    assert!("obstacle[0].name=two\nlines".parse::<scene::Override>().is_err(), "a bare word is one line");
    for ok in ["contact.restitution=0.5", "contact.strikes=all", "pose.q_deg=[0, -90, 0]", "contact.restitution = 0.5 # a note"] {
        assert!(ok.parse::<scene::Override>().is_ok(), "{ok}");
    }
    let deg = "pose.impact.bucket_angle_deg=1".parse::<scene::Override>().unwrap();
    let rad = "pose.impact.bucket_angle_rad=1".parse::<scene::Override>().unwrap();
    let whole = "pose.impact=1".parse::<scene::Override>().unwrap();
    let other = "pose.impact.edge_m=1".parse::<scene::Override>().unwrap();
    assert!(deg.overlaps(&rad) && whole.overlaps(&deg) && !other.overlaps(&rad));
}
