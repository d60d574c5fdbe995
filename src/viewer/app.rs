//! The viewer's window contents in egui: the 3D view drawn by the renderer, the timeline, plots, the run and edit panel, and the keys.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use egui::{Color32, Key, Pos2, Rect, Sense, Stroke, Ui, Vec2};
use egui_plot::{Legend, Line, LineStyle, Plot, VLine};
use parry3d_f64::glamx::glam::Vec3;

use super::browser::Browser;
use super::edits::{self, Edits};
use super::recent;
use super::runs::{Base, Run, Status};
use super::timeline::{SPEEDS, Timeline};
use crate::frame::Frame;
use crate::model::View;
use crate::model::{CylinderLaw, PictureTime, Strikes};
use crate::render::camera::{Adjust, Camera};
use crate::render::meshes::Layers;
use crate::render::{self, PICTURE_FORMAT, Renderer};
use crate::series::{self, Quantity};
use crate::style;

/// What the viewer was asked to do from the command line besides showing a file.
pub struct Options {
    /// `--set` overrides for a scene opened at the start.
    pub overrides: Vec<String>,
    /// Where runs made in the viewer are recorded.
    pub out: PathBuf,
    pub view: View,
    /// The recent-files list's file; `None` keeps no list (tests).
    pub recent_file: Option<PathBuf>,
}

/// The scripted screenshot: draw an instant, save the window, exit.
pub struct Script {
    pub output: PathBuf,
    pub at: PictureTime,
    stage: Stage,
}

#[derive(Clone, Debug, PartialEq)]
enum Stage {
    /// The run is still arriving.
    Waiting,
    /// The cursor is on the instant; frames left before the picture is asked for (layout settles).
    Posed(u32),
    Requested,
    /// No picture will come, and why: the window exits non-zero with it.
    Failed(String),
}

impl Script {
    pub fn new(output: PathBuf, at: PictureTime) -> Self {
        Self { output, at, stage: Stage::Waiting }
    }
}

/// A screenshot as the painter hands it back, and where it goes.
pub type Shot = (PathBuf, Arc<egui::ColorImage>);

/// The device the window draws with, and the 3D view's texture on it.
pub struct Gpu {
    state: egui_wgpu::RenderState,
    renderer: Renderer,
    target: Option<Target>,
}

struct Target {
    size: (u32, u32),
    view: wgpu::TextureView,
    id: egui::TextureId,
    drawn: Option<DrawKey>,
}

/// Everything a drawn 3D view depends on: it is drawn again only when this changes.
#[derive(Clone, Debug, PartialEq)]
struct DrawKey {
    run: usize,
    cursor: usize,
    states: usize,
    view: View,
    adjust: Adjust,
    layers: Layers,
}

impl Gpu {
    pub fn new(state: egui_wgpu::RenderState) -> Self {
        let adapter = render::adapter_name(&state.adapter);
        let renderer = Renderer::with_device(state.device.clone(), state.queue.clone(), adapter);
        Self { state, renderer, target: None }
    }

    pub fn adapter(&self) -> &str {
        &self.renderer.adapter
    }
}

/// The 3D view's texture, made again when the view's size changes.
fn ensure_target<'a>(state: &egui_wgpu::RenderState, slot: &'a mut Option<Target>, size: (u32, u32)) -> Option<&'a mut Target> {
    if slot.as_ref().is_none_or(|t| t.size != size) {
        let texture = state.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("3D view"),
            size: wgpu::Extent3d { width: size.0, height: size.1, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: PICTURE_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        });
        let view = texture.create_view(&Default::default());
        let mut egui_renderer = state.renderer.write();
        // egui takes texture bytes as sRGB-encoded, which is what the renderer writes.
        let id = match slot.take() {
            Some(old) => {
                egui_renderer.update_egui_texture_from_wgpu_texture(&state.device, &view, wgpu::FilterMode::Nearest, old.id);
                old.id
            }
            None => egui_renderer.register_native_texture(&state.device, &view, wgpu::FilterMode::Nearest),
        };
        *slot = Some(Target { size, view, id, drawn: None });
    }
    slot.as_mut()
}

pub struct App {
    pub runs: Vec<Run>,
    /// The run shown in the 3D view and on the timeline.
    pub active: usize,
    pub timeline: Timeline,
    /// The camera (the presets' keys and buttons, and the mouse's orbit, set it).
    pub preset: View,
    pub adjust: Adjust,
    pub layers: Layers,
    pub edits: Option<Edits>,
    /// Plots show time from each run's first impact.
    pub align_on_impact: bool,
    pub plots: Vec<Quantity>,
    pub options: Options,
    /// The last message for the status line, and whether it is an error.
    pub message: Option<(String, bool)>,
    pub recent: Vec<PathBuf>,
    pub script: Option<Script>,
    /// The 3D view's rectangle in window pixels (x, y, width, height), as last drawn.
    pub view_rect_px: Option<[u32; 4]>,
    /// A screenshot asked for by key or button: where it goes.
    pub screenshot_to: Option<PathBuf>,
    /// A finished screenshot handed back by the painter, and where it goes.
    pub shot: Arc<Mutex<Option<Shot>>>,
    pub gpu: Option<Gpu>,
    browser: Option<Browser>,
    wake: Option<egui::Context>,
    last_time: Option<f64>,
    screenshots: u32,
}

