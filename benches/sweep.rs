//! Sweep throughput: runs per second of the bundled workspace sweep (`sweeps/case_a_workspace.toml`) on one core and on all, the whole `koparka sweep` as a user runs it (results, maps and index written), plus the stepping alone for comparison (`cargo bench --bench sweep`).

use std::path::Path;
use std::time::Instant;

use koparka_sweep::{self as sweep, Options};

/// One whole sweep into a fresh folder with `jobs` threads: its runs per second.
fn measure(file: &Path, jobs: usize) -> (usize, usize, f64) {
    let out = std::env::temp_dir().join(format!("koparka-bench-sweep-{}-{jobs}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let t = Instant::now();
    let w = sweep::run(file, &Options { out: out.clone(), jobs, shard: None }).unwrap_or_else(|e| panic!("{e:#}"));
    let secs = t.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&out);
    (w.rows, w.failed, w.rows as f64 / secs)
}

fn main() {
    // `cargo bench` passes `--bench`; nothing else is taken.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let file = root.join("sweeps/case_a_workspace.toml");
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!("koparka sweep benchmark: {} ({cores} cores here)", file.display());
    let best = |jobs| (0..2).map(|_| measure(&file, jobs)).fold((0, 0, 0.0f64), |a, b| if b.2 > a.2 { b } else { a });
    let (rows, failed, one) = best(1);
    println!("  1 job:   {one:>8.1} runs/s, best of 2 ({rows} runs, {failed} not set up or failed: unreachable poses)");
    let (_, _, all) = best(cores);
    println!("  {cores} jobs:  {all:>8.1} runs/s, best of 2: {:.2} × one job", all / one);
    // What the runs would cost if setting each one up were free: case a's own pose, stepped alone.
    let sets: Vec<koparka_scene::Override> =
        ["contact.restitution=0.8", "simulation.duration_s=0.03"].iter().map(|s| s.parse().expect("override")).collect();
    let model = koparka_scene::load(&root.join("scenes/krajewski2012_case_a.toml"), &sets).unwrap_or_else(|e| panic!("{e}"));
    let n = 200;
    let t = Instant::now();
    for _ in 0..n {
        koparka_sim::run(&model, &mut koparka_sim::NoObserver).unwrap_or_else(|e| panic!("{e}"));
    }
    let stepping = n as f64 / t.elapsed().as_secs_f64();
    // And what setting one up costs: the model from the scene parsed once, with a pose's overrides.
    let text = std::fs::read_to_string(root.join("scenes/krajewski2012_case_a.toml")).expect("case a");
    let path = root.join("scenes/krajewski2012_case_a.toml");
    let source = koparka_scene::Source::file(&text, &path);
    let parsed = koparka_scene::Parsed::new(&source).unwrap_or_else(|e| panic!("{e}"));
    let mut with = sets.clone();
    with.push("pose.impact.edge_m[0]=1.5".parse().expect("override"));
    let t = Instant::now();
    for _ in 0..n {
        parsed.model(&with).unwrap_or_else(|e| panic!("{e}"));
    }
    println!("  setting up a run (its model from the scene parsed once): {:.0} µs", t.elapsed().as_secs_f64() / n as f64 * 1e6);
    let set_up = (rows - failed) as f64 / rows as f64;
    println!(
        "  stepping alone, one core: {stepping:>8.1} runs/s of case a's pose; the sweep's runs that were set up go at {:.0} % of that",
        100.0 * one * set_up / stepping
    );
}
