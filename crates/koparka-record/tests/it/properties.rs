//! Property tests: random mutations of the bundled scenes and recordings, random `--set` lines, random bytes as mesh and recording files — an error or a complete result, never a panic; a recording replays its own run.

use std::path::PathBuf;

use koparka_record::{self as record, RecordInfo, Recording};
use koparka_scene::{self as scene, Override, Source};
use koparka_sim::{self as sim, NoObserver};
use koparka_testkit::*;
use proptest::prelude::*;

/// Each case is small and of fixed size: short runs, files of at most a few kilobytes, so that
/// memory stays far inside the input limits and the whole file runs in well under a minute.
fn config() -> ProptestConfig {
    ProptestConfig { cases: 48, failure_persistence: None, ..ProptestConfig::default() }
}

/// Runs cut short so that a random scene that does load costs milliseconds.
const SHORT: &str = "simulation.duration_s=0.002";

fn scene_texts() -> Vec<(PathBuf, String)> {
    bundled_scenes().into_iter().map(|p| (p.clone(), std::fs::read_to_string(&p).unwrap())).collect()
}

/// A scene text with one line changed: deleted, doubled, cut, or one number in it replaced.
fn mutate(text: &str, line: usize, op: u8, value: &str) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    if lines.is_empty() {
        return value.to_string();
    }
    let i = line % lines.len();
    match op % 5 {
        0 => {
            lines.remove(i);
        }
        1 => {
            let l = lines[i].clone();
            lines.insert(i, l);
        }
        2 => {
            let cut = lines[i].len() / 2;
            let cut = (0..=cut).rev().find(|&c| lines[i].is_char_boundary(c)).unwrap_or(0);
            lines[i].truncate(cut);
        }
        3 => {
            // The first number on the line becomes `value`.
            let l = &lines[i];
            if let Some(start) = l.find(|c: char| c.is_ascii_digit() || c == '-') {
                let end = l[start..]
                    .find(|c: char| !(c.is_ascii_alphanumeric() || c == '.' || c == '-' || c == '+'))
                    .map_or(l.len(), |e| start + e);
                lines[i] = format!("{}{value}{}", &l[..start], &l[end..]);
            }
        }
        _ => lines[i] = format!("{} = {value}", lines[i].split('=').next().unwrap_or("x").trim()),
    }
    lines.join("\n")
}

fn values() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("0".to_string()),
        Just("-1".to_string()),
        Just("1e300".to_string()),
        Just("-1e-300".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("\"word\"".to_string()),
        Just("[1, 2]".to_string()),
        Just("[]".to_string()),
        Just("{ a = 1 }".to_string()),
        (-1e6..1e6f64).prop_map(|x| format!("{x:e}")),
        (0u32..5000).prop_map(|x| x.to_string()),
    ]
}