impl App {
    pub fn new(options: Options, script: Option<Script>) -> Self {
        let preset = options.view;
        let recent = recent::load(options.recent_file.as_deref());
        Self {
            runs: Vec::new(),
            active: 0,
            timeline: Timeline::default(),
            preset,
            adjust: Adjust::default(),
            layers: Layers::default(),
            edits: None,
            align_on_impact: false,
            plots: vec![Quantity::PhiDot, Quantity::CylinderForce, Quantity::CylinderExtension, Quantity::Energy],
            options,
            message: None,
            recent,
            script,
            view_rect_px: None,
            screenshot_to: None,
            shot: Default::default(),
            gpu: None,
            browser: None,
            wake: None,
            last_time: None,
            screenshots: 0,
        }
    }

    pub fn run(&self) -> Option<&Run> {
        self.runs.get(self.active)
    }

    fn say(&mut self, text: impl Into<String>, error: bool) {
        self.message = Some((text.into(), error));
    }

    fn waker(&self) -> impl Fn() + Send + 'static {
        let ctx = self.wake.clone();
        move || {
            if let Some(c) = &ctx {
                c.request_repaint();
            }
        }
    }

    fn adapter(&self) -> Option<String> {
        self.gpu.as_ref().map(|g| g.adapter().to_string())
    }

    /// Opens a scene (simulated live) or a recording, replacing what is shown.
    pub fn open(&mut self, path: &Path) {
        let result = match kind_of(path) {
            Ok(Kind::Scene) => {
                let overrides = if self.runs.is_empty() { self.options.overrides.clone() } else { Vec::new() };
                Base::from_file(path)
                    .and_then(|base| Run::simulate(base, overrides, &self.options.out, false, self.adapter(), self.waker()))
                    .map(|r| (r, None))
            }
            Ok(Kind::Recording) => Run::open(path, super::runs::PREVIEW_ABOVE_BYTES, self.waker()),
            Err(e) => Err(e),
        };
        match result {
            Ok((run, warning)) => {
                self.edits = Some(Edits::of(&run.model));
                self.runs = vec![run];
                self.active = 0;
                self.timeline = Timeline::default();
                self.adjust = Adjust::default();
                match warning {
                    Some(w) => self.say(format!("{}: {w}", path.display()), true),
                    None => self.say(format!("opened {}", path.display()), false),
                }
                self.recent = recent::add(self.options.recent_file.as_deref(), path);
            }
            Err(e) => self.say(e, true),
        }
    }

    /// A new live run of the active run's scene with the edit panel's values, shown over the others.
    pub fn rerun(&mut self) {
        let (Some(run), Some(edits)) = (self.run(), &self.edits) else {
            return;
        };
        let overrides = edits.overrides(&run.model, &run.overrides);
        let base = run.base.clone();
        match Run::simulate(base, overrides, &self.options.out, true, self.adapter(), self.waker()) {
            Ok(new) => {
                for r in &mut self.runs {
                    r.overlay = true;
                }
                self.say(format!("running {} → {}", new.label, new.recording.display()), false);
                self.runs.push(new);
                self.active = self.runs.len() - 1;
                self.timeline.cursor = 0;
            }
            Err(e) => self.say(e, true),
        }
    }

    /// Where a screenshot goes: next to the recordings, numbered.
    fn next_screenshot_path(&mut self) -> PathBuf {
        self.screenshots += 1;
        let name = self.run().map_or("koparka".to_string(), |r| r.model.name.clone());
        self.options.out.join(format!("{name}-screenshot-{}.png", self.screenshots))
    }

    /// One frame of the window.
    pub fn ui(&mut self, ui: &mut Ui) {
        let ctx = ui.ctx().clone();
        self.wake.get_or_insert_with(|| ctx.clone());
        let mut moved = false;
        for r in &mut self.runs {
            moved |= r.poll();
        }
        if let Some(run) = self.runs.get(self.active) {
            self.timeline.clamp(&run.times);
            if run.status == Status::Running && self.script.is_none() && !self.timeline.playing {
                // Follow a live run as its states arrive.
                self.timeline.cursor = run.times.len().saturating_sub(1);
            }
        }
        let now = ctx.input(|i| i.time);
        let wall = self.last_time.map_or(0.0, |t| now - t);
        self.last_time = Some(now);
        if let Some(run) = self.runs.get(self.active) {
            moved |= self.timeline.advance(&run.times, wall.min(0.1));
        }
        self.keys(&ctx);
        self.script_step(&ctx);

        egui::Panel::top("bar").show(ui, |ui| self.top_bar(ui));
        egui::Panel::bottom("timeline").show(ui, |ui| self.timeline_ui(ui));
        // Side panels in proportion to the window, so the 3D view keeps half of a small one.
        let width = ctx.content_rect().width();
        egui::Panel::left("run").resizable(true).default_size((0.2 * width).clamp(220.0, 340.0)).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| self.run_panel(ui));
        });
        egui::Panel::right("plots").resizable(true).default_size((0.26 * width).clamp(260.0, 440.0)).show(ui, |ui| self.plots_ui(ui));
        egui::CentralPanel::default().show(ui, |ui| self.view_3d(ui));
        self.browser_ui(&ctx);

        if let Some(path) = self.screenshot_to.take() {
            let shot = self.shot.clone();
            ctx.request_screenshot(move |image| {
                if let Ok(mut s) = shot.lock() {
                    *s = Some((path, image));
                }
            });
        }
        let live = self.runs.iter().any(Run::busy);
        if self.timeline.playing || moved || live || self.script.is_some() {
            ctx.request_repaint();
        }
    }

    fn keys(&mut self, ctx: &egui::Context) {
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        let Some(run) = self.runs.get(self.active) else {
            if ctx.input(|i| i.modifiers.command && i.key_pressed(Key::O)) {
                self.browser = Some(Browser::new());
            }
            return;
        };
        let (times, impacts) = (&run.times, &run.impacts_s);
        let tl = &mut self.timeline;
        ctx.input(|i| {
            let by = if i.modifiers.shift { 10 } else { 1 };
            if i.key_pressed(Key::Space) {
                tl.toggle_play(times);
            }
            if i.key_pressed(Key::ArrowRight) || i.key_pressed(Key::Period) {
                tl.step(times, by);
            }
            if i.key_pressed(Key::ArrowLeft) || i.key_pressed(Key::Comma) {
                tl.step(times, -by);
            }
            if i.key_pressed(Key::Home) {
                tl.step(times, -(times.len() as i64));
            }
            if i.key_pressed(Key::End) {
                tl.step(times, times.len() as i64);
            }
            if i.key_pressed(Key::CloseBracket) || i.key_pressed(Key::PageDown) {
                tl.jump_impact(times, impacts, true);
            }
            if i.key_pressed(Key::OpenBracket) || i.key_pressed(Key::PageUp) {
                tl.jump_impact(times, impacts, false);
            }
            if i.key_pressed(Key::Plus) || i.key_pressed(Key::Equals) {
                tl.change_speed(true);
            }
            if i.key_pressed(Key::Minus) {
                tl.change_speed(false);
            }
        });
        let pressed = |k: Key| ctx.input(|i| i.key_pressed(k) && !i.modifiers.command);
        if pressed(Key::Num1) {
            self.preset = View::Side;
            self.adjust = Adjust::default();
        }
        if pressed(Key::Num2) {
            self.preset = View::ORBIT;
            self.adjust = Adjust::default();
        }
        if pressed(Key::Num3) {
            self.preset = View::Contact;
            self.adjust = Adjust::default();
        }
        if pressed(Key::R) {
            self.adjust = Adjust::default();
        }
        if pressed(Key::F12) || pressed(Key::P) {
            self.screenshot_to = Some(self.next_screenshot_path());
        }
        if ctx.input(|i| i.modifiers.command && i.key_pressed(Key::O)) {
            self.browser = Some(Browser::new());
        }
    }

    /// The scripted screenshot's progress: wait for the run, pose, let the layout settle, ask.
    /// A file that does not open, a run that fails and an instant the run lacks end it.
    fn script_step(&mut self, ctx: &egui::Context) {
        let Some(script) = &mut self.script else {
            return;
        };
        ctx.request_repaint();
        let Some(run) = self.runs.get(self.active) else {
            if let Some((m, true)) = &self.message {
                script.stage = Stage::Failed(m.clone());
            }
            return;
        };
        match script.stage {
            Stage::Waiting if !run.busy() => {
                script.stage = match (&run.status, run.index_at(script.at)) {
                    (Status::Failed(e), _) => Stage::Failed(format!("the run failed: {e}")),
                    (_, None) => Stage::Failed(format!("{} has no impact to show; give --at a time in seconds", run.label)),
                    (_, Some(i)) => {
                        self.timeline.cursor = i;
                        self.timeline.playing = false;
                        self.timeline.selected_impact = (!run.impacts_s.is_empty()).then_some(0);
                        Stage::Posed(3)
                    }
                };
            }
            Stage::Posed(0) => {
                script.stage = Stage::Requested;
                self.screenshot_to = Some(script.output.clone());
            }
            Stage::Posed(n) => script.stage = Stage::Posed(n - 1),
            _ => {}
        }
    }

    /// Why the script can give no picture, once it knows; the window then exits non-zero.
    pub fn script_failed(&self) -> Option<String> {
        match &self.script.as_ref()?.stage {
            Stage::Failed(why) => Some(why.clone()),
            _ => None,
        }
    }

    fn top_bar(&mut self, ui: &mut Ui) {
        ui.horizontal_wrapped(|ui| {
            if ui.button("Open…").on_hover_text("Ctrl+O; or drop a .toml or .mcap file on the window").clicked() {
                self.browser = Some(Browser::new());
            }
            let mut chosen = None;
            ui.menu_button("Recent", |ui| {
                if self.recent.is_empty() {
                    ui.label("(none yet)");
                }
                for p in &self.recent {
                    if ui.button(p.display().to_string()).clicked() {
                        chosen = Some(p.clone());
                        ui.close();
                    }
                }
            });
            if let Some(p) = chosen {
                self.open(&p);
            }
            ui.separator();
            ui.label("camera:");
            for (name, preset, key) in [("side", View::Side, "1"), ("orbit", View::ORBIT, "2"), ("contact", View::Contact, "3")] {
                let on = std::mem::discriminant(&self.preset) == std::mem::discriminant(&preset);
                if ui.selectable_label(on, name).on_hover_text(format!("key {key}")).clicked() {
                    self.preset = preset;
                    self.adjust = Adjust::default();
                }
            }
            if ui.button("reset view").on_hover_text("R, or double-click the view").clicked() {
                self.adjust = Adjust::default();
            }
            ui.separator();
            ui.checkbox(&mut self.layers.trail, "trail");
            ui.checkbox(&mut self.layers.contact, "contact");
            ui.checkbox(&mut self.layers.cylinder_colours, "cylinder colours");
            ui.checkbox(&mut self.layers.obstacles, "obstacles");
            ui.checkbox(&mut self.layers.grid, "grid");
            ui.separator();
            if ui.button("Screenshot").on_hover_text("F12 or P: the window as PNG, next to the recordings").clicked() {
                self.screenshot_to = Some(self.next_screenshot_path());
            }
        });
    }

    fn timeline_ui(&mut self, ui: &mut Ui) {
        let Some(run) = self.runs.get(self.active) else {
            ui.label("Open a scene or a recording: Open…, Ctrl+O, or drop a file on the window.");
            return;
        };
        let (times, impacts) = (run.times.clone(), run.impacts_s.clone());
        let tl = &mut self.timeline;
        ui.horizontal(|ui| {
            if ui.button("|< impact").on_hover_text("previous impact ([ or Page Up)").clicked() {
                tl.jump_impact(&times, &impacts, false);
            }
            if ui.button("< step").on_hover_text("one state back (← or ,; Shift: ten)").clicked() {
                tl.step(&times, -1);
            }
            if ui.button(if tl.playing { "pause" } else { "play" }).on_hover_text("play / pause (Space)").clicked() {
                tl.toggle_play(&times);
            }
            if ui.button("step >").on_hover_text("one state on (→ or .; Shift: ten)").clicked() {
                tl.step(&times, 1);
            }
            if ui.button("impact >|").on_hover_text("next impact (] or Page Down)").clicked() {
                tl.jump_impact(&times, &impacts, true);
            }
            ui.separator();
            let speed = tl.speed;
            egui::ComboBox::from_id_salt("speed").selected_text(speed_name(speed)).show_ui(ui, |ui| {
                for s in SPEEDS {
                    if ui.selectable_label(s == speed, speed_name(s)).clicked() {
                        tl.set_speed(s);
                    }
                }
            });
            ui.label("speed (− +)");
            ui.separator();
            let mut looping = tl.loop_s.is_some();
            if ui.checkbox(&mut looping, "loop").changed() {
                tl.loop_s = looping.then(|| default_loop(&times, &impacts, tl.selected_impact));
            }
            if let Some((a, b)) = &mut tl.loop_s {
                ui.add(egui::DragValue::new(a).speed(1e-4).range(0.0..=*b).prefix("from ").suffix(" s").max_decimals(5));
                ui.add(egui::DragValue::new(b).speed(1e-4).range(*a..=f64::MAX).prefix("to ").suffix(" s").max_decimals(5));
            }
            ui.separator();
            if let Some(t) = tl.time(&times) {
                let mut text = format!("t = {t:.6} s  (state {} of {})", tl.cursor + 1, times.len());
                if let Some(d) = tl.since_impact(&times, &impacts) {
                    text += &format!("   {:+.4} ms from impact {}", d * 1e3, tl.selected_impact.map_or(0, |i| i + 1));
                }
                ui.monospace(text);
            }
        });
        scrub_bar(ui, tl, &times, &impacts);
    }

    fn run_panel(&mut self, ui: &mut Ui) {
        if let Some((text, error)) = &self.message {
            let colour = if *error { Color32::from_rgb(200, 40, 40) } else { ui.visuals().weak_text_color() };
            // Long paths are cut to the panel (whole on hover), so they do not widen it.
            ui.add(egui::Label::new(egui::RichText::new(text.as_str()).color(colour)).truncate()).on_hover_text(text.as_str());
            ui.separator();
        }
        if self.runs.is_empty() {
            ui.label("No run open.");
            return;
        }
        ui.heading("Runs");
        let mut remove = None;
        let several = self.runs.len() > 1;
        for (i, r) in self.runs.iter_mut().enumerate() {
            ui.horizontal(|ui| {
                if ui.radio(i == self.active, "").on_hover_text("show this run").clicked() {
                    self.active = i;
                }
                ui.checkbox(&mut r.overlay, "").on_hover_text("overlay in the plots");
                let status = match &r.status {
                    Status::Running => format!(" (running, {} states)", r.states.len()),
                    Status::Loading => " (reading…)".into(),
                    Status::Done => String::new(),
                    Status::Failed(_) => " (failed)".into(),
                };
                ui.add(egui::Label::new(format!("{}{status}", r.label)).truncate()).on_hover_text(r.recording.display().to_string());
                if several && ui.small_button("✖").on_hover_text("close this run").clicked() {
                    remove = Some(i);
                }
            });
            if let Status::Failed(e) = &r.status {
                ui.colored_label(Color32::from_rgb(200, 40, 40), e);
            }
        }
        if let Some(i) = remove.filter(|_| self.runs.len() > 1) {
            self.runs.remove(i);
            self.active = self.active.min(self.runs.len() - 1);
        }
        let Some(run) = self.runs.get(self.active) else {
            return;
        };
        ui.label("Repeat it on the command line:");
        ui.add(
            egui::TextEdit::multiline(&mut edits::command_line(&run.base.scene_path, &run.overrides))
                .font(egui::TextStyle::Monospace)
                .desired_rows(2),
        );
        let recorded = format!("recorded in {}", run.recording.display());
        ui.add(egui::Label::new(recorded.as_str()).truncate()).on_hover_text(recorded.as_str());
        ui.separator();
        self.edit_panel(ui);
        ui.separator();
        self.caption_ui(ui);
    }

    fn edit_panel(&mut self, ui: &mut Ui) {
        let Some(run) = self.runs.get(self.active) else {
            return;
        };
        let model = run.model.clone();
        let Some(e) = &mut self.edits else { return };
        ui.heading("Edit and run again");
        egui::Grid::new("edits").num_columns(2).show(ui, |ui| {
            ui.label("restitution k");
            ui.add(egui::Slider::new(&mut e.restitution, 0.0..=1.0).step_by(0.01));
            ui.end_row();
            ui.label("strikes");
            egui::ComboBox::from_id_salt("strikes").selected_text(e.strikes.name()).show_ui(ui, |ui| {
                for &v in Strikes::ALL {
                    ui.selectable_value(&mut e.strikes, v, v.name());
                }
            });
            ui.end_row();
            ui.label("cylinder law");
            egui::ComboBox::from_id_salt("law").selected_text(e.law.name()).show_ui(ui, |ui| {
                for &v in CylinderLaw::ALL {
                    ui.selectable_value(&mut e.law, v, v.name());
                }
            });
            ui.end_row();
            ui.label("time step [s]");
            ui.add(egui::DragValue::new(&mut e.dt_s).range(1e-8..=1e-3).speed(1e-7).custom_formatter(|v, _| format!("{v:e}")));
            ui.end_row();
            for (name, f) in &mut e.rate_scale {
                ui.label(format!("{name} drive rates ×"));
                ui.add(egui::Slider::new(f, 0.0..=3.0).step_by(0.05));
                ui.end_row();
            }
        });
        let changes = e.overrides(&model, &[]);
        let (run, reset) = ui
            .horizontal(|ui| (ui.add_enabled(!changes.is_empty(), egui::Button::new("Run")).clicked(), ui.button("Reset").clicked()))
            .inner;
        if reset {
            *e = Edits::of(&model);
        }
        if !changes.is_empty() {
            ui.small(format!("adds --set {}", changes.join(" --set ")));
        }
        if run {
            self.rerun();
        }
    }

    fn caption_ui(&mut self, ui: &mut Ui) {
        let Some(run) = self.runs.get(self.active) else {
            return;
        };
        let Ok(Some(frame)) = run.frame(self.timeline.cursor) else {
            return;
        };
        ui.heading("At the cursor");
        for line in render::caption(&run.model, &frame, run.impacts_s.first().copied()).iter().skip(1) {
            ui.small(line);
        }
        legend(ui);
    }

    fn plots_ui(&mut self, ui: &mut Ui) {
        ui.horizontal_wrapped(|ui| {
            ui.checkbox(&mut self.align_on_impact, "time from impact");
            for q in Quantity::ALL {
                let mut on = self.plots.contains(&q);
                if ui.checkbox(&mut on, short_name(q)).changed() {
                    if on {
                        self.plots.push(q);
                        self.plots.sort_by_key(|q| Quantity::ALL.iter().position(|a| a == q));
                    } else {
                        self.plots.retain(|p| *p != q);
                    }
                }
            }
        });
        let Some(active) = self.runs.get(self.active) else {
            return;
        };
        let shown: Vec<usize> = (0..self.runs.len()).filter(|&i| i == self.active || self.runs[i].overlay).collect();
        let offset = |r: &Run| {
            if self.align_on_impact { r.impacts_s.first().copied().unwrap_or(0.0) } else { 0.0 }
        };
        let cursor_t = self.timeline.time(&active.times).map(|t| t - offset(active));
        let n = self.plots.len().max(1) as f32;
        let height = ((ui.available_height() - 8.0 * n) / n).max(80.0);
        let mut seek = None;
        for q in self.plots.clone() {
            let plot = Plot::new(("plot", short_name(q)))
                .height(height)
                .legend(Legend::default())
                .x_axis_label(if self.align_on_impact { "t − t_impact [s]" } else { "t [s]" })
                .y_axis_label(q.label())
                .link_axis(egui::Id::unique("time axis"), [true, false])
                .link_cursor(egui::Id::unique("time cursor"), [true, false]);
            let response = plot.show(ui, |p| {
                for (k, &i) in shown.iter().enumerate() {
                    let r = &self.runs[i];
                    let dt = offset(r);
                    for (j, c) in series::curves(&r.model, &r.states, q, 1500).into_iter().enumerate() {
                        let pts: Vec<[f64; 2]> = c.points.iter().map(|&[t, v]| [t - dt, v]).collect();
                        let name = if shown.len() > 1 { format!("{} · {}", c.name, r.label) } else { c.name };
                        let style = [LineStyle::Solid, LineStyle::dashed_loose(), LineStyle::dotted_dense()][k % 3];
                        p.line(Line::new(name, pts).color(curve_colour(j)).style(style));
                    }
                    if i == self.active {
                        for &ti in &r.impacts_s {
                            p.vline(VLine::new("", ti - dt).color(Color32::from_rgba_unmultiplied(220, 40, 40, 90)));
                        }
                    }
                }
                if let Some(t) = cursor_t {
                    p.vline(VLine::new("", t).color(Color32::from_rgb(255, 190, 0)).width(1.5));
                }
                p.pointer_coordinate()
            });
            if response.response.clicked()
                && let Some(pt) = response.inner
            {
                seek = Some(pt.x + offset(active));
            }
        }
        if let Some(t) = seek {
            let times = active.times.clone();
            self.timeline.seek(&times, t);
            self.timeline.playing = false;
        }
    }

    fn view_3d(&mut self, ui: &mut Ui) {
        let ppp = ui.ctx().pixels_per_point();
        let avail = ui.available_rect_before_wrap();
        // Whole pixels, so the texture lands on the window pixel for pixel.
        let min = (avail.min.to_vec2() * ppp).round();
        let size_px = ((avail.size() * ppp).floor()).max(Vec2::splat(1.0));
        let rect = Rect::from_min_size(Pos2::new(min.x / ppp, min.y / ppp), size_px / ppp);
        let (w, h) = (size_px.x as u32, size_px.y as u32);
        let response = ui.allocate_rect(rect, Sense::click_and_drag());
        let frame = self.runs.get(self.active).map(|r| r.frame(self.timeline.cursor));
        let frame = match frame {
            None => return,
            Some(Err(e)) => {
                ui.painter().text(
                    rect.center(),
                    egui::Align2::CENTER_CENTER,
                    format!("cannot draw this state: {e}"),
                    egui::FontId::proportional(16.0),
                    Color32::RED,
                );
                return;
            }
            Some(Ok(None)) => {
                ui.painter().text(
                    rect.center(),
                    egui::Align2::CENTER_CENTER,
                    "waiting for the first state…",
                    egui::FontId::proportional(16.0),
                    ui.visuals().weak_text_color(),
                );
                return;
            }
            Some(Ok(Some(f))) => f,
        };
        self.mouse(&response, &frame, (w, h));
        let camera = Camera::adjusted(self.preset, &frame, w, h, self.adjust);
        let key = DrawKey {
            run: self.active,
            cursor: self.timeline.cursor,
            states: self.runs[self.active].states.len().min(self.timeline.cursor + 1),
            view: self.preset,
            adjust: self.adjust,
            layers: self.layers,
        };
        let model = &self.runs[self.active].model;
        let Some(Gpu { state, renderer, target }) = &mut self.gpu else {
            return;
        };
        let Some(target) = ensure_target(state, target, (w, h)) else {
            return;
        };
        if target.drawn.as_ref() != Some(&key) {
            let mesh = render::frame_mesh(model, &frame, &camera, &self.layers);
            if let Err(e) = renderer.draw_to(&mesh, &camera, &target.view, w, h) {
                self.message = Some((e.to_string(), true));
            }
            target.drawn = Some(key);
        }
        let id = target.id;
        ui.painter().image(id, rect, Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0)), Color32::WHITE);
        self.view_rect_px = Some([min.x as u32, min.y as u32, w, h]);
        if let Some(pos) = response.hover_pos().filter(|_| self.script.is_none())
            && let Some(text) = hover_text(&self.runs[self.active], self.timeline.cursor, &frame, &camera, rect, (w, h), pos)
        {
            egui::Tooltip::always_open(ui.ctx().clone(), ui.layer_id(), egui::Id::unique("hover"), egui::PopupAnchor::Pointer).show(|ui| {
                ui.label(text);
            });
        }
    }

    /// Orbit with the primary button (a side view turns into the orbit), pan with the secondary
    /// or middle button or Shift, zoom with the wheel or a pinch; double-click resets.
    fn mouse(&mut self, response: &egui::Response, frame: &Frame, (w, h): (u32, u32)) {
        if response.double_clicked() {
            self.adjust = Adjust::default();
        }
        let ctx = &response.ctx;
        let (shift, scroll, pinch) = ctx.input(|i| (i.modifiers.shift, i.smooth_scroll_delta.y, i.zoom_delta()));
        if response.hovered() {
            let factor = (scroll as f64 * 0.003).exp() * pinch as f64;
            if factor != 1.0 {
                self.adjust.zoom = (self.adjust.zoom * factor).clamp(0.05, 200.0);
            }
        }
        let d = response.drag_delta() * ctx.pixels_per_point();
        if d == Vec2::ZERO {
            return;
        }
        let panning = response.dragged_by(egui::PointerButton::Secondary) || response.dragged_by(egui::PointerButton::Middle) || shift;
        if panning {
            let camera = Camera::adjusted(self.preset, frame, w, h, self.adjust);
            // Metres per pixel at the point looked at.
            let m = (camera.max[0] - camera.min[0]).max(camera.max[1] - camera.min[1]) / w.max(h) as f64 / self.adjust.zoom;
            let (dx, dy) = (-(d.x as f64) * m, d.y as f64 * m);
            match self.preset {
                View::Orbit { azimuth_deg, elevation_deg, .. } => {
                    let (az, el) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
                    let right = [az.cos(), 0.0, -az.sin()];
                    let up = [-el.sin() * az.sin(), el.cos(), -el.sin() * az.cos()];
                    for k in 0..3 {
                        self.adjust.pan_m[k] += dx * right[k] + dy * up[k];
                    }
                }
                _ => {
                    self.adjust.pan_m[0] += dx;
                    self.adjust.pan_m[1] += dy;
                }
            }
        } else if response.dragged_by(egui::PointerButton::Primary) {
            let (az, el, distance_m) = match self.preset {
                View::Orbit { azimuth_deg, elevation_deg, distance_m } => (azimuth_deg, elevation_deg, distance_m),
                _ => (0.0, 0.0, None),
            };
            self.preset =
                View::Orbit { azimuth_deg: az - 0.4 * d.x as f64, elevation_deg: (el + 0.4 * d.y as f64).clamp(-89.0, 89.0), distance_m };
        }
    }

    fn browser_ui(&mut self, ctx: &egui::Context) {
        let Some(b) = &mut self.browser else { return };
        let mut open = true;
        let chosen = b.show(ctx, &mut open);
        if !open {
            self.browser = None;
        }
        if let Some(p) = chosen {
            self.browser = None;
            self.open(&p);
        }
    }

    /// Files dropped on the window: the first is opened.
    pub fn dropped(&mut self, path: PathBuf) {
        self.open(&path);
    }
}

