//! The viewer's state: the runs shown, the timeline, the camera and layers, the open files; opening a scene or a recording, running it again with edits, and the frame that lays out the panels (`panels`), reads the keys and mouse (`input`), draws the 3D view (`view3d`) and steps the scripted screenshot (`script`).

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use egui::Ui;

use super::browser::Browser;
use super::edits::Edits;
use super::recent;
use super::runs::{Base, Run, Status};
use super::timeline::Timeline;
use koparka_model::View;
use koparka_plot::series::Quantity;
use koparka_render::camera::Adjust;
use koparka_render::meshes::Layers;

pub use super::script::Script;
pub use super::view3d::Gpu;

/// What the viewer was asked to do from the command line besides showing a file.
pub struct Options {
    /// `--set` overrides for a scene opened at the start.
    pub overrides: Vec<String>,
    /// Where runs made in the viewer are recorded.
    pub out: PathBuf,
    /// The 3D view's camera to start with.
    pub view: View,
    /// The recent-files list's file; `None` keeps no list (tests).
    pub recent_file: Option<PathBuf>,
}

/// A screenshot as the painter hands it back, and where it goes.
pub type Shot = (PathBuf, Arc<egui::ColorImage>);

/// Everything the window shows and remembers between frames.
pub struct App {
    /// The runs shown: the one opened, then each re-run, in order.
    pub runs: Vec<Run>,
    /// The run shown in the 3D view and on the timeline.
    pub active: usize,
    /// Where in the active run the view is: the cursor, playback, the loop.
    pub timeline: Timeline,
    /// The camera (the presets' keys and buttons, and the mouse's orbit, set it).
    pub preset: View,
    /// The mouse's zoom and pan of that camera.
    pub adjust: Adjust,
    /// What the 3D view draws: the layers' toggles.
    pub layers: Layers,
    /// The edit panel's values for a re-run; `None` until a run is open.
    pub edits: Option<Edits>,
    /// Plots show time from each run's first impact.
    pub align_on_impact: bool,
    /// The quantities plotted, in order.
    pub plots: Vec<Quantity>,
    /// What the command line asked for.
    pub options: Options,
    /// The last message for the status line, and whether it is an error.
    pub message: Option<(String, bool)>,
    /// Recently opened files, newest first.
    pub recent: Vec<PathBuf>,
    /// The scripted screenshot (`--screenshot`), if one was asked for.
    pub script: Option<Script>,
    /// The 3D view's rectangle in window pixels (x, y, width, height), as last drawn.
    pub view_rect_px: Option<[u32; 4]>,
    /// A screenshot asked for by key or button: where it goes.
    pub screenshot_to: Option<PathBuf>,
    /// A finished screenshot handed back by the painter, and where it goes.
    pub shot: Arc<Mutex<Option<Shot>>>,
    /// The window's device and the 3D view's texture on it; `None` without a device (headless).
    pub gpu: Option<Gpu>,
    pub(super) browser: Option<Browser>,
    wake: Option<egui::Context>,
    last_time: Option<f64>,
    screenshots: u32,
}

impl App {
    /// Nothing open yet: the camera `options` asks for, the default plots and layers, and the
    /// recent files from its list.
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
            plots: vec![Quantity::PhiDot, Quantity::CylinderForce, Quantity::CylinderExtension, Quantity::Energy, Quantity::Gap],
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

    /// The active run, if one is open.
    pub fn run(&self) -> Option<&Run> {
        self.runs.get(self.active)
    }

    pub(super) fn say(&mut self, text: impl Into<String>, error: bool) {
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

    /// Opens a scene (simulated live) or a recording, replacing what is shown.
    pub fn open(&mut self, path: &Path) {
        let result = match kind_of(path) {
            Ok(Kind::Scene) => {
                let overrides = if self.runs.is_empty() { self.options.overrides.clone() } else { Vec::new() };
                Base::from_file(path)
                    .and_then(|base| Run::simulate(base, overrides, &self.options.out, false, self.waker()))
                    .map(|r| (r, None))
            }
            Ok(Kind::Recording) => Run::open(path, super::runs::PREVIEW_ABOVE_BYTES, self.waker()),
            Err(e) => Err(e),
        };
        match result {
            Ok((run, warning)) => {
                self.edits = Some(Edits::of(&run.model));
                // A machine on an undercarriage: its heave, roll, pitch and support forces are plotted too.
                let base = [Quantity::Heave, Quantity::RollPitch, Quantity::SupportForce];
                if run.model.machine.base.is_some() {
                    for q in base {
                        if !self.plots.contains(&q) {
                            self.plots.push(q);
                        }
                    }
                }
                // Oil columns: their pressures are plotted too.
                if run.model.machine.any_hydraulic() && !self.plots.contains(&Quantity::Pressure) {
                    self.plots.push(Quantity::Pressure);
                }
                self.plots.retain(|q| q.applies_to(&run.model));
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
        match Run::simulate(base, overrides, &self.options.out, true, self.waker()) {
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
    pub(super) fn next_screenshot_path(&mut self) -> PathBuf {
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
