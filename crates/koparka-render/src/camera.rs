//! Cameras: the side view and the contact close-up (orthographic on the plane of motion), and the orbit (perspective), each framed on its subject.

use parry3d_f64::glamx::glam::camera::rh::{
    proj::directx::{orthographic, perspective},
    view::look_at_mat4,
};
use parry3d_f64::glamx::glam::{Mat4, Vec3, Vec4};

use koparka_model::View;
use koparka_record::frame::Frame;
use nalgebra::{Isometry3, Point3};

/// One view of one frame for a picture of one size: where it looks from, how it projects, and
/// where the light is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// World to clip space, projection after view, with wgpu's depth from 0 to 1.
    pub view_proj: Mat4,
    /// Direction towards the light, world.
    pub light: Vec3,
    /// The rectangle the picture shows, in the plane of motion's x–y, m: its lower left corner.
    /// In perspective, the bounds of what the camera is framed on.
    pub min: [f64; 2],
    /// Its upper right corner, m.
    pub max: [f64; 2],
    /// Perspective (the orbit) rather than orthographic on the plane of motion.
    pub perspective: bool,
    /// The plane of motion's frame in the world: `min` and `max` are in its `x–y`.
    pub plane: Isometry3<f64>,
}

/// A world point in the plane of motion's coordinates.
fn in_plane(frame: &Frame, p: [f64; 3]) -> [f64; 3] {
    let q = frame.plane.inverse_transform_point(&Point3::from(p));
    [q.x, q.y, q.z]
}

/// A point of the plane's coordinates in the world, for glam.
fn world(plane: &Isometry3<f64>, p: [f64; 3]) -> Vec3 {
    let w = plane * Point3::from(p);
    Vec3::new(w.x as f32, w.y as f32, w.z as f32)
}

/// The orbit camera's vertical field of view.
const FOV_DEG: f32 = 35.0;

/// The side view: looking along −z at the x–y plane, x to the right and y up, fitted to the
/// frame's bodies, cylinders and contact with a margin (centre, width, height in metres).
fn side_framing(frame: &Frame) -> ([f64; 2], f64, f64) {
    let (lo, mut hi) = bounds(frame);
    let margin = 0.12 * (hi[0] - lo[0]).max(hi[1] - lo[1]) + 0.3;
    // Room at the top for the caption, which covers about a quarter of the picture.
    hi[1] += 0.35 * (hi[1] - lo[1] + 2.0 * margin);
    ([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])], hi[0] - lo[0] + 2.0 * margin, hi[1] - lo[1] + 2.0 * margin)
}

/// The contact close-up: 2.4 m round the contact point; before contact round the edge and the
/// nearest obstacle's closest point, wide enough for the gap between them too.
fn contact_framing(frame: &Frame) -> ([f64; 2], f64, f64) {
    if let Some(c) = frame.contact {
        let k = in_plane(frame, c.point_m);
        return ([k[0], k[1]], 2.4, 2.4);
    }
    let k = in_plane(frame, frame.edge.middle_m);
    match frame.gaps.iter().min_by(|a, b| a.gap_m.total_cmp(&b.gap_m)) {
        Some(g) => {
            let p = in_plane(frame, g.to_m);
            let span = (1.6 * (p[0] - k[0]).hypot(p[1] - k[1])).max(2.4);
            ([0.5 * (k[0] + p[0]), 0.5 * (k[1] + p[1])], span, span)
        }
        None => ([k[0], k[1]], 2.4, 2.4),
    }
}

/// The world rectangle (x, y) round the frame's bodies, cylinders and contact.
fn bounds(frame: &Frame) -> ([f64; 2], [f64; 2]) {
    let mut lo = [0.0f64, 0.0];
    let mut hi = [0.0f64, 0.0];
    let mut take = |p: [f64; 2]| {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    };
    let xy = |p: [f64; 3]| {
        let q = in_plane(frame, p);
        [q[0], q[1]]
    };
    match &frame.base {
        None => {
            take(crate::meshes::CHASSIS_MIN);
            take(crate::meshes::CHASSIS_MAX);
        }
        // The whole undercarriage, wheels to platform roof, and the ground under it.
        Some(b) => {
            for s in &b.supports {
                take(xy(s.point_m));
            }
            let o1 = b.undercarriage.translation.vector;
            take(xy([o1.x, o1.y + 1.6, o1.z]));
            take(xy([o1.x, 0.0, o1.z]));
        }
    }
    for l in &frame.links {
        take(xy(l.origin()));
        take(xy(l.tip()));
    }
    for c in frame.cylinders.iter().flatten() {
        take(xy(c.parent_end_m));
        take(xy(c.child_end_m));
    }
    take(xy(frame.edge.middle_m));
    if let Some(c) = frame.contact {
        take(xy(c.point_m));
        // And the tip of the contact's arrow.
        let len = koparka_record::style::arrow_length(c.impulse_n_s, c.force_n);
        take(xy(std::array::from_fn(|k| c.point_m[k] + len * c.normal[k])));
    }
    (lo, hi)
}