enum Kind {
    Scene,
    Recording,
}

/// A scene or a recording, by its first bytes (the MCAP magic), whatever its name.
fn kind_of(path: &Path) -> Result<Kind, String> {
    use std::io::Read;
    let mut head = [0u8; 8];
    let n = std::fs::File::open(path).and_then(|mut f| f.read(&mut head)).map_err(|e| format!("cannot open {}: {e}", path.display()))?;
    if head[..n].starts_with(b"\x89MCAP") {
        return Ok(Kind::Recording);
    }
    if path.extension().is_some_and(|e| e == "toml") || std::str::from_utf8(&head[..n]).is_ok() {
        return Ok(Kind::Scene);
    }
    Err(format!("{} is neither a scene (.toml) nor a recording (.mcap)", path.display()))
}

fn speed_name(s: f64) -> String {
    if s >= 1.0 { format!("{s}×") } else { format!("1/{}×", (1.0 / s).round()) }
}

fn short_name(q: Quantity) -> &'static str {
    match q {
        Quantity::PhiDot => "dφ/dt",
        Quantity::Phi => "φ",
        Quantity::CylinderForce => "forces",
        Quantity::CylinderExtension => "extensions",
        Quantity::Energy => "energy",
    }
}

fn curve_colour(j: usize) -> Color32 {
    const C: [Color32; 8] = [
        Color32::from_rgb(31, 119, 180),
        Color32::from_rgb(255, 127, 14),
        Color32::from_rgb(44, 160, 44),
        Color32::from_rgb(214, 39, 40),
        Color32::from_rgb(148, 103, 189),
        Color32::from_rgb(140, 86, 75),
        Color32::from_rgb(227, 119, 194),
        Color32::from_rgb(127, 127, 127),
    ];
    C[j % C.len()]
}

