//! The window: winit's event loop, egui's input and painter on wgpu, repaints when the UI or a live run asks, screenshots saved as PNG.

use std::num::NonZeroU32;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::anyhow;
use egui::{ViewportCommand, ViewportId};
use egui_wgpu::winit::Painter;
use winit::application::ApplicationHandler;
use winit::dpi::PhysicalSize;
use winit::event::{StartCause, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoopProxy};
use winit::window::{Window, WindowId};

use super::app::{App, Gpu};

/// A scripted screenshot that has not come within this long has failed.
const SCRIPT_TIMEOUT: Duration = Duration::from_secs(300);

/// Wakes the event loop: egui asked for a repaint (from this thread or the simulation's).
pub struct Repaint(pub Duration);

pub struct Shell {
    app: App,
    ctx: egui::Context,
    size: (u32, u32),
    initial: Option<PathBuf>,
    window: Option<Arc<Window>>,
    input: Option<egui_winit::State>,
    painter: Option<Painter>,
    display: winit::event_loop::OwnedDisplayHandle,
    next_repaint: Option<Instant>,
    started: Instant,
    verbose: bool,
    /// Why the viewer stopped, when it was not the person closing it.
    pub error: Option<anyhow::Error>,
}

impl Shell {
    pub fn new(
        app: App,
        size: (u32, u32),
        initial: Option<PathBuf>,
        verbose: bool,
        proxy: EventLoopProxy<Repaint>,
        display: winit::event_loop::OwnedDisplayHandle,
    ) -> Self {
        let ctx = egui::Context::default();
        ctx.set_request_repaint_callback(move |info| {
            let _ = proxy.send_event(Repaint(info.delay));
        });
        Self {
            app,
            ctx,
            size,
            initial,
            window: None,
            input: None,
            painter: None,
            display,
            next_repaint: None,
            started: Instant::now(),
            verbose,
            error: None,
        }
    }

    fn fail(&mut self, el: &ActiveEventLoop, e: anyhow::Error) {
        self.error = Some(e);
        el.exit();
    }

    fn start(&mut self, el: &ActiveEventLoop) -> anyhow::Result<()> {
        let attrs = Window::default_attributes().with_title("koparka").with_inner_size(PhysicalSize::new(self.size.0, self.size.1));
        let window = Arc::new(el.create_window(attrs).map_err(|e| anyhow!("cannot open a window: {e}"))?);
        let config = egui_wgpu::WgpuConfiguration {
            wgpu_setup: egui_wgpu::WgpuSetup::from_display_handle(self.display.clone()),
            ..Default::default()
        };
        // No dithering and no MSAA of egui's own: the 3D view is shown pixel for pixel as drawn.
        let options = egui_wgpu::RendererOptions {
            msaa_samples: 1,
            depth_stencil_format: None,
            dithering: false,
            predictable_texture_filtering: false,
        };
        let mut painter = pollster::block_on(Painter::new(self.ctx.clone(), config, false, options));
        pollster::block_on(painter.set_window(ViewportId::ROOT, Some(window.clone()))).map_err(|e| {
            anyhow!(
                "no graphics adapter can draw into the window ({e}); install Mesa's software driver (Debian: `apt-get install mesa-vulkan-drivers libvulkan1 libegl1 libegl-mesa0 libgl1-mesa-dri`) or check WGPU_BACKEND"
            )
        })?;
        let input = egui_winit::State::new(
            self.ctx.clone(),
            ViewportId::ROOT,
            &window,
            Some(window.scale_factor() as f32),
            None,
            painter.max_texture_side(),
        );
        self.app.gpu = painter.render_state().map(Gpu::new);
        if let Some(g) = self.app.gpu.as_ref().filter(|_| self.verbose) {
            eprintln!("adapter: {}", g.adapter());
        }
        self.window = Some(window.clone());
        self.input = Some(input);
        self.painter = Some(painter);
        if let Some(p) = self.initial.take() {
            self.app.open(&p);
        }
        window.request_redraw();
        Ok(())
    }

