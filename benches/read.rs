//! Reading a long recording back: a 100 s run of case a (200 000 states, the most a recording keeps) surveyed as `koparka info` does, streamed as `koparka export` does, read whole as a replay does, and sought at twenty instants through its index, with the process's peak memory after each (`cargo bench --bench read`).

use std::path::Path;
use std::time::Instant;

use koparka_record::{self as record, RecordInfo, Recording};
use koparka_scene::{self as scene, Override};
use koparka_sim::NoObserver;

/// The process's peak resident memory so far, MiB (Linux; `None` elsewhere).
fn peak_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    Some(line.split_whitespace().nth(1)?.parse::<f64>().ok()? / 1024.0)
}

fn peak() -> String {
    peak_mib().map_or_else(|| "peak memory unknown".into(), |m| format!("peak memory so far {m:.0} MiB"))
}

fn main() {
    let scene_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/krajewski2012_case_a.toml");
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/tmp/read-bench");
    std::fs::create_dir_all(&dir).expect("target/tmp");
    let path = dir.join("case_a_100s.mcap");
    let sets: Vec<Override> = vec!["simulation.duration_s=100".parse().expect("override")];
    let model = scene::load(&scene_path, &sets).unwrap_or_else(|e| panic!("{e}"));
    let info = RecordInfo {
        scene_text: std::fs::read_to_string(&scene_path).expect("case a"),
        scene_path: scene_path.clone(),
        overrides: vec!["simulation.duration_s=100".into()],
    };
    let t = Instant::now();
    record::run_recorded(&model, &info, &path, &mut NoObserver, None).unwrap_or_else(|e| panic!("{e}"));
    let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    println!(
        "koparka read benchmark: case a for 100 s, recorded as by default in {:.1} s, {:.0} MB",
        t.elapsed().as_secs_f64(),
        size as f64 / 1e6
    );
    println!("  before reading: {}", peak());

    // Twenty instants across the run, each sought afresh: footer, summary, one chunk.
    let mut times: Vec<f64> = (0..20)
        .map(|i| {
            let at = 100.0 * (i as f64 + 0.37) / 20.0;
            let t = Instant::now();
            let s = record::seek_state(&path, at).unwrap_or_else(|e| panic!("{e}"));
            // At or before the instant, to the recording's nanosecond clock.
            assert!(s.t_s <= at + 1e-9 && at - s.t_s < 1e-3, "sought {at} s, found {} s", s.t_s);
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    println!("  seek to an instant (20 instants): median {:.1} ms, slowest {:.1} ms; {}", times[10], times[19], peak());

    let t = Instant::now();
    let survey = Recording::survey(&path).unwrap_or_else(|e| panic!("{e}"));
    println!("  survey (`koparka info`): {} states in {:.2} s; {}", survey.state_count, t.elapsed().as_secs_f64(), peak());

    let t = Instant::now();
    let mut streamed = 0usize;
    Recording::stream_states(&path, &mut |_| {
        streamed += 1;
        true
    })
    .unwrap_or_else(|e| panic!("{e}"));
    println!("  stream (`koparka export`): {streamed} states handed over in {:.2} s; {}", t.elapsed().as_secs_f64(), peak());

    let t = Instant::now();
    let whole = Recording::open(&path).unwrap_or_else(|e| panic!("{e}"));
    let read = t.elapsed().as_secs_f64();
    let model = whole.model().unwrap_or_else(|e| panic!("{e}"));
    // What a replay then does per instant shown: the frame the renderer draws, gaps and
    // overlaps included (a viewer makes one per frame it shows).
    let t = Instant::now();
    let frames = whole.frames(&model).take(2000).filter(|f| f.is_ok()).count();
    println!(
        "  read whole (a replay, the viewer): {} states in {read:.2} s; {}; a frame made from a state in {:.0} µs",
        whole.states.len(),
        peak(),
        t.elapsed().as_secs_f64() * 1e6 / frames.max(1) as f64
    );
    let _ = std::fs::remove_file(&path);
}
