//! The renderer: a wgpu device (Mesa's software driver where there is no GPU), lit 4× MSAA meshes drawn into any texture view (`Renderer::draw_to`: the viewer's window) or read back as pictures and PNG; a model's obstacles stay on the device, the moving rest is written every frame.

pub mod camera;
mod gpu;
pub mod meshes;
pub mod pictures;
pub mod text;

use image::RgbaImage;

use camera::Camera;
pub use gpu::{MESH_WGSL, PICTURE_FORMAT, Renderer, adapter_name};
use koparka_model::units::{fixed, signed};
use koparka_model::{Model, Obstacle, View};
use koparka_record::frame::Frame;
use meshes::{Layers, Mesh};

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
    #[error(transparent)]
    Frame(#[from] koparka_sim::SimError),
    #[error(transparent)]
    Output(#[from] koparka_record::output::OutputError),
}

impl Renderer {
    /// One frame seen by `view` with every layer but the wireframe, with its caption and the
    /// cylinders' colour legend drawn in.
    pub fn picture(
        &mut self,
        model: &Model,
        frame: &Frame,
        view: View,
        first_impact_s: Option<f64>,
        width: u32,
        height: u32,
    ) -> Result<RgbaImage, RenderError> {
        self.picture_with(model, frame, view, first_impact_s, (width, height), &Layers::default())
    }

    /// [`Self::picture`] with the layers given (the wireframe of `[[picture]] wireframe`, `--wireframe`).
    pub fn picture_with(
        &mut self,
        model: &Model,
        frame: &Frame,
        view: View,
        first_impact_s: Option<f64>,
        (width, height): (u32, u32),
        layers: &Layers,
    ) -> Result<RgbaImage, RenderError> {
        let camera = Camera::new(view, frame, width, height);
        let mesh = frame_mesh(model, frame, &camera, layers);
        let mut img = self.draw(&mesh, &camera, width, height)?;
        if width >= 160 && height >= 90 {
            // Each gap line labelled with its length, beside its middle.
            for g in &frame.gaps {
                let mid: [f64; 3] = std::array::from_fn(|k| 0.5 * (g.from_m[k] + g.to_m[k]));
                let [x, y] =
                    camera.project(parry3d_f64::glamx::glam::Vec3::new(mid[0] as f32, mid[1] as f32, mid[2] as f32), width, height);
                let label = format!("{:.1} mm", g.gap_m * 1e3);
                let size = 15.0;
                let w = text::width(&label, size);
                text::panel(&mut img, x + 6.0, y - 0.5 * size - 3.0, w + 8.0, size + 6.0, [255, 255, 255], 0.8);
                text::draw(&mut img, x + 10.0, y - 0.5 * size, size, &label, [26, 89, 217]);
            }
            text::caption(&mut img, &caption(model, frame, first_impact_s));
            let mm = koparka_record::style::EXTENSION_SCALE_M * 1e3;
            text::legend(&mut img, "cylinder extension [mm]", &format!("-{mm}"), &format!("+{mm}"), koparka_record::style::diverging);
        }
        Ok(img)
    }
}

/// What one view of a frame draws: the triangles that move, built for every frame, and the
/// obstacles, which the renderer builds and uploads once and keeps (see [`Renderer::draw`]).
#[derive(Clone, Debug)]
pub struct FrameMesh<'a> {
    /// Grid, machine, cylinders, trail, contact.
    pub moving: Mesh,
    /// The model's obstacles, or none when the layer is off.
    pub obstacles: &'a [Obstacle],
}

impl FrameMesh<'_> {
    /// Only `moving`: a mesh of one's own, drawn without obstacles.
    pub fn of(moving: Mesh) -> Self {
        FrameMesh { moving, obstacles: &[] }
    }
}

/// All a frame shows in 3D seen by `camera`: a 1 m grid (behind the plane of motion in the side
/// views; in perspective a floor under everything, since the planar model has no ground of its
/// own), then the machine and contact, and the obstacles (drawn last).
pub fn frame_mesh<'a>(model: &'a Model, frame: &Frame, camera: &Camera, layers: &Layers) -> FrameMesh<'a> {
    let (lo, hi) = (camera.min, camera.max);
    // Lines about a pixel and a half wide in a 720-pixel picture of the side view, whatever it spans.
    let half_width = (0.0011 * (hi[1] - lo[1])).clamp(0.002, 0.05) as f32;
    // On an undercarriage the machine has a ground, y = 0; the paper's planar model has none.
    let floor = if frame.base.is_some() { -0.001 } else { (lo[1] - 0.5) as f32 };
    let mut mesh = match (layers.grid, camera.perspective) {
        (false, _) => Mesh::default(),
        (true, false) => meshes::backdrop_grid([lo[0] - 1.0, lo[1] - 1.0], [hi[0] + 1.0, hi[1] + 1.0], -3.0, half_width),
        (true, true) => meshes::floor_grid(lo[0] - 2.0, hi[0] + 2.0, 3.0, floor, 0.012),
    };
    // Drawn in the plane of motion's frame: the platform's, for a machine that can turn.
    mesh.transform(&camera.plane);
    if frame.base.is_some() {
        mesh.append(&meshes::ground(&camera.plane, lo, hi, -2.95, camera.perspective));
    }
    mesh.append(&meshes::scene(model, frame, layers));
    // The side views cut every obstacle by the plane of motion: a face seen edge-on draws no
    // area of its own.
    if layers.obstacles && !camera.perspective {
        mesh.append(&meshes::sections(&model.obstacles, &camera.plane, lo, hi));
    }
    if layers.wireframe {
        mesh.append(&meshes::wireframe(&model.obstacles));
    }
    FrameMesh { moving: mesh, obstacles: if layers.obstacles { &model.obstacles } else { &[] } }
}

