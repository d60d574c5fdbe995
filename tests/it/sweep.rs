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

/// The binary run with `args` (and `env`), killed and the test failed if it has not ended within
/// `secs`: what these tests guard against is a sweep that never ends.
fn within(secs: u64, args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_koparka"));
    c.args(args).current_dir(env!("CARGO_MANIFEST_DIR"));
    for (k, v) in env {
        c.env(k, v);
    }
    wait_within(secs, c.output_spawned(), &format!("koparka {}", args.join(" ")))
}

fn wait_within(secs: u64, mut child: std::process::Child, what: &str) -> Output {
    let start = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > std::time::Duration::from_secs(secs) {
            let _ = child.kill();
            let o = child.wait_with_output().unwrap();
            panic!("{what} did not end within {secs} s: {}", text(&o));
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// The same through `sh -c`, for a limit set with `ulimit` first.
fn within_sh(secs: u64, script: &str) -> Output {
    let mut c = Command::new("sh");
    c.arg("-c").arg(script).current_dir(env!("CARGO_MANIFEST_DIR"));
    wait_within(secs, c.output_spawned(), script)
}

/// A sweep of `scene` (a file in `dir`) over three restitutions, 20 ms runs.
fn sweep_of(dir: &Path, scene: &str) -> PathBuf {
    let path = dir.join("of.toml");
    std::fs::write(
        &path,
        format!(
            "scene = \"{scene}\"\nset = [\"simulation.duration_s=0.02\"]\n[[axis]]\nkey = \"contact.restitution\"\nvalues = [0.2, 0.5, 0.8]\n"
        ),
    )
    .unwrap();
    path
}

#[test]
fn resume_and_merge_refuse_a_changed_scene_or_mesh_naming_it() {
    let dir = fresh("identity");
    let scene = dir.join("case_a.toml");
    std::fs::copy(scenes_dir().join("krajewski2012_case_a.toml"), &scene).unwrap();
    let file = sweep_of(&dir, "case_a.toml");
    let out = dir.join("out");
    let o = koparka_env(&["sweep", s(&file), "--out", s(&out), "--jobs", "1"], &[("KOPARKA_SWEEP_STOP_AFTER", "1")]);
    assert_eq!(o.status.code(), Some(130), "{}", text(&o));
    // The base scene edited between the stop and the resume: its runs would mix two machines.
    let original = std::fs::read_to_string(&scene).unwrap();
    std::fs::write(&scene, original.replacen("[pose.impact]", "[pose.impact]\n# edited", 1)).unwrap();
    let o = koparka(&["sweep", s(&file), "--out", s(&out), "--jobs", "1"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("case_a.toml") && text(&o).contains("has changed"), "{}", text(&o));
    assert_eq!(std::fs::read_to_string(out.join("results.journal")).unwrap().lines().count(), 2, "the journal is kept as it was");
    // Put back, the resume goes on.
    std::fs::write(&scene, &original).unwrap();
    let o = koparka(&["sweep", s(&file), "--out", s(&out), "--jobs", "1"]);
    assert!(o.status.success() && text(&o).contains("1 of 3 runs already done"), "{}", text(&o));

    // Shards of one sweep run on two versions of the scene are not merged.
    let sharded = dir.join("sharded");
    let o = koparka(&["sweep", s(&file), "--out", s(&sharded), "--jobs", "1", "--shard", "0/2"]);
    assert!(o.status.success(), "{}", text(&o));
    std::fs::write(&scene, original.replacen("[pose.impact]", "[pose.impact]\n# edited", 1)).unwrap();
    let o = koparka(&["sweep", s(&file), "--out", s(&sharded), "--jobs", "1", "--shard", "1/2"]);
    assert!(o.status.success(), "{}", text(&o));
    let o = koparka(&["sweep", "merge", s(&sharded)]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("case_a.toml"), "{}", text(&o));
    assert!(!sharded.join("results.csv").exists());

    // A mesh the scene reads counts as much as the scene.
    for f in ["trench_wall_mesh.toml", "trench.obj"] {
        std::fs::copy(scenes_dir().join(f), dir.join(f)).unwrap();
    }
    let file = sweep_of(&dir, "trench_wall_mesh.toml");
    let out = dir.join("mesh");
    let o = koparka_env(&["sweep", s(&file), "--out", s(&out), "--jobs", "1"], &[("KOPARKA_SWEEP_STOP_AFTER", "1")]);
    assert_eq!(o.status.code(), Some(130), "{}", text(&o));
    let mut obj = std::fs::read_to_string(dir.join("trench.obj")).unwrap();
    obj.push_str("# edited\n");
    std::fs::write(dir.join("trench.obj"), obj).unwrap();
    let o = koparka(&["sweep", s(&file), "--out", s(&out), "--jobs", "1"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("trench.obj") && text(&o).contains("has changed"), "{}", text(&o));
}

#[test]
fn a_journal_is_bounded_by_its_plan_and_never_deleted_for_its_size() {
    let dir = fresh("journal-size");
    let file = small_sweep(&dir, "");
    let out = dir.join("out");
    let o = koparka_env(&["sweep", s(&file), "--out", s(&out), "--jobs", "1"], &[("KOPARKA_SWEEP_STOP_AFTER", "2")]);
    assert_eq!(o.status.code(), Some(130), "{}", text(&o));
    // Far more than sixteen rows could take: not this sweep's journal, whatever its first line says.
    let journal = out.join("results.journal");
    let mut bytes = read(&journal);
    bytes.extend(std::iter::repeat_n(b'x', 40 << 20));
    bytes.push(b'\n');
    std::fs::write(&journal, &bytes).unwrap();
    let o = koparka(&["sweep", s(&file), "--out", s(&out), "--jobs", "1"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let t = text(&o);
    assert!(t.contains("results.journal") && t.contains("16 runs") && t.contains("limit"), "{t}");
    assert!(!t.contains("delete it"), "the journal's rows are someone's work: {t}");
    assert_eq!(read(&journal).len(), bytes.len(), "the journal is kept as it was");
}

#[test]
fn too_many_runs_are_counted_and_refused_before_any_value_is_made() {
    let dir = fresh("count-first");
    let scene = scenes_dir().join("krajewski2012_case_a.toml");
    let axis = |key: &str, steps: &str| format!("[[axis]]\nkey = \"{key}\"\nfrom = 0\nto = 1\nsteps = {steps}\n");
    let over = dir.join("over.toml");
    std::fs::write(
        &over,
        format!("scene = \"{}\"\n{}{}", scene.display(), axis("contact.restitution", "4000000"), axis("simulation.dt_s", "4000000")),
    )
    .unwrap();
    // Under a 1 GiB address space: values made before the count would not fit.
    let o = within_sh(
        60,
        &format!("ulimit -v 1048576; exec {} sweep {} --out {} --jobs 1", env!("CARGO_BIN_EXE_koparka"), s(&over), s(&dir.join("out"))),
    );
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("16000000000000 runs") && text(&o).contains("10000000"), "{}", text(&o));
    // One axis of the most steps allowed checks at once, in little memory.
    let most = dir.join("most.toml");
    std::fs::write(&most, format!("scene = \"{}\"\n{}", scene.display(), axis("contact.restitution", "10000000"))).unwrap();
    let o = within_sh(60, &format!("ulimit -v 1048576; exec {} check {}", env!("CARGO_BIN_EXE_koparka"), s(&most)));
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("of 10000000 runs"), "{}", text(&o));
    // `steps` past the most runs a sweep may have: the message says the real limit.
    for steps in ["1000000000000", "1e12"] {
        std::fs::write(&most, format!("scene = \"{}\"\n{}", scene.display(), axis("contact.restitution", steps))).unwrap();
        let o = koparka(&["check", s(&most)]);
        assert_eq!(o.status.code(), Some(1), "{}", text(&o));
        let t = text(&o);
        assert!(t.contains("`axis[0].steps`") && t.contains("10000000") && !t.contains("(2 or more)"), "{steps}: {t}");
    }
}

#[test]
fn more_jobs_than_runs_are_clamped_with_a_note() {
    let dir = fresh("many-jobs");
    let file = small_sweep(&dir, "");
    let o = within(120, &["sweep", s(&file), "--out", s(&dir.join("out")), "--jobs", "100000"], &[]);
    assert!(o.status.success(), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--jobs 100000") && err.contains("at once"), "{err}");
    sweep(&file, &dir.join("one"), "1");
    assert_eq!(read(&dir.join("out/results.csv")), read(&dir.join("one/results.csv")));
}

#[test]
fn shards_are_no_more_than_runs() {
    let dir = fresh("shard-count");
    let file = small_sweep(&dir, "");
    let out = dir.join("out");
    let o = within(60, &["sweep", s(&file), "--out", s(&out), "--jobs", "1", "--shard", "0/18446744073709551615"], &[]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("16 runs") && text(&o).contains("at most 16 shards"), "{}", text(&o));
    // A shard file that claims such a split (made by an older koparka, or by hand) is refused by name.
    let o = koparka(&["sweep", s(&file), "--out", s(&out), "--jobs", "1", "--shard", "0/4"]);
    assert!(o.status.success(), "{}", text(&o));
    let forged = String::from_utf8(read(&out.join("results-0-of-4.json"))).unwrap().replacen(
        "\"shard\": [\n    0,\n    4\n  ]",
        "\"shard\": [\n    0,\n    18446744073709551615\n  ]",
        1,
    );
    assert!(forged.contains("18446744073709551615"));
    std::fs::remove_file(out.join("results-0-of-4.json")).unwrap();
    let name = "results-0-of-18446744073709551615.json";
    std::fs::write(out.join(name), forged).unwrap();
    let o = within(60, &["sweep", "merge", s(&out)], &[]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains(name) && text(&o).contains("16 runs"), "{}", text(&o));
}

#[test]
fn a_map_that_cannot_be_written_is_refused_before_the_first_run() {
    let dir = fresh("map-target");
    let file = small_sweep(&dir, "");
    let out = dir.join("out");
    for map in ["pose_map.png", "map_impulse_n_s.png"] {
        let _ = std::fs::remove_dir_all(&out);
        std::fs::create_dir_all(out.join(map)).unwrap();
        let o = koparka(&["sweep", s(&file), "--out", s(&out), "--jobs", "2"]);
        assert_eq!(o.status.code(), Some(1), "{}", text(&o));
        assert!(text(&o).contains(map) && text(&o).contains("is a folder"), "{}", text(&o));
        assert!(!out.join("results.journal").exists() && !out.join("results.csv").exists(), "no run was made");
    }
}

#[test]
fn maps_draw_axes_that_span_the_doubles() {
    let dir = fresh("huge-axis");
    let scene = scenes_dir().join("krajewski2012_case_a.toml");
    let file = dir.join("huge.toml");
    std::fs::write(
        &file,
        format!(
            "scene = \"{}\"\nset = [\"simulation.duration_s=0.02\"]\n[[axis]]\nkey = \"pose.impact.edge_m[0]\"\nvalues = [-1.7e308, 1.2, 1.7e308]\n[[axis]]\nkey = \"pose.impact.edge_m[1]\"\nvalues = [-4.0, -3.7]\n",
            scene.display()
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let o = within(120, &["sweep", s(&file), "--out", s(&out), "--jobs", "2"], &[]);
    assert!(o.status.success(), "{}", text(&o));
    for m in ["map_boom_force_max_n.png", "map_impulse_n_s.png", "pose_map.png"] {
        assert_eq!(&read(&out.join(m))[1..4], b"PNG", "{m}");
    }
    // One numeric axis: a line plot along it.
    std::fs::write(
        &file,
        format!(
            "scene = \"{}\"\nset = [\"simulation.duration_s=0.02\"]\n[[axis]]\nkey = \"pose.impact.edge_m[0]\"\nvalues = [-1.7e308, 1.2, 1.3, 1.7e308]\n",
            scene.display()
        ),
    )
    .unwrap();
    let o = within(120, &["sweep", s(&file), "--out", s(&out), "--jobs", "2"], &[]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(&read(&out.join("plot_impulse_n_s.png"))[1..4], b"PNG");
}

#[test]
fn journal_and_shard_rows_that_do_not_fit_the_sweep_are_redone_or_refused() {
    let dir = fresh("rows");
    let file = small_sweep(&dir, "");
    sweep(&file, &dir.join("whole"), "2");
    let out = dir.join("out");
    let o = koparka_env(&["sweep", s(&file), "--out", s(&out), "--jobs", "1"], &[("KOPARKA_SWEEP_STOP_AFTER", "5")]);
    assert_eq!(o.status.code(), Some(130), "{}", text(&o));
    // Run 3's row with one cell, run 4's with another run's axis values.
    let journal = String::from_utf8(read(&out.join("results.journal"))).unwrap();
    let lines: Vec<String> = journal
        .lines()
        .map(|l| {
            if l.starts_with("{\"run\":3,") {
                "{\"run\":3,\"cells\":[\"3\"]}".to_string()
            } else if l.starts_with("{\"run\":4,") {
                l.replacen("\"1.2\"", "\"0.9\"", 1)
            } else {
                l.to_string()
            }
        })
        .collect();
    assert!(lines.iter().any(|l| l == "{\"run\":3,\"cells\":[\"3\"]}") && lines.join("\n") != journal.trim_end(), "{journal}");
    std::fs::write(out.join("results.journal"), lines.join("\n") + "\n").unwrap();
    let o = koparka(&["sweep", s(&file), "--out", s(&out), "--jobs", "2"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("results.journal:5") && text(&o).contains("results.journal:6") && text(&o).contains("3 of 16 runs already done"),
        "{}",
        text(&o)
    );
    assert_eq!(read(&out.join("results.csv")), read(&dir.join("whole/results.csv")));
    // A shard's row of the wrong width: the merge names the file and the row.
    let sharded = dir.join("sharded");
    for i in 0..2 {
        let o = koparka(&["sweep", s(&file), "--out", s(&sharded), "--jobs", "1", "--shard", &format!("{i}/2")]);
        assert!(o.status.success(), "{}", text(&o));
    }
    let shard = sharded.join("results-1-of-2.json");
    let mut json: serde_json::Value = serde_json::from_slice(&read(&shard)).unwrap();
    json["rows"][2]["cells"] = serde_json::json!(["5"]);
    std::fs::write(&shard, serde_json::to_string_pretty(&json).unwrap()).unwrap();
    let o = koparka(&["sweep", "merge", s(&sharded)]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("results-1-of-2.json") && text(&o).contains("rows[2]") && text(&o).contains("run 5"), "{}", text(&o));
    assert!(!sharded.join("results.csv").exists());
}

#[test]
fn degrees_and_radians_of_one_key_are_one_axis() {
    let dir = fresh("deg-rad");
    let scene = scenes_dir().join("krajewski2012_case_a.toml");
    let file = dir.join("twice.toml");
    for (a, b) in [("pose.impact.bucket_angle_deg", "pose.impact.bucket_angle_rad"), ("pose.impact.edge_m", "pose.impact.edge_m[0]")] {
        std::fs::write(
            &file,
            format!(
                "scene = \"{}\"\n[[axis]]\nkey = \"{a}\"\nvalues = [-150, -155]\n[[axis]]\nkey = \"{b}\"\nvalues = [-2.6]\n",
                scene.display()
            )
            .replace(
                "values = [-150, -155]\n[[axis]]\nkey = \"pose.impact.edge_m[0]\"",
                "values = [[1.2, -4.0]]\n[[axis]]\nkey = \"pose.impact.edge_m[0]\"",
            ),
        )
        .unwrap();
        let o = koparka(&["check", s(&file)]);
        assert_eq!(o.status.code(), Some(1), "{a} and {b}: {}", text(&o));
        assert!(text(&o).contains("`axis[1].key`") && text(&o).contains(a), "{}", text(&o));
    }
}

#[test]
fn a_set_of_more_than_one_value_is_refused() {
    let dir = fresh("multi-line-set");
    let scene = scenes_dir().join("krajewski2012_case_a.toml");
    let o = koparka(&["run", s(&scene), "--out", s(&dir), "--set", "contact.restitution=0.5\n[machine]\nbucket_width_m=2"]);
    assert_eq!(o.status.code(), Some(2), "a usage error: {}", text(&o));
    assert!(text(&o).contains("one TOML value"), "{}", text(&o));
    let file = dir.join("set.toml");
    std::fs::write(&file, format!("scene = \"{}\"\nset = [\"contact.restitution = 0.5\\nsimulation.dt_s = 1\"]\n", scene.display()))
        .unwrap();
    let o = koparka(&["check", s(&file)]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("`set[0]`") && text(&o).contains("one TOML value"), "{}", text(&o));
}

#[test]
fn a_fifo_as_a_base_scene_does_not_block_and_sigterm_ends_the_wait() {
    let dir = fresh("fifo");
    let fifo = dir.join("scene.toml");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let file = sweep_of(&dir, "scene.toml");
    // No writer: refused at once, by name.
    let o = within(30, &["sweep", s(&file), "--out", s(&dir.join("out")), "--jobs", "1"], &[]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("scene.toml") && text(&o).contains("FIFO"), "{}", text(&o));
    // A writer that never writes: the read waits, as a pipe's does, and SIGTERM ends it.
    let writer = std::fs::OpenOptions::new().read(true).write(true).open(&fifo).unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_koparka"))
        .args(["sweep", s(&file), "--out", s(&dir.join("out")), "--jobs", "1"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output_spawned();
    std::thread::sleep(std::time::Duration::from_millis(500));
    assert!(Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap().success());
    let o = wait_within(30, child, "a sweep reading a FIFO, after SIGTERM");
    assert_ne!(o.status.code(), Some(0), "{}", text(&o));
    drop(writer);
}

#[test]
fn ctrl_c_says_what_it_waits_for_and_a_second_leaves_no_partial_files() {
    let dir = fresh("sigint-twice");
    let scene = scenes_dir().join("krajewski2012_case_a.toml");
    let file = dir.join("slow.toml");
    std::fs::write(
        &file,
        format!(
            "scene = \"{}\"\nrecord = \"full\"\nset = [\"simulation.duration_s=1.0\", \"recording.interval_s=1e-5\"]\n[[axis]]\nkey = \"contact.restitution\"\nfrom = 0.1\nto = 0.9\nsteps = 10\n",
            scene.display()
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let runs = out.join("runs");
    let child = Command::new(env!("CARGO_BIN_EXE_koparka"))
        .args(["sweep", s(&file), "--out", s(&out), "--jobs", "1"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output_spawned();
    let partial = || {
        std::fs::read_dir(&runs)
            .map_or(0, |d| d.filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().ends_with(".partial")).count())
    };
    let start = std::time::Instant::now();
    while partial() == 0 {
        assert!(start.elapsed().as_secs() < 120, "no run started recording");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let int = || assert!(Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap().success());
    int();
    std::thread::sleep(std::time::Duration::from_millis(300));
    int();
    let o = wait_within(60, child, "a sweep after two Ctrl-C");
    assert_eq!(o.status.code(), Some(130), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("waiting for 1 run under way"), "{err}");
    assert_eq!(partial(), 0, "{:?}", std::fs::read_dir(&runs).unwrap().map(|e| e.unwrap().file_name()).collect::<Vec<_>>());
}

#[test]
fn expectations_of_a_base_the_machine_lacks_are_refused_at_check() {
    let dir = fresh("fixed-base");
    let text_a = std::fs::read_to_string(scenes_dir().join("krajewski2012_case_a.toml")).unwrap();
    for q in ["coordinates.heave.max", "supports.0.force_max_n", "impacts[0].coordinate_rate_jump.pitch"] {
        let scene = dir.join("fixed.toml");
        std::fs::write(&scene, format!("{text_a}\n[[expect]]\nquantity = \"{q}\"\nbelow = 1\n")).unwrap();
        let o = koparka(&["check", s(&scene)]);
        assert_eq!(o.status.code(), Some(1), "{q}: {}", text(&o));
        assert!(text(&o).contains("`expect[0].quantity`") && text(&o).contains("undercarriage"), "{q}: {}", text(&o));
        let file = dir.join("sweep.toml");
        std::fs::write(
            &file,
            format!(
                "scene = \"{}\"\n[[expect]]\nquantity = \"{q}\"\nbelow = 1\n",
                scenes_dir().join("krajewski2012_case_a.toml").display()
            ),
        )
        .unwrap();
        let o = koparka(&["check", s(&file)]);
        assert_eq!(o.status.code(), Some(1), "{q}: {}", text(&o));
        assert!(text(&o).contains("`expect[0].quantity`") && text(&o).contains("undercarriage"), "{q}: {}", text(&o));
    }
    // On an undercarriage they are quantities like any other.
    let wheeled = std::fs::read_to_string(scenes_dir().join("wheeled_case_a_boulder.toml")).unwrap();
    let scene = dir.join("wheeled.toml");
    std::fs::write(&scene, format!("{wheeled}\n[[expect]]\nquantity = \"coordinates.heave.max\"\nbelow = 1\n")).unwrap();
    let o = koparka(&["check", s(&scene)]);
    assert!(o.status.success(), "{}", text(&o));
}

#[test]
fn a_swing_of_1e308_degrees_is_refused() {
    let dir = fresh("swing");
    let wheeled = std::fs::read_to_string(scenes_dir().join("wheeled_case_a_boulder.toml")).unwrap();
    let scene = dir.join("wheeled.toml");
    let huge = wheeled.replacen("swing_deg = 90 ", "swing_deg = 1e308 ", 1);
    assert_ne!(huge, wheeled);
    std::fs::write(&scene, huge).unwrap();
    let o = koparka(&["check", s(&scene)]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("swing_deg") && text(&o).contains("360"), "{}", text(&o));
}
