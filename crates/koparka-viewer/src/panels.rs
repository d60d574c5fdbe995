//! The viewer's panels in egui: the top bar, the timeline and its scrub bar, the run and edit panel with the caption and legend, the plots, the open-file window, and the 3D view's hover text.

use egui::{Color32, Pos2, Rect, Sense, Stroke, Ui, Vec2};
use egui_plot::{Legend, Line, LineStyle, Plot, VLine};
use parry3d_f64::glamx::glam::Vec3;

use super::app::App;
use super::browser::Browser;
use super::edits::{self, Edits};
use super::runs::{Run, Status};
use super::timeline::{SPEEDS, Timeline};
use koparka_model::View;
use koparka_model::units::{fixed, signed};
use koparka_model::{CylinderLaw, Strikes};
use koparka_plot::series::{self, Quantity};
use koparka_record::frame::Frame;
use koparka_record::style;
use koparka_render as render;
use koparka_render::camera::{Adjust, Camera};

impl App {
    pub(super) fn top_bar(&mut self, ui: &mut Ui) {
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
            ui.checkbox(&mut self.layers.wireframe, "wireframe");
            ui.separator();
            if ui.button("Screenshot").on_hover_text("F12 or P: the window as PNG, next to the recordings").clicked() {
                self.screenshot_to = Some(self.next_screenshot_path());
            }
        });
    }

    pub(super) fn timeline_ui(&mut self, ui: &mut Ui) {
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
                    text += &format!("   {} ms from impact {}", signed(d * 1e3, 4), tl.selected_impact.map_or(0, |i| i + 1));
                }
                ui.monospace(text);
            }
        });
        scrub_bar(ui, tl, &times, &impacts);
    }

    pub(super) fn run_panel(&mut self, ui: &mut Ui) {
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
        legend(ui, frame.cylinders.iter().flatten().any(|c| c.p_cap_pa.is_some()));
    }

    pub(super) fn plots_ui(&mut self, ui: &mut Ui) {
        ui.horizontal_wrapped(|ui| {
            ui.checkbox(&mut self.align_on_impact, "time from impact");
            let model = self.runs.get(self.active).map(|r| &r.model);
            // The undercarriage's plots only for a machine that has one, the pressures for one on oil columns.
            for q in Quantity::ALL.into_iter().filter(|q| model.is_some_and(|m| q.applies_to(m))) {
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

    pub(super) fn browser_ui(&mut self, ctx: &egui::Context) {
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
        Quantity::Heave => "heave",
        Quantity::RollPitch => "roll, pitch",
        Quantity::SupportForce => "supports",
        Quantity::Gap => "gap",
        Quantity::Pressure => "pressures",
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

/// The cylinders' colour legend, as the renderer colours them: by extension, or on oil columns
/// by cap-side pressure (docs/model.md §9).
fn legend(ui: &mut Ui, oil: bool) {
    let (title, scale) = match oil {
        true => ("cap-side pressure [MPa]; orange ring: relief open", style::PRESSURE_SCALE_PA * 1e-6),
        false => ("cylinder extension [mm]", style::EXTENSION_SCALE_M * 1e3),
    };
    ui.small(title);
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
    ui.horizontal(|ui| {
        ui.small(format!("−{scale}"));
        ui.add_space(80.0);
        ui.small("0");
        ui.add_space(80.0);
        ui.small(format!("+{scale}"));
    });
}

/// What is under the pointer: a link or a cylinder within 8 pixels, with its values.
pub(super) fn hover_text(
    run: &Run,
    cursor: usize,
    frame: &Frame,
    camera: &Camera,
    rect: Rect,
    (w, h): (u32, u32),
    pos: Pos2,
) -> Option<String> {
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
                "{name} cylinder\nforce {} kN (+ pulls)\nextension {} mm\nextension rate {} m/s",
                signed(c.force_n / 1e3, 2),
                signed(c.extension_m * 1e3, 4),
                signed(rate, 4)
            ),
        );
    }
    for (i, l) in frame.links.iter().enumerate() {
        let v = |x: &Vec<f64>| x.get(i).copied().unwrap_or(0.0);
        offer(
            dist(to_screen(l.origin()), to_screen(l.tip())),
            format!(
                "{}\nworking angle a = {}°\ndeflection φ = {} mrad\ndeflection rate dφ/dt = {} rad/s\nangle rate dq/dt = {} rad/s",
                l.name,
                fixed(v(&s.a_rad).to_degrees(), 4),
                signed(v(&s.phi_rad) * 1e3, 4),
                signed(v(&s.phidot_rad_per_s), 5),
                signed(v(&s.qd_rad_per_s), 5)
            ),
        );
    }
    best.map(|(_, t)| t)
}
