//! Never lose or clobber a file: outputs over devices, FIFOs, folders and inputs are refused, nothing makes folders it was not asked to, and commands running at once each write whole files.

use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use koparka_testkit::*;

fn koparka(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_koparka")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A copy of the committed example recording in `dir`.
fn example(dir: &Path) -> PathBuf {
    let p = dir.join("r.mcap");
    std::fs::copy(Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/example_case_a.mcap"), &p).unwrap();
    p
}

/// Nothing half-written is left in `dir`.
fn no_temporaries_left(dir: &Path) {
    let left: Vec<_> =
        std::fs::read_dir(dir).unwrap().filter_map(|e| e.ok()).filter(|e| e.file_name().to_string_lossy().ends_with(".partial")).collect();
    assert!(left.is_empty(), "{left:?}");
}

fn refused(o: &Output, what: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains(what), "wanted `{what}` in: {err}");
}

#[test]
fn devices_fifos_and_folders_are_never_replaced() {
    let dir = tempdir("out-special");
    let rec = example(&dir);
    let fifo = dir.join("pipe");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    // A device node of our own (the same numbers as /dev/null), made here rather than touching /dev.
    let node = dir.join("null");
    let made_node = Command::new("mknod").arg(&node).args(["c", "1", "3"]).status().is_ok_and(|st| st.success());
    let mut targets = vec![fifo.clone(), dir.clone()];
    if made_node {
        targets.push(node.clone());
    }
    for t in &targets {
        let why = if t.is_dir() { "is a folder" } else { "not a regular file" };
        refused(&koparka(&["render", s(&rec), "-o", s(t)]), why);
        refused(&koparka(&["export", s(&rec), "--csv", s(t)]), why);
    }
    assert!(std::fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo(), "the FIFO is still a FIFO");
    if made_node {
        assert!(std::fs::symlink_metadata(&node).unwrap().file_type().is_char_device(), "the device is still a device");
    }
    // No temporary is left beside any of them.
    no_temporaries_left(&dir);
}

#[test]
fn an_output_that_is_an_input_is_refused_and_the_input_kept() {
    let dir = tempdir("out-input");
    let rec = example(&dir);
    let before = std::fs::read(&rec).unwrap();
    refused(&koparka(&["render", s(&rec), "-o", s(&rec)]), "also this command's input");
    refused(&koparka(&["export", s(&rec), "--csv", s(&rec)]), "also this command's input");
    // Through another name for the same file, too.
    let link = dir.join("link.mcap");
    std::os::unix::fs::symlink(&rec, &link).unwrap();
    refused(&koparka(&["plot", s(&rec), "-o", s(&link)]), "also this command's input");
    assert_eq!(std::fs::read(&rec).unwrap(), before, "the recording is untouched");
    // A scene's summary may not go over the scene.
    let scene = dir.join("case_a.toml");
    std::fs::copy(scenes_dir().join("krajewski2012_case_a.toml"), &scene).unwrap();
    refused(&koparka(&["run", s(&scene), "--out", s(&dir), "--summary", s(&scene)]), "also this command's input");
}

#[test]
fn folders_are_made_only_where_asked() {
    let dir = tempdir("out-folders");
    let rec = example(&dir);
    refused(&koparka(&["render", s(&rec), "-o", s(&dir.join("no/such/x.png"))]), "does not exist");
    assert!(!dir.join("no").exists(), "-o never makes folders");
    refused(&koparka(&["run", "scenes/krajewski2012_case_a.toml", "--out", s(&dir.join("a/b"))]), "parent");
    assert!(!dir.join("a").exists(), "--out makes its own folder only");
    let o = koparka(&["run", "scenes/krajewski2012_case_a.toml", "--out", s(&dir.join("new")), "--set", "simulation.duration_s=0.01"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(dir.join("new/krajewski2012_case_a.mcap").is_file());
}

#[test]
fn four_runs_into_one_folder_at_once_each_write_whole_files() {
    let dir = tempdir("out-four");
    let handles: Vec<_> = (0..4)
        .map(|_| {
            let d = dir.clone();
            std::thread::spawn(move || {
                Command::new(env!("CARGO_BIN_EXE_koparka"))
                    .args(["run", "scenes/krajewski2012_case_a.toml", "--out", d.to_str().unwrap()])
                    .current_dir(env!("CARGO_MANIFEST_DIR"))
                    .output()
                    .unwrap()
            })
        })
        .collect();
    let mut drawn = true;
    for h in handles {
        let o = h.join().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        // Without a graphics adapter the runs record and say so; the pictures are then not asked of them.
        drawn &= !String::from_utf8_lossy(&o.stdout).contains("pictures NOT drawn");
    }
    let rec = koparka_record::Recording::open(&dir.join("krajewski2012_case_a.mcap")).unwrap();
    assert!(rec.complete && rec.warning.is_none(), "the file is whole");
    assert_eq!(rec.impacts().len(), 1);
    let fresh = run(&load("krajewski2012_case_a.toml", &[]));
    assert_eq!(rec.states.last().unwrap().t_s, fresh.last.t_s, "and holds the whole run");
    for png in ["krajewski2012_case_a-side.png", "krajewski2012_case_a-contact.png"].iter().filter(|_| drawn) {
        let img = image::open(dir.join(png)).unwrap_or_else(|e| panic!("{png}: {e}"));
        assert_eq!((img.width(), img.height()), (1280, 720), "{png} is whole");
    }
    no_temporaries_left(&dir);
}

#[test]
fn exporting_an_mcap_that_is_not_ours_says_so() {
    let dir = tempdir("out-foreign");
    let path = dir.join("foreign.mcap");
    {
        let mut w = mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(&path).unwrap())).unwrap();
        let ch = w.add_channel(0, "/chatter", "json", &Default::default()).unwrap();
        let header = mcap::records::MessageHeader { channel_id: ch, sequence: 0, log_time: 0, publish_time: 0 };
        w.write_to_known_channel(&header, b"{}").unwrap();
        w.finish().unwrap();
    }
    refused(&koparka(&["export", s(&path), "--csv", s(&dir.join("x.csv"))]), "not a koparka recording");
    assert!(!dir.join("x.csv").exists());
}

#[test]
fn a_recording_that_cannot_be_written_is_named_as_it_is() {
    let dir = tempdir("out-unwritable");
    let scene = scenes_dir().join("krajewski2012_case_a.toml");
    // A folder no file can be made in, even by root: nothing is simulated.
    let o = koparka(&["run", s(&scene), "--out", "/proc", "--set", "simulation.duration_s=0.02"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(!err.contains("what was simulated"), "nothing was: {err}");
    assert!(err.contains("/proc") && err.contains("no recording of this run was kept"), "{err}");
    // A write that fails part way (the file-size limit): the earlier recording at the target is not
    // this run's, and the message says which file the write was to.
    let o = koparka(&["run", s(&scene), "--out", s(&dir), "--set", "simulation.duration_s=0.02"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "trap '' XFSZ; ulimit -f 64; exec {} run {} --out {} --set simulation.duration_s=0.5 --set recording.interval_s=1e-5",
            env!("CARGO_BIN_EXE_koparka"),
            s(&scene),
            s(&dir)
        ))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(!err.contains("what was simulated"), "{err}");
    assert!(err.contains(".partial") && err.contains("no recording of this run was kept") && err.contains("an earlier run's"), "{err}");
    no_temporaries_left(&dir);
}
