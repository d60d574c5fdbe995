//! Triangle meshes for the picture: boxes, cylinders, spheres and arrows, and a frame's machine, obstacles and contact built from them.

use parry3d_f64::glamx::glam::{Quat, Vec3};

use koparka_model::{Model, Obstacle};
use koparka_record::frame::Frame;
use koparka_record::style::*;

/// One vertex, laid out as `shaders/mesh.wgsl` reads it.
#[repr(C)]
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Vertex {
    /// Position (world), m.
    pub position: [f32; 3],
    /// Unit normal (world) for the lighting; zero on a degenerate triangle.
    pub normal: [f32; 3],
    /// Linear RGBA ([`Rgba`]); alpha below 1 puts its triangle among the translucent.
    pub color: [f32; 4],
}

/// Triangles with per-vertex normals and colours: opaque ones, and translucent ones drawn after
/// them, blended (opaque triangles skip blending, which the software driver pays for per sample).
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// Every vertex, for both lists.
    pub vertices: Vec<Vertex>,
    /// The opaque triangles: three indices into `vertices` each.
    pub indices: Vec<u32>,
    /// The translucent triangles (alpha below 1), likewise: drawn after the opaque, blended.
    pub translucent: Vec<u32>,
}

impl Mesh {
    fn list(&mut self, color: Rgba) -> &mut Vec<u32> {
        if color[3] < 1.0 { &mut self.translucent } else { &mut self.indices }
    }

    /// Whether it has no triangle.
    pub fn is_empty(&self) -> bool {
        self.indices.is_empty() && self.translucent.is_empty()
    }

    /// How many triangles it has, opaque and translucent.
    pub fn triangles(&self) -> usize {
        (self.indices.len() + self.translucent.len()) / 3
    }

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
        self.list(color).extend([i, i + 1, i + 2]);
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
                self.list(color).extend(quad.map(|q| base + q));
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
            self.list(color).extend([p, q, p + 1, q, q + 1, p + 1]);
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
                self.list(color).extend([c, ring + i, ring + i + 1]);
            }
        }
    }

    /// A tube of `sides` faces along a polyline in the plane z = const, without caps: one ring
    /// per point, so a long trail costs 2·sides triangles a point.
    pub fn tube(&mut self, points: &[Vec3], radius: f32, sides: u32, color: Rgba) {
        if points.len() < 2 {
            return;
        }
        let base = self.vertices.len() as u32;
        for (i, &p) in points.iter().enumerate() {
            let (a, b) = (points[i.saturating_sub(1)], points[(i + 1).min(points.len() - 1)]);
            let t = (b - a).normalize_or_zero();
            let side = Vec3::new(-t.y, t.x, 0.0);
            for k in 0..sides {
                let th = k as f32 / sides as f32 * std::f32::consts::TAU;
                let n = side * th.cos() + Vec3::Z * th.sin();
                self.push(p + n * radius, n, color);
            }
        }
        for i in 0..points.len() as u32 - 1 {
            for k in 0..sides {
                let (p, q) = (base + i * sides + k, base + i * sides + (k + 1) % sides);
                self.list(color).extend([p, q, p + sides, q, q + sides, p + sides]);
            }
        }
    }

    /// A flat rectangle round `c` spanned by half sides `u` and `v`.
    pub fn quad(&mut self, c: Vec3, u: Vec3, v: Vec3, color: Rgba) {
        let n = u.cross(v).normalize_or_zero();
        let base = self.vertices.len() as u32;
        for p in [c - u - v, c + u - v, c + u + v, c - u + v] {
            self.push(p, n, color);
        }
        self.list(color).extend([0, 1, 2, 0, 2, 3].map(|q| base + q));
    }

    /// A sphere round `c` of radius `r`: 8 rings of 16 segments.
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
                self.list(color).extend([p, q, p + 1, q, q + 1, p + 1]);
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

fn p3(p: [f64; 3]) -> Vec3 {
    Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32)
}

/// A link's orientation for the GPU.
fn quat(pose: &nalgebra::Isometry3<f64>) -> Quat {
    let r = pose.rotation;
    Quat::from_xyzw(r.i as f32, r.j as f32, r.k as f32, r.w as f32)
}

/// What a picture may leave out (the viewer's toggles); pictures from the command line show all.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layers {
    /// The 1 m grid: a backdrop in the side views, a floor in perspective.
    pub grid: bool,
    /// The edge's trail.
    pub trail: bool,
    /// The contact's point, arrow and frame, the gap lines, and the supports' force arrows.
    pub contact: bool,
    /// Cylinders coloured by their extension ([`diverging`]); plain grey without.
    pub cylinder_colours: bool,
    /// The obstacles, and in the side views their sections.
    pub obstacles: bool,
    /// Obstacle meshes as wireframes with their face normals, faces wound against a neighbour in red.
    pub wireframe: bool,
}

