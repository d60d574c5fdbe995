//! The real window, under an X server (Xvfb when there is no display): the scripted screenshot shows the machine as the off-screen renderer draws it, a scene and its recording show the same frame, and a run made in the viewer is the run `koparka run` makes, byte for byte.

use std::path::{Path, PathBuf};
use std::process::Command;

use koparka_model::PictureTime;
use koparka_model::View;
use koparka_record::Recording;
use koparka_record::frame::frame_at;
use koparka_render::camera::Camera;
use koparka_render::meshes::Layers;
use koparka_render::{self as render, Renderer};
use koparka_viewer::runs::Run;

const THRESHOLD: u8 = 24;
const BUDGET: f64 = 0.005;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `koparka ARGS` on the display there is, or on a fresh Xvfb through `xvfb-run` when there is
/// none; one at a time, since two `xvfb-run -a` starting together can pick the same display.
fn on_display(args: &[&str]) -> std::process::Output {
    static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let bin = env!("CARGO_BIN_EXE_koparka");
    let mut cmd = if std::env::var_os("DISPLAY").is_some_and(|d| !d.is_empty()) {
        Command::new(bin)
    } else {
        let found = Command::new("xvfb-run").arg("--help").output().is_ok();
        assert!(
            found,
            "the window tests need an X display: set DISPLAY, or install Xvfb (Debian: apt-get install xvfb xauth; .ci/run does)"
        );
        let mut c = Command::new("xvfb-run");
        c.args(["-a", "-s", "-screen 0 1920x1080x24", bin]);
        c
    };
    cmd.args(args).current_dir(root()).output().unwrap()
}

fn koparka_on_display(args: &[&str]) -> String {
    let out = on_display(args);
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned());
    assert!(out.status.success(), "koparka {args:?} failed:\n{stdout}\n{stderr}");
    stdout
}

/// The scripted screenshot of `input` at impact: the picture and its 3D view's rectangle.
fn screenshot(input: &Path, out: &Path, png: &str) -> (image::RgbaImage, [u32; 4]) {
    let png = out.join(png);
    let stdout = koparka_on_display(&[
        "view",
        &input.display().to_string(),
        "--out",
        &out.display().to_string(),
        "--screenshot",
        &png.display().to_string(),
        "--at",
        "impact",
        "--size",
        "1600x900",
    ]);
    // "<png>: 1600×900 window, 3D view at X,Y size W×H, t = … s"
    let rect = stdout.split("3D view at ").nth(1).and_then(|r| {
        let (xy, rest) = r.split_once(" size ")?;
        let (x, y) = xy.split_once(',')?;
        let (w, h) = rest.split(',').next()?.split_once('×')?;
        Some([x.parse().ok()?, y.parse().ok()?, w.parse().ok()?, h.parse().ok()?])
    });
    let rect = rect.unwrap_or_else(|| panic!("no view rectangle in {stdout:?}"));
    let img = image::open(&png).unwrap().to_rgba8();
    assert_eq!(img.dimensions(), (1600, 900), "the window's size");
    (img, rect)
}

fn crop(img: &image::RgbaImage, [x, y, w, h]: [u32; 4]) -> image::RgbaImage {
    image::imageops::crop_imm(img, x, y, w, h).to_image()
}

fn share_differing(a: &image::RgbaImage, b: &image::RgbaImage, what: &str, out: &Path) -> f64 {
    assert_eq!(a.dimensions(), b.dimensions(), "{what}: sizes");
    let (n, diff) = koparka_testkit::differing(a, b, THRESHOLD);
    let share = n as f64 / (a.width() * a.height()) as f64;
    if share > BUDGET {
        a.save(out.join(format!("{what}-a.png"))).unwrap();
        b.save(out.join(format!("{what}-b.png"))).unwrap();
        diff.save(out.join(format!("{what}-diff.png"))).unwrap();
    }
    share
}

