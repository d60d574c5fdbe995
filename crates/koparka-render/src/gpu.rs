//! The device side of the renderer: pipelines, the multisampled targets, the obstacles kept on the device, and drawing a frame into any texture view (or into a picture read back).

use image::RgbaImage;
use parry3d_f64::math::Pose;
use parry3d_f64::shape::SharedShape;
use wgpu::util::DeviceExt;

use super::camera::Camera;
use super::meshes::{self, Mesh, Vertex};
use super::{FrameMesh, MAX_SIDE, RenderError};
use koparka_model::Obstacle;
use koparka_record::style::encode_srgb;

/// The shader, also validated by a test through naga.
pub const MESH_WGSL: &str = include_str!("../../../shaders/mesh.wgsl");

const SAMPLES: u32 = 4;
/// What the renderer draws into: 8-bit RGBA holding sRGB-encoded values (the shader encodes).
/// Not an `…Srgb` format because Mesa's software driver resolves those on a slow path (~30 ms
/// a 1280×720 frame, against ~4 ms for this one); a texture of this format made with
/// `Rgba8UnormSrgb` among its view formats reads back as linear through such a view.
pub const PICTURE_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// The background, in linear light.
const BACKGROUND: [f64; 3] = [0.96, 0.965, 0.975];

/// A device and what draws meshes on it.
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    /// Which adapter draws: name and backend.
    pub adapter: String,
    opaque_pipeline: wgpu::RenderPipeline,
    translucent_pipeline: wgpu::RenderPipeline,
    globals: wgpu::Buffer,
    globals_bind: wgpu::BindGroup,
    /// What moves, written again every frame into buffers kept between frames and grown when
    /// a mesh needs more: a viewer draws every frame.
    moving: Option<Geometry>,
    /// The obstacles last drawn, built and uploaded once and kept while they stay the same.
    fixed: Option<Fixed>,
    /// The multisampled targets of the last size drawn, reused while the size stays.
    targets: Option<Targets>,
    /// The single-sampled picture and its read-back buffer, for pictures returned as images.
    readback: Option<Readback>,
}

struct Geometry {
    vertices: wgpu::Buffer,
    /// The opaque triangles' indices, then the translucent ones'.
    indices: wgpu::Buffer,
}

/// A model's obstacles on the device, and which obstacles they are.
struct Fixed {
    key: ObstacleKey,
    /// `None` when there is nothing to draw.
    geometry: Option<Geometry>,
    /// How many of the indices are the opaque triangles' (first) and the translucent ones'.
    opaque: u32,
    translucent: u32,
    triangles: usize,
}

/// Which obstacles a kept mesh shows: each one's shape and pose. The shape is compared as the
/// `Arc` it lives in, which is held here, so no other shape can take its address while the key
/// lives, and a shape never changes behind a shared `Arc` (parry copies on write). So a model
/// loaded again, cloned, or edited in anything but its obstacles keeps the mesh on the device,
/// and a moved, added or removed obstacle builds it again. Names and everything else in the
/// model do not show in the obstacles' triangles.
struct ObstacleKey(Vec<(SharedShape, Pose)>);

impl ObstacleKey {
    fn of(obstacles: &[Obstacle]) -> Self {
        Self(obstacles.iter().map(|o| (o.shape.clone(), o.pose)).collect())
    }

    fn shows(&self, obstacles: &[Obstacle]) -> bool {
        self.0.len() == obstacles.len()
            && self.0.iter().zip(obstacles).all(|((shape, pose), o)| std::sync::Arc::ptr_eq(&shape.0, &o.shape.0) && *pose == o.pose)
    }
}

struct Targets {
    size: (u32, u32),
    color: wgpu::TextureView,
    depth: wgpu::TextureView,
}

