//! Helpers shared by the integration tests of every crate: the repository's folders, bundled and inline scenes, runs that keep their samples.

#![warn(missing_docs)]

use std::path::{Path, PathBuf};

use koparka_model::Model;
use koparka_record::RecordInfo;
use koparka_scene::{self as scene, Override, SceneError, Source};
use koparka_sim::{self as sim, ImpactEvent, NoObserver, Observer, RunOutput, Sample};

/// The repository's root, where `scenes/`, `sweeps/`, `tests/data/` and `recordings/` are,
/// whichever crate's tests ask.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().expect("the repository's root exists")
}

/// The bundled scenes' folder.
pub fn scenes_dir() -> PathBuf {
    root().join("scenes")
}

/// Every bundled scene file.
pub fn bundled_scenes() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(scenes_dir())
        .expect("scenes/ exists")
        .map(|e| e.expect("readable entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    assert!(v.len() >= 5, "the paper's three cases and at least two of our own");
    v
}

/// `--set` overrides parsed from their command-line form (`KEY=VALUE`); panics on a bad one.
pub fn overrides(list: &[&str]) -> Vec<Override> {
    list.iter().map(|s| s.parse().expect("valid override")).collect()
}

/// The bundled scene `name` (a file in scenes/) under the overrides `sets`; panics, naming the
/// scene, if it does not load.
pub fn load(name: &str, sets: &[&str]) -> Model {
    scene::load(&scenes_dir().join(name), &overrides(sets)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// A scene written in the test, as if it were a file in scenes/ (so meshes resolve there).
pub fn inline(text: &str) -> Result<Model, SceneError> {
    scene::from_source(&Source::file(text, &scenes_dir().join("inline-test.toml")), &[])
}

/// Runs `model` to its end with no observer; panics, naming the scene, if the run fails.
pub fn run(model: &Model) -> RunOutput {
    sim::run(model, &mut NoObserver).unwrap_or_else(|e| panic!("{}: {e}", model.name))
}

/// Keeps every sample in the order the recorder sees them: steps, and the pair around each impact.
#[derive(Default)]
pub struct Seen(
    /// The samples, in that order.
    pub Vec<Sample>,
    /// The impacts, in order.
    pub Vec<ImpactEvent>,
);
impl Observer for Seen {
    fn sample(&mut self, s: &Sample) {
        self.0.push(*s);
    }
    fn impact(&mut self, e: &ImpactEvent, before: &Sample, after: &Sample) {
        self.0.push(*before);
        self.0.push(*after);
        self.1.push(e.clone());
    }
}

/// Runs and keeps every sample.
pub fn run_samples(model: &Model) -> (RunOutput, Vec<Sample>) {
    struct Keep(Vec<Sample>);
    impl Observer for Keep {
        fn sample(&mut self, s: &Sample) {
            self.0.push(*s);
        }
    }
    let mut keep = Keep(Vec::new());
    let out = sim::run(model, &mut keep).unwrap_or_else(|e| panic!("{}: {e}", model.name));
    (out, keep.0)
}

/// Case a's text with its `[drive.*]` and `[[obstacle]]` tables removed, for experiments on the bare machine.
pub fn case_a_machine_only() -> String {
    machine_only("krajewski2012_case_a.toml")
}

/// A bundled scene's text with its `[drive.*]`, `[[obstacle]]` and `[contact]` tables removed.
pub fn machine_only(scene: &str) -> String {
    let text = std::fs::read_to_string(scenes_dir().join(scene)).unwrap();
    let mut out = String::new();
    let mut skipping = false;
    for line in text.lines() {
        let header = line.trim_start().starts_with('[');
        if header {
            skipping = line.starts_with("[drive.") || line.starts_with("[[obstacle]]") || line.starts_with("[contact]");
        }
        if !skipping {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

/// How many pixels of two pictures of one size differ by more than `threshold` in some channel,
/// and a picture of where (red), over a faded copy of `actual`.
pub fn differing(actual: &image::RgbaImage, expected: &image::RgbaImage, threshold: u8) -> (usize, image::RgbaImage) {
    let mut diff = image::RgbaImage::new(actual.width(), actual.height());
    let mut n = 0usize;
    for (x, y, a) in actual.enumerate_pixels() {
        let e = expected.get_pixel(x, y);
        let d = (0..3).map(|k| a.0[k].abs_diff(e.0[k])).max().unwrap_or(0);
        if d > threshold {
            n += 1;
            diff.put_pixel(x, y, image::Rgba([255, 0, 0, 255]));
        } else {
            let g = (a.0[0] as u16 + a.0[1] as u16 + a.0[2] as u16) / 12 + 170;
            diff.put_pixel(x, y, image::Rgba([g as u8, g as u8, g as u8, 255]));
        }
    }
    (n, diff)
}

/// An empty folder of its own for a test: `<tmp>/koparka-<name>-<pid>`.
pub fn tempdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("koparka-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// What a recording of the bundled `scene` under `sets` says it was made from.
pub fn info_for(scene: &str, sets: &[&str]) -> RecordInfo {
    let path = scenes_dir().join(scene);
    RecordInfo {
        scene_text: std::fs::read_to_string(&path).unwrap(),
        scene_path: path,
        overrides: sets.iter().map(|s| s.to_string()).collect(),
    }
}

/// Records the bundled `scene` under `sets` to `path`, keeping every sample.
pub fn record(scene: &str, sets: &[&str], path: &Path) -> Seen {
    let model = load(scene, sets);
    let mut seen = Seen::default();
    koparka_record::run_recorded(&model, &info_for(scene, sets), path, &mut seen, None).unwrap();
    seen
}

/// One link on an oil column (docs/model.md §9), for checks against hand formulas: a 2 m link of
/// 100 kg, `B` 5 kg·m², its centre of mass 1 m out on the link line, level at the start (`q = 0`),
/// its cylinder from (0, −1) m on the chassis to (1, 0) m on the link, so `L = √2` m and
/// `L' = 1/√2` m there; 80 mm bore, 45 mm rod, 0.8 m stroke, half a litre of dead volume a side,
/// no relief, no leakage, no friction. `closed_length_m` sets where the start lies in the stroke;
/// `extra` is appended to the scene (a drive, `[pose]` keys, more keys of the hydraulic table are
/// not: give them through `--set`).
pub fn one_link_hydraulic(closed_length_m: f64, gravity: f64, phidot_rad_per_s: f64, duration_s: f64) -> String {
    format!(
        r#"
[simulation]
duration_s = {duration_s}
gravity_m_per_s2 = {gravity}
[machine]
cylinder_law = "hydraulic"
bucket_width_m = 0.5
[[machine.links]]
name = "boom"
length_m = 2.0
mass_kg = 100.0
inertia_kg_m2 = 5.0
com_m = 1.0
[machine.links.cylinder]
parent_point_m = [0.0, -1.0]
child_point_m = [1.0, 0.0]
[machine.links.cylinder.hydraulic]
bore_m = 0.08
rod_m = 0.045
closed_length_m = {closed_length_m}
stroke_m = 0.8
dead_volume_m3 = [5e-4, 5e-4]
makeup_gain_m3_per_s_per_pa = 1e-8
[pose]
q_deg = [0.0]
phidot_rad_per_s = [{phidot_rad_per_s}]
"#
    )
}

/// The bundled scenes whose cylinders are oil columns (docs/model.md §9).
pub fn bundled_hydraulic_scenes() -> Vec<PathBuf> {
    bundled_scenes()
        .into_iter()
        .filter(|p| {
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_string();
            load(&name, &[]).machine.any_hydraulic()
        })
        .collect()
}
