//! `koparka modes` on the kick: the scene loaded and checked (its static start included), then balanced, linearised and its eigenproblems solved (`cargo bench --bench modes`; the aim is under 50 ms for the whole).

use std::path::Path;
use std::time::{Duration, Instant};

use koparka_scene as scene;

/// The best time of `f` over at least `budget` and three runs.
fn best(budget: Duration, mut f: impl FnMut()) -> (f64, usize) {
    let (mut best, mut runs) = (f64::INFINITY, 0);
    let start = Instant::now();
    while start.elapsed() < budget || runs < 3 {
        let t = Instant::now();
        f();
        best = best.min(t.elapsed().as_secs_f64());
        runs += 1;
    }
    (best, runs)
}

fn main() {
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    println!("koparka modes benchmark: what `koparka modes SCENE` computes, best of the runs in 2 s");
    for name in ["vujic2017_kick.toml", "wheeled_tipping.toml", "krajewski2012_case_a.toml"] {
        let path = scenes.join(name);
        if !path.exists() {
            continue;
        }
        let (whole, runs) = best(Duration::from_secs(2), || {
            let model = scene::load(&path, &[]).unwrap_or_else(|e| panic!("{e}"));
            std::hint::black_box(koparka_sim::modes(&model).unwrap_or_else(|e| panic!("{e}")));
        });
        let model = scene::load(&path, &[]).unwrap_or_else(|e| panic!("{e}"));
        let (modes, _) = best(Duration::from_secs(1), || {
            std::hint::black_box(koparka_sim::modes(&model).unwrap_or_else(|e| panic!("{e}")));
        });
        println!("{name:<28} load + modes {:>8.3} ms (best of {runs}); modes alone {:>8.3} ms", whole * 1e3, modes * 1e3);
    }
}
