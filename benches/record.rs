//! Recorder cost: microseconds per recorded state for the recorder alone — the record, each obstacle's gap, protobuf, `/tf` and the cylinders at their rate, with zstd (the default) and uncompressed — on case a's states, into memory (`cargo bench --bench record`).

use std::io::Cursor;
use std::path::Path;
use std::time::{Duration, Instant};

use koparka_record::{Note, RecordInfo, Recorder};
use koparka_scene::{self as scene, Override};
use koparka_sim::{self as sim, Observer, PHASE_STEP, Sample};

/// Every step's sample of a run.
struct Keep(Vec<Sample>);

impl Observer for Keep {
    fn sample(&mut self, s: &Sample) {
        self.0.push(*s);
    }
}

/// Records every `every`-th of `samples` again and again for at least `budget`: the best
/// microseconds per state of any pass, and the bytes one pass writes.
fn measure(model: &koparka_model::Model, info: &RecordInfo, samples: &[Sample], every: usize, budget: Duration) -> (usize, f64, usize) {
    let states: Vec<Sample> = samples.iter().step_by(every).copied().collect();
    let (mut best, mut bytes, mut passes) = (f64::INFINITY, 0, 0);
    // One buffer for every pass, its pages touched before the first: a file's writes cost the
    // recorder a copy into the page cache, not fresh pages.
    let mut sink = vec![0u8; 64 << 20];
    let start = Instant::now();
    while start.elapsed() < budget || passes < 3 {
        sink.clear();
        let t = Instant::now();
        let mut rec = Recorder::new(model, info, Cursor::new(sink)).unwrap_or_else(|e| panic!("{e}"));
        for s in &states {
            rec.note(Note::State(*s, PHASE_STEP));
        }
        sink = rec.finish("complete").unwrap_or_else(|e| panic!("{e}")).into_inner();
        best = best.min(t.elapsed().as_secs_f64());
        bytes = sink.len();
        passes += 1;
    }
    (states.len(), best / states.len() as f64 * 1e6, bytes)
}

fn main() {
    // `cargo bench` passes `--bench`; nothing else is taken.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/krajewski2012_case_a.toml");
    let text = std::fs::read_to_string(&path).expect("case a");
    let info = RecordInfo { scene_path: path.clone(), scene_text: text, overrides: Vec::new() };
    println!("koparka recorder benchmark: case a's states (0.2 s, through its impact), the recorder alone, into memory");
    for compression in ["zstd", "none"] {
        for (label, interval, every) in [("every step (1e-5 s)", "1e-5", 1), ("the default interval (1e-4 s)", "1e-4", 10)] {
            let sets: Vec<Override> =
                ["simulation.duration_s=0.2", &format!("recording.interval_s={interval}"), &format!("recording.compression={compression}")]
                    .iter()
                    .map(|s| s.parse().expect("override"))
                    .collect();
            let model = scene::load(&path, &sets).unwrap_or_else(|e| panic!("{e}"));
            let mut keep = Keep(Vec::new());
            sim::run(&model, &mut keep).unwrap_or_else(|e| panic!("{e}"));
            let (n, us, bytes) = measure(&model, &info, &keep.0, every, Duration::from_secs(2));
            println!(
                "  {compression:<5} {label:<30} {n:>6} states: {us:>6.2} µs a state (best pass), {:>5.0} bytes a state, {:>5.1} MB per simulated second",
                bytes as f64 / n as f64,
                bytes as f64 / 0.2 / 1e6
            );
        }
    }
}
