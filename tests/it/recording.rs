//! Recordings as the command line meets them: a run killed mid-way leaves readable chunks, a damaged chunk costs only itself.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use koparka_record::{self as record, Recording};
use koparka_testkit::*;

#[test]
fn a_killed_run_leaves_its_complete_chunks_readable() {
    let dir = tempdir("kill");
    let out = dir.to_str().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_koparka"))
        .args([
            "run",
            "scenes/krajewski2012_case_a.toml",
            "--out",
            out,
            "--set",
            "simulation.duration_s=60",
            "--set",
            "contact.strikes=all",
        ])
        .current_dir(koparka_testkit::root())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // The run writes beside its target under a temporary name of its own, renamed only when finished.
    let partial = || -> Option<PathBuf> {
        std::fs::read_dir(&dir).ok()?.filter_map(|e| e.ok().map(|e| e.path())).find(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            name.starts_with(".krajewski2012_case_a.mcap.") && name.ends_with(".partial")
        })
    };
    let start = Instant::now();
    // Several 256 kB chunks written.
    while partial().and_then(|p| std::fs::metadata(p).ok()).map_or(0, |m| m.len()) < 1_500_000 {
        assert!(start.elapsed() < Duration::from_secs(120), "the run wrote too little");
        assert!(child.try_wait().unwrap().is_none(), "the run ended before it was killed");
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!dir.join("krajewski2012_case_a.mcap").exists(), "nothing is left under the target's name as if complete");
    let path = partial().unwrap();
    let rec = Recording::open(&path).unwrap();
    assert!(!rec.complete);
    let warning = rec.warning.clone().unwrap();
    assert!(warning.contains("incomplete at byte") && warning.contains("did not finish"), "{warning}");
    assert!(rec.states.len() > 1000, "recovered {} states", rec.states.len());
    assert!(!rec.impacts().is_empty(), "the impacts before the kill are kept");
    // States come back in order, without a gap.
    for w in rec.states.windows(2) {
        assert!(w[1].t_s >= w[0].t_s);
    }
    // `info` and `export` read it and warn.
    for args in [vec!["info", path.to_str().unwrap()], vec!["export", path.to_str().unwrap(), "--csv", dir.join("k.csv").to_str().unwrap()]]
    {
        let o = Command::new(env!("CARGO_BIN_EXE_koparka")).args(&args).output().unwrap();
        assert!(o.status.success(), "{args:?}");
        assert!(String::from_utf8_lossy(&o.stderr).contains("warning:"), "{args:?} warns");
    }
    // The CSV streamed from the file is the CSV of every state recovered.
    let mut whole = Vec::new();
    record::export::csv(&rec, &mut whole).unwrap();
    assert_eq!(std::fs::read(dir.join("k.csv")).unwrap(), whole);
    assert!(
        String::from_utf8_lossy(
            &Command::new(env!("CARGO_BIN_EXE_koparka")).args(["info", path.to_str().unwrap()]).output().unwrap().stdout
        )
        .contains("INCOMPLETE")
    );
}

#[test]
fn a_flipped_byte_inside_a_chunk_costs_that_chunk_only() {
    let dir = tempdir("flipped");
    let made = dir.join("every-step.mcap");
    record("krajewski2012_case_a.toml", &["recording.interval_s=1e-5"], &made);
    let good = std::fs::read(&made).unwrap();
    let whole = Recording::from_bytes(Path::new("whole.mcap"), &good).unwrap();
    let summary = mcap::Summary::read(&good).unwrap().unwrap();
    assert!(summary.chunk_indexes.len() >= 3, "a file of several chunks");
    // A byte deep inside the first chunk's compressed data (where the channels are declared:
    // the summary repeats them) and inside the second's.
    for c in &summary.chunk_indexes[..2] {
        let mut bad = good.clone();
        let at = (c.chunk_start_offset + c.chunk_length / 2) as usize;
        bad[at] ^= 0x40;
        let path = dir.join("flipped.mcap");
        std::fs::write(&path, &bad).unwrap();
        let rec = Recording::open(&path).unwrap();
        assert!(rec.complete, "the file is finished: it has its footer");
        let w = rec.warning.clone().unwrap();
        assert!(w.contains(&format!("chunk at byte {}", c.chunk_start_offset)) && w.contains("every other chunk is read"), "{w}");
        assert!(!rec.states.is_empty() && rec.states.len() < whole.states.len(), "{} of {}", rec.states.len(), whole.states.len());
        // The states after the damaged chunk are all there: the last is the run's last.
        assert_eq!(rec.states.last().unwrap(), whole.states.last().unwrap());
        let o = Command::new(env!("CARGO_BIN_EXE_koparka")).args(["info", path.to_str().unwrap()]).output().unwrap();
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(text.contains("DAMAGED") && !text.contains("INCOMPLETE"), "{text}");
    }
}

#[test]
fn a_complete_recording_with_bytes_after_it_is_complete() {
    let dir = tempdir("appended");
    let made = dir.join("r.mcap");
    record("krajewski2012_case_a.toml", &["simulation.duration_s=0.02"], &made);
    let mut bytes = std::fs::read(&made).unwrap();
    let whole = bytes.len();
    bytes.extend_from_slice(b"appended by something else\n");
    std::fs::write(&made, &bytes).unwrap();
    let rec = Recording::open(&made).unwrap();
    assert!(rec.complete, "{:?}", rec.warning);
    let w = rec.warning.clone().unwrap_or_default();
    assert!(w.contains(&format!("{} bytes after its end at byte {whole}", bytes.len() - whole)), "{w}");
    let o = Command::new(env!("CARGO_BIN_EXE_koparka")).args(["info", made.to_str().unwrap()]).output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success() && !text.contains("INCOMPLETE"), "{text}");
}