/// What the picture says: scene, time, restitution, the contact's impulse or force, the cylinders' forces, the arrow's scale.
pub fn caption(model: &Model, frame: &Frame, first_impact_s: Option<f64>) -> Vec<String> {
    let mut title = model.title.clone();
    if title.chars().count() > 72 {
        title = title.chars().take(71).collect::<String>() + "…";
    }
    let mut t = format!("t = {:.6} s", frame.t_s);
    if let Some(ti) = first_impact_s {
        t += &format!("   ({} ms from the first impact)", signed((frame.t_s - ti) * 1e3, 3));
    }
    let strikes = model.contact.strikes.name();
    let mut lines = vec![title, t, format!("restitution k = {}, strikes = {strikes}", model.contact.restitution)];
    if let Some(c) = frame.contact {
        let what = if c.impulse_n_s > 0.0 {
            format!("impulse {:.1} N·s", c.impulse_n_s)
        } else {
            format!("holding force {:.1} kN", c.force_n / 1e3)
        };
        let on = c.obstacle.and_then(|i| model.obstacles.get(i)).map_or_else(String::new, |o| format!(" on `{}` (gap 0)", o.name));
        let [px, py, pz] = c.point_m.map(|v| fixed(v, 3));
        let [nx, ny, nz] = c.normal.map(|v| fixed(v, 3));
        lines.push(format!("contact{on}: {what} at ({px}, {py}, {pz}) m, normal ({nx}, {ny}, {nz})"));
    }
    if let Some(b) = &frame.base {
        let [heave, roll, pitch] = b.coordinates;
        let forces: Vec<String> = koparka_model::SUPPORT_NAMES
            .iter()
            .zip(&b.supports)
            .map(|(n, s)| {
                // front_left → FL: four of them must fit on one line.
                let short: String = n.split('_').filter_map(|w| w.chars().next()).collect::<String>().to_uppercase();
                if s.force_n > 0.0 { format!("{short} {:.1}", s.force_n / 1e3) } else { format!("{short} lifted") }
            })
            .collect();
        let (heave, roll, pitch) = (signed(heave * 1e3, 1), signed(roll * 1e3, 2), signed(pitch * 1e3, 2));
        lines.push(format!("undercarriage: heave {heave} mm, roll {roll} mrad, pitch {pitch} mrad"));
        lines.push(format!("supports [kN] (green arrows, 1 m per {:.0} kN): {}", meshes::SUPPORT_ARROW_N_PER_M / 1e3, forces.join(", ")));
        let margins: Vec<String> =
            koparka_sim::stability::LINES.iter().zip(&b.margins_m).map(|((n, _), m)| format!("{n} {}", signed(*m, 3))).collect();
        lines.push(format!("stability margins [m] (teal polygon, blue mass centre): {}", margins.join(", ")));
        let (line, margin) = koparka_sim::stability::smallest(&b.margins_m);
        let line = koparka_sim::stability::line_name(line);
        // Said to the millimetre the margins are printed to: at a located tipping the centre is on the line.
        if margin <= -5e-4 {
            lines.push(format!("OUTSIDE THE SUPPORT POLYGON (red): the mass centre is {:.3} m beyond its {line} tipping line", -margin));
        } else if margin < 5e-4 {
            lines.push(format!("ON THE EDGE OF THE SUPPORT POLYGON: the mass centre is over its {line} tipping line"));
        }
    }
    if let Some((t, line)) = &frame.tipped {
        lines.push(format!("TIPPED over the {line} tipping line at t = {t:.6} s (docs/model.md §10)"));
    }
    // Which obstacle is touched, and every other's gap at this instant.
    let gaps: Vec<String> = frame.gaps.iter().map(|g| format!("`{}` {:.1} mm", g.obstacle, g.gap_m * 1e3)).collect();
    if !gaps.is_empty() {
        lines.push(format!("gap to {} (blue line)", gaps.join(", ")));
    }
    for o in &frame.overlaps {
        lines.push(format!(
            "UNMODELLED OVERLAP (red): the {} drawn {:.0} mm inside `{}` — only the cutting edge collides",
            o.link,
            o.depth_m * 1e3,
            o.obstacle
        ));
    }
    if let Some(p) = &frame.penetration {
        lines.push(format!("PENETRATION: the edge is {:.3} mm inside `{}`", p.depth_m * 1e3, p.obstacle));
    }
    let forces: Vec<String> = frame
        .links
        .iter()
        .zip(&frame.cylinders)
        .filter_map(|(l, c)| c.map(|c| format!("{} {} kN", l.name, signed(c.force_n / 1e3, 1))))
        .collect();
    if !forces.is_empty() {
        lines.push(format!("cylinder forces (+ pulls): {}", forces.join(", ")));
    }
    lines.push(format!(
        "green arrow: 1 m per {:.0} kN·s of impulse, or per {:.0} kN of holding force",
        koparka_record::style::IMPULSE_PER_M / 1e3,
        koparka_record::style::FORCE_PER_M / 1e3
    ));
    lines
}