#[test]
fn the_window_shows_the_machine_as_drawn_off_screen_and_a_recording_as_its_scene() {
    let out = koparka_testkit::tempdir("window-test-screens");
    let scene = root().join("scenes/krajewski2012_case_a.toml");
    let (shot, rect) = screenshot(&scene, &out, "scene.png");
    let view = crop(&shot, rect);
    assert!(rect[2] > 300 && rect[3] > 300, "a 3D view of some size: {rect:?}");

    // Not blank: the machine's steel, the background and more.
    let mut colours = std::collections::HashSet::new();
    let background = view.get_pixel(2, 2).0;
    let mut drawn = 0;
    for p in view.pixels() {
        colours.insert(p.0);
        if (0..3).any(|k| p.0[k].abs_diff(background[k]) > 40) {
            drawn += 1;
        }
    }
    assert!(colours.len() > 100, "{} colours", colours.len());
    assert!(drawn as f64 > 0.03 * (rect[2] * rect[3]) as f64, "{drawn} pixels drawn over the background");

    // The same instant drawn off screen, from the recording the viewer made, with the same camera.
    let recording = out.join("krajewski2012_case_a.mcap");
    let rec = Recording::open(&recording).unwrap();
    let model = rec.model().unwrap();
    let (run, _) = Run::open(&recording, u64::MAX, || {}).unwrap();
    let i = run.index_at(PictureTime::Impact).unwrap();
    let frame = frame_at(&model, &rec.states, &rec.impacts(), i).unwrap().unwrap();
    let camera = Camera::new(View::Side, &frame, rect[2], rect[3]);
    let offscreen =
        Renderer::new().unwrap().draw(&render::frame_mesh(&model, &frame, &camera, &Layers::default()), &camera, rect[2], rect[3]).unwrap();
    let share = share_differing(&view, &offscreen, "window-vs-offscreen", &out);
    assert!(
        share <= BUDGET,
        "the window's 3D view differs from the off-screen picture in {:.2} % of its pixels (see {})",
        100.0 * share,
        out.display()
    );

    // The recording the viewer wrote, opened in the viewer, shows the same frame.
    let (shot2, rect2) = screenshot(&recording, &koparka_testkit::tempdir("window-test-screens-rec"), "recording.png");
    assert_eq!(rect2, rect);
    let share = share_differing(&crop(&shot2, rect2), &view, "recording-vs-scene", &out);
    assert!(share <= BUDGET, "recording and scene differ in {:.2} % of the view", 100.0 * share);
}

#[test]
fn a_run_made_in_the_viewer_is_the_one_koparka_run_makes_byte_for_byte() {
    let (a, b) = (koparka_testkit::tempdir("window-test-bytes-view"), koparka_testkit::tempdir("window-test-bytes-run"));
    let scene = "scenes/krajewski2012_case_a.toml";
    let set = "contact.restitution=0.6";
    koparka_on_display(&[
        "view",
        scene,
        "--set",
        set,
        "--out",
        &a.display().to_string(),
        "--screenshot",
        &a.join("s.png").display().to_string(),
    ]);
    let run = Command::new(env!("CARGO_BIN_EXE_koparka"))
        .args(["run", scene, "--set", set, "--out", &b.display().to_string()])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let (x, y) = (std::fs::read(a.join("krajewski2012_case_a.mcap")).unwrap(), std::fs::read(b.join("krajewski2012_case_a.mcap")).unwrap());
    // The files name the adapter their pictures were drawn with; on one machine it is the same.
    assert!(x == y, "the viewer's recording ({} bytes) differs from koparka run's ({} bytes)", x.len(), y.len());
}

#[test]
fn without_a_display_the_viewer_says_how_to_get_one() {
    let out = Command::new(env!("CARGO_BIN_EXE_koparka"))
        .args(["view", "scenes/krajewski2012_case_a.toml"])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .current_dir(root())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no display") && err.contains("xvfb-run"), "{err}");
}

#[test]
fn a_scripted_screenshot_that_cannot_be_taken_fails_at_once_and_says_why() {
    let dir = koparka_testkit::tempdir("window-test-fails");
    let broken = dir.join("broken.toml");
    std::fs::write(&broken, "title = 3\n[simulation\n").unwrap();
    let png = dir.join("never.png");
    let (b, p, o) = (broken.display().to_string(), png.display().to_string(), dir.display().to_string());
    for (args, says) in [
        (vec!["view", b.as_str(), "--screenshot", p.as_str()], "broken.toml"),
        // The boulder moved 3 m along the edge: the bucket passes it by.
        (
            vec![
                "view",
                "scenes/boulder_off_centre.toml",
                "--set",
                "obstacle[0].offset_m=[0.0, 0.0, 3.0]",
                "--out",
                o.as_str(),
                "--screenshot",
                p.as_str(),
            ],
            "has no impact",
        ),
        (
            vec![
                "view",
                "scenes/krajewski2012_case_a.toml",
                "--set",
                "simulation.dt_s=0.02",
                "--set",
                "simulation.duration_s=1",
                "--out",
                o.as_str(),
                "--screenshot",
                p.as_str(),
                "--at",
                "0.5",
            ],
            "the run failed",
        ),
    ] {
        let started = std::time::Instant::now();
        let out = on_display(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(started.elapsed().as_secs() < 60, "{args:?} took {:?}", started.elapsed());
        assert!(!png.exists());
    }
}
