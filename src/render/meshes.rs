//! Triangle meshes for the picture: boxes, cylinders, spheres and arrows, and a frame's machine, obstacles and contact built from them.

use parry3d_f64::glamx::glam::{Quat, Vec3};

use crate::frame::Frame;
use crate::model::Model;

#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Vertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    pub color: [f32; 4],
}

/// Triangles with per-vertex normals and colours.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    pub vertices: Vec<Vertex>,
    pub indices: Vec<u32>,
}

pub type Rgba = [f32; 4];

pub const STEEL: Rgba = [0.93, 0.66, 0.12, 1.0];
pub const PIN: Rgba = [0.18, 0.18, 0.2, 1.0];
pub const EDGE: Rgba = [0.85, 0.08, 0.08, 1.0];
pub const ROCK: Rgba = [0.56, 0.52, 0.47, 1.0];
pub const FACE: Rgba = [0.5, 0.46, 0.42, 0.45];
pub const CONTACT: Rgba = [0.05, 0.75, 0.2, 1.0];
pub const GRID: Rgba = [0.78, 0.8, 0.84, 1.0];
pub const TRAIL: Rgba = [0.45, 0.1, 0.55, 1.0];

/// Blue (compressed) through white to red (stretched), for `x` in [−1, 1].
pub fn diverging(x: f64) -> Rgba {
    let x = x.clamp(-1.0, 1.0) as f32;
    if x >= 0.0 { [1.0, 1.0 - 0.8 * x, 1.0 - 0.85 * x, 1.0] } else { [1.0 + 0.85 * x, 1.0 + 0.6 * x, 1.0, 1.0] }
}

impl Mesh {
    fn push(&mut self, p: Vec3, n: Vec3, c: Rgba) -> u32 {
        self.vertices.push(Vertex { position: p.to_array(), normal: n.to_array(), color: c });
        (self.vertices.len() - 1) as u32
    }

    /// A flat triangle (both faces lit: the shader is two-sided).
    pub fn triangle(&mut self, a: Vec3, b: Vec3, c: Vec3, color: Rgba) {
        let n = (b - a).cross(c - a).normalize_or_zero();
        let i = self.push(a, n, color);
        self.push(b, n, color);
        self.push(c, n, color);
        self.indices.extend([i, i + 1, i + 2]);
    }

    /// A box with its centre at `c`, turned by `r`, of half extents `h`.
    pub fn cuboid(&mut self, c: Vec3, r: Quat, h: Vec3, color: Rgba) {
        let axes = [Vec3::X, Vec3::Y, Vec3::Z];
        for (k, &n) in axes.iter().enumerate() {
            let (u, v) = (axes[(k + 1) % 3], axes[(k + 2) % 3]);
            for s in [1.0f32, -1.0] {
                let face = n * s * h[k];
                let (du, dv) = (u * h[(k + 1) % 3], v * h[(k + 2) % 3]);
                let corners = [face - du - dv, face + du - dv, face + du + dv, face - du + dv].map(|p| c + r * p);
                let normal = r * (n * s);
                let base = self.vertices.len() as u32;
                for p in corners {
                    self.push(p, normal, color);
                }
                let quad = if s > 0.0 { [0, 1, 2, 0, 2, 3] } else { [0, 2, 1, 0, 3, 2] };
                self.indices.extend(quad.map(|q| base + q));
            }
        }
    }

    /// A cylinder (or, with `r1 = 0`, a cone) from `a` to `b`.
    pub fn cylinder(&mut self, a: Vec3, b: Vec3, r0: f32, r1: f32, color: Rgba) {
        let axis = b - a;
        if axis.length() < 1e-9 {
            return;
        }
        let rot = Quat::from_rotation_arc(Vec3::Z, axis.normalize());
        let n = 16;
        let base = self.vertices.len() as u32;
        for i in 0..=n {
            let t = i as f32 / n as f32 * std::f32::consts::TAU;
            let radial = rot * Vec3::new(t.cos(), t.sin(), 0.0);
            self.push(a + radial * r0, radial, color);
            self.push(b + radial * r1, radial, color);
        }
        for i in 0..n as u32 {
            let (p, q) = (base + 2 * i, base + 2 * i + 2);
            self.indices.extend([p, q, p + 1, q, q + 1, p + 1]);
        }
        // Caps.
        for (centre, r, normal) in [(a, r0, -axis.normalize()), (b, r1, axis.normalize())] {
            if r <= 0.0 {
                continue;
            }
            let c = self.push(centre, normal, color);
            let ring = self.vertices.len() as u32;
            for i in 0..=n {
                let t = i as f32 / n as f32 * std::f32::consts::TAU;
                self.push(centre + rot * Vec3::new(t.cos(), t.sin(), 0.0) * r, normal, color);
            }
            for i in 0..n as u32 {
                self.indices.extend([c, ring + i, ring + i + 1]);
            }
        }
    }

