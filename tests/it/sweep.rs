//! `koparka sweep` as a user and a cluster run it: results byte-identical for any `--jobs`, resumed after a stop, sharded over separate processes and merged, expectations that fail with status 3, sweep files refused with the place and the fix.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use koparka_testkit::scenes_dir;

fn koparka(args: &[&str]) -> Output {
    koparka_env(args, &[])
}

fn koparka_env(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_koparka"));
    c.args(args).current_dir(env!("CARGO_MANIFEST_DIR"));
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("the binary runs")
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn fresh(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("koparka-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A 4 × 4 sweep of case a's edge round its impact point, one column out of reach, 20 ms runs.
fn small_sweep(dir: &Path, extra: &str) -> PathBuf {
    let scene = scenes_dir().join("krajewski2012_case_a.toml");
    let text = format!(
        "title = \"test sweep\"\nscene = \"{}\"\nset = [\"simulation.duration_s=0.02\"]\n\n[[axis]]\nkey = \"pose.impact.edge_m[0]\"\nvalues = [0.9, 1.2, 1.5, 20.0]\n\n[[axis]]\nkey = \"pose.impact.edge_m[1]\"\nfrom = -4.3\nto = -3.7\nsteps = 4\n{extra}",
        scene.display()
    );
    let path = dir.join("small.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// The same double but for the last bit: serde_json reads the summary's numbers back to within an
/// ulp (its exact parser is a feature the program does not need), the CSV's cells exactly.
fn same(a: f64, b: f64) -> bool {
    (a - b).abs() <= 4.0 * f64::EPSILON * b.abs()
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The sweep run whole into `out` with `jobs` threads.
fn sweep(file: &Path, out: &Path, jobs: &str) -> Output {
    let o = koparka(&["sweep", s(file), "--out", s(out), "--jobs", jobs]);
    assert!(o.status.success(), "{}", text(&o));
    o
}

#[test]
fn any_number_of_jobs_gives_the_same_files_and_failed_runs_are_rows() {
    let dir = fresh("jobs");
    let file = small_sweep(&dir, "");
    sweep(&file, &dir.join("one"), "1");
    sweep(&file, &dir.join("two"), "2");
    for f in ["results.csv", "results.json", "index.md", "map_bucket_force_max_n.png", "pose_map.png"] {
        assert_eq!(read(&dir.join("one").join(f)), read(&dir.join("two").join(f)), "{f} differs between --jobs 1 and 2");
    }
    let csv = String::from_utf8(read(&dir.join("one/results.csv"))).unwrap();
    let rows = koparka_sweep::results::read_csv(&csv);
    assert_eq!(
        rows[0].join(","),
        "run,pose.impact.edge_m[0],pose.impact.edge_m[1],struck,t_impact_s,vn_before_m_per_s,impulse_n_s,energy_lost_j,\
         boom_force_max_n,arm_force_max_n,bucket_force_max_n,boom_phidot_max_abs_rad_per_s,arm_phidot_max_abs_rad_per_s,\
         bucket_phidot_max_abs_rad_per_s,ledger_error_relative,error"
    );
    assert_eq!(rows.len(), 17, "a header and 16 runs");
    assert!(csv.ends_with("\r\n") && csv.matches("\r\n").count() == 17, "RFC 4180 lines");
    // Run order, the last axis fastest.
    assert_eq!(rows[2][0..2], ["1", "0.9"]);
    assert!((rows[2][2].parse::<f64>().unwrap() + 4.1).abs() < 1e-12, "{:?}", rows[2]);
    assert_eq!(rows[5][0..3], ["4", "1.2", "-4.3"]);
    // The first twelve strike; the four at x = 20 m are out of reach: an error, nothing else.
    for r in &rows[1..13] {
        assert_eq!(r[3], "true", "{r:?}");
        assert!(r[6].parse::<f64>().unwrap() > 1000.0, "an impulse: {r:?}");
        assert!(r[15].is_empty());
    }
    for r in &rows[13..] {
        assert!(r[3..15].iter().all(|c| c.is_empty()) && !r[15].is_empty(), "{r:?}");
    }
    let json: serde_json::Value = serde_json::from_slice(&read(&dir.join("one/results.json"))).unwrap();
    assert_eq!(json["runs"], 16);
    assert_eq!(json["axes"][0]["key"], "pose.impact.edge_m[0]");
    assert!(json["sweep_sha256"].as_str().unwrap().len() == 64 && json["scenes"][0]["sha256"].as_str().unwrap().len() == 64);
    assert!(json["program"].as_str().unwrap().starts_with("koparka "));
    assert_eq!(json["rows"][0][3], true);
    assert!(json["rows"][15][15].as_str().unwrap().contains("edge_m"), "the error names the key: {}", json["rows"][15][15]);
    // Maps for two numeric axes: one per cylinder and the impulse, and the pose map; the index names them.
    let index = String::from_utf8(read(&dir.join("one/index.md"))).unwrap();
    for m in ["map_boom_force_max_n.png", "map_arm_force_max_n.png", "map_bucket_force_max_n.png", "map_impulse_n_s.png", "pose_map.png"] {
        let png = read(&dir.join("one").join(m));
        assert_eq!(&png[1..4], b"PNG", "{m}");
        assert!(index.contains(m), "index names {m}");
    }
    assert!(index.contains("koparka run ") && index.contains("--set 'pose.impact.edge_m[0]="), "{index}");
}

#[test]
fn the_worst_run_is_remade_by_the_command_the_index_gives() {
    let dir = fresh("remake");
    let file = small_sweep(&dir, "");
    sweep(&file, &dir.join("out"), "2");
    let index = String::from_utf8(read(&dir.join("out/index.md"))).unwrap();
    let line = index.lines().find(|l| l.starts_with("koparka run ")).expect("the remake line");
    let run: usize =
        index.split("Run ").nth(1).and_then(|r| r.split(' ').next()).and_then(|n| n.parse().ok()).expect("the worst run's number");
    let json = dir.join("remade.json");
    let o = Command::new("sh")
        .arg("-c")
        .arg(format!("{} --out {} --summary {}", line.replacen("koparka", env!("CARGO_BIN_EXE_koparka"), 1), s(&dir.join("rec")), s(&json)))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let summary: serde_json::Value = serde_json::from_slice(&read(&json)).unwrap();
    let rows = koparka_sweep::results::read_csv(&String::from_utf8(read(&dir.join("out/results.csv"))).unwrap());
    let row = &rows[run + 1];
    for (i, col) in [(8, 0), (9, 1), (10, 2)] {
        let remade = summary["cylinder_force_max_n"][col].as_f64().unwrap();
        assert!(same(row[i].parse::<f64>().unwrap(), remade), "column {i} of run {run} against the remade run: {} {remade}", row[i]);
    }
}

#[test]
fn a_stopped_sweep_keeps_its_rows_and_the_rerun_finishes_it_identically() {
    let dir = fresh("resume");
    let file = small_sweep(&dir, "[[expect]]\nquantity = \"cylinder_force_max_n.bucket\"\nbelow = 6.5e5\n");
    let o = koparka(&["sweep", s(&file), "--out", s(&dir.join("whole")), "--jobs", "2"]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    let out = dir.join("stopped");
    // Stopped after five rows, as Ctrl-C stops it (the same flag).
    let o = koparka_env(&["sweep", s(&file), "--out", s(&out), "--jobs", "1"], &[("KOPARKA_SWEEP_STOP_AFTER", "5")]);
    assert_eq!(o.status.code(), Some(130), "{}", text(&o));
    assert!(text(&o).contains("stopped: 5 of 16 runs done"), "{}", text(&o));
    assert!(!out.join("results.csv").exists(), "no results until every run is done");
    let journal = String::from_utf8(read(&out.join("results.journal"))).unwrap();
    assert_eq!(journal.lines().count(), 1 + 5, "the head and five rows: {journal}");
    // A kill in the middle of a line leaves it cut: that run is done again.
    std::fs::write(out.join("results.journal"), format!("{journal}{{\"run\": 7, \"cel")).unwrap();
    let o = koparka(&["sweep", s(&file), "--out", s(&out), "--jobs", "2"]);
    assert_eq!(o.status.code(), Some(3), "the journal's broken expectations count too: {}", text(&o));
    assert!(text(&o).contains("5 of 16 runs already done"), "{}", text(&o));
    assert_eq!(read(&out.join("results.csv")), read(&dir.join("whole/results.csv")));
    assert_eq!(read(&out.join("results.json")), read(&dir.join("whole/results.json")));
    assert!(!out.join("results.journal").exists(), "the journal goes once the results hold every row");
    assert!(std::fs::read_dir(&out).unwrap().all(|e| !e.unwrap().file_name().to_string_lossy().ends_with(".partial")));
}

#[test]
fn ctrl_c_stops_a_sweep_cleanly() {
    let dir = fresh("sigint");
    let scene = scenes_dir().join("krajewski2012_case_a.toml");
    // Long enough runs that the signal comes while most are still to do.
    let file = dir.join("slow.toml");
    std::fs::write(
        &file,
        format!(
            "scene = \"{}\"\nset = [\"simulation.duration_s=0.5\"]\n[[axis]]\nkey = \"contact.restitution\"\nfrom = 0.1\nto = 0.9\nsteps = 40\n",
            scene.display()
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_koparka"))
        .args(["sweep", s(&file), "--out", s(&out), "--jobs", "1"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let journal = out.join("results.journal");
    // Wait for the first finished row (no time limit: the row is what is waited for).
    while std::fs::read_to_string(&journal).map_or(0, |j| j.lines().count()) < 2 {
        assert!(child.try_wait().unwrap().is_none(), "the sweep ended before its first row");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let killed = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(killed.success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = std::fs::read_to_string(&journal).unwrap().lines().count() - 1;
    assert!((1..40).contains(&rows), "{rows} rows kept");
    assert!(String::from_utf8_lossy(&o.stderr).contains(&format!("stopped: {rows} of 40 runs done")));
    assert!(!out.join("results.csv").exists());
}

#[test]
fn four_shards_at_once_merge_into_the_unsharded_results() {
    let dir = fresh("shards");
    // An expectation some runs break: what they broke merges as exactly as their rows.
    let file = small_sweep(&dir, "[[expect]]\nquantity = \"cylinder_force_max_n.bucket\"\nbelow = 6.5e5\n");
    let o = koparka(&["sweep", s(&file), "--out", s(&dir.join("whole")), "--jobs", "1"]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    let out = dir.join("sharded");
    std::fs::create_dir(&out).unwrap();
    let children: Vec<_> = (0..4)
        .map(|i| {
            Command::new(env!("CARGO_BIN_EXE_koparka"))
                .args(["sweep", s(&file), "--out", s(&out), "--jobs", "1", "--shard", &format!("{i}/4")])
                .current_dir(env!("CARGO_MANIFEST_DIR"))
                .output_spawned()
        })
        .collect();
    for c in children {
        let o = c.wait_with_output().unwrap();
        assert!(matches!(o.status.code(), Some(0 | 3)), "{}", text(&o));
    }
    for i in 0..4 {
        let rows = koparka_sweep::results::read_csv(&String::from_utf8(read(&out.join(format!("results-{i}-of-4.csv")))).unwrap());
        assert_eq!(rows.len(), 1 + 4);
        assert!(rows[1..].iter().all(|r| r[0].parse::<usize>().unwrap() % 4 == i));
    }
    let o = koparka(&["sweep", "merge", s(&out)]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(text(&o).contains("expectation broken: run "), "{}", text(&o));
    assert_eq!(read(&out.join("results.csv")), read(&dir.join("whole/results.csv")), "merged byte for byte");
    assert!(String::from_utf8(read(&out.join("results.json"))).unwrap().contains("\"broken\": [\n    [\n"), "some runs broke it");
    assert_eq!(read(&out.join("results.json")), read(&dir.join("whole/results.json")));
    // A shard missing: the merge names its runs and writes nothing.
    let part = dir.join("part");
    std::fs::create_dir(&part).unwrap();
    for i in [0, 1, 3] {
        std::fs::copy(out.join(format!("results-{i}-of-4.json")), part.join(format!("results-{i}-of-4.json"))).unwrap();
    }
    let o = koparka(&["sweep", "merge", s(&part)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).contains("4 of 16 runs are missing: 2, 6, 10, 14 (from results-2-of-4)"), "{}", text(&o));
    assert!(!part.join("results.csv").exists());
    // Shards of another sweep file are refused.
    let other = small_sweep(&fresh("shards-other"), "# another\n");
    let o = koparka(&["sweep", s(&other), "--out", s(&part), "--jobs", "1", "--shard", "2/4"]);
    assert!(matches!(o.status.code(), Some(0 | 3)), "{}", text(&o));
    let o = koparka(&["sweep", "merge", s(&part)]);
    assert!(text(&o).contains("is of another sweep file"), "{}", text(&o));
}

/// `spawn` with the output captured, for processes run side by side.
trait SpawnOutput {
    fn output_spawned(&mut self) -> std::process::Child;
}

impl SpawnOutput for Command {
    fn output_spawned(&mut self) -> std::process::Child {
        self.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap()
    }
}

#[test]
fn shard_env_reads_the_schedulers_index() {
    let dir = fresh("env");
    let file = small_sweep(&dir, "");
    let out = dir.join("out");
    let o = koparka_env(
        &["sweep", s(&file), "--out", s(&out), "--jobs", "1", "--shard", "env", "--shards", "8"],
        &[("JOB_COMPLETION_INDEX", "3")],
    );
    assert!(o.status.success(), "{}", text(&o));
    let rows = koparka_sweep::results::read_csv(&String::from_utf8(read(&out.join("results-3-of-8.csv"))).unwrap());
    assert_eq!(rows.iter().skip(1).map(|r| r[0].as_str()).collect::<Vec<_>>(), ["3", "11"]);
    let slurm = [("SLURM_ARRAY_TASK_ID", "11"), ("SLURM_ARRAY_TASK_MIN", "10"), ("SLURM_ARRAY_TASK_COUNT", "5")];
    let o = koparka_env(&["sweep", s(&file), "--out", s(&out), "--jobs", "1", "--shard", "env"], &slurm);
    assert!(o.status.success(), "{}", text(&o));
    assert!(out.join("results-1-of-5.json").exists());
}

#[test]
fn broken_expectations_exit_3_naming_run_value_and_bound() {
    let dir = fresh("expect");
    let file = small_sweep(
        &dir,
        "\n[[expect]]\nquantity = \"cylinder_force_max_n.bucket\"\nbelow = 6.0e5\n\n[[expect]]\nquantity = \"impacts[0].impulse_n_s\"\nbetween = [1000, 5000]\n",
    );
    let o = koparka(&["sweep", s(&file), "--out", s(&dir.join("out")), "--jobs", "2"]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("expectation broken: run ")).collect();
    assert!(!lines.is_empty(), "{err}");
    assert!(lines.iter().all(|l| l.contains("cylinder_force_max_n.bucket = ") && l.ends_with("expected below 6e5")), "{err}");
    assert!(lines[0].contains("(pose.impact.edge_m[0]="), "the run's values: {}", lines[0]);
    assert!(err.contains("expectations broken in"), "{err}");
    // The results are written all the same.
    assert!(dir.join("out/results.csv").exists());
    let index = String::from_utf8(read(&dir.join("out/index.md"))).unwrap();
    assert!(index.contains("## Broken expectations"));

    // `koparka run` of a scene whose expectation breaks: the run, its value, the bound; status 3.
    let scene = dir.join("strict.toml");
    let text_a = std::fs::read_to_string(scenes_dir().join("krajewski2012_case_a.toml")).unwrap();
    std::fs::write(&scene, format!("{text_a}\n[[expect]]\nquantity = \"impacts[1].t_s\"\nbelow = 1\n")).unwrap();
    let o = koparka(&["run", s(&scene), "--out", s(&dir.join("rec")), "--set", "simulation.duration_s=0.02"]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(text(&o).contains("strict.toml: impacts[1].t_s: the run has no impacts[1] (1 impacts), expected below 1e0"), "{}", text(&o));

    // `koparka check` refuses a quantity that is not one, listing the valid ones.
    std::fs::write(&scene, format!("{text_a}\n[[expect]]\nquantity = \"peak_force.bucket\"\nbelow = 1\n")).unwrap();
    let o = koparka(&["check", s(&scene)]);
    assert_eq!(o.status.code(), Some(1));
    let t = text(&o);
    assert!(t.contains("`expect[0].quantity`") && t.contains("`peak_force.bucket` is not a summary quantity"), "{t}");
    assert!(t.contains("cylinder_force_max_n.<link>") && t.contains("impacts[<i>].impulse_n_s"), "{t}");
}

#[test]
fn the_bundled_scene_with_expectations_meets_them() {
    let text_b = std::fs::read_to_string(scenes_dir().join("krajewski2012_case_b.toml")).unwrap();
    assert!(text_b.contains("[[expect]]"));
    let dir = fresh("bundled");
    let o = koparka(&["run", "scenes/krajewski2012_case_b.toml", "--out", s(&dir)]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(koparka(&["check", "scenes/krajewski2012_case_b.toml"]).status.success());
    // The bundled sweeps check as sweeps.
    let o = koparka(&["check", "sweeps/case_a_workspace.toml", "sweeps/restitution.toml"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("sweeps/case_a_workspace.toml: ok — sweep `Case a over the workspace` of 1024 runs over 2 axes"),
        "{}",
        text(&o)
    );
    assert!(text(&o).contains("of 33 runs over 2 axes"), "{}", text(&o));
    // And run as CI runs them: every expectation holds (the scene's on every run of the sweep too).
    for (sweep_file, rows) in [("sweeps/restitution.toml", 33), ("sweeps/case_a_workspace.toml", 1024)] {
        let out = dir.join(sweep_file.trim_start_matches("sweeps/"));
        let o = koparka(&["sweep", sweep_file, "--out", s(&out), "--jobs", "2"]);
        assert!(o.status.success(), "{sweep_file}: {}", text(&o));
        let csv = koparka_sweep::results::read_csv(&String::from_utf8(read(&out.join("results.csv"))).unwrap());
        assert_eq!(csv.len(), 1 + rows);
        let struck = csv.iter().filter(|r| r[3] == "true").count(); // after the run and the two axes
        assert!(struck >= 33.min(rows), "{sweep_file}: {struck} struck");
    }
}

#[test]
fn every_number_in_a_summary_is_a_quantity_an_expectation_may_name() {
    for (scene, sets) in [
        ("krajewski2012_case_a.toml", &["simulation.duration_s=0.02", "contact.strikes=all"][..]),
        ("wheeled_case_a_boulder.toml", &["simulation.duration_s=0.02"][..]),
        ("krajewski2012_case_a_hydraulic.toml", &["simulation.duration_s=0.02"][..]),
    ] {
        let model = koparka_testkit::load(scene, sets);
        let out = koparka_testkit::run(&model);
        let summary = koparka_scene::summary::Summary::new(scene, &model, &out);
        every_number_is_named(&summary);
    }
}

fn every_number_is_named(summary: &koparka_scene::summary::Summary) {
    let json = serde_json::to_value(summary).unwrap();
    let mut leaves = Vec::new();
    fn walk(v: &serde_json::Value, path: String, out: &mut Vec<(String, f64)>) {
        match v {
            serde_json::Value::Object(m) => {
                m.iter().for_each(|(k, v)| walk(v, if path.is_empty() { k.clone() } else { format!("{path}.{k}") }, out))
            }
            serde_json::Value::Array(a) => a.iter().enumerate().for_each(|(i, v)| walk(v, format!("{path}[{i}]"), out)),
            serde_json::Value::Number(n) => out.push((path, n.as_f64().unwrap())),
            _ => {}
        }
    }
    walk(&json, String::new(), &mut leaves);
    assert!(leaves.len() > 40, "{leaves:?}");
    for (path, v) in leaves {
        assert_eq!(
            koparka_scene::summary::expect::value_of(&path, summary),
            Ok(v),
            "`{path}` is a summary number an expectation cannot name"
        );
    }
    assert_eq!(koparka_scene::summary::expect::value_of("cylinder_force_max_n.bucket", summary), Ok(summary.cylinder_force_max_n[2]));
    let bucket = summary.coordinates.iter().find(|c| c.name == "bucket").unwrap();
    assert_eq!(koparka_scene::summary::expect::value_of("coordinates.bucket.max", summary), Ok(bucket.max));
    let at = summary.coordinates.iter().position(|c| c.name == "bucket").unwrap();
    assert_eq!(
        koparka_scene::summary::expect::value_of("impacts[0].coordinate_rate_jump.bucket", summary),
        Ok(summary.impacts[0].event.coordinate_rate_jump[at])
    );
}

#[test]
fn bad_sweep_files_are_refused_with_the_place_and_the_fix() {
    let dir = fresh("bad");
    let scene = scenes_dir().join("krajewski2012_case_a.toml");
    let head = format!("scene = \"{}\"\n", scene.display());
    let cases: Vec<(String, &str)> = vec![
        (
            format!("{head}[[axis]]\nkey = \"contact.restitution\"\nvalues = []\n"),
            "bad.toml:4:10: `axis[0].values`: is empty: give at least one value",
        ),
        (
            format!("{head}[[axis]]\nkey = \"contact.restitution\"\nfrom = 0\nto = 1\n"),
            "`axis[0]`: give `values = [...]`, or all of `from`, `to` and `steps`",
        ),
        (format!("{head}[[axis]]\nkey = \"contact.restitution\"\nvalues = [\"high\"]\n"), "`axis[0].values[0]`"),
        (format!("{head}[[axis]]\nkey = \"machine.links[7].mass_kg\"\nvalues = [1]\n"), "index 7 is past the end"),
        (
            format!(
                "{head}combine = \"zip\"\n[[axis]]\nkey = \"contact.restitution\"\nvalues = [0.1, 0.2]\n[[axis]]\nkey = \"simulation.dt_s\"\nvalues = [1e-5]\n"
            ),
            "zipped axes must have as many values each; these have `contact.restitution` 2, `simulation.dt_s` 1",
        ),
        (format!("{head}[[axes]]\nkey = \"x\"\n"), "bad.toml:2:1: `axes`: unknown field `axes`"),
        (format!("{head}[[expect]]\nquantity = \"impulse\"\nbelow = 1\n"), "`expect[0].quantity`: `impulse` is not a summary quantity"),
        ("scenes = [\"nowhere.toml\"]\n".to_string(), "bad.toml:1:11: `scenes[0]`: cannot read scene file"),
        ("title = \"no scene\"\n".to_string(), "names no base scene: give `scene = \"FILE\"`"),
        (format!("{head}[[axis]\n"), "bad.toml:2:"),
    ];
    for (text_in, want) in cases {
        let file = dir.join("bad.toml");
        std::fs::write(&file, &text_in).unwrap();
        let o = koparka(&["sweep", s(&file), "--out", s(&dir.join("out")), "--jobs", "1"]);
        assert_eq!(o.status.code(), Some(1), "{text_in}");
        assert!(text(&o).contains(want), "for\n{text_in}\nwanted `{want}` in\n{}", text(&o));
    }
    assert!(!dir.join("out/results.csv").exists());
}

#[test]
fn runs_record_their_summary_or_everything_when_asked() {
    let dir = fresh("record");
    let scene = scenes_dir().join("krajewski2012_case_a.toml");
    for mode in ["summary", "full"] {
        let file = dir.join(format!("{mode}.toml"));
        std::fs::write(
            &file,
            format!(
                "scene = \"{}\"\nrecord = \"{mode}\"\ncombine = \"zip\"\nset = [\"simulation.duration_s=0.02\"]\n[[axis]]\nkey = \"contact.restitution\"\nvalues = [0.5, 1.0]\n[[axis]]\nkey = \"contact.strikes\"\nvalues = [\"first\", \"all\"]\n",
                scene.display()
            ),
        )
        .unwrap();
        let out = dir.join(mode);
        sweep(&file, &out, "2");
        let rows = koparka_sweep::results::read_csv(&String::from_utf8(read(&out.join("results.csv"))).unwrap());
        assert_eq!(rows.len(), 3, "zipped: two runs");
        assert_eq!(rows[2][1..3], ["1.0", "all"]);
        for run in 0..2 {
            let summary: serde_json::Value = serde_json::from_slice(&read(&out.join(format!("runs/run-{run}.json")))).unwrap();
            let impulse = summary["impacts"][0]["impulse_n_s"].as_f64().unwrap();
            assert!(same(rows[run + 1][6].parse::<f64>().unwrap(), impulse), "the row is the run's summary");
            assert_eq!(out.join(format!("runs/run-{run}.mcap")).exists(), mode == "full");
        }
    }
    // The recording is the run `koparka run` makes: its overrides replay it.
    let rec = koparka_record::Recording::open(&dir.join("full/runs/run-1.mcap")).unwrap();
    assert!(rec.complete);
    assert_eq!(rec.overrides(), ["simulation.duration_s=0.02", "contact.restitution=1.0", "contact.strikes=all"]);
}

#[test]
fn a_scene_with_a_mesh_sweeps_reading_its_mesh_once() {
    let dir = fresh("mesh");
    for f in ["trench_wall_mesh.toml", "trench.obj"] {
        std::fs::copy(scenes_dir().join(f), dir.join(f)).unwrap();
    }
    let file = dir.join("mesh.toml");
    std::fs::write(
        &file,
        "scene = \"trench_wall_mesh.toml\"\nset = [\"simulation.duration_s=0.05\"]\n[[axis]]\nkey = \"contact.restitution\"\nvalues = [0.3, 0.6]\n",
    )
    .unwrap();
    let o = koparka(&["sweep", s(&file), "--out", s(&dir.join("out")), "--jobs", "2", "--set-never-taken"]);
    assert_eq!(o.status.code(), Some(2), "an unknown option is a command-line error");
    sweep(&file, &dir.join("out"), "2");
    let rows = koparka_sweep::results::read_csv(&String::from_utf8(read(&dir.join("out/results.csv"))).unwrap());
    assert_eq!(rows.len(), 3);
    assert!(rows[1..].iter().all(|r| r.last().unwrap().is_empty()), "every run set up from the mesh read once: {rows:?}");
}

#[test]
fn the_stroke_sweep_crosses_the_oil_columns_softest_stroke() {
    // The first paper's finding on oil columns (docs/model.md §9): more oil under the piston, a
    // softer column, until the emptying rod side stiffens it again; the sweep's axis crosses the
    // minimum its comment names, and every run keeps its ledger (its expectation).
    let dir = fresh("stroke");
    let o = koparka(&["sweep", "sweeps/stroke_stiffness.toml", "--out", s(&dir), "--jobs", "2"]);
    assert!(o.status.success(), "{}", text(&o));
    let csv = koparka_sweep::results::read_csv(&String::from_utf8(read(&dir.join("results.csv"))).unwrap());
    let header = &csv[0];
    let col = |name: &str| header.iter().position(|c| c == name).unwrap_or_else(|| panic!("no column {name} in {header:?}"));
    for link in ["boom", "arm", "bucket"] {
        for q in ["p_cap_max_pa", "p_rod_max_pa", "relief_loss_j", "stiffness_start_n_per_m"] {
            col(&format!("{link}_{q}"));
        }
    }
    let k: Vec<f64> = csv[1..].iter().map(|r| r[col("bucket_stiffness_start_n_per_m")].parse().unwrap()).collect();
    let closed: Vec<f64> = csv[1..].iter().map(|r| r[1].parse().unwrap()).collect();
    let least = (0..k.len()).min_by(|&a, &b| k[a].total_cmp(&k[b])).unwrap();
    assert!(least > 0 && least < k.len() - 1, "the minimum lies inside the axis: {k:?}");
    assert!((closed[least] - 1.25).abs() < 0.026, "K_h least at closed_length_m = {}", closed[least]);
    // The same strike with more oil under the piston (a shorter closed length) is softer on the cap side.
    let p: Vec<f64> = csv[1..].iter().map(|r| r[col("bucket_p_cap_max_pa")].parse().unwrap()).collect();
    assert!(p.windows(2).all(|w| w[1] < w[0]), "{p:?}");
    assert!(dir.join("plot_bucket_stiffness_start_n_per_m.png").exists() && dir.join("plot_bucket_p_cap_max_pa.png").exists());
}
