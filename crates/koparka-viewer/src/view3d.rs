//! The 3D view: the window's device and the view's texture on it, drawn by the renderer again only when what it shows changes.

use egui::{Color32, Pos2, Rect, Sense, Ui, Vec2};

use super::app::App;
use super::panels::hover_text;
use koparka_model::View;
use koparka_render::camera::{Adjust, Camera};
use koparka_render::meshes::Layers;
use koparka_render::{self as render, PICTURE_FORMAT, Renderer};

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
    /// The 3D view on the window's device, with a renderer that shares it.
    pub fn new(state: egui_wgpu::RenderState) -> Self {
        let adapter = render::adapter_name(&state.adapter);
        let renderer = Renderer::with_device(state.device.clone(), state.queue.clone(), adapter);
        Self { state, renderer, target: None }
    }

    /// The adapter it draws with: its name and backend.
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

impl App {
    pub(super) fn view_3d(&mut self, ui: &mut Ui) {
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
}