    pub fn sphere(&mut self, c: Vec3, r: f32, color: Rgba) {
        let (rings, segs) = (8, 16);
        let base = self.vertices.len() as u32;
        for i in 0..=rings {
            let phi = i as f32 / rings as f32 * std::f32::consts::PI;
            for j in 0..=segs {
                let th = j as f32 / segs as f32 * std::f32::consts::TAU;
                let n = Vec3::new(phi.sin() * th.cos(), phi.cos(), phi.sin() * th.sin());
                self.push(c + n * r, n, color);
            }
        }
        let w = segs as u32 + 1;
        for i in 0..rings as u32 {
            for j in 0..segs as u32 {
                let (p, q) = (base + i * w + j, base + (i + 1) * w + j);
                self.indices.extend([p, q, p + 1, q, q + 1, p + 1]);
            }
        }
    }

    /// An arrow from `a` along `dir` of length `len`.
    pub fn arrow(&mut self, a: Vec3, dir: Vec3, len: f32, radius: f32, color: Rgba) {
        let d = dir.normalize_or_zero();
        let head = (0.25 * len).min(6.0 * radius);
        self.cylinder(a, a + d * (len - head), radius, radius, color);
        self.cylinder(a + d * (len - head), a + d * len, 2.5 * radius, 0.0, color);
    }
}

fn v3(p: [f64; 2], z: f64) -> Vec3 {
    Vec3::new(p[0] as f32, p[1] as f32, z as f32)
}

/// Impulses are drawn 1 m long per this many N·s, forces per this many N (capped to stay in the picture).
pub const IMPULSE_PER_M: f64 = 2.0e3;
pub const FORCE_PER_M: f64 = 2.0e5;
/// A cylinder's colour is fully saturated at this extension, either way.
pub const EXTENSION_SCALE_M: f64 = 2.0e-3;

/// The contact arrow's length: the impulse, or else the holding force, on its scale, kept
/// between 0.3 and 4 m so it stays visible and in the picture.
pub fn arrow_length(c: &crate::frame::ContactFrame) -> f64 {
    let len = if c.impulse_n_s > 0.0 { c.impulse_n_s / IMPULSE_PER_M } else { c.force_n / FORCE_PER_M };
    len.clamp(0.3, 4.0)
}

/// Everything but the background grid for one frame: machine, cylinders, obstacles, contact.
pub fn scene(model: &Model, frame: &Frame) -> Mesh {
    let mut m = Mesh::default();
    let width = model.machine.edge_width_m;
    let depth = (0.35 * width).clamp(0.15, 0.6);
    // The chassis: a block round the boom foot pin, which the planar model holds fixed.
    m.cuboid(Vec3::new(-0.6, -0.2, 0.0), Quat::IDENTITY, Vec3::new(0.8, 0.5, (0.5 * depth + 0.1) as f32), [0.35, 0.36, 0.4, 1.0]);
    let n = frame.links.len();
    for (i, l) in frame.links.iter().enumerate() {
        let thick = 0.14 + 0.06 * (n - i) as f32;
        let mid = [l.origin_m[0] + 0.5 * l.length_m * l.angle_rad.cos(), l.origin_m[1] + 0.5 * l.length_m * l.angle_rad.sin()];
        let r = Quat::from_rotation_z(l.angle_rad as f32);
        let z_half = if i + 1 == n { 0.5 * width as f32 } else { 0.5 * depth as f32 };
        m.cuboid(v3(mid, 0.0), r, Vec3::new(0.5 * l.length_m as f32, 0.5 * thick, z_half), STEEL);
        m.cylinder(v3(l.origin_m, -z_half as f64 - 0.06), v3(l.origin_m, z_half as f64 + 0.06), 0.07, 0.07, PIN);
    }
    // Where the edge has been: a thin dark line in the plane of motion.
    for w in frame.trail_m.windows(2) {
        m.cylinder(v3(w[0], 0.0), v3(w[1], 0.0), 0.012, 0.012, TRAIL);
    }
    // An edge inside an obstacle is ringed in red, bigger the deeper it is.
    if let Some(p) = &frame.penetration {
        m.sphere(v3(frame.edge_m, 0.0), (0.08 + 2.0 * p.depth_m).min(0.5) as f32, [0.9, 0.05, 0.05, 1.0]);
    }
    // The cutting edge along z through K.
    let half = 0.5 * width;
    m.cylinder(v3(frame.edge_m, -half), v3(frame.edge_m, half), 0.045, 0.045, EDGE);
    // Cylinders in front of the links (towards the viewer), barrel on the parent's end.
    let zc = 0.5 * depth + 0.12;
    for c in frame.cylinders.iter().flatten() {
        let (a, b) = (v3(c.parent_end_m, zc), v3(c.child_end_m, zc));
        let color = diverging(c.extension_m / EXTENSION_SCALE_M);
        let split = a + (b - a) * 0.6;
        m.cylinder(a, split, 0.11, 0.11, color);
        m.cylinder(split - (b - a) * 0.05, b, 0.055, 0.055, [0.8, 0.82, 0.86, 1.0]);
        m.sphere(a, 0.08, PIN);
        m.sphere(b, 0.07, PIN);
    }
    if let Some(c) = frame.contact {
        let p = Vec3::new(c.point_m[0] as f32, c.point_m[1] as f32, c.point_m[2] as f32);
        let dir = Vec3::new(c.normal[0] as f32, c.normal[1] as f32, c.normal[2] as f32);
        m.sphere(p, 0.07, CONTACT);
        m.arrow(p, dir, arrow_length(&c) as f32, 0.035, CONTACT);
    }
    // Last, so that translucent faces blend over everything they stand in front of.
    for o in &model.obstacles {
        obstacle(&mut m, o);
    }
    m
}

