//! Golden pictures, drawn on the software driver CI uses: a per-pixel threshold and a small budget of differing pixels; `UPDATE_SNAPSHOTS=1` blesses.

use std::path::PathBuf;

use image::RgbaImage;
use koparka_model::{Picture, PictureTime, View};
use koparka_record::frame::Snapshots;
use koparka_render::Renderer;
use koparka_testkit::*;

/// A channel may differ by this much before the pixel counts as different (software rasterisers
/// on other processors round differently at edges).
const THRESHOLD: u8 = 24;
/// At most this share of the pixels may differ.
const BUDGET: f64 = 0.005;

fn golden_dir() -> PathBuf {
    koparka_testkit::root().join("tests/snapshots")
}

fn draw(scene: &str, at: PictureTime, camera: View) -> RgbaImage {
    let model = load(scene, &[]);
    let mut shots = Snapshots::new(&model, vec![Picture { name: "x".into(), at, camera, width: 640, height: 360, wireframe: false }]);
    koparka_sim::run(&model, &mut shots).unwrap();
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
    let (differing, diff) = koparka_testkit::differing(actual, &expected, THRESHOLD);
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

#[test]
fn trench_wall_at_impact_contact_close_up_shows_the_wall_in_section() {
    // The wall is a mesh seen edge-on: its faces draw no area, only its section shows it — a band
    // on the ground's side of the near wall (x from 2.9 to 3.05 m, y from −4.6 to −2 m), none in the trench.
    let model = load("trench_wall_mesh.toml", &[]);
    let m = koparka_render::meshes::sections(&model.obstacles, &nalgebra::Isometry3::identity(), [-2.0, -6.0], [10.0, 2.0]);
    let on_wall = |v: &[f32; 3]| (2.5..3.1).contains(&v[0]) && (-4.65..-1.95).contains(&v[1]);
    assert!(m.vertices.iter().filter(|v| on_wall(&v.position)).count() >= 6, "the near wall's section");
    assert!(m.vertices.iter().all(|v| v.position[2].abs() < 0.01), "drawn in the plane of motion");
    // Inside the trench (x 3.3–5.8 m, y −4.5 to −2.1 m) is the free side: nothing drawn there.
    assert!(!m.vertices.iter().any(|v| (3.3..5.8).contains(&v.position[0]) && (-4.5..-2.1).contains(&v.position[1])));
    check("trench_wall_impact_contact", &draw("trench_wall_mesh.toml", PictureTime::Impact, View::Contact));
}

#[test]
fn wheeled_machine_at_impact_side_view() {
    check("wheeled_case_a_boulder_impact_side", &draw("wheeled_case_a_boulder.toml", PictureTime::Impact, View::Side));
}

#[test]
fn trench_wall_at_impact_side_view() {
    check("trench_wall_impact_side", &draw("trench_wall_mesh.toml", PictureTime::Impact, View::Side));
}

#[test]
fn boulder_off_centre_at_impact_side_and_contact() {
    check("boulder_off_centre_impact_side", &draw("boulder_off_centre.toml", PictureTime::Impact, View::Side));
    check("boulder_off_centre_impact_contact", &draw("boulder_off_centre.toml", PictureTime::Impact, View::Contact));
}

#[test]
fn case_a_before_impact_shows_the_gap() {
    // 2.7 ms before the impact: the blue gap line and its label, about 10 mm.
    check("case_a_gap_contact", &draw("krajewski2012_case_a.toml", PictureTime::Seconds(0.006), View::Contact));
}
