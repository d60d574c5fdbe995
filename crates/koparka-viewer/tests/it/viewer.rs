//! The viewer's logic without a window: the timeline, the edit panel's overrides, and the UI driven headless through egui with keys.

use std::path::{Path, PathBuf};

use egui::Key;
use koparka_model::View;
use koparka_model::{PictureTime, Strikes};
use koparka_viewer::app::{App, Options};
use koparka_viewer::edits::{self, Edits};
use koparka_viewer::runs::{Run, Status};
use koparka_viewer::timeline::{SPEEDS, Timeline};

fn example() -> PathBuf {
    koparka_testkit::root().join("recordings/example_case_a.mcap")
}

/// Times as a run has them: every 0.1 ms, with a pre- and post-impact pair at 2.05 ms and 5.0 ms.
fn times() -> (Vec<f64>, Vec<f64>) {
    let mut t: Vec<f64> = (0..=100).map(|i| i as f64 / 1e4).collect();
    for ti in [2.05e-3, 5.0e-3] {
        let k = t.partition_point(|&x| x <= ti);
        t.insert(k, ti);
        t.insert(k, ti);
    }
    (t, vec![2.05e-3, 5.0e-3])
}

#[test]
fn the_timeline_steps_seeks_and_stays_in_range() {
    let (t, _) = times();
    let mut tl = Timeline::default();
    tl.step(&t, -1);
    assert_eq!(tl.cursor, 0, "no state before the first");
    tl.step(&t, 3);
    assert_eq!(tl.time(&t), Some(3e-4));
    tl.step(&t, 1000);
    assert_eq!(tl.cursor, t.len() - 1, "no state after the last");
    tl.seek(&t, 4.56e-3);
    assert_eq!(tl.time(&t), Some(4.5e-3), "the last state at or before");
    tl.seek(&t, -1.0);
    assert_eq!(tl.cursor, 0);
    tl.cursor = 50;
    tl.clamp(&t[..10]);
    assert_eq!(tl.cursor, 9, "a shorter run keeps the cursor on a state");
}

#[test]
fn impacts_are_jumped_to_and_times_read_relative_to_them() {
    let (t, imp) = times();
    let mut tl = Timeline::default();
    tl.jump_impact(&t, &imp, true);
    assert_eq!(tl.time(&t), Some(2.05e-3));
    assert_eq!(t[tl.cursor + 1], 2.1e-3, "on the post-impact state, the later of the pair");
    assert_eq!(tl.selected_impact, Some(0));
    tl.jump_impact(&t, &imp, true);
    assert_eq!((tl.time(&t), tl.selected_impact), (Some(5.0e-3), Some(1)));
    tl.jump_impact(&t, &imp, true);
    assert_eq!(tl.selected_impact, Some(1), "no impact after the last: stays");
    tl.step(&t, 3);
    let d = tl.since_impact(&t, &imp).unwrap();
    assert!((d - 3e-4).abs() < 1e-12, "{d}");
    tl.jump_impact(&t, &imp, false);
    assert_eq!(tl.selected_impact, Some(1), "back from after impact 2 is impact 2");
    tl.jump_impact(&t, &imp, false);
    assert_eq!(tl.selected_impact, Some(0));
}

#[test]
fn playback_speed_is_bounded_and_play_advances_by_speed_times_wall_time() {
    let (t, _) = times();
    let mut tl = Timeline::default();
    tl.set_speed(1e-9);
    assert_eq!(tl.speed, SPEEDS[0]);
    tl.set_speed(1e9);
    assert_eq!(tl.speed, 10.0);
    tl.set_speed(f64::NAN);
    assert_eq!(tl.speed, 10.0, "a NaN changes nothing");
    tl.set_speed(0.01);
    tl.change_speed(true);
    assert_eq!(tl.speed, 0.02);
    tl.change_speed(false);
    tl.change_speed(false);
    assert_eq!(tl.speed, 0.005);
    tl.set_speed(1e-3);
    tl.change_speed(false);
    assert_eq!(tl.speed, 1e-3, "the slowest stays");

    tl.set_speed(0.01);
    tl.toggle_play(&t);
    assert!(tl.playing);
    assert!(tl.advance(&t, 0.05));
    assert_eq!(tl.time(&t), Some(5e-4), "0.05 s of wall time at 1/100 is 0.5 ms");
    // To the end, where play stops.
    tl.advance(&t, 100.0);
    assert!(!tl.playing);
    assert_eq!(tl.cursor, t.len() - 1);
    // Play again starts over.
    tl.toggle_play(&t);
    assert_eq!(tl.cursor, 0);
}

