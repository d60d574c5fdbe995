//! Inputs that are too big, not files, or outside the scene's folder are refused quickly and by name; a long drive is checked in linear time.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use koparka_record::Recording;
use koparka_scene::{self as scene, MESH_LIMIT, SCENE_LIMIT};
use koparka_testkit::*;

/// Runs `f` on a thread of its own and fails the test if it has not returned within `secs`:
/// what these tests guard against is a read that waits for ever.
fn within<T: Send + 'static>(secs: u64, what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(Duration::from_secs(secs)).unwrap_or_else(|_| panic!("{what} did not return within {secs} s"))
}

fn mkfifo(path: &Path) {
    let status = Command::new("mkfifo").arg(path).status().expect("mkfifo runs");
    assert!(status.success(), "mkfifo {}", path.display());
}

/// Case a with the boom driven by `n` keyframes, 1 µs apart, the rate varying a little.
fn keyframes_scene(n: usize) -> String {
    let text = std::fs::read_to_string(scenes_dir().join("krajewski2012_case_a.toml")).unwrap();
    let t: Vec<String> = (0..n).map(|k| format!("{k}e-6")).collect();
    let r: Vec<String> = (0..n).map(|k| format!("0.2{}", k % 7)).collect();
    let drive = format!("t_s = [{}]\nrate_rad_per_s = [{}]", t.join(","), r.join(","));
    let out = text.replacen("t_s = [0.0]\nrate_rad_per_s = [0.2]", &drive, 1);
    assert_ne!(out, text, "case a's boom drive is where the test expects it");
    out
}

fn write_keyframes_scene(name: &str, n: usize) -> PathBuf {
    let dir = tempdir(name);
    let path = dir.join("keyframes.toml");
    std::fs::write(&path, keyframes_scene(n)).unwrap();
    path
}

#[test]
fn a_hundred_thousand_keyframes_pass_check_with_the_angles_of_a_plain_sum() {
    let n = 100_000;
    let path = write_keyframes_scene("keyframes", n);
    let model = within(120, "check of 100 000 keyframes", move || scene::load(&path, &[]).map_err(|e| e.to_string())).unwrap();
    let d = &model.drive[0];
    assert_eq!(d.keyframes.len(), n);
    // The angle at each keyframe against the trapezoid rule summed in order, the way the
    // integral was taken before it was precomputed: the same to round-off.
    let mut sum = 0.0;
    let mut worst: f64 = 0.0;
    for w in d.keyframes.windows(2) {
        let ((t0, r0), (t1, r1)) = (w[0], w[1]);
        sum += 0.5 * (r0 + r1) * (t1 - t0);
        worst = worst.max((d.angle(t1) - (d.a0_rad + sum)).abs());
        let mid = 0.5 * (t0 + t1);
        let half = sum - 0.5 * (d.rate(mid) + r1) * (t1 - mid);
        worst = worst.max((d.angle(mid) - (d.a0_rad + half)).abs());
    }
    assert!(worst < 1e-13, "angles differ from the running sum by {worst:e} rad");
    assert!((d.integral(0.01, 0.02) - (d.angle(0.02) - d.angle(0.01))).abs() < 1e-14);
}

/// `cargo test --test inputs -- --ignored --nocapture bench_100k_keyframes`: loading and
/// checking a scene of 100 000 keyframes, then running it (0.1 s, 10 000 steps).
#[test]
#[ignore]
fn bench_100k_keyframes() {
    let path = write_keyframes_scene("bench-keyframes", 100_000);
    let start = Instant::now();
    let model = scene::load(&path, &[]).unwrap_or_else(|e| panic!("{e}"));
    let loaded = start.elapsed();
    let start = Instant::now();
    run(&model);
    let ran = start.elapsed();
    println!("100 000 keyframes: load and check {:.3} s; run of {} steps {:.3} s", loaded.as_secs_f64(), model.steps(), ran.as_secs_f64());
    assert_eq!(model.drive[0].keyframes.len(), 100_000);
}

