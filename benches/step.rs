//! Stepping speed: steps per second and real-time factor for every bundled scene, on the planar fast path and on the general tree core (`cargo bench --bench step`).

use std::path::Path;
use std::time::{Duration, Instant};

use koparka_scene::{self as scene, Override};
use koparka_sim::{self as sim, NoObserver};

/// Runs the scene repeatedly for at least `budget`, returning the best steps per second of any
/// run; skipped unless its label contains one of the words given after `--` (all run without).
fn measure(label: &str, scene_path: &Path, sets: &[&str], budget: Duration) {
    let words: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    if !words.is_empty() && !words.iter().any(|w| label.contains(w.as_str())) {
        return;
    }
    let overrides: Vec<Override> = sets.iter().map(|s| s.parse().expect("override")).collect();
    let model = scene::load(scene_path, &overrides).unwrap_or_else(|e| panic!("{e}"));
    let mut best = f64::INFINITY;
    let mut runs = 0;
    let mut steps = 0;
    let start = Instant::now();
    while start.elapsed() < budget || runs < 3 {
        let t = Instant::now();
        let out = sim::run(&model, &mut NoObserver).unwrap_or_else(|e| panic!("{e}"));
        best = best.min(t.elapsed().as_secs_f64());
        steps = out.steps;
        runs += 1;
    }
    let rate = steps as f64 / best;
    println!(
        "{label:<44} {steps:>7} steps in {:>8.3} ms (best of {runs}): {:>6.3} M steps/s, real-time factor {:>6.1}",
        best * 1e3,
        rate / 1e6,
        model.sim.duration_s / best
    );
}

fn main() {
    // `cargo bench` passes `--bench`; other words choose the measurements (`cargo bench --bench step -- "case a"`).
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let case_a = scenes.join("krajewski2012_case_a.toml");
    let budget = Duration::from_secs(2);
    println!("koparka step benchmark: RK4, dt = 1e-5 s, every step's sample and ledger; the planar fast path unless it says `tree`");
    measure("case a (strikes = first)", &case_a, &[], budget);
    measure("case a, 2 s (200 000 steps)", &case_a, &["simulation.duration_s=2"], budget);
    measure("case a, tree core", &case_a, &["simulation.dynamics=tree"], budget);
    measure("case a, strikes = all (20 strikes, then it holds)", &case_a, &["contact.strikes=all"], budget);
    measure("case a, linearized cylinders", &case_a, &["machine.cylinder_law=linearized"], budget);
    // docs/model.md §8's machine: heave, roll, pitch and the three links on the general core, the supports pressing.
    // The kick as it was measured before it stood on its stabilizers: on tyres, the swing axis through O1.
    let before = ["machine.undercarriage.supports=tyres", "machine.platform.swing_axis_m=[0, 0]", "simulation.duration_s=0.1"];
    measure("six coordinates (vujic2017_kick on tyres, 0.1 s)", &scenes.join("vujic2017_kick.toml"), &before, budget);
    let mut all: Vec<_> = std::fs::read_dir(&scenes)
        .expect("scenes/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    all.sort();
    for path in all {
        let stem = path.file_stem().unwrap_or_default().to_string_lossy().into_owned();
        measure(&stem, &path, &[], budget / 2);
        // A machine on an undercarriage is stepped by the tree core anyway.
        if !std::fs::read_to_string(&path).unwrap_or_default().contains("[machine.undercarriage]") {
            measure(&format!("{stem}, tree core"), &path, &["simulation.dynamics=tree"], budget / 2);
        }
    }
}
