//! Off-screen picture speed on whatever adapter wgpu picks (the software driver here): frames per second at 1280×720, drawing and PNG encoding apart (`cargo bench --bench render`).

use std::path::Path;
use std::time::Instant;

use koparka::record::Recording;
use koparka::render::{Renderer, View};

fn main() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/example_case_a.mcap");
    let rec = Recording::open(&path).unwrap_or_else(|e| panic!("{e}"));
    let model = rec.model().unwrap_or_else(|e| panic!("{e}"));
    let frames: Vec<_> = rec.frames(&model).collect::<Result<_, _>>().unwrap_or_else(|e| panic!("{e}"));
    let renderer = Renderer::new().unwrap_or_else(|e| panic!("{e}"));
    let (w, h) = (1280, 720);
    // Warm up the pipeline and the rasteriser's caches.
    let _ = renderer.picture(&model, &frames[0], View::Side, None, w, h);
    let n = 60.min(frames.len());
    let step = frames.len() / n;
    let mut pictures = Vec::with_capacity(n);
    let t = Instant::now();
    for f in frames.iter().step_by(step).take(n) {
        pictures.push(renderer.picture(&model, f, View::Side, None, w, h).unwrap_or_else(|e| panic!("{e}")));
    }
    let draw = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let mut bytes = 0;
    for p in &pictures {
        let mut out = std::io::Cursor::new(Vec::new());
        p.write_to(&mut out, image::ImageFormat::Png).unwrap_or_else(|e| panic!("{e}"));
        bytes += out.get_ref().len();
    }
    let encode = t.elapsed().as_secs_f64();
    println!("koparka render benchmark: {n} side views of case a at {w}×{h} on {}", renderer.adapter);
    println!("  draw + read back: {:>6.1} frames/s ({:.1} ms each)", n as f64 / draw, 1e3 * draw / n as f64);
    println!("  PNG encoding:     {:>6.1} frames/s ({:.1} ms each, {} kB each)", n as f64 / encode, 1e3 * encode / n as f64, bytes / n / 1024);
    println!("  together:         {:>6.1} frames/s", n as f64 / (draw + encode));
}