/// Loads and, when that succeeds, runs briefly: either may fail, neither may panic.
fn load_and_run(text: &str, path: &std::path::Path, sets: &[Override]) {
    if scene::from_source(&Source::file(text, path), sets).is_ok() {
        let mut short = sets.to_vec();
        short.push(SHORT.parse().unwrap());
        if let Ok(model) = scene::from_source(&Source::file(text, path), &short) {
            let _ = sim::run(&model, &mut NoObserver);
        }
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn a_mutated_bundled_scene_is_an_error_or_a_run(scene in 0usize..64, line in 0usize..400, op in any::<u8>(), value in values()) {
        let texts = scene_texts();
        let (path, text) = &texts[scene % texts.len()];
        load_and_run(&mutate(text, line, op, &value), path, &[]);
    }

    #[test]
    fn any_set_line_is_an_error_or_a_run(key in prop::sample::select(vec![
        "simulation.dt_s", "simulation.duration_s", "contact.restitution", "contact.strikes", "contact.rest_speed_m_per_s",
        "machine.links[0].mass_kg", "machine.links[2].cylinder.stiffness_n_per_m", "machine.links[1].cylinder.parent_body",
        "machine.links[1].torsion_spring.from_cylinder", "machine.bucket_width_m", "pose.impact.edge_m[0]", "obstacle[0].offset_m",
        "drive.boom.rate_rad_per_s", "simulation.dynamics", "recording.interval_s", "picture[0].camera", "nonsense.key", "machine.links[9].name",
    ]), value in values()) {
        let path = scenes_dir().join("krajewski2012_case_a.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        if let Ok(o) = format!("{key}={value}").parse::<Override>() {
            load_and_run(&text, &path, &[o]);
        }
    }

    #[test]
    fn any_set_line_on_the_wheeled_machine_is_an_error_or_a_run(key in prop::sample::select(vec![
        "machine.undercarriage.mass_kg", "machine.undercarriage.inertia_kg_m2", "machine.undercarriage.inertia_kg_m2[1]",
        "machine.undercarriage.com_height_m", "machine.undercarriage.tyres.spacing_m[0]", "machine.undercarriage.supports",
        "machine.undercarriage.tyres.stiffness_n_per_m", "machine.undercarriage.tyres.damping_n_s_per_m", "machine.undercarriage.stabilizers",
        "machine.platform.swing_rad", "machine.platform.mass_kg", "machine.platform.com_m[1]", "machine.platform.boom_pin_m",
        "machine.platform.inertia_kg_m2[2]", "machine.links[0].inertia_3d_kg_m2", "machine.undercarriage", "machine.platform",
    ]), value in values()) {
        let path = scenes_dir().join("wheeled_case_a_boulder.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        if let Ok(o) = format!("{key}={value}").parse::<Override>() {
            load_and_run(&text, &path, &[o]);
        }
    }

    #[test]
    fn any_set_line_on_the_oil_columns_is_an_error_or_a_run(key in prop::sample::select(vec![
        "machine.cylinder_law", "machine.links[0].cylinder.law", "machine.links[1].cylinder.hydraulic.bore_m",
        "machine.links[1].cylinder.hydraulic.rod_m", "machine.links[2].cylinder.hydraulic.closed_length_m",
        "machine.links[2].cylinder.hydraulic.stroke_m", "machine.links[0].cylinder.hydraulic.dead_volume_m3",
        "machine.links[0].cylinder.hydraulic.dead_volume_m3[1]", "machine.links[2].cylinder.hydraulic.bulk_modulus_pa",
        "machine.links[2].cylinder.hydraulic.back_pressure_pa", "machine.links[2].cylinder.hydraulic.relief_pa",
        "machine.links[2].cylinder.hydraulic.relief_pa[0]", "machine.links[2].cylinder.hydraulic.relief_gain_m3_per_s_per_pa",
        "machine.links[1].cylinder.hydraulic.makeup_gain_m3_per_s_per_pa", "machine.links[1].cylinder.hydraulic.leakage_m3_per_s_per_pa",
        "machine.links[0].cylinder.hydraulic.friction_n_s_per_m", "machine.links[0].cylinder.stiffness_n_per_m",
        "machine.links[1].torsion_spring.from_cylinder", "machine.links[2].cylinder.hydraulic",
    ]), value in values()) {
        let path = scenes_dir().join("krajewski2012_case_a_hydraulic.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        if let Ok(o) = format!("{key}={value}").parse::<Override>() {
            load_and_run(&text, &path, &[o]);
        }
    }

    #[test]
    fn random_bytes_as_a_mesh_file_are_an_error_or_a_mesh(bytes in prop::collection::vec(any::<u8>(), 0..2048), stl in any::<bool>(), text_like in any::<bool>()) {
        let dir = tempdir("prop-mesh");
        let name = if stl { "m.stl" } else { "m.obj" };
        // Half the cases look like text (a solid, vertices), so the parsers get past their first line.
        let mut data = if text_like { if stl { b"solid x\nfacet normal 0 0 1\n".to_vec() } else { b"v 0 0 0\nv 1 0 0\nf 1 2 ".to_vec() } } else { Vec::new() };
        data.extend(&bytes);
        std::fs::write(dir.join(name), &data).unwrap();
        let text = format!("{}[[obstacle]]\nname = \"m\"\nshape = \"mesh\"\nfile = \"{name}\"\npoint_m = [3, -3, 0]\n", case_a_machine_only());
        let path = dir.join("s.toml");
        load_and_run(&text, &path, &[]);
    }

    #[test]
    fn a_damaged_or_random_recording_is_an_error_or_a_readable_prefix(seed in any::<u64>(), flips in 1usize..8, cut in any::<bool>(), random in any::<bool>()) {
        let good = std::fs::read(koparka_testkit::root().join("recordings/example_case_a.mcap")).unwrap();
        let mut x = seed | 1;
        let mut next = || { x ^= x << 13; x ^= x >> 7; x ^= x << 17; x };
        let mut bytes = if random { (0..4096).map(|_| next() as u8).collect() } else { good.clone() };
        for _ in 0..flips {
            let i = (next() as usize) % bytes.len();
            bytes[i] ^= 1 << (next() % 8);
        }
        if cut {
            let n = (next() as usize) % bytes.len();
            bytes.truncate(n);
        }
        let dir = tempdir("prop-rec");
        let path = dir.join("r.mcap");
        std::fs::write(&path, &bytes).unwrap();
        if let Ok(rec) = Recording::open(&path) {
            // What opens can be replayed as far as it goes, or says why not.
            if let Ok(model) = rec.model() {
                for f in rec.frames(&model).take(50) {
                    let _ = f;
                }
            }
            let mut csv = Vec::new();
            let _ = record::export::csv(&rec, &mut csv);
        }
        let _ = record::seek_state(&path, 0.01);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn a_recording_replays_its_own_run(k in 0.0..1.0f64, all in any::<bool>(), interval in prop::sample::select(vec!["1e-5", "1e-4", "7e-5"])) {
        let sets = [
            format!("contact.restitution={k}"),
            format!("contact.strikes={}", if all { "all" } else { "first" }),
            format!("recording.interval_s={interval}"),
            "simulation.duration_s=0.015".to_string(),
        ];
        let path = scenes_dir().join("krajewski2012_case_a.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let overrides: Vec<Override> = sets.iter().map(|s| s.parse().unwrap()).collect();
        let model = scene::from_source(&Source::file(&text, &path), &overrides).unwrap();
        let out = tempdir("prop-replay").join("r.mcap");
        let info = RecordInfo { scene_path: path.clone(), scene_text: text.clone(), overrides: sets.to_vec() };
        let first = record::run_recorded(&model, &info, &out, &mut NoObserver, None).unwrap();
        let rec = Recording::open(&out).unwrap();
        prop_assert!(rec.complete);
        // The model rebuilt from the file runs the same run, to the last bit.
        let again = sim::run(&rec.model().unwrap(), &mut NoObserver).unwrap();
        prop_assert_eq!(first, again);
        prop_assert_eq!(rec.overrides(), sets.to_vec());
    }
}