#[test]
fn a_scene_over_the_limit_is_refused_with_the_limit_before_it_is_parsed() {
    let dir = tempdir("big-scene");
    let path = dir.join("big.toml");
    let mut text = std::fs::read_to_string(scenes_dir().join("krajewski2012_case_a.toml")).unwrap();
    let pad = SCENE_LIMIT.bytes as usize + 1 - text.len();
    text.push('#');
    text.push_str(&"x".repeat(pad - 1));
    assert_eq!(text.len() as u64, SCENE_LIMIT.bytes + 1);
    std::fs::write(&path, &text).unwrap();
    let e = scene::load(&path, &[]).unwrap_err().to_string();
    assert!(e.contains("big.toml") && e.contains("larger than the 4194304-byte (4 MiB) limit (it holds 4194305 bytes)"), "{e}");
    // One byte less is a scene like any other.
    text.pop();
    std::fs::write(&path, &text).unwrap();
    scene::load(&path, &[]).unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn scenes_from_devices_folders_and_pipes() {
    for dev in ["/dev/zero", "/dev/urandom"] {
        let e = within(30, dev, move || scene::load(Path::new(dev), &[]).unwrap_err().to_string());
        assert!(e.contains("larger than the 4194304-byte (4 MiB) limit (it goes on past that)"), "{e}");
    }
    let e = scene::load(&scenes_dir(), &[]).unwrap_err().to_string();
    assert!(e.contains("it is a folder, not a scene file"), "{e}");
    // A pipe is read as far as it goes (within the limit): `koparka check <(generate-scene)` works.
    let dir = tempdir("scene-fifo");
    let fifo = dir.join("scene.toml");
    mkfifo(&fifo);
    let writer = {
        let fifo = fifo.clone();
        let text = std::fs::read_to_string(scenes_dir().join("krajewski2012_case_a.toml")).unwrap();
        std::thread::spawn(move || std::fs::write(fifo, text))
    };
    let model = within(30, "a scene from a FIFO", move || scene::load(&fifo, &[]).map_err(|e| e.to_string())).unwrap();
    writer.join().unwrap().unwrap();
    assert_eq!(model.n_links(), 3);
}

/// A folder holding `scene.toml` (the trench scene, its mesh named `mesh_file`) and
/// `trench.obj`, inside a folder that holds `outside.obj`.
fn mesh_scene(name: &str, mesh_file: &str) -> (PathBuf, PathBuf) {
    let top = tempdir(name);
    let dir = top.join("scene");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(scenes_dir().join("trench.obj"), dir.join("trench.obj")).unwrap();
    std::fs::copy(scenes_dir().join("trench.obj"), top.join("outside.obj")).unwrap();
    let text = std::fs::read_to_string(scenes_dir().join("trench_wall_mesh.toml")).unwrap();
    let text = text.replacen("file = \"trench.obj\"", &format!("file = {}", toml_string(mesh_file)), 1);
    std::fs::write(dir.join("scene.toml"), text).unwrap();
    (dir, top)
}

fn toml_string(s: &str) -> String {
    format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))
}

/// Loads the scene in `dir` within a few seconds, its error as text.
fn load_in(dir: &Path) -> Result<koparka_model::Model, String> {
    let path = dir.join("scene.toml");
    within(30, "loading a scene with a mesh", move || scene::load(&path, &[]).map_err(|e| e.to_string()))
}

#[test]
fn meshes_beside_the_scene_or_below_it_load() {
    for name in ["trench.obj", "./trench.obj", "sub/trench.obj", "sub/../trench.obj", "inside-link.obj"] {
        let (dir, _) = mesh_scene(&format!("mesh-ok-{}", name.replace(['/', '.'], "_")), name);
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        std::fs::copy(dir.join("trench.obj"), dir.join("sub/trench.obj")).unwrap();
        std::os::unix::fs::symlink("sub/trench.obj", dir.join("inside-link.obj")).unwrap();
        let model = load_in(&dir).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(model.scene_files.len(), 1, "{name}");
        assert_eq!(model.scene_files[0].name, name);
        assert_eq!(model.scene_files[0].data, std::fs::read(scenes_dir().join("trench.obj")).unwrap());
    }
    // A scene named without a folder finds its mesh in the working folder.
    let (dir, _) = mesh_scene("mesh-ok-bare", "trench.obj");
    let o = Command::new(env!("CARGO_BIN_EXE_koparka")).args(["check", "scene.toml"]).current_dir(&dir).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn meshes_outside_the_scenes_folder_are_refused_by_key_with_the_fix() {
    let (_, top) = mesh_scene("mesh-out-abs", "placeholder.obj");
    let absolute = top.join("outside.obj");
    let cases: Vec<(String, &str)> = vec![
        ("../outside.obj".into(), "outside the scene's folder"),
        ("sub/../../outside.obj".into(), "outside the scene's folder"),
        (absolute.display().to_string(), "is an absolute path"),
        ("link-out.obj".into(), "outside the scene's folder"),
        ("link-dir/outside.obj".into(), "outside the scene's folder"),
        ("zero.obj".into(), "outside the scene's folder"),
    ];
    for (i, (name, expect)) in cases.iter().enumerate() {
        let (dir, _) = mesh_scene(&format!("mesh-out-{i}"), name);
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        std::os::unix::fs::symlink("../outside.obj", dir.join("link-out.obj")).unwrap();
        std::os::unix::fs::symlink("..", dir.join("link-dir")).unwrap();
        // Reading /dev/zero as an input is the hazard; the link to it lives in the test's folder.
        std::os::unix::fs::symlink("/dev/zero", dir.join("zero.obj")).unwrap();
        let e = load_in(&dir).unwrap_err();
        assert!(e.contains(expect), "{name}: {e}");
        assert!(e.contains("`obstacle[0].file`") && e.contains("scene.toml:"), "{name}: the key and the line: {e}");
        assert!(e.contains("copy"), "{name}: the fix: {e}");
    }
}

#[test]
fn mesh_files_that_are_not_regular_files_are_refused_without_waiting() {
    // A FIFO with no writer: opening it would wait for ever, so it is refused before it is opened.
    let (dir, _) = mesh_scene("mesh-fifo", "pipe.obj");
    mkfifo(&dir.join("pipe.obj"));
    let e = load_in(&dir).unwrap_err();
    assert!(e.contains("`obstacle[0].file`") && e.contains("it is a FIFO (named pipe), not a mesh file"), "{e}");
    let (dir, _) = mesh_scene("mesh-folder", "folder.obj");
    std::fs::create_dir_all(dir.join("folder.obj")).unwrap();
    let e = load_in(&dir).unwrap_err();
    assert!(e.contains("it is a folder, not a mesh file"), "{e}");
    // The extension is checked before the file is looked for.
    let (dir, _) = mesh_scene("mesh-ext", "pipe.txt");
    mkfifo(&dir.join("pipe.txt"));
    let e = load_in(&dir).unwrap_err();
    assert!(e.contains("pipe.txt: a mesh file must end in .obj or .stl"), "{e}");
}

#[test]
fn a_mesh_over_the_limit_is_refused_before_it_is_read() {
    let (dir, _) = mesh_scene("mesh-big", "big.stl");
    // Sparse: its size is over the limit, and reading it would be the slow part.
    let f = std::fs::File::create(dir.join("big.stl")).unwrap();
    f.set_len(MESH_LIMIT.bytes + 1).unwrap();
    let start = Instant::now();
    let e = load_in(&dir).unwrap_err();
    assert!(e.contains("larger than the 134217728-byte (128 MiB) limit (it holds 134217729 bytes)"), "{e}");
    assert!(start.elapsed() < Duration::from_secs(10));
}

fn koparka(args: &[&str]) -> (bool, String, Duration) {
    let start = Instant::now();
    let o = Command::new(env!("CARGO_BIN_EXE_koparka")).args(args).output().expect("the binary runs");
    let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.code().is_some(), "killed by a signal: {text}");
    (o.status.code() == Some(0), text, start.elapsed())
}