impl Default for Layers {
    fn default() -> Self {
        Self { grid: true, trail: true, contact: true, cylinder_colours: true, obstacles: true, wireframe: false }
    }
}

/// The chassis block round the boom foot pin, drawn for a machine without an undercarriage: its
/// lower left corner (world x, y), m.
pub const CHASSIS_MIN: [f64; 2] = [-1.4, -0.7];
/// The chassis block's upper right corner (world x, y), m.
pub const CHASSIS_MAX: [f64; 2] = [0.2, 0.3];
const BARREL_PLAIN: Rgba = [0.62, 0.64, 0.7, 1.0];

/// What moves in one frame, but the grid: machine, cylinders, trail, contact. The obstacles are
/// fixed for a whole model and built apart ([`obstacles`]), so the renderer can keep them on the
/// device.
pub fn scene(model: &Model, frame: &Frame, layers: &Layers) -> Mesh {
    let mut m = Mesh::default();
    let width = model.machine.edge_width_m;
    let depth = koparka_record::frame::link_depth(width);
    match &frame.base {
        // The chassis: a block round the boom foot pin, which the planar model holds fixed.
        None => {
            let (lo, hi) = (CHASSIS_MIN, CHASSIS_MAX);
            let centre = p3([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.0]);
            let half = Vec3::new((0.5 * (hi[0] - lo[0])) as f32, (0.5 * (hi[1] - lo[1])) as f32, (0.5 * depth + 0.1) as f32);
            m.cuboid(centre, Quat::IDENTITY, half, [0.35, 0.36, 0.4, 1.0]);
        }
        Some(b) => undercarriage(&mut m, b, layers),
    }
    for (i, l) in frame.links.iter().enumerate() {
        // Each body where the tree's forward kinematics puts it, the pin along its z: the last a
        // bucket's shell from its pin to the edge, the others box sections tapering outwards.
        let body = koparka_record::frame::LinkBody::of(model, i);
        let z_half = body.half_width();
        match body {
            koparka_record::frame::LinkBody::Bucket { side, z_half } => bucket(&mut m, l, side, z_half, model.machine.bucket_teeth),
            koparka_record::frame::LinkBody::BucketMesh { .. } => {
                if let Some((v, t)) = &model.machine.bucket_mesh {
                    for tri in t {
                        let [a, b, c] = tri.map(|k| p3(l.point(v[k as usize])));
                        m.triangle(a, b, c, BUCKET);
                    }
                }
            }
            koparka_record::frame::LinkBody::Tapered { h0, h1, z0, z1 } => tapered(&mut m, l, h0, h1, z0, z1),
        }
        // A body inside an obstacle, which the model does not see (only the edge collides): its
        // hull's edges in red.
        let overlapping = frame.overlaps.iter().any(|o| o.link == l.name);
        if let (true, koparka_record::frame::LinkBody::BucketMesh { .. }, Some((v, t))) = (overlapping, body, &model.machine.bucket_mesh) {
            for tri in t {
                for k in 0..3 {
                    m.cylinder(p3(l.point(v[tri[k] as usize])), p3(l.point(v[tri[(k + 1) % 3] as usize])), 0.01, 0.01, OVERLAP);
                }
            }
        } else if overlapping {
            let v: Vec<Vec3> = body.points(model, l.length_m).into_iter().map(|p| p3(l.point(p))).collect();
            for a in 0..v.len() {
                for b in a + 1..v.len() {
                    // The hull's outline: each box edge, or the bucket's profile and its ends across.
                    let (pa, pb) = (body.points(model, l.length_m)[a], body.points(model, l.length_m)[b]);
                    let box_edge =
                        matches!(body, koparka_record::frame::LinkBody::Tapered { .. }) && (0..3).filter(|&k| pa[k] != pb[k]).count() == 1;
                    let shell_edge = matches!(body, koparka_record::frame::LinkBody::Bucket { .. })
                        && (b == a + 2 || (b == a + 1 && a % 2 == 0 && (a == 0 || b + 1 == v.len())));
                    if box_edge || shell_edge {
                        m.cylinder(v[a], v[b], 0.02, 0.02, OVERLAP);
                    }
                }
            }
        }
        m.cylinder(p3(l.point([0.0, 0.0, -z_half - 0.06])), p3(l.point([0.0, 0.0, z_half + 0.06])), 0.07, 0.07, PIN);
    }
    // Where the edge has been: a thin dark line.
    if layers.trail {
        let trail: Vec<Vec3> = frame.trail_m.iter().map(|&p| p3(p)).collect();
        m.tube(&trail, 0.012, 6, TRAIL);
    }
    let edge = frame.edge;
    // An edge inside an obstacle is ringed in red, bigger the deeper it is.
    if let Some(p) = &frame.penetration {
        m.sphere(p3(edge.middle_m), (0.08 + 2.0 * p.depth_m).min(0.5) as f32, [0.9, 0.05, 0.05, 1.0]);
    }
    // The cutting edge along its axis through K.
    let half = 0.5 * width;
    m.cylinder(p3(edge.point_along(-half)), p3(edge.point_along(half)), 0.045, 0.045, EDGE);
    // Cylinders in front of the links (towards the viewer: along the pins, +z for the paper's
    // machine), barrel on the parent's end.
    let zc = 0.5 * depth + 0.12;
    for (c, l) in frame.cylinders.iter().zip(&frame.links).filter_map(|(c, l)| Some((c.as_ref()?, l))) {
        let front = l.pose.rotation * nalgebra::Vector3::z() * zc;
        let shift = |p: [f64; 3]| p3([p[0] + front.x, p[1] + front.y, p[2] + front.z]);
        let (a, b) = (shift(c.parent_end_m), shift(c.child_end_m));
        // An oil column by its cap-side pressure (docs/model.md §9), a Kelvin–Voigt one by its extension.
        let shade = match c.p_cap_pa {
            Some(p) => p / koparka_record::style::PRESSURE_SCALE_PA,
            None => c.extension_m / EXTENSION_SCALE_M,
        };
        let color = if layers.cylinder_colours { diverging(shade) } else { BARREL_PLAIN };
        let split = a + (b - a) * 0.6;
        m.cylinder(a, split, 0.11, 0.11, color);
        m.cylinder(split - (b - a) * 0.05, b, 0.055, 0.055, [0.8, 0.82, 0.86, 1.0]);
        // An open relief: a bright ring round the barrel at its port, the cap end or the rod end.
        for (open, at) in c.relief_open.iter().zip([a + (b - a) * 0.06, split - (b - a) * 0.06]) {
            if *open {
                let d = (b - a) * 0.03;
                m.cylinder(at - d, at + d, 0.16, 0.16, koparka_record::style::RELIEF_OPEN);
            }
        }
        m.sphere(a, 0.08, PIN);
        m.sphere(b, 0.07, PIN);
    }
    // The gap before contact: a thin line from the edge's axis to each obstacle within 1 m.
    if layers.contact {
        for g in &frame.gaps {
            m.cylinder(p3(g.from_m), p3(g.to_m), 0.01, 0.01, GAP_LINE);
            m.sphere(p3(g.to_m), 0.025, GAP_LINE);
        }
    }
    if let Some(c) = frame.contact.filter(|_| layers.contact) {
        let p = Vec3::new(c.point_m[0] as f32, c.point_m[1] as f32, c.point_m[2] as f32);
        let dir = Vec3::new(c.normal[0] as f32, c.normal[1] as f32, c.normal[2] as f32);
        m.sphere(p, 0.07, CONTACT);
        m.arrow(p, dir, arrow_length(c.impulse_n_s, c.force_n) as f32, 0.035, CONTACT);
        // The contact's frame, as MuJoCo draws one: the normal and two tangents, the first along
        // the edge's axis where it lies in the tangent plane.
        let axis = Vec3::new(frame.edge.axis[0] as f32, frame.edge.axis[1] as f32, frame.edge.axis[2] as f32);
        let t1 = {
            let along = axis - dir * axis.dot(dir);
            if along.length() > 1e-3 { along.normalize() } else { dir.any_orthonormal_vector() }
        };
        let t2 = dir.cross(t1);
        for t in [t1, t2] {
            m.arrow(p, t, 0.25, 0.012, TANGENT);
        }
        // A mesh's face touched: its outline.
        if let Some(face) = c.face {
            for k in 0..3 {
                m.cylinder(p3(face[k]), p3(face[(k + 1) % 3]), 0.015, 0.015, CONTACT);
            }
        }
    }
    m
}

