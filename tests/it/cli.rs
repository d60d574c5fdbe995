//! The `koparka` command as a user runs it: `run` with `--set` and `--summary`, `check`, exit codes and messages.

use std::path::PathBuf;
use std::process::{Command, Output};

use koparka_testkit::scenes_dir;
use serde_json::Value;

fn koparka(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_koparka")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().expect("the binary runs")
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("koparka-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn run_prints_a_summary_and_writes_the_json_with_the_agreed_keys() {
    let json = temp("case_a.json");
    let out = temp("runs");
    let o = koparka(&["run", "scenes/krajewski2012_case_a.toml", "--out", out.to_str().unwrap(), "--summary", json.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let printed = text(&o);
    for needle in ["impact 1 on `face` at t = ", "impulse", "energy lost", "ledger", "boom", "arm", "bucket", "recorded to"] {
        assert!(printed.contains(needle), "`{needle}` missing from:\n{printed}");
    }
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for key in ["scene", "duration_s", "dt_s", "steps", "impacts", "phidot_min_rad_per_s", "phidot_max_rad_per_s", "energy"] {
        assert!(v.get(key).is_some(), "summary lacks `{key}`");
    }
    assert_eq!(v["steps"], 10000);
    assert_eq!(v["dt_s"], 1e-5);
    let imp = &v["impacts"][0];
    for key in ["t_s", "vn_before_m_per_s", "vn_after_m_per_s", "impulse_n_s", "energy_lost_j"] {
        assert!(imp[key].as_f64().is_some(), "impact lacks `{key}`");
    }
    for (key, len) in [("point_m", 3), ("normal", 3), ("phidot_jump_rad_per_s", 3)] {
        assert_eq!(imp[key].as_array().map(Vec::len), Some(len), "impact `{key}`");
    }
    for key in ["phidot_min_rad_per_s", "phidot_max_rad_per_s"] {
        assert_eq!(v[key].as_array().map(Vec::len), Some(3));
    }
    for key in ["initial_j", "final_j", "max_ledger_error_j"] {
        assert!(v["energy"][key].as_f64().is_some(), "energy lacks `{key}`");
    }
    let vn = imp["vn_before_m_per_s"].as_f64().unwrap();
    assert!((imp["vn_after_m_per_s"].as_f64().unwrap() + 0.8 * vn).abs() < 1e-9 * vn.abs());
    // Two pictures by default, side and contact at the first impact, next to the recording.
    let pictures: Vec<&str> = v["pictures"].as_array().unwrap().iter().map(|p| p.as_str().unwrap()).collect();
    assert_eq!(pictures.len(), 2, "{pictures:?}");
    for (p, name) in pictures.iter().zip(["side", "contact"]) {
        assert!(p.ends_with(&format!("krajewski2012_case_a-{name}.png")), "{p}");
        let img = image::open(p).unwrap();
        assert_eq!((img.width(), img.height()), (1280, 720));
    }
    // The run was recorded where --out says, and the summary says where.
    let recording = out.join("krajewski2012_case_a.mcap");
    assert_eq!(v["recording"].as_str(), Some(recording.to_str().unwrap()));
    assert!(recording.exists());
    let info = koparka(&["info", recording.to_str().unwrap()]);
    assert!(info.status.success());
    let t = text(&info);
    // 0.1 s at the default 10 kHz, and the two states around the impact.
    for needle in ["complete", "/state", "koparka.State", "1003 messages", "impacts: 1", "scene_sha256"] {
        assert!(t.contains(needle), "`{needle}` missing from info:\n{t}");
    }
    // The adapter belongs to the pictures: in the summary, not in the recording.
    assert!(!t.contains("renderer_adapter"), "{t}");
    assert!(v["pictures_adapter"].as_str().is_some_and(|a| !a.is_empty()));
    let csv = temp("a.csv");
    let e = koparka(&["export", recording.to_str().unwrap(), "--csv", csv.to_str().unwrap()]);
    assert!(e.status.success(), "{}", text(&e));
    assert_eq!(std::fs::read_to_string(&csv).unwrap().lines().count(), 1003 + 1);
}

#[test]
fn set_overrides_the_named_keys() {
    let json = temp("overrides.json");
    let out = temp("runs-overrides");
    let o = koparka(&[
        "run",
        "scenes/krajewski2012_case_a.toml",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "contact.restitution=0.6",
        "--set",
        "contact.strikes=all",
        "--set",
        "simulation.dt_s=2e-5",
        "--set",
        "simulation.duration_s=0.05",
        "--set",
        "machine.cylinder_law=linearized",
        "--summary",
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let printed = text(&o);
    assert!(printed.contains("linearized cylinders") && printed.contains("strikes = all") && printed.contains("k = 0.6"), "{printed}");
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["steps"], 2500);
    assert_eq!(v["duration_s"], 0.05);
    let imp = &v["impacts"][0];
    let vn = imp["vn_before_m_per_s"].as_f64().unwrap();
    assert!((imp["vn_after_m_per_s"].as_f64().unwrap() + 0.6 * vn).abs() < 1e-9 * vn.abs());
}

#[test]
fn bad_input_exits_non_zero_with_a_message() {
    let o = koparka(&["info", "scenes/krajewski2012_case_a.toml"]);
    assert!(!o.status.success());
    assert!(text(&o).contains("not an MCAP file"), "{}", text(&o));
    let o = koparka(&["run", "scenes/krajewski2012_case_a.toml", "--set", "contact.strikes=sometimes"]);
    assert!(!o.status.success());
    assert!(text(&o).contains("--set contact.strikes=sometimes"), "{}", text(&o));
    let o = koparka(&["run", "scenes/krajewski2012_case_a.toml", "--set", "no-equals"]);
    assert!(!o.status.success());
    assert!(text(&o).contains("KEY=VALUE"), "{}", text(&o));
    let o = koparka(&["run", "scenes/does-not-exist.toml"]);
    assert!(!o.status.success());
    assert!(text(&o).contains("cannot read scene file scenes/does-not-exist.toml"), "{}", text(&o));
    let bad = temp("bad.toml");
    std::fs::write(&bad, "[simulation]\nduration_s = -1\n").unwrap();
    let o = koparka(&["check", bad.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(text(&o).contains("bad.toml"), "{}", text(&o));
}

#[test]
fn every_bundled_scene_passes_check() {
    let mut args = vec!["check".to_string()];
    for p in koparka_testkit::bundled_scenes() {
        args.push(p.strip_prefix(env!("CARGO_MANIFEST_DIR")).unwrap().to_str().unwrap().trim_start_matches('/').to_string());
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = koparka(&args);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(text(&o).matches(": ok").count(), args.len() - 1);
    assert!(scenes_dir().join("trench.obj").exists());
}

#[test]
fn without_a_graphics_adapter_run_still_records_and_says_why_there_are_no_pictures() {
    // A backend this build has not got: wgpu finds no adapter, as on a machine without Mesa.
    let without = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_koparka"))
            .args(args)
            .env("WGPU_BACKEND", "metal")
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .unwrap()
    };
    let (json, out) = (temp("nogpu.json"), temp("nogpu"));
    let o = without(&["run", "scenes/krajewski2012_case_a.toml", "--out", out.to_str().unwrap(), "--summary", json.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(out.join("krajewski2012_case_a.mcap").exists(), "the run is recorded");
    assert!(text(&o).contains("pictures NOT drawn") && text(&o).contains("mesa-vulkan-drivers"), "{}", text(&o));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["pictures"].as_array().map(Vec::len), Some(0));
    assert!(v["pictures_not_drawn"].as_str().is_some_and(|w| w.contains("no graphics adapter")));
    // Asking for a picture itself is an error naming the package.
    let png = temp("nogpu.png");
    let o = without(&["render", "recordings/example_case_a.mcap", "-o", png.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).contains("mesa-vulkan-drivers") && !png.exists(), "{}", text(&o));
}

#[test]
fn render_draws_a_recorded_instant_without_re_simulating() {
    let png = temp("rendered.png");
    for at in ["impact", "0.05"] {
        let o = koparka(&["render", "recordings/example_case_a.mcap", "--at", at, "--size", "321x200", "-o", png.to_str().unwrap()]);
        assert!(o.status.success(), "{}", text(&o));
        let t = if at == "impact" { "t = 0.008702 s" } else { "t = 0.050000 s" };
        assert!(text(&o).contains(t), "--at {at}: {}", text(&o));
        assert_eq!(image::open(&png).unwrap().to_rgba8().dimensions(), (321, 200));
    }
    // A recording without an impact, asked for its impact.
    let out = temp("no-impact");
    let o = koparka(&[
        "run",
        "scenes/boulder_off_centre.toml",
        "--set",
        "obstacle[0].offset_m=[0.0, 0.0, 3.0]",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let o = koparka(&["render", out.join("boulder_off_centre.mcap").to_str().unwrap(), "-o", png.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).contains("has no impact; give --at a time"), "{}", text(&o));
}

#[test]
fn a_bad_option_value_is_a_usage_error_with_status_2() {
    let png = temp("never.png");
    let png = png.to_str().unwrap();
    for (args, says) in [
        (vec!["render", "scenes/krajewski2012_case_a.toml", "--camera", "foo", "-o", png], "--camera"),
        (vec!["render", "scenes/krajewski2012_case_a.toml", "--size", "0x0", "-o", png], "a side is 1 to 8192 pixels"),
        (vec!["render", "scenes/krajewski2012_case_a.toml", "--at", "abc", "-o", png], "--at"),
        (vec!["view", "scenes/krajewski2012_case_a.toml", "--size", "9000x10"], "a side is 1 to 8192 pixels"),
        (vec!["sweep", "sweeps/restitution.toml", "--jobs", "0"], "--jobs"),
        (vec!["completions", "tcsh"], "tcsh"),
    ] {
        let o = koparka(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        assert!(text(&o).contains(says), "{args:?} says `{says}`: {}", text(&o));
    }
    assert!(!PathBuf::from(png).exists(), "nothing drawn for a refused command");
}

#[test]
fn render_at_a_time_outside_the_run_names_its_range() {
    let png = temp("late.png");
    for input in ["recordings/example_case_a.mcap", "scenes/krajewski2012_case_a.toml"] {
        let o = koparka(&["render", input, "--at", "5", "-o", png.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(1), "{}", text(&o));
        let said = text(&o);
        assert!(said.contains("--at 5 s") && said.contains("0.1 s") && said.contains(input), "{said}");
    }
    assert!(!png.exists());
}

#[test]
fn check_names_every_problem_in_a_file_in_the_file_s_order() {
    let scene = std::fs::read_to_string(scenes_dir().join("krajewski2012_case_a.toml")).unwrap();
    let bad = scene.replacen("restitution = 0.8", "restitution = \"x\"", 1).replacen("dt_s = 1e-5", "dt_s = \"fast\"", 1).replacen(
        "duration_s = 0.1",
        "duration_s = 0.1\nspeed = 3",
        1,
    );
    assert_ne!(bad, scene);
    let path = temp("three-problems.toml");
    std::fs::write(&path, &bad).unwrap();
    let o = koparka(&["check", path.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let said = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(said.contains("3 problems"), "{said}");
    let at = |key: &str| said.find(key).unwrap_or_else(|| panic!("`{key}` not named in:\n{said}"));
    // The file's order: simulation.duration_s's neighbour `speed`, then dt_s, then the contact's restitution.
    assert!(at("`simulation.speed`") < at("`simulation.dt_s`") && at("`simulation.dt_s`") < at("`contact.restitution`"), "{said}");
}

#[test]
fn completions_and_man_pages_come_from_the_same_definitions_as_the_parser() {
    let o = koparka(&["completions", "bash"]);
    assert!(o.status.success(), "{}", text(&o));
    let script = String::from_utf8_lossy(&o.stdout);
    for word in ["koparka", "sweep", "paper-figures", "--camera"] {
        assert!(script.contains(word), "the bash completion lacks `{word}`");
    }
    let dir = temp("man");
    let o = koparka(&["man", "--out", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let page = std::fs::read_to_string(dir.join("koparka-render.1")).unwrap();
    assert!(page.starts_with(".ie") || page.contains(".TH"), "roff: {}", &page[..page.len().min(200)]);
    assert!(page.contains("camera") && page.contains("8192"), "the render page documents its options");
    assert!(dir.join("koparka.1").exists() && dir.join("koparka-sweep-merge.1").exists());
}