struct Readback {
    size: (u32, u32),
    texture: wgpu::Texture,
    view: wgpu::TextureView,
    buffer: wgpu::Buffer,
    padded_row: u32,
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Globals {
    view_proj: [[f32; 4]; 4],
    light_dir: [f32; 4],
}

fn check_size(width: u32, height: u32) -> Result<(), RenderError> {
    if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE {
        return Err(RenderError::Size(width, height));
    }
    Ok(())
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
            .request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                ..Default::default()
            })
            .await
            .map_err(|e| RenderError::NoAdapter(e.to_string()))?;
        let name = adapter_name(&adapter);
        let limits = wgpu::Limits::downlevel_webgl2_defaults().using_resolution(adapter.limits());
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor { label: Some("koparka"), required_limits: limits, ..Default::default() })
            .await
            .map_err(|e| RenderError::Device { adapter: name.clone(), message: e.to_string() })?;
        Ok(Self::with_device(device, queue, name))
    }

    /// A renderer on a device someone else opened (the viewer's window shares its device).
    pub fn with_device(device: wgpu::Device, queue: wgpu::Queue, adapter: String) -> Self {
        let d = &device;
        let mesh_shader = d.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("mesh.wgsl"),
            source: wgpu::ShaderSource::Wgsl(MESH_WGSL.into()),
        });
        let globals_layout = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("globals"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer { ty: wgpu::BufferBindingType::Uniform, has_dynamic_offset: false, min_binding_size: None },
                count: None,
            }],
        });
        let globals = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("globals"),
            size: size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let globals_bind = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("globals"),
            layout: &globals_layout,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: globals.as_entire_binding() }],
        });
        let mesh_layout = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("mesh"),
            bind_group_layouts: &[Some(&globals_layout)],
            immediate_size: 0,
        });
        let attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x4];
        let pipeline = |blend: Option<wgpu::BlendState>| {
            d.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some("mesh"),
                layout: Some(&mesh_layout),
                vertex: wgpu::VertexState {
                    module: &mesh_shader,
                    entry_point: Some("vs_main"),
                    compilation_options: Default::default(),
                    buffers: &[Some(wgpu::VertexBufferLayout {
                        array_stride: size_of::<Vertex>() as u64,
                        step_mode: wgpu::VertexStepMode::Vertex,
                        attributes: &attributes,
                    })],
                },
                primitive: wgpu::PrimitiveState { cull_mode: None, ..Default::default() },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH,
                    // Translucent faces hide nothing drawn after them.
                    depth_write_enabled: Some(blend.is_none()),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: wgpu::MultisampleState { count: SAMPLES, ..Default::default() },
                fragment: Some(wgpu::FragmentState {
                    module: &mesh_shader,
                    entry_point: Some("fs_main"),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState { format: PICTURE_FORMAT, blend, write_mask: wgpu::ColorWrites::ALL })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let (opaque_pipeline, translucent_pipeline) = (pipeline(None), pipeline(Some(wgpu::BlendState::ALPHA_BLENDING)));
        Self {
            device,
            queue,
            adapter,
            opaque_pipeline,
            translucent_pipeline,
            globals,
            globals_bind,
            moving: None,
            fixed: None,
            targets: None,
            readback: None,
        }
    }

    /// Draws `mesh` seen by `camera` into `target`, a `width × height` view of a
    /// [`PICTURE_FORMAT`] texture, multisampled and resolved, and submits the work. The
    /// obstacles are kept on the device as [`Self::draw`] says.
    pub fn draw_to(
        &mut self,
        mesh: &FrameMesh,
        camera: &Camera,
        target: &wgpu::TextureView,
        width: u32,
        height: u32,
    ) -> Result<(), RenderError> {
        check_size(width, height)?;
        self.stage(mesh, width, height);
        let mut enc = self.device.create_command_encoder(&Default::default());
        self.encode(&mut enc, mesh, camera, target);
        self.queue.submit([enc.finish()]);
        Ok(())
    }

    /// Draws `mesh` seen by `camera` into a `width × height` picture and reads it back.
    ///
    /// The obstacles' triangles are built and uploaded the first time they are drawn and kept on
    /// the device until other obstacles are drawn (a moved, added or removed one: see
    /// `ObstacleKey`); the moving part is written every time.
    pub fn draw(&mut self, mesh: &FrameMesh, camera: &Camera, width: u32, height: u32) -> Result<RgbaImage, RenderError> {
        check_size(width, height)?;
        if self.readback.as_ref().is_none_or(|r| r.size != (width, height)) {
            self.readback = Some(readback_for(&self.device, width, height));
        }
        self.stage(mesh, width, height);
        let Some(r) = self.readback.as_ref() else {
            return Err(RenderError::Readback("no read-back target".into()));
        };
        let mut enc = self.device.create_command_encoder(&Default::default());
        self.encode(&mut enc, mesh, camera, &r.view);
        enc.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &r.texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &r.buffer,
                layout: wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(r.padded_row), rows_per_image: Some(height) },
            },
            wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
        );
        self.queue.submit([enc.finish()]);
        let slice = r.buffer.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |res| {
            let _ = tx.send(res);
        });
        self.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| RenderError::Readback(e.to_string()))?;
        rx.recv().map_err(|e| RenderError::Readback(e.to_string()))?.map_err(|e| RenderError::Readback(e.to_string()))?;
        let row = 4 * width as usize;
        let mut pixels = Vec::with_capacity(row * height as usize);
        {
            let data = slice.get_mapped_range().map_err(|e| RenderError::Readback(e.to_string()))?;
            for line in data.chunks(r.padded_row as usize).take(height as usize) {
                pixels.extend_from_slice(&line[..row]);
            }
        }
        r.buffer.unmap();
        RgbaImage::from_raw(width, height, pixels).ok_or_else(|| RenderError::Readback("short picture".into()))
    }

    /// The triangles of the obstacles kept on the device (0 before any are drawn).
    pub fn obstacle_triangles(&self) -> usize {
        self.fixed.as_ref().map_or(0, |f| f.triangles)
    }

    /// Everything a draw needs on the device before it is encoded: targets of its size, the
    /// moving triangles written, the obstacles' built and uploaded if they are not those kept.
    fn stage(&mut self, mesh: &FrameMesh, width: u32, height: u32) {
        if self.targets.as_ref().is_none_or(|t| t.size != (width, height)) {
            self.targets = Some(targets_for(&self.device, width, height));
        }
        if !mesh.moving.is_empty() {
            self.upload(&mesh.moving);
        }
        // A frame drawn without obstacles (their layer off) leaves those kept for when it is back on.
        if !mesh.obstacles.is_empty() && !self.fixed.as_ref().is_some_and(|f| f.key.shows(mesh.obstacles)) {
            self.fixed = Some(self.fixed_for(mesh.obstacles));
        }
    }

    /// Encodes the draw [`Self::stage`] readied: opaque triangles (moving, then fixed), then
    /// translucent ones (moving, then fixed), the order one mesh with the obstacles last had.
    fn encode(&self, enc: &mut wgpu::CommandEncoder, mesh: &FrameMesh, camera: &Camera, target: &wgpu::TextureView) {
        let Some(t) = self.targets.as_ref() else {
            return;
        };
        let [r, g, b] = BACKGROUND.map(encode_srgb);
        let background = wgpu::Color { r, g, b, a: 1.0 };
        let globals = Globals { view_proj: camera.view_proj.to_cols_array_2d(), light_dir: camera.light.extend(0.0).to_array() };
        self.queue.write_buffer(&self.globals, 0, bytemuck::bytes_of(&globals));
        let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("meshes"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &t.color,
                depth_slice: None,
                resolve_target: Some(target),
                ops: wgpu::Operations { load: wgpu::LoadOp::Clear(background), store: wgpu::StoreOp::Discard },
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
        pass.set_bind_group(0, &self.globals_bind, &[]);
        let moving = self.moving.as_ref().filter(|_| !mesh.moving.is_empty()).map(|g| {
            let opaque = mesh.moving.indices.len() as u32;
            (g, opaque, opaque + mesh.moving.translucent.len() as u32)
        });
        let fixed = self
            .fixed
            .as_ref()
            .filter(|_| !mesh.obstacles.is_empty())
            .and_then(|f| Some((f.geometry.as_ref()?, f.opaque, f.opaque + f.translucent)));
        for (pipeline, translucent) in [(&self.opaque_pipeline, false), (&self.translucent_pipeline, true)] {
            for (g, opaque, all) in moving.into_iter().chain(fixed) {
                let range = if translucent { opaque..all } else { 0..opaque };
                if !range.is_empty() {
                    pass.set_pipeline(pipeline);
                    pass.set_vertex_buffer(0, g.vertices.slice(..));
                    pass.set_index_buffer(g.indices.slice(..), wgpu::IndexFormat::Uint32);
                    pass.draw_indexed(range, 0, 0..1);
                }
            }
        }
    }

    /// Writes the moving mesh into the kept buffers, growing them when it does not fit: the
    /// opaque triangles' indices, then the translucent ones'.
    fn upload(&mut self, mesh: &Mesh) {
        let (vb, ib, tb): (&[u8], &[u8], &[u8]) =
            (bytemuck::cast_slice(&mesh.vertices), bytemuck::cast_slice(&mesh.indices), bytemuck::cast_slice(&mesh.translucent));
        let fits =
            self.moving.as_ref().is_some_and(|g| g.vertices.size() >= vb.len() as u64 && g.indices.size() >= (ib.len() + tb.len()) as u64);
        if !fits {
            let buffer = |len: usize, usage: wgpu::BufferUsages| {
                self.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("moving"),
                    size: (len as u64).next_power_of_two().max(4096),
                    usage: usage | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                })
            };
            self.moving = Some(Geometry {
                vertices: buffer(vb.len(), wgpu::BufferUsages::VERTEX),
                indices: buffer(ib.len() + tb.len(), wgpu::BufferUsages::INDEX),
            });
        }
        if let Some(g) = self.moving.as_ref() {
            self.queue.write_buffer(&g.vertices, 0, vb);
            if !ib.is_empty() {
                self.queue.write_buffer(&g.indices, 0, ib);
            }
            if !tb.is_empty() {
                self.queue.write_buffer(&g.indices, ib.len() as u64, tb);
            }
        }
    }

    /// The obstacles' triangles, built and put in buffers of their own, made to measure.
    fn fixed_for(&self, obstacles: &[Obstacle]) -> Fixed {
        let mesh = meshes::obstacles(obstacles);
        let indices: Vec<u32> = mesh.indices.iter().chain(&mesh.translucent).copied().collect();
        let geometry = (!mesh.is_empty()).then(|| {
            let buffer = |label: &str, contents: &[u8], usage: wgpu::BufferUsages| {
                self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor { label: Some(label), contents, usage })
            };
            Geometry {
                vertices: buffer("obstacle vertices", bytemuck::cast_slice(&mesh.vertices), wgpu::BufferUsages::VERTEX),
                indices: buffer("obstacle indices", bytemuck::cast_slice(&indices), wgpu::BufferUsages::INDEX),
            }
        });
        Fixed {
            key: ObstacleKey::of(obstacles),
            geometry,
            opaque: mesh.indices.len() as u32,
            translucent: mesh.translucent.len() as u32,
            triangles: mesh.triangles(),
        }
    }

    /// The device it draws on (the viewer's window's, when it was given one).
    pub fn device(&self) -> &wgpu::Device {
        &self.device
    }

    /// The queue its uploads and draws are submitted to.
    pub fn queue(&self) -> &wgpu::Queue {
        &self.queue
    }
}