/// A link as a box section from its proximal pin (`h0` deep, `z0` half-wide) to its distal one
/// (`h1`, `z1`): a real boom or arm tapers towards its tip.
fn tapered(m: &mut Mesh, l: &koparka_record::frame::LinkFrame, h0: f64, h1: f64, z0: f64, z1: f64) {
    let len = l.length_m;
    let corner = |end: usize, sy: f64, sz: f64| {
        let (x, h, z) = if end == 0 { (0.0, h0, z0) } else { (len, h1, z1) };
        p3(l.point([x, 0.5 * h * sy, z * sz]))
    };
    let quad = |m: &mut Mesh, a: Vec3, b: Vec3, c: Vec3, d: Vec3| {
        m.triangle(a, b, c, STEEL);
        m.triangle(a, c, d, STEEL);
    };
    for (sy, sz, ty, tz) in [(1.0, 1.0, 1.0, -1.0), (1.0, -1.0, -1.0, -1.0), (-1.0, -1.0, -1.0, 1.0), (-1.0, 1.0, 1.0, 1.0)] {
        quad(m, corner(0, sy, sz), corner(1, sy, sz), corner(1, ty, tz), corner(0, ty, tz));
    }
    for end in [0, 1] {
        quad(m, corner(end, 1.0, 1.0), corner(end, 1.0, -1.0), corner(end, -1.0, -1.0), corner(end, -1.0, 1.0));
    }
}