#[test]
fn a_loop_range_wraps_playback() {
    let (t, _) = times();
    let mut tl = Timeline::default();
    tl.loop_s = Some((2e-3, 3e-3));
    tl.set_speed(0.01);
    tl.seek(&t, 2e-3);
    tl.toggle_play(&t);
    tl.advance(&t, 0.15); // 1.5 ms on: past the end, wrapped to 2.5 ms.
    assert!(tl.playing, "a loop does not stop");
    let now = tl.time(&t).unwrap();
    assert!((now - 2.5e-3).abs() < 1e-9, "{now}");
}

#[test]
fn edits_make_the_overrides_the_command_line_takes() {
    let model = koparka_testkit::load("krajewski2012_case_a.toml", &[]);
    let mut e = Edits::of(&model);
    assert!(e.overrides(&model, &[]).is_empty(), "nothing changed, nothing set");
    e.restitution = 0.6;
    e.strikes = Strikes::All;
    e.law = koparka_model::CylinderLaw::Linearized;
    e.dt_s = 5e-6;
    e.rate_scale[1].1 = 2.0;
    let o = e.overrides(&model, &["contact.restitution=0.9".into(), "simulation.duration_s=0.05".into()]);
    assert_eq!(
        o,
        [
            "simulation.duration_s=0.05",
            "contact.restitution=0.6",
            "contact.strikes=all",
            "machine.cylinder_law=linearized",
            "simulation.dt_s=5e-6",
            "drive.arm.rate_rad_per_s=[-1]",
        ]
    );
    // They load, and make the model asked for.
    let sets: Vec<&str> = o.iter().map(String::as_str).collect();
    let edited = koparka_testkit::load("krajewski2012_case_a.toml", &sets);
    assert_eq!(edited.contact.restitution, 0.6);
    assert_eq!(edited.contact.strikes, Strikes::All);
    assert_eq!(edited.machine.cylinder_law, koparka_model::CylinderLaw::Linearized);
    assert_eq!(edited.sim.dt_s, 5e-6);
    assert_eq!(edited.sim.duration_s, 0.05);
    assert_eq!(edited.drive[1].keyframes, vec![(0.0, -1.0)]);
    assert_eq!(Edits::of(&edited).restitution, 0.6);
    assert_eq!(
        edits::command_line(Path::new("scenes/a b.toml"), &["contact.restitution=0.6".into(), "drive.arm.rate_rad_per_s=[-1, 2]".into()]),
        "koparka run 'scenes/a b.toml' --set contact.restitution=0.6 --set 'drive.arm.rate_rad_per_s=[-1, 2]'"
    );
}

fn app(out: &Path) -> App {
    App::new(Options { overrides: Vec::new(), out: out.to_path_buf(), view: View::Side, recent_file: None }, None)
}

/// One frame of the UI at `time` with these keys pressed.
fn frame(ctx: &egui::Context, app: &mut App, time: f64, keys: &[Key]) {
    let mut out = ctx.run_ui(koparka_viewer::input::headless((1600.0, 900.0), time, keys), |ui| app.ui(ui));
    out.textures_delta.clear();
}

