//! The off-screen renderer: a wgpu device (Mesa's software driver where there is no GPU), one lit MSAA pipeline, frames drawn to PNG.

pub mod camera;
pub mod meshes;
pub mod pictures;
pub mod text;

use std::path::Path;

use image::RgbaImage;
use wgpu::util::DeviceExt;

use crate::frame::Frame;
use crate::model::Model;
pub use camera::View;
use camera::Camera;
use meshes::{Mesh, Vertex};

/// The shader, also validated by a test through naga.
pub const MESH_WGSL: &str = include_str!("../../shaders/mesh.wgsl");

const SAMPLES: u32 = 4;
const COLOR: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
const BACKGROUND: wgpu::Color = wgpu::Color { r: 0.96, g: 0.965, b: 0.975, a: 1.0 };
/// The largest picture side; wgpu's downlevel limits allow this much on every backend.
pub const MAX_SIDE: u32 = 8192;

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(
        "no graphics adapter: install Mesa's software driver (Debian: `apt-get install mesa-vulkan-drivers libvulkan1`, or for GL `libegl1 libegl-mesa0 libgl1-mesa-dri`), or check WGPU_BACKEND ({0})"
    )]
    NoAdapter(String),
    #[error("the graphics device could not be opened on {adapter}: {message}")]
    Device { adapter: String, message: String },
    #[error("a picture is 1 to {MAX_SIDE} pixels a side, not {0}×{1}")]
    Size(u32, u32),
    #[error("reading the picture back from the device failed: {0}")]
    Readback(String),
    #[error("cannot write {}: {message}", path.display())]
    Write { path: std::path::PathBuf, message: String },
    #[error(transparent)]
    Frame(#[from] crate::sim::SimError),
}

/// A device and the pipeline that draws meshes.
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    /// Which adapter draws: name and backend.
    pub adapter: String,
    /// The targets of the last picture size, reused while the size stays.
    targets: std::cell::RefCell<Option<Targets>>,
}

/// Render targets and the read-back buffer for one picture size.
struct Targets {
    size: (u32, u32),
    msaa: wgpu::TextureView,
    resolved: wgpu::Texture,
    resolved_view: wgpu::TextureView,
    depth: wgpu::TextureView,
    readback: wgpu::Buffer,
    padded_row: u32,
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Globals {
    view_proj: [[f32; 4]; 4],
    light_dir: [f32; 4],
}

impl Renderer {
    /// Opens the first adapter wgpu offers (Vulkan, then GL; `WGPU_BACKEND` narrows it).
    pub fn new() -> Result<Self, RenderError> {
        pollster::block_on(Self::open())
    }