/// The bucket drawn from its link: a curved back plate from the pin to the cutting edge,
/// bulging to the side its centre of mass lies on (`side`, ±1 along the link's y), side plates
/// closing it, a wear strip along the edge and `teeth` teeth on it. Drawn only: the contact
/// feature stays the cutting edge (docs/model.md §6).
fn bucket(m: &mut Mesh, l: &koparka_record::frame::LinkFrame, side: f64, z_half: f64, teeth: u32) {
    let len = l.length_m;
    let profile = koparka_record::frame::bucket_profile(len, side);
    let at = |p: [f64; 2], z: f64| p3(l.point([p[0], p[1], z]));
    for w in profile.windows(2) {
        let (a, b) = (w[0], w[1]);
        m.triangle(at(a, -z_half), at(b, -z_half), at(b, z_half), BUCKET);
        m.triangle(at(a, -z_half), at(b, z_half), at(a, z_half), BUCKET);
        // Side plates: the region between the profile and the chord from pin to edge.
        for z in [-z_half, z_half] {
            m.triangle(at([0.0, 0.0], z), at(a, z), at(b, z), BUCKET_SIDE);
        }
    }
    // The wear strip along the edge, just behind K on the mouth's side.
    let strip = p3(l.point([len - 0.05, 0.0, 0.0]));
    m.cuboid(strip, quat(&l.pose), Vec3::new(0.06, 0.035, z_half as f32), PIN);
    // Teeth: wedges ahead of the edge, evenly across it.
    for k in 0..teeth {
        let z = -z_half + (k as f64 + 0.5) * 2.0 * z_half / teeth as f64;
        let w = (0.3 * z_half / teeth as f64).max(0.015);
        let base = [len, 0.0];
        let tip = p3(l.point([len + 0.14, -side * 0.02, z]));
        let (a, b) = (at(base, z - w), at(base, z + w));
        let (c, d) = (p3(l.point([len - 0.02, side * 0.04, z])), p3(l.point([len - 0.02, -side * 0.04, z])));
        m.triangle(a, b, tip, PIN);
        m.triangle(c, a, tip, PIN);
        m.triangle(b, c, tip, PIN);
        m.triangle(d, a, tip, PIN);
        m.triangle(b, d, tip, PIN);
    }
}

/// Wheel radius and width drawn for tyres: the support point is the bottom of the wheel.
const WHEEL_RADIUS_M: f64 = 0.5;
const WHEEL_WIDTH_M: f64 = 0.45;
/// Support-force arrows: 1 m per this many newtons.
pub const SUPPORT_ARROW_N_PER_M: f64 = 1e5;

