//! The viewer's frame time (`cargo bench --bench viewer`): its panels and plots laid out by egui while the committed example plays, and its 3D view drawn at the window's size, frame by frame, off-screen.

use std::path::Path;
use std::time::Instant;

use egui::Key;
use koparka_model::View;
use koparka_record::Recording;
use koparka_render::camera::Camera;
use koparka_render::meshes::Layers;
use koparka_render::{self as render, Renderer};
use koparka_viewer::app::{App, Options};

/// The window the viewer opens, and the 3D view's share of it (as its scripted screenshot lays them out).
const WINDOW: (f32, f32) = (1600.0, 900.0);
const VIEW: (u32, u32) = (848, 805);
const FRAMES: usize = 120;

fn median_ms(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    1e3 * v[v.len() / 2]
}

fn main() {
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/example_case_a.mcap");
    let out = std::env::temp_dir().join(format!("koparka-viewer-bench-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&out);
    let mut app = App::new(Options { overrides: Vec::new(), out: out.clone(), view: View::Side, recent_file: None }, None);
    app.open(&example);
    let ctx = egui::Context::default();
    // The panels with their default plots, the timeline playing (Space), one frame per 1/60 s of wall time.
    let mut panels = Vec::with_capacity(FRAMES);
    for k in 0..FRAMES + 10 {
        let keys: &[Key] = if k == 0 { &[Key::Space] } else { &[] };
        let input = koparka_viewer::input::headless(WINDOW, k as f64 / 60.0, keys);
        let t = Instant::now();
        let mut o = ctx.run_ui(input, |ui| app.ui(ui));
        o.textures_delta.clear();
        // The first frames build fonts and caches: not what a frame costs.
        if k >= 10 {
            panels.push(t.elapsed().as_secs_f64());
        }
    }
    // The 3D view: the same recording's frames drawn at the view's size.
    let rec = Recording::open(&example).unwrap_or_else(|e| panic!("{e}"));
    let model = rec.model().unwrap_or_else(|e| panic!("{e}"));
    let all: Vec<_> = rec.frames(&model).collect::<Result<_, _>>().unwrap_or_else(|e| panic!("{e}"));
    let mut renderer = Renderer::new().unwrap_or_else(|e| panic!("{e}"));
    let (w, h) = VIEW;
    let _ = renderer.picture(&model, &all[0], View::Side, None, w, h);
    let mut view = Vec::with_capacity(FRAMES);
    for f in all.iter().step_by((all.len() / FRAMES).max(1)).take(FRAMES) {
        let t = Instant::now();
        let camera = Camera::new(View::Side, f, w, h);
        let mesh = render::frame_mesh(&model, f, &camera, &Layers::default());
        renderer.draw(&mesh, &camera, w, h).unwrap_or_else(|e| panic!("{e}"));
        view.push(t.elapsed().as_secs_f64());
    }
    let (p, v) = (median_ms(panels), median_ms(view));
    println!("koparka viewer benchmark: {FRAMES} frames of the committed example playing, window {}×{}", WINDOW.0, WINDOW.1);
    println!("  panels and plots (egui layout, default plots):  {p:7.2} ms per frame (median)");
    println!("  3D view {w}×{h} on {} (draw and read back): {v:7.2} ms per frame (median)", renderer.adapter);
    println!("  frame time, both:                              {:7.2} ms = {:5.1} frames/s", p + v, 1e3 / (p + v));
    let _ = std::fs::remove_dir_all(&out);
}
