//! Cameras: the side view, orthographic on the plane of motion and framed on the whole machine and what it strikes.

use parry3d_f64::glamx::glam::camera::rh::{proj::directx::orthographic, view::look_at_mat4};
use parry3d_f64::glamx::glam::{Mat4, Vec3, Vec4};

use crate::frame::Frame;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub view_proj: Mat4,
    /// Direction towards the light, world.
    pub light: Vec3,
    /// The world rectangle (x, y) the picture shows.
    pub min: [f64; 2],
    pub max: [f64; 2],
}

impl Camera {
    /// Looking along −z at the x–y plane, x to the right and y up, fitted to the frame's bodies,
    /// cylinders and contact with a margin, at the picture's aspect ratio.
    pub fn side(frame: &Frame, width: u32, height: u32) -> Self {
        let mut lo = [0.0f64, 0.0];
        let mut hi = [0.0f64, 0.0];
        let mut take = |p: [f64; 2]| {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        };
        take([-1.4, -0.7]);
        take([0.2, 0.3]);
        for l in &frame.links {
            take(l.origin_m);
            take([l.origin_m[0] + l.length_m * l.angle_rad.cos(), l.origin_m[1] + l.length_m * l.angle_rad.sin()]);
        }
        for c in frame.cylinders.iter().flatten() {
            take(c.parent_end_m);
            take(c.child_end_m);
        }
        take(frame.edge_m);
        if let Some(c) = frame.contact {
            take([c.point_m[0], c.point_m[1]]);
        }
        let margin = 0.12 * (hi[0] - lo[0]).max(hi[1] - lo[1]) + 0.3;
        let (mut w, mut h) = (hi[0] - lo[0] + 2.0 * margin, hi[1] - lo[1] + 2.0 * margin);
        let aspect = width.max(1) as f64 / height.max(1) as f64;
        if w / h > aspect {
            h = w / aspect;
        } else {
            w = h * aspect;
        }
        let c = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
        let min = [c[0] - 0.5 * w, c[1] - 0.5 * h];
        let max = [c[0] + 0.5 * w, c[1] + 0.5 * h];
        let eye = Vec3::new(c[0] as f32, c[1] as f32, 50.0);
        let view = look_at_mat4(eye, Vec3::new(c[0] as f32, c[1] as f32, 0.0), Vec3::Y);
        // Depth 0..1, as wgpu wants (the Direct3D convention).
        let proj = orthographic((-0.5 * w) as f32, (0.5 * w) as f32, (-0.5 * h) as f32, (0.5 * h) as f32, 1.0, 100.0);
        Self { view_proj: proj * view, light: Vec3::new(0.35, 0.8, 0.5).normalize(), min, max }
    }

    /// Where world point `p` lands in a `width × height` picture, in pixels from the top left.
    pub fn project(&self, p: Vec3, width: u32, height: u32) -> [f32; 2] {
        let c = self.view_proj * Vec4::new(p.x, p.y, p.z, 1.0);
        let ndc = [c.x / c.w, c.y / c.w];
        [(0.5 * (ndc[0] + 1.0)) * width as f32, (0.5 * (1.0 - ndc[1])) * height as f32]
    }
}