/// A loop round the selected impact (1 ms before to 4 ms after), or the whole run.
fn default_loop(times: &[f64], impacts: &[f64], selected: Option<usize>) -> (f64, f64) {
    let (first, last) = (times.first().copied().unwrap_or(0.0), times.last().copied().unwrap_or(0.0));
    match selected.or((!impacts.is_empty()).then_some(0)).and_then(|i| impacts.get(i)) {
        Some(&t) => ((t - 1e-3).max(first), (t + 4e-3).min(last)),
        None => (first, last),
    }
}

/// The scrub bar: the run's span with its impacts marked (red), the loop range shaded and the
/// cursor; click or drag to move the cursor.
fn scrub_bar(ui: &mut Ui, tl: &mut Timeline, times: &[f64], impacts: &[f64]) {
    let (rect, response) = ui.allocate_exact_size(Vec2::new(ui.available_width(), 26.0), Sense::click_and_drag());
    let (Some(&t0), Some(&t1)) = (times.first(), times.last()) else {
        return;
    };
    let span = (t1 - t0).max(1e-12);
    let x_of = |t: f64| rect.left() + ((t - t0) / span) as f32 * rect.width();
    let p = ui.painter();
    p.rect_filled(rect, 3.0, ui.visuals().extreme_bg_color);
    if let Some((a, b)) = tl.loop_s {
        p.rect_filled(Rect::from_x_y_ranges(x_of(a)..=x_of(b), rect.y_range()), 0.0, Color32::from_rgba_unmultiplied(60, 120, 220, 50));
    }
    for &ti in impacts {
        let x = x_of(ti);
        p.line_segment([Pos2::new(x, rect.top()), Pos2::new(x, rect.bottom())], Stroke::new(2.0, Color32::from_rgb(210, 40, 40)));
    }
    if let Some(t) = tl.time(times) {
        let x = x_of(t);
        p.line_segment(
            [Pos2::new(x, rect.top() - 2.0), Pos2::new(x, rect.bottom() + 2.0)],
            Stroke::new(3.0, ui.visuals().strong_text_color()),
        );
    }
    if (response.clicked() || response.dragged())
        && let Some(pos) = response.interact_pointer_pos()
    {
        let t = t0 + ((pos.x - rect.left()) / rect.width()).clamp(0.0, 1.0) as f64 * span;
        tl.playing = false;
        // Snap to an impact within 4 pixels, so its post-impact state is easy to hit.
        let snap = impacts.iter().copied().find(|&ti| (x_of(ti) - pos.x).abs() < 4.0);
        match snap {
            Some(ti) => {
                let i = impacts.iter().position(|&x| x == ti).unwrap_or(0);
                tl.to_impact(times, impacts, i);
            }
            None => tl.seek(times, t),
        }
    }
    response.on_hover_text("click or drag to move; impacts in red");
}