    fn paint(&mut self, el: &ActiveEventLoop) {
        let (Some(window), Some(input), Some(painter)) = (&self.window, &mut self.input, &mut self.painter) else {
            return;
        };
        let raw = input.take_egui_input(window);
        let app = &mut self.app;
        let out = self.ctx.run_ui(raw, |ui| app.ui(ui));
        let egui::FullOutput { platform_output, mut textures_delta, shapes, pixels_per_point, viewport_output } = out;
        input.handle_platform_output(window, platform_output);
        let primitives = self.ctx.tessellate(shapes, pixels_per_point);
        let mut captures = Vec::new();
        if let Some(v) = viewport_output.get(&ViewportId::ROOT) {
            for c in &v.commands {
                if let ViewportCommand::Screenshot(cb) = c {
                    captures.push(cb.clone());
                }
            }
            if v.repaint_delay.is_zero() {
                window.request_redraw();
            }
        }
        painter.paint_and_update_textures(
            ViewportId::ROOT,
            pixels_per_point,
            [0.0, 0.0, 0.0, 1.0],
            &primitives,
            &mut textures_delta,
            captures,
            window,
        );
        self.after_paint(el);
    }

    /// Saves a finished screenshot; ends a scripted run when its picture is saved or cannot come.
    fn after_paint(&mut self, el: &ActiveEventLoop) {
        let shot = self.app.shot.lock().ok().and_then(|mut s| s.take());
        if let Some((path, image)) = shot {
            match save(&path, &image) {
                Ok(()) => {
                    let [x, y, w, h] = self.app.view_rect_px.unwrap_or_default();
                    let t = self.app.run().and_then(|r| self.app.timeline.time(&r.times)).unwrap_or(0.0);
                    println!(
                        "{}: {}×{} window, 3D view at {x},{y} size {w}×{h}, t = {t:.6} s",
                        path.display(),
                        image.size[0],
                        image.size[1]
                    );
                    if self.app.script.is_some() {
                        el.exit();
                    } else {
                        self.app.message = Some((format!("saved {}", path.display()), false));
                    }
                }
                Err(e) => {
                    if self.app.script.is_some() {
                        return self.fail(el, e);
                    }
                    self.app.message = Some((e.to_string(), true));
                }
            }
        }
        if self.app.script.is_some() {
            if let Some(e) = self.app.script_failed() {
                return self.fail(el, anyhow!(e));
            }
            if self.started.elapsed() > SCRIPT_TIMEOUT {
                self.fail(el, anyhow!("no picture within {} s", SCRIPT_TIMEOUT.as_secs()));
            }
        }
    }
}

/// The window's pixels as PNG, whole or not at all.
fn save(path: &std::path::Path, image: &egui::ColorImage) -> anyhow::Result<()> {
    let [w, h] = image.size;
    let bytes: Vec<u8> = image.pixels.iter().flat_map(|c| c.to_srgba_unmultiplied()).collect();
    let img = image::RgbaImage::from_raw(w as u32, h as u32, bytes).ok_or_else(|| anyhow!("the screenshot came back short"))?;
    koparka_record::output::save_png(&img, path, &[])?;
    Ok(())
}

impl ApplicationHandler<Repaint> for Shell {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.window.is_none()
            && let Err(e) = self.start(el)
        {
            self.fail(el, e);
        }
    }

    fn new_events(&mut self, _el: &ActiveEventLoop, cause: StartCause) {
        if let StartCause::ResumeTimeReached { .. } = cause
            && let Some(w) = &self.window
        {
            w.request_redraw();
        }
    }

    fn user_event(&mut self, _el: &ActiveEventLoop, Repaint(delay): Repaint) {
        let at = Instant::now() + delay;
        if delay.is_zero() {
            if let Some(w) = &self.window {
                w.request_redraw();
            }
        } else if self.next_repaint.is_none_or(|n| at < n) {
            self.next_repaint = Some(at);
        }
    }

    fn about_to_wait(&mut self, el: &ActiveEventLoop) {
        match self.next_repaint {
            Some(at) if at <= Instant::now() => {
                self.next_repaint = None;
                if let Some(w) = &self.window {
                    w.request_redraw();
                }
                el.set_control_flow(ControlFlow::Wait);
            }
            Some(at) => el.set_control_flow(ControlFlow::WaitUntil(at)),
            None => el.set_control_flow(ControlFlow::Wait),
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let (Some(window), Some(input)) = (&self.window, &mut self.input) else {
            return;
        };
        let response = input.on_window_event(window, &event);
        match event {
            WindowEvent::CloseRequested => el.exit(),
            WindowEvent::Resized(size) => {
                if let (Some(p), Some(w), Some(h)) = (&mut self.painter, NonZeroU32::new(size.width), NonZeroU32::new(size.height)) {
                    p.on_window_resized(ViewportId::ROOT, w, h);
                }
            }
            WindowEvent::DroppedFile(path) => self.app.dropped(path),
            WindowEvent::RedrawRequested => return self.paint(el),
            _ => {}
        }
        if response.repaint
            && let Some(w) = &self.window
        {
            w.request_redraw();
        }
    }
}