#[test]
fn info_and_check_of_devices_and_folders_end_at_once_with_exit_1() {
    for dev in ["/dev/zero", "/dev/urandom"] {
        let (ok, text, took) = koparka(&["info", dev]);
        assert!(!ok && text.contains("not an MCAP file"), "info {dev}: {text}");
        assert!(took < Duration::from_secs(20), "info {dev} took {took:?}");
        let (ok, text, took) = koparka(&["check", dev]);
        assert!(!ok && text.contains("larger than the 4194304-byte (4 MiB) limit"), "check {dev}: {text}");
        assert!(took < Duration::from_secs(20), "check {dev} took {took:?}");
    }
    let dir = scenes_dir();
    let (ok, text, _) = koparka(&["info", dir.to_str().unwrap()]);
    assert!(!ok && text.contains("it is a folder, not a recording"), "{text}");
    let o = Command::new(env!("CARGO_BIN_EXE_koparka")).args(["info", "/dev/zero"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
}

fn example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/example_case_a.mcap")
}

#[test]
fn a_recording_streams_from_a_pipe_and_a_record_longer_than_the_limit_is_refused() {
    let dir = tempdir("recording-fifo");
    let fifo = dir.join("run.mcap");
    mkfifo(&fifo);
    let bytes = std::fs::read(example()).unwrap();
    let writer = {
        let (fifo, bytes) = (fifo.clone(), bytes.clone());
        std::thread::spawn(move || std::fs::write(fifo, bytes))
    };
    let piped = {
        let fifo = fifo.clone();
        within(30, "a recording from a FIFO", move || Recording::open(&fifo).map_err(|e| e.to_string())).unwrap()
    };
    writer.join().unwrap().unwrap();
    let whole = Recording::open(&example()).unwrap();
    assert!(piped.complete && whole.complete);
    assert_eq!(piped.states, whole.states);
    assert_eq!(piped.attachments, whole.attachments);

    // A record that claims more than the file holds, or (in a pipe, whose size is not known)
    // more than one record may: refused at its header, nothing allocated for it.
    let mut hostile = bytes[..8].to_vec();
    hostile.push(0x01);
    hostile.extend((1u64 << 40).to_le_bytes());
    hostile.extend([0u8; 64]);
    let e = Recording::from_bytes(&dir.join("hostile.mcap"), &hostile).unwrap_err().to_string();
    assert!(e.contains("at byte 8: a record is cut off (73 bytes remain)"), "{e}");
    let writer = {
        let (fifo, hostile) = (fifo.clone(), hostile.clone());
        std::thread::spawn(move || std::fs::write(fifo, hostile))
    };
    let e = within(30, "a hostile recording from a FIFO", move || Recording::open(&fifo).unwrap_err().to_string());
    writer.join().unwrap().unwrap();
    assert!(e.contains("a record claims 1099511627776 bytes, more than the 268435456-byte (256 MiB) limit on one record"), "{e}");
}

#[test]
fn preview_refuses_what_it_cannot_seek() {
    let e = koparka_record::preview(Path::new("/dev/zero")).unwrap_err().to_string();
    assert!(e.contains("it is a character device, not a recording"), "{e}");
    let e = koparka_record::preview(&scenes_dir()).unwrap_err().to_string();
    assert!(e.contains("it is a folder, not a recording"), "{e}");
}