/// A person's adjustment of a framed camera (the viewer's mouse): zoom (1 = as framed) and a pan
/// of the point looked at, in metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Adjust {
    /// Magnification: 1 as framed, 2 showing half the span (kept within 10⁻³ to 10⁴).
    pub zoom: f64,
    /// Shift of the point looked at, m, in the plane of motion's frame: x and y in its plane,
    /// z across it (the orbit alone uses z).
    pub pan_m: [f64; 3],
}

impl Default for Adjust {
    fn default() -> Self {
        Self { zoom: 1.0, pan_m: [0.0; 3] }
    }
}

impl Camera {
    /// The camera `view` frames on `frame` for a `width × height` picture, with no adjustment.
    pub fn new(view: View, frame: &Frame, width: u32, height: u32) -> Self {
        Self::adjusted(view, frame, width, height, Adjust::default())
    }

    /// The camera `view` frames on `frame`, then zoomed and panned by `adjust`.
    pub fn adjusted(view: View, frame: &Frame, width: u32, height: u32, adjust: Adjust) -> Self {
        let zoom = adjust.zoom.clamp(1e-3, 1e4);
        let [px, py, pz] = adjust.pan_m;
        match view {
            View::Side | View::Contact => {
                let (c, w, h) = if view == View::Side { side_framing(frame) } else { contact_framing(frame) };
                Self::plane([c[0] + px, c[1] + py], w / zoom, h / zoom, width, height, frame.plane)
            }
            View::Orbit { azimuth_deg, elevation_deg, distance_m } => {
                let (lo, hi) = bounds(frame);
                let target = world(&frame.plane, [0.5 * (lo[0] + hi[0]) + px, 0.5 * (lo[1] + hi[1]) + py, pz]);
                let radius = (0.5 * ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2)).sqrt()) as f32 + 0.5;
                let fov = FOV_DEG.to_radians();
                let aspect = width.max(1) as f32 / height.max(1) as f32;
                // Framed in the lower 78 % of the picture: the caption takes the top.
                let fit = radius / (0.5 * fov * aspect.min(1.0)).sin() / 0.78;
                let dist = (distance_m.map_or(fit, |d| d as f32) / zoom as f32).max(0.5);
                let (az, el) = (azimuth_deg.to_radians() as f32, elevation_deg.to_radians().clamp(-1.5, 1.5) as f32);
                // From the plane's +z towards its +x: the same view of the linkage whichever way the platform turns.
                let (a, e) = (az as f64, el as f64);
                let d = frame.plane.rotation * nalgebra::Vector3::new(e.cos() * a.sin(), e.sin(), e.cos() * a.cos());
                let dir = Vec3::new(d.x as f32, d.y as f32, d.z as f32);
                let view = look_at_mat4(target + dir * dist, target, Vec3::Y);
                let proj = perspective(fov, aspect, 0.1, dist + 4.0 * radius + 20.0);
                let below_caption = Mat4::from_translation(Vec3::new(0.0, -0.22, 0.0));
                Self {
                    view_proj: below_caption * proj * view,
                    light: (dir + Vec3::new(0.3, 0.8, 0.0)).normalize(),
                    min: [lo[0], lo[1]],
                    max: [hi[0], hi[1]],
                    perspective: true,
                    plane: frame.plane,
                }
            }
        }
    }

    /// An orthographic view of the plane of motion (`plane`'s x–y) centred at `c`, at least `w` × `h` metres.
    fn plane(c: [f64; 2], w: f64, h: f64, width: u32, height: u32, plane: Isometry3<f64>) -> Self {
        let (mut w, mut h) = (w, h);
        let aspect = width.max(1) as f64 / height.max(1) as f64;
        if w / h > aspect {
            h = w / aspect;
        } else {
            w = h * aspect;
        }
        let min = [c[0] - 0.5 * w, c[1] - 0.5 * h];
        let max = [c[0] + 0.5 * w, c[1] + 0.5 * h];
        let eye = world(&plane, [c[0], c[1], 50.0]);
        let up = plane.rotation * nalgebra::Vector3::y();
        let view = look_at_mat4(eye, world(&plane, [c[0], c[1], 0.0]), Vec3::new(up.x as f32, up.y as f32, up.z as f32));
        // Depth 0..1, as wgpu wants (the Direct3D convention).
        let proj = orthographic((-0.5 * w) as f32, (0.5 * w) as f32, (-0.5 * h) as f32, (0.5 * h) as f32, 1.0, 100.0);
        let l = plane.rotation * nalgebra::Vector3::new(0.35, 0.8, 0.5).normalize();
        Self { view_proj: proj * view, light: Vec3::new(l.x as f32, l.y as f32, l.z as f32), min, max, perspective: false, plane }
    }

    /// Where world point `p` lands in a `width × height` picture, in pixels from the top left.
    pub fn project(&self, p: Vec3, width: u32, height: u32) -> [f32; 2] {
        let c = self.view_proj * Vec4::new(p.x, p.y, p.z, 1.0);
        let ndc = [c.x / c.w, c.y / c.w];
        [(0.5 * (ndc[0] + 1.0)) * width as f32, (0.5 * (1.0 - ndc[1])) * height as f32]
    }
}