#[test]
fn keys_drive_the_timeline_in_the_ui() {
    let dir = koparka_testkit::tempdir("viewer-test-keys");
    let mut app = app(&dir);
    app.open(&example());
    assert!(app.message.as_ref().is_some_and(|m| !m.1), "{:?}", app.message);
    let ctx = egui::Context::default();
    frame(&ctx, &mut app, 0.0, &[]);
    let run = app.run().unwrap();
    let (times, post) = (run.times.clone(), run.index_at(PictureTime::Impact).unwrap());
    assert_eq!(app.timeline.cursor, 0);
    frame(&ctx, &mut app, 0.01, &[Key::CloseBracket]);
    assert_eq!(app.timeline.cursor, post, "] jumps to just after the first impact");
    frame(&ctx, &mut app, 0.02, &[Key::ArrowRight]);
    assert_eq!(app.timeline.cursor, post + 1);
    frame(&ctx, &mut app, 0.03, &[Key::ArrowLeft]);
    frame(&ctx, &mut app, 0.035, &[Key::ArrowLeft]);
    assert_eq!(app.timeline.cursor, post - 1, "the pre-impact state");
    assert_eq!(times[post - 1], times[post]);
    frame(&ctx, &mut app, 0.04, &[Key::Plus]);
    assert_eq!(app.timeline.speed, 0.02);
    frame(&ctx, &mut app, 0.05, &[Key::Minus]);
    frame(&ctx, &mut app, 0.055, &[Key::Minus]);
    assert_eq!(app.timeline.speed, 0.005);
    frame(&ctx, &mut app, 0.06, &[Key::Space]);
    assert!(app.timeline.playing);
    let t0 = app.timeline.time(&times).unwrap();
    frame(&ctx, &mut app, 0.16, &[]);
    let t1 = app.timeline.time(&times).unwrap();
    // 0.1 s of wall time at 1/200 is 0.5 ms, to within one recorded interval.
    let step = times[post + 2] - times[post + 1];
    assert!((t1 - t0 - 5e-4).abs() <= step + 1e-12, "{t0} → {t1}");
    frame(&ctx, &mut app, 0.17, &[Key::Space, Key::Num3]);
    assert!(!app.timeline.playing);
    assert_eq!(app.preset, View::Contact);
}