/// The undercarriage on its wheels (or stabilizer pads), the platform with cab and
/// counterweight, and each support's force as an upward arrow; a lifted support ringed in red.
fn undercarriage(m: &mut Mesh, b: &koparka_record::frame::BaseFrame, layers: &Layers) {
    let u = &b.undercarriage;
    let at = |pose: &nalgebra::Isometry3<f64>, p: [f64; 3]| {
        let w = pose * nalgebra::Point3::from(p);
        Vec3::new(w.x as f32, w.y as f32, w.z as f32)
    };
    // The wheels at the tyres' contour; stabilizers' pads at theirs, wider (docs/model.md §8).
    let (ha, hb, h1) = (0.5 * b.tyre_spacing_m[0], 0.5 * b.tyre_spacing_m[1], b.com_height_m);
    let (pa, pb) = (0.5 * b.spacing_m[0], 0.5 * b.spacing_m[1]);
    let body_y = -h1 + WHEEL_RADIUS_M + 0.05;
    m.cuboid(
        at(u, [0.0, body_y, 0.0]),
        quat(u),
        Vec3::new((ha + 0.6) as f32, 0.28, (hb - 0.5 * WHEEL_WIDTH_M - 0.05).max(0.3) as f32),
        CHASSIS,
    );
    for (k, s) in b.supports.iter().enumerate() {
        let side = if k % 2 == 0 { -1.0 } else { 1.0 };
        let (x, px) = if k < 2 { (ha, pa) } else { (-ha, -pa) };
        if b.stabilizers {
            // Pads let down at their own contour, each on an outrigger from the body; the wheels
            // just clear of the ground.
            let pad = at(u, [px, -h1 + 0.04, side * pb]);
            m.cuboid(pad, quat(u), Vec3::new(0.3, 0.04, 0.3), STEEL);
            m.cylinder(pad, at(u, [px.clamp(-ha - 0.5, ha + 0.5), body_y, side * (hb - 0.5 * WHEEL_WIDTH_M - 0.1)]), 0.08, 0.08, STEEL);
        }
        let lift = if b.stabilizers { 0.12 } else { 0.0 };
        let axle = [x, -h1 + WHEEL_RADIUS_M + lift, side * hb];
        let half = 0.5 * WHEEL_WIDTH_M;
        let (a, c) = (at(u, [axle[0], axle[1], axle[2] - half]), at(u, [axle[0], axle[1], axle[2] + half]));
        m.cylinder(a, c, WHEEL_RADIUS_M as f32, WHEEL_RADIUS_M as f32, TYRE);
        m.cylinder(a - (c - a) * 0.02, c + (c - a) * 0.02, 0.25, 0.25, PIN);
        let p = p3(s.point_m);
        if s.force_n > 0.0 {
            if layers.contact {
                m.arrow(
                    p - Vec3::Y * (s.force_n / SUPPORT_ARROW_N_PER_M) as f32,
                    Vec3::Y,
                    (s.force_n / SUPPORT_ARROW_N_PER_M) as f32,
                    0.03,
                    CONTACT,
                );
            }
        } else {
            // Lifted: nothing carried here.
            m.sphere(p, 0.12, [0.9, 0.05, 0.05, 1.0]);
        }
    }
    // The support polygon on the ground, its tipping lines in the order front, rear, left, right
    // (docs/model.md §10), one the mass centre is outside of in red; the mass centre itself,
    // with its plumb line down to its ground projection.
    let lift = |p: [f64; 3]| Vec3::new(p[0] as f32, 0.012, p[2] as f32);
    for (k, (_, [i, j])) in koparka_sim::stability::LINES.iter().enumerate() {
        let colour = if b.margins_m[k] < 0.0 { OVERLAP } else { SUPPORT_POLYGON };
        m.cylinder(lift(b.polygon_m[*i]), lift(b.polygon_m[*j]), 0.03, 0.03, colour);
    }
    let outside = b.margins_m.iter().any(|&x| x < 0.0);
    let colour = if outside { OVERLAP } else { MASS_CENTRE };
    let c = b.mass_centre_m;
    let (top, foot) = (p3(c), lift(c));
    m.sphere(top, 0.14, colour);
    m.cylinder(top, foot, 0.02, 0.02, colour);
    m.cylinder(foot, foot + Vec3::Y * 0.02, 0.16, 0.16, colour);
    let pf = &b.platform;
    m.cuboid(at(pf, [-0.4, 0.45, 0.0]), quat(pf), Vec3::new(1.7, 0.3, 1.15), STEEL_DARK);
    // Counterweight at the back, cab on the right of the boom.
    m.cuboid(at(pf, [-2.0, 0.85, 0.0]), quat(pf), Vec3::new(0.35, 0.45, 1.1), CHASSIS);
    m.cuboid(at(pf, [0.2, 1.35, 0.75]), quat(pf), Vec3::new(0.55, 0.6, 0.4), CAB);
}

/// The ground `y = 0` of a machine on an undercarriage: in the side views its section, earth
/// below a line (the bucket may work under it, in a trench), on the plane `z` behind the
/// machine; in perspective a plane under the wheels. `min`, `max` in the plane of motion.
pub fn ground(plane: &nalgebra::Isometry3<f64>, min: [f64; 2], max: [f64; 2], z: f64, perspective: bool) -> Mesh {
    let mut m = Mesh::default();
    let w = |x: f64, y: f64, z: f64| {
        let p = plane * nalgebra::Point3::new(x, y, z);
        Vec3::new(p.x as f32, p.y as f32, p.z as f32)
    };
    let (x0, x1) = (min[0] - 2.0, max[0] + 2.0);
    if perspective {
        let (cx, hx) = (0.5 * (x0 + x1), 0.5 * (x1 - x0));
        m.quad(w(cx, -0.002, 0.0), w(hx, 0.0, 0.0) - w(0.0, 0.0, 0.0), w(0.0, 0.0, 6.0) - w(0.0, 0.0, 0.0), EARTH_SEE_THROUGH);
        return m;
    }
    let y0 = min[1].min(0.0) - 2.0;
    let (cx, hx, cy, hy) = (0.5 * (x0 + x1), 0.5 * (x1 - x0), 0.5 * y0, -0.5 * y0);
    m.quad(w(cx, cy, z), w(hx, 0.0, 0.0) - w(0.0, 0.0, 0.0), w(0.0, hy, 0.0) - w(0.0, 0.0, 0.0), EARTH);
    m.quad(w(cx, 0.0, z + 0.01), w(hx, 0.0, 0.0) - w(0.0, 0.0, 0.0), w(0.0, 0.02, 0.0) - w(0.0, 0.0, 0.0), GROUND_LINE);
    m
}

/// The obstacles, where the model places them, from the same parry shapes the collision layer
/// uses. Drawn after everything [`scene`] and the grid draw (the translucent half-space patch
/// blends over the machine).
pub fn obstacles(obstacles: &[Obstacle]) -> Mesh {
    let mut m = Mesh::default();
    for o in obstacles {
        obstacle(&mut m, o);
    }
    m
}

