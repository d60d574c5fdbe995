//! Off-screen picture speed on whatever adapter wgpu picks (the software driver here): frames per second at 1280×720, split into building the meshes (what moves: the obstacles are built once and kept on the device), drawing + reading back, the caption, and PNG encoding (`cargo bench --bench render`).

use std::path::Path;
use std::time::Instant;

use koparka_model::View;
use koparka_record::Recording;
use koparka_render::camera::Camera;
use koparka_render::meshes::Layers;
use koparka_render::{self as render, Renderer, text};

fn main() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/example_case_a.mcap");
    let rec = Recording::open(&path).unwrap_or_else(|e| panic!("{e}"));
    let model = rec.model().unwrap_or_else(|e| panic!("{e}"));
    let all: Vec<_> = rec.frames(&model).collect::<Result<_, _>>().unwrap_or_else(|e| panic!("{e}"));
    let t = Instant::now();
    let mut renderer = Renderer::new().unwrap_or_else(|e| panic!("{e}"));
    let setup = t.elapsed().as_secs_f64();
    let (w, h) = (1280, 720);
    // Warm up the pipelines and the rasteriser's caches; this also puts the obstacles on the
    // device, where they stay for every frame after it.
    let t = Instant::now();
    let _ = renderer.picture(&model, &all[0], View::Side, None, w, h);
    let first = t.elapsed().as_secs_f64();
    let n = 60.min(all.len());
    let frames: Vec<_> = all.iter().step_by(all.len() / n).take(n).collect();

    let t = Instant::now();
    let scenes: Vec<_> = frames
        .iter()
        .map(|f| {
            let camera = Camera::new(View::Side, f, w, h);
            (render::frame_mesh(&model, f, &camera, &Layers::default()), camera)
        })
        .collect();
    let build = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let mut pictures: Vec<_> = scenes.iter().map(|(m, c)| renderer.draw(m, c, w, h).unwrap_or_else(|e| panic!("{e}"))).collect();
    let draw = t.elapsed().as_secs_f64();

    let t = Instant::now();
    for (p, f) in pictures.iter_mut().zip(&frames) {
        text::caption(p, &render::caption(&model, f, None));
        text::legend(p, "cylinder extension [mm]", "-2", "+2", koparka_record::style::diverging);
    }
    let overlay = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let mut bytes = 0;
    for p in &pictures {
        bytes += koparka_record::output::encode_png(p).unwrap_or_else(|e| panic!("{e}")).len();
    }
    let encode = t.elapsed().as_secs_f64();

    // As a picture sequence would be made: each frame's PNG encoded on another thread while the
    // next one is drawn.
    let t = Instant::now();
    let (tx, rx) = std::sync::mpsc::sync_channel::<image::RgbaImage>(2);
    let encoder = std::thread::spawn(move || {
        let mut n = 0usize;
        for p in rx {
            n += koparka_record::output::encode_png(&p).unwrap_or_else(|e| panic!("{e}")).len();
        }
        n
    });
    for ((m, c), f) in scenes.iter().zip(&frames) {
        let mut p = renderer.draw(m, c, w, h).unwrap_or_else(|e| panic!("{e}"));
        text::caption(&mut p, &render::caption(&model, f, None));
        text::legend(&mut p, "cylinder extension [mm]", "-2", "+2", koparka_record::style::diverging);
        let _ = tx.send(p);
    }
    drop(tx);
    let _ = encoder.join();
    let pipelined = t.elapsed().as_secs_f64() + build;

    let tris = scenes.iter().map(|(m, _)| m.moving.triangles() + renderer.obstacle_triangles()).sum::<usize>() / n;
    println!("koparka render benchmark: {n} side views of case a at {w}×{h} on {} (~{tris} triangles each)", renderer.adapter);
    println!("  the device set up (once a process): {:.0} ms; the first picture, its pipelines built: {:.0} ms", 1e3 * setup, 1e3 * first);
    let line = |what: &str, s: f64| println!("  {what:<28} {:>7.1} frames/s ({:.1} ms each)", n as f64 / s, 1e3 * s / n as f64);
    line("meshes:", build);
    line("draw + read back:", draw);
    line("caption + legend:", overlay);
    line("render (all above):", build + draw + overlay);
    line("PNG encoding:", encode);
    println!("  PNG size: {} kB each", bytes / n / 1024);
    line("together:", build + draw + overlay + encode);
    line("together, PNG on a thread:", pipelined);
}
