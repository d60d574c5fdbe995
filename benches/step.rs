//! Stepping speed: steps per second and real-time factor for the paper's case a (`cargo bench --bench step`).

use std::path::Path;
use std::time::{Duration, Instant};

use koparka::scene::{self, Override};
use koparka::sim::{self, NoObserver};

/// Runs the scene repeatedly for at least `budget`, returning the best steps per second of any run.
fn measure(label: &str, scene_path: &Path, sets: &[&str], budget: Duration) {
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
        "{label:<44} {steps:>7} steps in {:>8.3} ms (best of {runs}): {:>6.2} M steps/s, real-time factor {:>6.1}",
        best * 1e3,
        rate / 1e6,
        model.sim.duration_s / best
    );
}

fn main() {
    // `cargo bench` passes `--bench`; nothing else is taken.
    let case_a = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/krajewski2012_case_a.toml");
    let budget = Duration::from_secs(2);
    println!("koparka step benchmark: RK4, 3 links, dt = 1e-5 s, 0.1 s of simulated time per run");
    measure("case a (strikes = first)", &case_a, &[], budget);
    measure("case a, strikes = all (20 strikes, then it holds)", &case_a, &["contact.strikes=all"], budget);
    measure("case a, linearized cylinders", &case_a, &["machine.cylinder_law=linearized"], budget);
}