fn obstacle(m: &mut Mesh, o: &Obstacle) {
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
    } else if let Some((vertices, triangles)) = koparka_sim::geometry::triangles(shape) {
        let w = |k: u32| {
            let v = vertices[k as usize];
            p + r * Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32)
        };
        for t in triangles {
            m.triangle(w(t[0]), w(t[1]), w(t[2]), ROCK);
        }
    }
}

/// Each obstacle cut by the plane of motion (`plane`'s z = 0), the way a section drawing shows
/// it: the cut filled on the solid side with an outline, the free side clear, so that a face seen
/// edge-on — a half-space, a mesh's walls — is a visible line with its solid behind it. Convex
/// shapes (cuboid, ball, convex) fill their whole section; a half-space shades a band behind its
/// face across the view's rectangle (`min`, `max`, in the plane); a mesh, open or closed, a band
/// behind each cut face, on the side its orientation says is inside. Built in the plane's
/// coordinates and carried into the world.
pub fn sections(obstacles: &[Obstacle], plane: &nalgebra::Isometry3<f64>, min: [f64; 2], max: [f64; 2]) -> Mesh {
    let mut m = Mesh::default();
    let span = (max[0] - min[0]).max(max[1] - min[1]);
    // About two pixels of a 720-pixel picture for the outline, twenty for a mesh's band.
    let line = (0.0015 * span).clamp(0.004, 0.05);
    let band = (0.03 * span).clamp(0.05, 0.4);
    for o in obstacles {
        // The shape's frame in the plane's: its points are carried by this into plane coordinates.
        let to_plane = plane.inverse() * iso_of(&o.pose);
        let pt = |v: [f64; 3]| to_plane * nalgebra::Point3::new(v[0], v[1], v[2]);
        let shape = o.shape.as_ref();
        if let Some(h) = shape.as_halfspace() {
            let n = to_plane.rotation * nalgebra::Vector3::new(h.normal.x, h.normal.y, h.normal.z);
            let o2 = to_plane.translation.vector;
            let n2 = [n.x, n.y];
            let len = (n2[0] * n2[0] + n2[1] * n2[1]).sqrt();
            // A face parallel to the plane has no line in it.
            if len < 1e-9 {
                continue;
            }
            let (lo, hi) = ([min[0] - 1.0, min[1] - 1.0], [max[0] + 1.0, max[1] + 1.0]);
            let rect = [[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]];
            // Solid where n·(x − o) < 0, with the plane's z = 0 put into the face's equation.
            let c = n.x * o2.x + n.y * o2.y + n.z * o2.z;
            let inside = |p: [f64; 2]| n.x * p[0] + n.y * p[1] - c;
            // A band behind the face, as for a mesh: the paper's head-on face is a wall the
            // machine itself stands inside, and filling all of it would bury the machine.
            let behind = |p: [f64; 2]| -inside(p) - band * len;
            let poly = clip(&clip(&rect, inside), behind);
            fill(&mut m, &poly, SECTION);
            if poly.len() >= 2 {
                // The face's line: where the clipped polygon's boundary has n·(x − o) = 0.
                let on: Vec<[f64; 2]> = poly.iter().copied().filter(|p| inside(*p).abs() < 1e-9 * (1.0 + span)).collect();
                if let [a, b, ..] = on[..] {
                    segment(&mut m, a, b, line, SECTION_LINE);
                }
            }
            continue;
        }
        if let Some(b) = shape.as_ball() {
            let c = pt([0.0; 3]);
            let r2 = b.radius * b.radius - c.z * c.z;
            if r2 <= 0.0 {
                continue;
            }
            let r = r2.sqrt();
            let poly: Vec<[f64; 2]> =
                (0..64).map(|k| std::f64::consts::TAU * k as f64 / 64.0).map(|a| [c.x + r * a.cos(), c.y + r * a.sin()]).collect();
            fill(&mut m, &poly, SECTION);
            outline(&mut m, &poly, line);
            continue;
        }
        let (vertices, triangles, convex) = if let Some(b) = shape.as_cuboid() {
            let h = b.half_extents;
            let v: Vec<[f64; 3]> = (0..8)
                .map(|k| [if k & 1 == 0 { -h.x } else { h.x }, if k & 2 == 0 { -h.y } else { h.y }, if k & 4 == 0 { -h.z } else { h.z }])
                .collect();
            let e = [[0, 1], [2, 3], [4, 5], [6, 7], [0, 2], [1, 3], [4, 6], [5, 7], [0, 4], [1, 5], [2, 6], [3, 7]];
            // Edges as degenerate triangles: only their crossings are needed for a convex section.
            (v, e.iter().map(|[a, b]| [*a as u32, *b as u32, *b as u32]).collect::<Vec<_>>(), true)
        } else if let Some((v, t)) = koparka_sim::geometry::triangles(shape) {
            (v, t, shape.as_convex_polyhedron().is_some())
        } else {
            continue;
        };
        let vs: Vec<nalgebra::Point3<f64>> = vertices.iter().map(|v| pt(*v)).collect();
        let mut crossings: Vec<[f64; 2]> = Vec::new();
        for t in &triangles {
            let [a, b, c] = t.map(|k| vs[k as usize]);
            let mut ends: Vec<[f64; 2]> = Vec::new();
            for (p, q) in [(a, b), (b, c), (c, a)] {
                if (p.z > 0.0) != (q.z > 0.0) {
                    let s = p.z / (p.z - q.z);
                    ends.push([p.x + s * (q.x - p.x), p.y + s * (q.y - p.y)]);
                }
            }
            if convex {
                crossings.extend(ends);
                continue;
            }
            if let [e0, e1] = ends[..] {
                // The solid side: against the face's outward normal, in the plane.
                let n = (b - a).cross(&(c - a));
                let n2 = nalgebra::Vector2::new(n.x, n.y);
                if n2.norm() < 1e-12 {
                    continue;
                }
                let inward = -n2.normalize() * band;
                let (p0, p1) = ([e0[0] + inward.x, e0[1] + inward.y], [e1[0] + inward.x, e1[1] + inward.y]);
                fill(&mut m, &[e0, e1, p1, p0], SECTION);
                segment(&mut m, e0, e1, line, SECTION_LINE);
            }
        }
        if convex && crossings.len() >= 3 {
            let (cx, cy) = crossings.iter().fold((0.0, 0.0), |(x, y), p| (x + p[0], y + p[1]));
            let centre = [cx / crossings.len() as f64, cy / crossings.len() as f64];
            crossings.sort_by(|p, q| (p[1] - centre[1]).atan2(p[0] - centre[0]).total_cmp(&(q[1] - centre[1]).atan2(q[0] - centre[0])));
            crossings.dedup_by(|p, q| (p[0] - q[0]).abs() < 1e-12 && (p[1] - q[1]).abs() < 1e-12);
            fill(&mut m, &crossings, SECTION);
            outline(&mut m, &crossings, line);
        }
    }
    m.transform(plane);
    m
}

