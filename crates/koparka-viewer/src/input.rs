//! The viewer's input: the keys (timeline, cameras, screenshot, open) and the mouse on the 3D view (orbit, pan, zoom).

use egui::{Key, Vec2};

use super::app::App;
use super::browser::Browser;
use koparka_model::View;
use koparka_record::frame::Frame;
use koparka_render::camera::{Adjust, Camera};

/// One frame's input for a window of `size` points at `time` seconds with `keys` pressed and
/// released: how the tests and the viewer's bench drive the UI without a window.
pub fn headless(size: (f32, f32), time: f64, keys: &[Key]) -> egui::RawInput {
    let events = keys
        .iter()
        .flat_map(|&key| {
            [true, false].map(|pressed| egui::Event::Key {
                key,
                physical_key: None,
                pressed,
                repeat: false,
                modifiers: egui::Modifiers::NONE,
            })
        })
        .collect();
    egui::RawInput {
        screen_rect: Some(egui::Rect::from_min_size(egui::Pos2::ZERO, egui::vec2(size.0, size.1))),
        time: Some(time),
        events,
        ..Default::default()
    }
}

impl App {
    pub(super) fn keys(&mut self, ctx: &egui::Context) {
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

    /// Orbit with the primary button (a side view turns into the orbit), pan with the secondary
    /// or middle button or Shift, zoom with the wheel or a pinch; double-click resets.
    pub(super) fn mouse(&mut self, response: &egui::Response, frame: &Frame, (w, h): (u32, u32)) {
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
}