    async fn open() -> Result<Self, RenderError> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        if std::env::var_os("WGPU_BACKEND").is_none() {
            desc.backends = wgpu::Backends::VULKAN | wgpu::Backends::GL;
        }
        let instance = wgpu::Instance::new(desc);
        let adapter = instance
            .request_adapter(&wgpu::RequestAdapterOptions { power_preference: wgpu::PowerPreference::HighPerformance, ..Default::default() })
            .await
            .map_err(|e| RenderError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let name = format!("{} ({:?})", info.name, info.backend);
        let limits = wgpu::Limits::downlevel_webgl2_defaults().using_resolution(adapter.limits());
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor { label: Some("koparka"), required_limits: limits, ..Default::default() })
            .await
            .map_err(|e| RenderError::Device { adapter: name.clone(), message: e.to_string() })?;
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor { label: Some("mesh.wgsl"), source: wgpu::ShaderSource::Wgsl(MESH_WGSL.into()) });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("globals"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer { ty: wgpu::BufferBindingType::Uniform, has_dynamic_offset: false, min_binding_size: None },
                count: None,
            }],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor { label: Some("mesh"), bind_group_layouts: &[Some(&layout)], immediate_size: 0 });
        let attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x4];
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("mesh"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout { array_stride: size_of::<Vertex>() as u64, step_mode: wgpu::VertexStepMode::Vertex, attributes: &attributes })],
            },
            primitive: wgpu::PrimitiveState { cull_mode: None, ..Default::default() },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: wgpu::MultisampleState { count: SAMPLES, ..Default::default() },
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState { format: COLOR, blend: Some(wgpu::BlendState::ALPHA_BLENDING), write_mask: wgpu::ColorWrites::ALL })],
            }),
            multiview_mask: None,
            cache: None,
        });
        Ok(Self { device, queue, pipeline, layout, adapter: name, targets: Default::default() })
    }

    /// Draws `mesh` seen by `camera` into a `width × height` picture.
    pub fn draw(&self, mesh: &Mesh, camera: &Camera, width: u32, height: u32) -> Result<RgbaImage, RenderError> {
        if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE {
            return Err(RenderError::Size(width, height));
        }
        let d = &self.device;
        let extent = wgpu::Extent3d { width, height, depth_or_array_layers: 1 };
        let mut cache = self.targets.borrow_mut();
        if cache.as_ref().is_none_or(|t| t.size != (width, height)) {
            *cache = Some(self.targets(width, height));
        }
        let Some(t) = cache.as_ref() else { return Err(RenderError::Readback("no render targets".into())) };
        let globals = Globals { view_proj: camera.view_proj.to_cols_array_2d(), light_dir: camera.light.extend(0.0).to_array() };
        let uniform = d.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: None, contents: bytemuck::bytes_of(&globals), usage: wgpu::BufferUsages::UNIFORM });
        let bind = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &self.layout,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: uniform.as_entire_binding() }],
        });
        let vertices = d.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: None, contents: bytemuck::cast_slice(&mesh.vertices), usage: wgpu::BufferUsages::VERTEX });
        let indices = d.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: None, contents: bytemuck::cast_slice(&mesh.indices), usage: wgpu::BufferUsages::INDEX });
        let (row, padded) = (4 * width, t.padded_row);
        let mut enc = d.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("frame"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &t.msaa,
                    depth_slice: None,
                    resolve_target: Some(&t.resolved_view),
                    ops: wgpu::Operations { load: wgpu::LoadOp::Clear(BACKGROUND), store: wgpu::StoreOp::Discard },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &t.depth,
                    depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Discard }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            if !mesh.indices.is_empty() {
                pass.set_pipeline(&self.pipeline);
                pass.set_bind_group(0, &bind, &[]);
                pass.set_vertex_buffer(0, vertices.slice(..));
                pass.set_index_buffer(indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..mesh.indices.len() as u32, 0, 0..1);
            }
        }
        enc.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo { texture: &t.resolved, mip_level: 0, origin: wgpu::Origin3d::ZERO, aspect: wgpu::TextureAspect::All },
            wgpu::TexelCopyBufferInfo { buffer: &t.readback, layout: wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(padded), rows_per_image: Some(height) } },
            extent,
        );
        self.queue.submit([enc.finish()]);
        let slice = t.readback.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        d.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| RenderError::Readback(e.to_string()))?;
        rx.recv().map_err(|e| RenderError::Readback(e.to_string()))?.map_err(|e| RenderError::Readback(e.to_string()))?;
        let mut pixels = Vec::with_capacity((row * height) as usize);
        {
            let data = slice.get_mapped_range().map_err(|e| RenderError::Readback(e.to_string()))?;
            for r in data.chunks(padded as usize).take(height as usize) {
                pixels.extend_from_slice(&r[..row as usize]);
            }
        }
        t.readback.unmap();
        RgbaImage::from_raw(width, height, pixels).ok_or_else(|| RenderError::Readback("short picture".into()))
    }

    fn targets(&self, width: u32, height: u32) -> Targets {
        let d = &self.device;
        let extent = wgpu::Extent3d { width, height, depth_or_array_layers: 1 };
        let target = |samples: u32, format: wgpu::TextureFormat, usage: wgpu::TextureUsages| {
            d.create_texture(&wgpu::TextureDescriptor {
                label: None,
                size: extent,
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let resolved = target(1, COLOR, wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC);
        // Rows of a texture copy are padded to 256 bytes.
        let padded_row = (4 * width).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        Targets {
            size: (width, height),
            msaa: target(SAMPLES, COLOR, wgpu::TextureUsages::RENDER_ATTACHMENT).create_view(&Default::default()),
            resolved_view: resolved.create_view(&Default::default()),
            resolved,
            depth: target(SAMPLES, DEPTH, wgpu::TextureUsages::RENDER_ATTACHMENT).create_view(&Default::default()),
            readback: d.create_buffer(&wgpu::BufferDescriptor {
                label: None,
                size: padded_row as u64 * height as u64,
                usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                mapped_at_creation: false,
            }),
            padded_row,
        }
    }

    /// One frame seen by `view`, a 1 m grid behind the plane of motion, with its caption and
    /// the cylinders' colour legend drawn in.
    pub fn picture(&self, model: &Model, frame: &Frame, view: View, first_impact_s: Option<f64>, width: u32, height: u32) -> Result<RgbaImage, RenderError> {
        let camera = Camera::new(view, frame, width, height);
        let (lo, hi) = (camera.min, camera.max);
        let mut mesh = meshes::grid([lo[0] - 1.0, lo[1] - 1.0], [hi[0] + 1.0, hi[1] + 1.0], -3.0);
        mesh.append(&meshes::scene(model, frame));
        let mut img = self.draw(&mesh, &camera, width, height)?;
        if width >= 160 && height >= 90 {
            text::caption(&mut img, &caption(model, frame, first_impact_s));
            let mm = meshes::EXTENSION_SCALE_M * 1e3;
            text::legend(&mut img, "cylinder extension [mm]", &format!("-{mm}"), &format!("+{mm}"), meshes::diverging);
        }
        Ok(img)
    }
}

/// What the picture says: scene, time, restitution, the contact's impulse or force, the cylinders' forces, the arrow's scale.
pub fn caption(model: &Model, frame: &Frame, first_impact_s: Option<f64>) -> Vec<String> {
    let mut title = model.title.clone();
    if title.chars().count() > 72 {
        title = title.chars().take(71).collect::<String>() + "…";
    }
    let mut t = format!("t = {:.6} s", frame.t_s);
    if let Some(ti) = first_impact_s {
        t += &format!("   ({:+.3} ms from the first impact)", (frame.t_s - ti) * 1e3);
    }
    let strikes = match model.contact.strikes {
        crate::model::Strikes::First => "first",
        crate::model::Strikes::All => "all",
    };
    let mut lines = vec![title, t, format!("restitution k = {}, strikes = {strikes}", model.contact.restitution)];
    if let Some(c) = frame.contact {
        let what = if c.impulse_n_s > 0.0 { format!("impulse {:.1} N·s", c.impulse_n_s) } else { format!("holding force {:.1} kN", c.force_n / 1e3) };
        lines.push(format!(
            "contact: {what} at ({:.3}, {:.3}, {:.3}) m, normal ({:.3}, {:.3}, {:.3})",
            c.point_m[0], c.point_m[1], c.point_m[2], c.normal[0], c.normal[1], c.normal[2]
        ));
    }
    if let Some(p) = &frame.penetration {
        lines.push(format!("PENETRATION: the edge is {:.3} mm inside `{}`", p.depth_m * 1e3, p.obstacle));
    }
    let forces: Vec<String> = frame
        .links
        .iter()
        .zip(&frame.cylinders)
        .filter_map(|(l, c)| c.map(|c| format!("{} {:+.1} kN", l.name, c.force_n / 1e3)))
        .collect();
    if !forces.is_empty() {
        lines.push(format!("cylinder forces (+ pulls): {}", forces.join(", ")));
    }
    lines.push(format!(
        "green arrow: 1 m per {:.0} kN·s of impulse, or per {:.0} kN of holding force",
        meshes::IMPULSE_PER_M / 1e3,
        meshes::FORCE_PER_M / 1e3
    ));
    lines
}

/// Writes a picture as PNG, whole or not at all (to a temporary name, then renamed).
pub fn save_png(image: &RgbaImage, path: &Path) -> Result<(), RenderError> {
    let err = |message: String| RenderError::Write { path: path.to_path_buf(), message };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| err(e.to_string()))?;
    }
    let tmp = path.with_extension("png.partial");
    image.save_with_format(&tmp, image::ImageFormat::Png).map_err(|e| err(e.to_string()))?;
    std::fs::rename(&tmp, path).map_err(|e| err(e.to_string()))
}