/// The pose of an obstacle (parry's) as nalgebra's.
fn iso_of(p: &parry3d_f64::math::Pose) -> nalgebra::Isometry3<f64> {
    let (t, r) = (p.translation, p.rotation);
    nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(t.x, t.y, t.z),
        nalgebra::UnitQuaternion::new_normalize(nalgebra::Quaternion::new(r.w, r.x, r.y, r.z)),
    )
}

/// The part of convex polygon `poly` where `f ≤ 0` (Sutherland–Hodgman against one line, `f` linear).
fn clip(poly: &[[f64; 2]], f: impl Fn([f64; 2]) -> f64) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    for k in 0..poly.len() {
        let (p, q) = (poly[k], poly[(k + 1) % poly.len()]);
        let (fp, fq) = (f(p), f(q));
        if fp <= 0.0 {
            out.push(p);
        }
        if (fp <= 0.0) != (fq <= 0.0) {
            let s = fp / (fp - fq);
            out.push([p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1])]);
        }
    }
    out
}

/// A convex polygon (plane coordinates, z = 0) filled as a fan.
fn fill(m: &mut Mesh, poly: &[[f64; 2]], color: Rgba) {
    let v = |p: [f64; 2]| Vec3::new(p[0] as f32, p[1] as f32, 0.0);
    for k in 1..poly.len().saturating_sub(1) {
        m.triangle(v(poly[0]), v(poly[k]), v(poly[k + 1]), color);
    }
}

/// A closed polygon's outline.
fn outline(m: &mut Mesh, poly: &[[f64; 2]], width: f64) {
    for k in 0..poly.len() {
        segment(m, poly[k], poly[(k + 1) % poly.len()], width, SECTION_LINE);
    }
}

/// A line from `a` to `b` as a flat strip `width` wide, a hair in front of the fill.
fn segment(m: &mut Mesh, a: [f64; 2], b: [f64; 2], width: f64, color: Rgba) {
    let d = nalgebra::Vector2::new(b[0] - a[0], b[1] - a[1]);
    if d.norm() < 1e-12 {
        return;
    }
    let n = nalgebra::Vector2::new(-d.y, d.x).normalize() * (0.5 * width);
    let v = |p: [f64; 2], s: f64| Vec3::new((p[0] + s * n.x) as f32, (p[1] + s * n.y) as f32, 0.002);
    m.triangle(v(a, 1.0), v(b, 1.0), v(b, -1.0), color);
    m.triangle(v(a, 1.0), v(b, -1.0), v(a, -1.0), color);
}