/// The cylinders' colour legend, as the renderer colours them.
fn legend(ui: &mut Ui) {
    ui.small("cylinder extension [mm]");
    let (rect, _) = ui.allocate_exact_size(Vec2::new(200.0, 14.0), Sense::hover());
    let n = 50;
    for i in 0..n {
        let x = -1.0 + 2.0 * (i as f64 + 0.5) / n as f64;
        let [r, g, b] = style::srgb8(style::diverging(x));
        let w = rect.width() / n as f32;
        ui.painter().rect_filled(
            Rect::from_min_size(Pos2::new(rect.left() + i as f32 * w, rect.top()), Vec2::new(w + 0.5, rect.height())),
            0.0,
            Color32::from_rgb(r, g, b),
        );
    }
    let mm = style::EXTENSION_SCALE_M * 1e3;
    ui.horizontal(|ui| {
        ui.small(format!("−{mm}"));
        ui.add_space(80.0);
        ui.small("0");
        ui.add_space(80.0);
        ui.small(format!("+{mm}"));
    });
}

/// What is under the pointer: a link or a cylinder within 8 pixels, with its values.
fn hover_text(run: &Run, cursor: usize, frame: &Frame, camera: &Camera, rect: Rect, (w, h): (u32, u32), pos: Pos2) -> Option<String> {
    let s = run.states.get(cursor)?;
    let to_screen = |p: [f64; 3]| {
        let q = camera.project(Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32), w, h);
        Pos2::new(rect.left() + q[0] * rect.width() / w as f32, rect.top() + q[1] * rect.height() / h as f32)
    };
    let dist = |a: Pos2, b: Pos2| {
        let ab = b - a;
        let t = ((pos - a).dot(ab) / ab.length_sq().max(1e-9)).clamp(0.0, 1.0);
        (a + ab * t - pos).length()
    };
    let mut best: Option<(f32, String)> = None;
    let mut offer = |d: f32, text: String| {
        if d < 8.0 && best.as_ref().is_none_or(|(b, _)| d < *b) {
            best = Some((d, text));
        }
    };
    for (i, c) in frame.cylinders.iter().enumerate() {
        let Some(c) = c else { continue };
        let name = &frame.links[i].name;
        let rate = s.cylinder_extension_rate_m_per_s.get(i).copied().unwrap_or(0.0);
        offer(
            dist(to_screen(c.parent_end_m), to_screen(c.child_end_m)) - 2.0,
            format!(
                "{name} cylinder\nforce {:+.2} kN (+ pulls)\nextension {:+.4} mm\nextension rate {:+.4} m/s",
                c.force_n / 1e3,
                c.extension_m * 1e3,
                rate
            ),
        );
    }
    for (i, l) in frame.links.iter().enumerate() {
        let v = |x: &Vec<f64>| x.get(i).copied().unwrap_or(0.0);
        offer(
            dist(to_screen(l.origin()), to_screen(l.tip())),
            format!(
                "{}\nworking angle a = {:.4}°\ndeflection φ = {:+.4} mrad\ndeflection rate dφ/dt = {:+.5} rad/s\nangle rate dq/dt = {:+.5} rad/s",
                l.name,
                v(&s.a_rad).to_degrees(),
                v(&s.phi_rad) * 1e3,
                v(&s.phidot_rad_per_s),
                v(&s.qd_rad_per_s)
            ),
        );
    }
    best.map(|(_, t)| t)
}