fn texture(
    device: &wgpu::Device,
    width: u32,
    height: u32,
    samples: u32,
    format: wgpu::TextureFormat,
    usage: wgpu::TextureUsages,
) -> wgpu::Texture {
    device.create_texture(&wgpu::TextureDescriptor {
        label: None,
        size: wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
        mip_level_count: 1,
        sample_count: samples,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage,
        view_formats: &[],
    })
}

fn targets_for(device: &wgpu::Device, width: u32, height: u32) -> Targets {
    let attachment =
        |format| texture(device, width, height, SAMPLES, format, wgpu::TextureUsages::RENDER_ATTACHMENT).create_view(&Default::default());
    Targets { size: (width, height), color: attachment(PICTURE_FORMAT), depth: attachment(DEPTH) }
}

fn readback_for(device: &wgpu::Device, width: u32, height: u32) -> Readback {
    let texture = texture(device, width, height, 1, PICTURE_FORMAT, wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC);
    // Rows of a texture copy are padded to 256 bytes.
    let padded_row = (4 * width).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    let buffer = device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: padded_row as u64 * height as u64,
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    Readback { size: (width, height), view: texture.create_view(&Default::default()), texture, buffer, padded_row }
}

/// An adapter as people name it: its name and backend.
pub fn adapter_name(adapter: &wgpu::Adapter) -> String {
    let info = adapter.get_info();
    format!("{} ({:?})", info.name, info.backend)
}