/// The obstacles' meshes (convex shapes and triangle meshes) as wireframes: every edge, each
/// face's normal as a short arrow from its middle (the side the mesh calls outside), and each
/// face wound against a neighbour filled in red — a mesh that would give a wrong inside.
pub fn wireframe(obstacles: &[Obstacle]) -> Mesh {
    let mut m = Mesh::default();
    for o in obstacles {
        let Some((vertices, triangles)) = koparka_sim::geometry::triangles(o.shape.as_ref()) else {
            continue;
        };
        let pose = iso_of(&o.pose);
        let w: Vec<Vec3> = vertices
            .iter()
            .map(|v| {
                p3({
                    let p = pose * nalgebra::Point3::new(v[0], v[1], v[2]);
                    [p.x, p.y, p.z]
                })
            })
            .collect();
        let bad = koparka_sim::geometry::misoriented(&triangles);
        // Lines and arrows a fraction of the mesh's size, so that a small rock and a trench both read.
        let (lo, hi) = w.iter().fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(a, b), p| (a.min(*p), b.max(*p)));
        let size = (hi - lo).length().max(0.1);
        let (line, arrow) = (0.002 * size, 0.05 * size);
        let mut drawn = std::collections::HashSet::new();
        for (t, tri) in triangles.iter().enumerate() {
            let [a, b, c] = tri.map(|k| w[k as usize]);
            for (i, j) in [(tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])] {
                if drawn.insert((i.min(j), i.max(j))) {
                    m.cylinder(w[i as usize], w[j as usize], line, line, WIRE);
                }
            }
            let n = (b - a).cross(c - a).normalize_or_zero();
            m.arrow((a + b + c) / 3.0, n, arrow, 0.4 * line.max(0.002), if bad[t] { OVERLAP } else { WIRE });
            if bad[t] {
                m.triangle(a, b, c, MISORIENTED);
            }
        }
    }
    m
}

/// Grid lines 1 m apart, drawn as flat strips `2 · half_width` wide: for the side views a
/// backdrop in the plane z = `z` behind the machine, from `min` to `max` (world x, y).
pub fn backdrop_grid(min: [f64; 2], max: [f64; 2], z: f32, half_width: f32) -> Mesh {
    let mut m = Mesh::default();
    let (x0, x1, y0, y1) = (min[0].floor(), max[0].ceil(), min[1].floor(), max[1].ceil());
    let (cx, cy) = ((0.5 * (x0 + x1)) as f32, (0.5 * (y0 + y1)) as f32);
    let (hx, hy) = ((0.5 * (x1 - x0)) as f32, (0.5 * (y1 - y0)) as f32);
    for x in (x0 as i64)..=(x1 as i64) {
        m.quad(Vec3::new(x as f32, cy, z), Vec3::X * half_width, Vec3::Y * hy, GRID);
    }
    for y in (y0 as i64)..=(y1 as i64) {
        m.quad(Vec3::new(cx, y as f32, z), Vec3::X * hx, Vec3::Y * half_width, GRID);
    }
    m
}

/// For perspective views: a floor, the plane y = `y`, as grid lines 1 m apart from x = `x_min`
/// to `x_max` and `half_z` either side of the plane of motion.
pub fn floor_grid(x_min: f64, x_max: f64, half_z: f64, y: f32, half_width: f32) -> Mesh {
    let mut m = Mesh::default();
    let (x0, x1, z1) = (x_min.floor(), x_max.ceil(), half_z.ceil());
    let cx = (0.5 * (x0 + x1)) as f32;
    let hx = (0.5 * (x1 - x0)) as f32;
    for x in (x0 as i64)..=(x1 as i64) {
        m.quad(Vec3::new(x as f32, y, 0.0), Vec3::Z * z1 as f32, Vec3::X * half_width, GRID);
    }
    for z in (-z1 as i64)..=(z1 as i64) {
        m.quad(Vec3::new(cx, y, z as f32), Vec3::X * hx, Vec3::Z * half_width, GRID);
    }
    m
}

impl Mesh {
    /// Every vertex moved by `pose` (positions and normals).
    pub fn transform(&mut self, pose: &nalgebra::Isometry3<f64>) {
        for v in &mut self.vertices {
            let [x, y, z] = v.position;
            let p = pose * nalgebra::Point3::new(x as f64, y as f64, z as f64);
            let [a, b, c] = v.normal;
            let n = pose.rotation * nalgebra::Vector3::new(a as f64, b as f64, c as f64);
            v.position = [p.x as f32, p.y as f32, p.z as f32];
            v.normal = [n.x as f32, n.y as f32, n.z as f32];
        }
    }

    /// Adds `other`'s vertices and triangles to its own, opaque and translucent alike.
    pub fn append(&mut self, other: &Mesh) {
        let base = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.indices.extend(other.indices.iter().map(|i| i + base));
        self.translucent.extend(other.translucent.iter().map(|i| i + base));
    }
}
