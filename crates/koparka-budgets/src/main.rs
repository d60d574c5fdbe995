//! The workloads whose instructions `benches/budgets.py` counts under callgrind, each inside `measured` (the only code counted), so that setup, scene parsing and the process's start stay out of the figures.
//!
//! `koparka-budgets WORKLOAD` prints the work done (steps or states) on stdout; the script
//! divides the instructions callgrind counted inside `measured` by it. A crate of its own, low
//! in the graph, so that CI builds it optimised without the GPU stack.

use std::io::Cursor;
use std::path::{Path, PathBuf};

use koparka_record::{Note, RecordInfo, Recorder};
use koparka_scene::{self as scene, Override};
use koparka_sim::{self as sim, NoObserver, Observer, PHASE_STEP, Sample};

/// The counted region: callgrind is started with `--toggle-collect=*measured*`. Never inlined,
/// or there would be no symbol to toggle on.
#[inline(never)]
fn measured<R>(work: impl FnOnce() -> R) -> R {
    std::hint::black_box(work())
}

fn scenes() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes")
}

fn model(scene: &str, sets: &[&str]) -> koparka_model::Model {
    let overrides: Vec<Override> = sets.iter().map(|s| s.parse().expect("a valid override")).collect();
    scene::load(&scenes().join(scene), &overrides).unwrap_or_else(|e| panic!("{e}"))
}

/// Steps a whole run with no observer: the stepping loop, its event location, the summary's extremes.
fn step(scene: &str, sets: &[&str]) -> u64 {
    let m = model(scene, sets);
    measured(|| sim::run(&m, &mut NoObserver).unwrap_or_else(|e| panic!("{e}"))).steps
}

/// Every step's sample of a run.
struct Keep(Vec<Sample>);

impl Observer for Keep {
    fn sample(&mut self, s: &Sample) {
        self.0.push(*s);
    }
}

/// The recorder alone over case a's states at the default interval, into memory, compressed as `compression` says.
fn record(compression: &str) -> usize {
    let interval = format!("recording.compression={compression}");
    let m = model("krajewski2012_case_a.toml", &["simulation.duration_s=0.2", "recording.interval_s=1e-4", &interval]);
    let path = scenes().join("krajewski2012_case_a.toml");
    let info = RecordInfo { scene_text: std::fs::read_to_string(&path).expect("case a"), scene_path: path, overrides: Vec::new() };
    let mut keep = Keep(Vec::new());
    sim::run(&m, &mut keep).unwrap_or_else(|e| panic!("{e}"));
    let states: Vec<Sample> = keep.0.iter().step_by(10).copied().collect();
    let sink = Cursor::new(Vec::with_capacity(16 << 20));
    measured(|| {
        let mut rec = Recorder::new(&m, &info, sink).unwrap_or_else(|e| panic!("{e}"));
        for s in &states {
            rec.note(Note::State(*s, PHASE_STEP));
        }
        rec.finish("complete").unwrap_or_else(|e| panic!("{e}"))
    });
    states.len()
}

fn main() {
    let work = std::env::args().nth(1).unwrap_or_default();
    let done = match work.as_str() {
        // The paper's case a on the planar fast path (the AVX2 loop where the processor has it).
        "step-case-a" => step("krajewski2012_case_a.toml", &[]) as usize,
        // The same machine through the general tree core.
        "step-case-a-tree" => step("krajewski2012_case_a.toml", &["simulation.dynamics=tree"]) as usize,
        // The six-coordinate machine on its supports.
        "step-six" => step("vujic2017_kick.toml", &["simulation.duration_s=0.1"]) as usize,
        "record-zstd" => record("zstd"),
        "record-none" => record("none"),
        _ => {
            eprintln!("give a workload: step-case-a, step-case-a-tree, step-six, record-zstd or record-none");
            std::process::exit(2);
        }
    };
    println!("{done}");
}