fn obstacle(m: &mut Mesh, o: &crate::model::Obstacle) {
    let t = o.pose.translation;
    let p = Vec3::new(t.x as f32, t.y as f32, t.z as f32);
    let q = o.pose.rotation;
    let r = Quat::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32);
    let shape = o.shape.as_ref();
    if let Some(h) = shape.as_halfspace() {
        // A half-space has no end, and the paper's head-on face cuts through the bucket behind the
        // edge: a translucent patch, 3 m along the face and 0.2 m deep behind it, shows where the
        // face is without hiding the machine. Obstacles are drawn last, so it blends over it.
        let n = r * Vec3::new(h.normal.x as f32, h.normal.y as f32, h.normal.z as f32);
        let patch = Quat::from_rotation_arc(Vec3::X, n);
        m.cuboid(p - n * 0.1, patch, Vec3::new(0.1, 1.5, 1.5), FACE);
    } else if let Some(b) = shape.as_cuboid() {
        let h = b.half_extents;
        m.cuboid(p, r, Vec3::new(h.x as f32, h.y as f32, h.z as f32), ROCK);
    } else if let Some(b) = shape.as_ball() {
        m.sphere(p, b.radius as f32, ROCK);
    } else if let Some((vertices, triangles)) = crate::geometry::triangles(shape) {
        let w = |k: u32| {
            let v = vertices[k as usize];
            p + r * Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32)
        };
        for t in triangles {
            m.triangle(w(t[0]), w(t[1]), w(t[2]), ROCK);
        }
    }
}

/// A 1 m grid in the plane of motion, behind everything, from `min` to `max` (world x, y).
pub fn grid(min: [f64; 2], max: [f64; 2], z: f32) -> Mesh {
    let mut m = Mesh::default();
    let w = 0.012;
    let (x0, x1, y0, y1) = (min[0].floor(), max[0].ceil(), min[1].floor(), max[1].ceil());
    let mut x = x0;
    while x <= x1 {
        let mid = Vec3::new(x as f32, (0.5 * (y0 + y1)) as f32, z);
        m.cuboid(mid, Quat::IDENTITY, Vec3::new(w, (0.5 * (y1 - y0)) as f32, 0.001), GRID);
        x += 1.0;
    }
    let mut y = y0;
    while y <= y1 {
        let mid = Vec3::new((0.5 * (x0 + x1)) as f32, y as f32, z);
        m.cuboid(mid, Quat::IDENTITY, Vec3::new((0.5 * (x1 - x0)) as f32, w, 0.001), GRID);
        y += 1.0;
    }
    m
}

impl Mesh {
    pub fn append(&mut self, other: &Mesh) {
        let base = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.indices.extend(other.indices.iter().map(|i| i + base));
    }
}
