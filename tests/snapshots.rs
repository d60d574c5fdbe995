//! Golden pictures, drawn on the software driver CI uses: a per-pixel threshold and a small budget of differing pixels; `UPDATE_SNAPSHOTS=1` blesses.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use image::RgbaImage;
use koparka::frame::Snapshots;
use koparka::model::{Picture, PictureTime, View};
use koparka::render::Renderer;

/// A channel may differ by this much before the pixel counts as different (software rasterisers
/// on other processors round differently at edges).
const THRESHOLD: u8 = 24;
/// At most this share of the pixels may differ.
const BUDGET: f64 = 0.005;

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/snapshots")
}

fn draw(scene: &str, at: PictureTime, camera: View) -> RgbaImage {
    let model = load(scene, &[]);
    let mut shots = Snapshots::new(&model, vec![Picture { name: "x".into(), at, camera, width: 640, height: 360 }]);
    koparka::sim::run(&model, &mut shots).unwrap();
    let first = shots.first_impact_s;
    let m = shots.into_moments().pop().unwrap();
    let frame = m.frame(&model).unwrap();
    assert!(frame.trail_m.len() > 10, "the edge's trail is drawn");
    let mut renderer = Renderer::new().expect("a graphics adapter (CI installs Mesa's software driver)");
    renderer.picture(&model, &frame, m.picture.camera, first, m.picture.width, m.picture.height).unwrap()
}

fn check(name: &str, actual: &RgbaImage) {
    let golden = golden_dir().join(format!("{name}.png"));
    let actual_path = golden_dir().join(format!("{name}-actual.png"));
    let diff_path = golden_dir().join(format!("{name}-diff.png"));
    if std::env::var_os("UPDATE_SNAPSHOTS").is_some() {
        actual.save(&golden).unwrap();
        return;
    }
    let Ok(expected) = image::open(&golden).map(|i| i.to_rgba8()) else {
        actual.save(&actual_path).unwrap();
        panic!("no golden picture {}: look at {} and bless it with UPDATE_SNAPSHOTS=1", golden.display(), actual_path.display());
    };
    assert_eq!(expected.dimensions(), actual.dimensions(), "{name}: size");
    let (differing, diff) = common::differing(actual, &expected, THRESHOLD);
    let share = differing as f64 / (actual.width() * actual.height()) as f64;
    if share > BUDGET {
        actual.save(&actual_path).unwrap();
        diff.save(&diff_path).unwrap();
        panic!(
            "{name}: {:.2} % of pixels differ (budget {:.2} %); see {} and {}",
            100.0 * share,
            100.0 * BUDGET,
            actual_path.display(),
            diff_path.display()
        );
    }
    let _ = std::fs::remove_file(&actual_path);
    let _ = std::fs::remove_file(&diff_path);
}

#[test]
fn case_a_at_impact_side_view() {
    check("case_a_impact_side", &draw("krajewski2012_case_a.toml", PictureTime::Impact, View::Side));
}

#[test]
fn case_a_at_impact_contact_close_up() {
    check("case_a_impact_contact", &draw("krajewski2012_case_a.toml", PictureTime::Impact, View::Contact));
}

#[test]
fn rock_push_holding_orbit_view() {
    let orbit = View::ORBIT;
    check("rock_push_holding_orbit", &draw("rock_push_all.toml", PictureTime::Seconds(0.08), orbit));
}