#[test]
fn a_rerun_from_the_edit_panel_is_recorded_with_its_overrides() {
    let dir = koparka_testkit::tempdir("viewer-test-rerun");
    let mut app = app(&dir);
    app.open(&example());
    let edits = app.edits.as_mut().unwrap();
    edits.restitution = 0.6;
    app.rerun();
    assert_eq!(app.runs.len(), 2);
    assert_eq!(app.active, 1);
    assert!(app.runs[0].overlay, "the first run stays, overlaid");
    let run = &mut app.runs[1];
    // The recording's own override stays; the edit follows it.
    assert_eq!(run.overrides, ["recording.interval_s=2e-4", "contact.restitution=0.6"]);
    assert_eq!(run.label, "krajewski2012_case_a (interval_s = 2e-4, k = 0.6)");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    while run.status == Status::Running && std::time::Instant::now() < deadline {
        run.poll();
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert_eq!(run.status, Status::Done);
    assert!(!run.impacts.is_empty());
    let rec = koparka_record::Recording::open(&run.recording).unwrap();
    assert_eq!(rec.overrides(), ["recording.interval_s=2e-4", "contact.restitution=0.6"]);
    assert_eq!(rec.states.len(), run.states.len(), "the viewer saw every state the file holds");
    assert!(rec.states == run.states, "and the same ones");
}

#[test]
fn a_file_that_is_neither_scene_nor_recording_is_refused_in_the_window() {
    let dir = koparka_testkit::tempdir("viewer-test-bad");
    let bad = dir.join("noise.bin");
    std::fs::write(&bad, [0u8, 159, 146, 150, 255, 1, 2, 3]).unwrap();
    let mut app = app(&dir);
    app.open(&bad);
    assert!(app.runs.is_empty());
    let (text, error) = app.message.clone().unwrap();
    assert!(error && text.contains("neither a scene"), "{text}");
    let broken = dir.join("broken.toml");
    std::fs::write(&broken, "title = 3\n[simulation\n").unwrap();
    app.open(&broken);
    let (text, error) = app.message.clone().unwrap();
    assert!(error && text.contains("broken.toml"), "{text}");
    // The UI still draws.
    frame(&egui::Context::default(), &mut app, 0.0, &[Key::Space]);
}

#[test]
fn a_recorded_run_gives_each_state_as_a_frame_with_its_impact() {
    let (rec, _) = Run::open(&example(), u64::MAX, || {}).unwrap();
    let i = rec.index_at(PictureTime::Impact).unwrap();
    let f = rec.frame(i).unwrap().unwrap();
    let c = f.contact.expect("the post-impact state carries its impact");
    assert!(c.impulse_n_s > 0.0);
    assert_eq!(rec.frame(rec.states.len()).unwrap(), None);
}

#[test]
fn a_large_recording_opens_at_once_from_its_index_and_fills_in() {
    let full = koparka_record::Recording::open(&example()).unwrap();
    // Every file is "large" here: it opens from its summary's indexes.
    let (mut run, warning) = Run::open(&example(), 0, || {}).unwrap();
    assert_eq!(warning, None);
    assert_eq!(run.status, Status::Loading);
    assert_eq!(run.states.len(), 1, "the first state, read through the chunk index");
    assert!(run.states[0] == full.states[0]);
    assert_eq!(run.model.name, "krajewski2012_case_a", "the scene, read through the attachment index");
    assert_eq!(run.overrides, ["recording.interval_s=2e-4"], "the metadata, through the metadata index");
    assert!(run.frame(0).unwrap().is_some(), "a frame to show at once");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while run.busy() && std::time::Instant::now() < deadline {
        run.poll();
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert_eq!(run.status, Status::Done);
    assert!(run.states == full.states);
    assert_eq!(run.impacts_s, full.impacts().iter().map(|e| e.t_s).collect::<Vec<_>>());
}

#[test]
fn a_cut_recording_is_read_whole_as_far_as_it_goes_instead() {
    let dir = koparka_testkit::tempdir("viewer-test-cut");
    // A recording of many chunks (every step), so that two thirds of it hold whole ones.
    let scene = koparka_testkit::scenes_dir().join("krajewski2012_case_a.toml");
    let sets = ["recording.interval_s=1e-5"];
    let model = koparka_testkit::load("krajewski2012_case_a.toml", &sets);
    let info = koparka_record::RecordInfo {
        scene_text: std::fs::read_to_string(&scene).unwrap(),
        scene_path: scene,
        overrides: sets.map(String::from).to_vec(),
    };
    let whole = dir.join("whole.mcap");
    koparka_record::run_recorded(&model, &info, &whole, &mut koparka_sim::NoObserver, None).unwrap();
    let bytes = std::fs::read(&whole).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    // No footer, so no index: read in the foreground, with the reader's warning.
    let (run, warning) = Run::open(&cut, 0, || {}).unwrap();
    assert_eq!(run.status, Status::Done);
    assert!(run.states.len() > 1);
    assert!(warning.is_some_and(|w| w.contains("incomplete")));
}

#[test]
fn the_gap_plot_reaches_zero_at_the_impact_on_a_recording() {
    // The committed example, as the viewer opens it: its gap to the face closes to the impact.
    let (run, _) = Run::open(&example(), koparka_viewer::runs::PREVIEW_ABOVE_BYTES, || {}).unwrap();
    let curves = koparka_plot::series::curves(&run.model, &run.states, koparka_plot::series::Quantity::Gap, 100_000);
    let [face] = &curves[..] else { panic!("one obstacle within the metre: {curves:?}") };
    assert_eq!(face.name, "face");
    let t_impact = run.impacts[0].t_s;
    let at_impact = face.points.iter().find(|p| (p[0] - t_impact).abs() < 1e-12).expect("a point at the impact");
    assert!(at_impact[1].abs() < 1e-6, "the gap is zero at the impact: {} mm", at_impact[1]);
    assert!(face.points[0][1] > 20.0, "and some 32 mm at the start: {} mm", face.points[0][1]);
}
