//! The library's API in one page: load a bundled scene with an override, step it while an observer watches, print its summary.
//!
//! `cargo run --example run_scene -- scenes/krajewski2012_case_b.toml contact.restitution=0.8`

use std::path::PathBuf;

use koparka_scene::summary::Summary;
use koparka_scene::{self as scene, Override};
use koparka_sim::{ImpactEvent, Observer, Sample};

/// Watches the run: the bucket's largest deflection rate and each impact as it is located.
#[derive(Default)]
struct Watch {
    largest_phidot_rad_per_s: f64,
}

impl Observer for Watch {
    fn sample(&mut self, s: &Sample) {
        // The deflection rate φ̇ = q̇ − ȧ (docs/model.md §2) of the last link, the bucket.
        if let Some(i) = s.n.checked_sub(1) {
            self.largest_phidot_rad_per_s = self.largest_phidot_rad_per_s.max((s.qd[i] - s.ad[i]).abs());
        }
    }
    fn impact(&mut self, e: &ImpactEvent, _before: &Sample, _after: &Sample) {
        println!("impact at t = {:.6} s, impulse {:.1} N·s", e.t_s, e.impulse_n_s);
    }
}

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let path = PathBuf::from(args.next().unwrap_or_else(|| "scenes/krajewski2012_case_a.toml".into()));
    // Every further argument is a `--set` override, `key=value`, checked as the scene's own keys are.
    let overrides: Vec<Override> = args.map(|a| a.parse()).collect::<Result<_, _>>().map_err(anyhow::Error::msg)?;
    let model = scene::load(&path, &overrides)?;
    let mut watch = Watch::default();
    let out = koparka_sim::run(&model, &mut watch)?;
    println!("largest bucket deflection rate: {:.4} rad/s", watch.largest_phidot_rad_per_s);
    print!("{}", Summary::new(&path.display().to_string(), &model, &out).to_text(&model));
    Ok(())
}
