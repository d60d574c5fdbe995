//! Foxglove's well-known messages for a run: `/tf` link frames, `/scene` bodies, cylinders and obstacles, `/contacts` markers, `/log` lines.

use foxglove::schemas::{
    ArrowPrimitive, Color, CubePrimitive, LinePrimitive, Log, Point3, Pose, Quaternion, SceneEntity, SceneEntityDeletion, SceneUpdate,
    SpherePrimitive, Timestamp, TriangleListPrimitive, Vector3, line_primitive, log, scene_entity_deletion,
};
#[cfg(test)]
use foxglove::schemas::{FrameTransform, FrameTransforms};
use parry3d_f64::glamx::DQuat;

use super::convert as pb;
use crate::style;
use koparka_model::Model;
use koparka_sim::{ImpactEvent, Sample};

pub const WORLD: &str = "world";
pub const CHASSIS: &str = "chassis";
/// The platform on an undercarriage: the frame the links' first joint is placed in.
pub const PLATFORM: &str = "platform";

/// Simulation time as a message timestamp (the same value as the log time).
pub fn stamp(t_s: f64) -> Timestamp {
    let ns = time_ns(t_s);
    Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
}

/// Simulation time in whole nanoseconds.
pub fn time_ns(t_s: f64) -> u64 {
    (t_s.max(0.0) * 1e9).round() as u64
}

fn v3(x: f64, y: f64, z: f64) -> Vector3 {
    Vector3 { x, y, z }
}

fn about_z(angle: f64) -> Quaternion {
    let (s, c) = (0.5 * angle).sin_cos();
    Quaternion { x: 0.0, y: 0.0, z: s, w: c }
}

fn quat(q: DQuat) -> Quaternion {
    Quaternion { x: q.x, y: q.y, z: q.z, w: q.w }
}

fn pose(p: Vector3, q: Quaternion) -> Option<Pose> {
    Some(Pose { position: Some(p), orientation: Some(q) })
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

/// world → chassis → each body of the tree, parent → child, each the full 3D transform the
/// tree's forward kinematics gives (a link's frame at its proximal pin, x along the link line):
/// `f(parent, child, translation, rotation as x, y, z, w)` for each, in order.
fn each_frame(model: &Model, poses: &[nalgebra::Isometry3<f64>], mut f: impl FnMut(&str, &str, [f64; 3], [f64; 4])) {
    let q = |r: &nalgebra::UnitQuaternion<f64>| [r.i, r.j, r.k, r.w];
    let z0 = about_z(0.0);
    f(WORLD, CHASSIS, [0.0; 3], [z0.x, z0.y, z0.z, z0.w]);
    let tree = &model.machine.tree;
    if poses.len() != tree.dof() {
        return;
    }
    let machine = &model.machine;
    // On an undercarriage the platform is a frame fixed on it, and the links hang from the platform.
    let platform = machine.base.as_ref().map(|b| (poses[koparka_model::CHASSIS_BODY] * b.platform_frame(), b.platform_frame()));
    if let Some((_, fixed)) = &platform {
        let t = fixed.translation.vector;
        f(&tree.bodies()[koparka_model::CHASSIS_BODY].name, PLATFORM, [t.x, t.y, t.z], q(&fixed.rotation));
    }
    for (i, body) in tree.bodies().iter().enumerate() {
        let (parent, relative) = match (body.parent, &platform) {
            (Some(koparka_model::CHASSIS_BODY), Some((world, _))) if i == machine.link_body(0) => (PLATFORM, world.inv_mul(&poses[i])),
            (Some(p), _) => (tree.bodies()[p].name.as_str(), poses[p].inv_mul(&poses[i])),
            (None, _) => (CHASSIS, poses[i]),
        };
        let t = relative.translation.vector;
        f(parent, &body.name, [t.x, t.y, t.z], q(&relative.rotation));
    }
}

/// `/tf` at `t_s` as Foxglove's message; the recorder writes the same bytes through
/// [`encode_transforms`], which a test holds equal to this message's.
#[cfg(test)]
pub fn transforms(model: &Model, t_s: f64, poses: &[nalgebra::Isometry3<f64>]) -> FrameTransforms {
    let mut out = Vec::new();
    each_frame(model, poses, |parent, child, t, r| {
        out.push(FrameTransform {
            timestamp: Some(stamp(t_s)),
            parent_frame_id: parent.into(),
            child_frame_id: child.into(),
            translation: Some(v3(t[0], t[1], t[2])),
            rotation: Some(Quaternion { x: r[0], y: r[1], z: r[2], w: r[3] }),
        })
    });
    FrameTransforms { transforms: out }
}

/// A timestamp field (`foxglove.Timestamp`: sec 1, nsec 2).
fn put_stamp(number: u32, t_s: f64, buf: &mut Vec<u8>) {
    let t = stamp(t_s);
    pb::message(number, buf, |b| {
        pb::uint(1, t.sec(), b);
        pb::uint(2, t.nsec(), b);
    });
}

/// A `Vector3`/`Point3` field (x 1, y 2, z 3), or a `Quaternion`/`Color` one with a fourth value.
fn put_doubles(number: u32, v: &[f64], buf: &mut Vec<u8>) {
    pb::message(number, buf, |b| {
        for (i, x) in v.iter().enumerate() {
            pb::double(i as u32 + 1, *x, b);
        }
    });
}

/// `/tf` at `t_s`, appended to `buf` as `foxglove.FrameTransforms` (transforms 1: timestamp 1,
/// parent 2, child 3, translation 4, rotation 5), without the message built first: the bytes
/// prost writes for [`transforms`].
pub fn encode_transforms(model: &Model, t_s: f64, poses: &[nalgebra::Isometry3<f64>], buf: &mut Vec<u8>) {
    each_frame(model, poses, |parent, child, t, r| {
        pb::message(1, buf, |b| {
            put_stamp(1, t_s, b);
            pb::string(2, parent, b);
            pb::string(3, child, b);
            put_doubles(4, &t, b);
            put_doubles(5, &r, b);
        })
    });
}

fn entity(t_s: f64, frame: &str, id: &str) -> SceneEntity {
    SceneEntity { timestamp: Some(stamp(t_s)), frame_id: frame.into(), id: id.into(), frame_locked: true, ..Default::default() }
}

/// The bodies and obstacles, once at the start: each link a box along its line in its own frame
/// (so it follows `/tf`), the cutting edge, and every obstacle from its parry shape.
pub fn scene(model: &Model) -> SceneUpdate {
    let links = &model.machine.links;
    let mut entities = Vec::new();
    for (i, l) in links.iter().enumerate() {
        let mut e = entity(0.0, &l.name, &l.name);
        let depth = 0.3 * model.machine.edge_width_m.min(1.0);
        e.cubes.push(CubePrimitive {
            pose: pose(v3(0.5 * l.length_m, 0.0, 0.0), about_z(0.0)),
            size: Some(v3(l.length_m, 0.12 + 0.04 * (links.len() - i) as f64, depth)),
            color: color(0.95, 0.68, 0.1, 1.0),
        });
        e.spheres.push(SpherePrimitive {
            pose: pose(v3(0.0, 0.0, 0.0), about_z(0.0)),
            size: Some(v3(0.18, 0.18, depth + 0.1)),
            color: color(0.2, 0.2, 0.22, 1.0),
        });
        if i + 1 == links.len() {
            e.lines.push(LinePrimitive {
                r#type: line_primitive::Type::LineStrip as i32,
                pose: pose(v3(l.length_m, 0.0, 0.0), about_z(0.0)),
                thickness: 0.03,
                points: vec![
                    Point3 { x: 0.0, y: 0.0, z: -0.5 * model.machine.edge_width_m },
                    Point3 { x: 0.0, y: 0.0, z: 0.5 * model.machine.edge_width_m },
                ],
                color: color(0.85, 0.1, 0.1, 1.0),
                ..Default::default()
            });
        }
        entities.push(e);
    }
    if let Some(b) = &model.machine.base {
        // The undercarriage in its own frame (origin O1), its wheels at the tyres' contour and,
        // let down, the stabilizers' pads at theirs (each kind its own, docs/model.md §8); the
        // platform's deck, counterweight and cab in the platform's.
        let u = &b.undercarriage;
        let mut e = entity(0.0, &model.machine.tree.bodies()[koparka_model::CHASSIS_BODY].name, "undercarriage");
        let grey = color(0.35, 0.36, 0.4, 1.0);
        let (ha, hb, h1) = (0.5 * u.tyres.spacing_m[0], 0.5 * u.tyres.spacing_m[1], u.com_height_m);
        e.cubes.push(CubePrimitive {
            pose: pose(v3(0.0, -h1 + 0.55, 0.0), about_z(0.0)),
            size: Some(v3(2.0 * ha + 1.2, 0.56, (2.0 * hb - 0.6).max(0.6))),
            color: grey,
        });
        for [sx, sz] in [[1.0, -1.0], [1.0, 1.0], [-1.0, -1.0], [-1.0, 1.0]] {
            // A wheel: a short cylinder about z (Foxglove's cylinders stand along their z).
            e.cylinders.push(foxglove::schemas::CylinderPrimitive {
                pose: pose(v3(sx * ha, -h1 + 0.5, sz * hb), about_z(0.0)),
                size: Some(v3(1.0, 1.0, 0.45)),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: color(0.12, 0.12, 0.13, 1.0),
            });
        }
        if u.supports == koparka_model::SupportKind::Stabilizers {
            for p in b.support_points() {
                e.cubes.push(CubePrimitive {
                    pose: pose(v3(p[0], p[1] + 0.04, p[2]), about_z(0.0)),
                    size: Some(v3(0.6, 0.08, 0.6)),
                    color: grey,
                });
            }
        }
        entities.push(e);
        let mut e = entity(0.0, PLATFORM, "platform");
        e.cubes.push(CubePrimitive {
            pose: pose(v3(-0.4, 0.45, 0.0), about_z(0.0)),
            size: Some(v3(3.4, 0.6, 2.3)),
            color: color(0.8, 0.56, 0.1, 1.0),
        });
        e.cubes.push(CubePrimitive { pose: pose(v3(-2.0, 0.85, 0.0), about_z(0.0)), size: Some(v3(0.7, 0.9, 2.2)), color: grey });
        e.cubes.push(CubePrimitive {
            pose: pose(v3(0.2, 1.35, 0.75), about_z(0.0)),
            size: Some(v3(1.1, 1.2, 0.8)),
            color: color(0.45, 0.6, 0.72, 1.0),
        });
        entities.push(e);
        // The ground, y = 0.
        let mut e = entity(0.0, WORLD, "ground");
        e.cubes.push(CubePrimitive {
            pose: pose(v3(0.0, -0.01, 0.0), about_z(0.0)),
            size: Some(v3(30.0, 0.02, 30.0)),
            color: color(0.76, 0.66, 0.5, 0.5),
        });
        entities.push(e);
    }
    for (i, o) in model.obstacles.iter().enumerate() {
        let mut e = entity(0.0, WORLD, &format!("obstacle/{i}/{}", o.name));
        let p = o.pose.translation;
        let q = quat(o.pose.rotation);
        let grey = color(0.55, 0.5, 0.45, 0.8);
        let shape = o.shape.as_ref();
        if let Some(h) = shape.as_halfspace() {
            // A thin slab behind the face stands for the half-space.
            let n = o.pose.rotation * h.normal;
            let r = DQuat::from_rotation_arc(parry3d_f64::glamx::DVec3::Z, n);
            let c = p - n * 0.025;
            e.cubes.push(CubePrimitive { pose: pose(v3(c.x, c.y, c.z), quat(r)), size: Some(v3(8.0, 8.0, 0.05)), color: grey });
        } else if let Some(b) = shape.as_cuboid() {
            let h = b.half_extents * 2.0;
            e.cubes.push(CubePrimitive { pose: pose(v3(p.x, p.y, p.z), q), size: Some(v3(h.x, h.y, h.z)), color: grey });
        } else if let Some(b) = shape.as_ball() {
            let d = 2.0 * b.radius;
            e.spheres.push(SpherePrimitive { pose: pose(v3(p.x, p.y, p.z), q), size: Some(v3(d, d, d)), color: grey });
        } else if let Some((vertices, triangles)) = koparka_sim::geometry::triangles(shape) {
            let points = triangles.iter().flatten().map(|&k| {
                let v = vertices[k as usize];
                Point3 { x: v[0], y: v[1], z: v[2] }
            });
            e.triangles.push(TriangleListPrimitive {
                pose: pose(v3(p.x, p.y, p.z), q),
                points: points.collect(),
                color: grey,
                ..Default::default()
            });
        }
        entities.push(e);
    }
    SceneUpdate { entities, ..Default::default() }
}

/// The cylinders as lines between their attachments, in the world, at one instant, coloured by
/// extension as the pictures colour them.
/// Each cylinder as a line between its ends, coloured by its extension as in the pictures:
/// `f(one end, the other, colour)`.
fn each_cylinder(model: &Model, s: &Sample, poses: &[nalgebra::Isometry3<f64>], mut f: impl FnMut([f64; 3], [f64; 3], [f64; 4])) {
    for (i, ends) in model.machine.cylinder_ends(poses).into_iter().enumerate() {
        let Some((a, b)) = ends else { continue };
        let c = style::diverging(s.cylinders[i].delta_m / style::EXTENSION_SCALE_M);
        f(a, b, [c[0] as f64, c[1] as f64, c[2] as f64, 1.0]);
    }
}

/// The cylinders' entity id in `/scene`, and their lines' thickness, m.
const CYLINDERS: &str = "cylinders";
const CYLINDER_THICKNESS_M: f64 = 0.08;

/// The cylinders in `/scene` as Foxglove's message; the recorder writes the same bytes through
/// [`encode_cylinders`], which a test holds equal to this message's.
#[cfg(test)]
pub fn cylinders(model: &Model, s: &Sample, poses: &[nalgebra::Isometry3<f64>]) -> SceneUpdate {
    let mut e = entity(s.t_s, WORLD, CYLINDERS);
    e.frame_locked = false;
    let point = |p: [f64; 3]| Point3 { x: p[0], y: p[1], z: p[2] };
    each_cylinder(model, s, poses, |a, b, c| {
        e.lines.push(LinePrimitive {
            r#type: line_primitive::Type::LineStrip as i32,
            pose: pose(v3(0.0, 0.0, 0.0), about_z(0.0)),
            thickness: CYLINDER_THICKNESS_M,
            points: vec![point(a), point(b)],
            color: color(c[0], c[1], c[2], c[3]),
            ..Default::default()
        })
    });
    SceneUpdate { entities: vec![e], ..Default::default() }
}

/// The cylinders in `/scene`, appended to `buf` as `foxglove.SceneUpdate` (entities 2: timestamp
/// 1, frame id 2, id 3, lines 11: type 1 (a line strip, 0, not written), pose 2, thickness 3,
/// points 5, colour 6), without the message built first: the bytes prost writes for
/// [`cylinders`].
pub fn encode_cylinders(model: &Model, s: &Sample, poses: &[nalgebra::Isometry3<f64>], buf: &mut Vec<u8>) {
    let z0 = about_z(0.0);
    pb::message(2, buf, |e| {
        put_stamp(1, s.t_s, e);
        pb::string(2, WORLD, e);
        pb::string(3, CYLINDERS, e);
        each_cylinder(model, s, poses, |a, b, c| {
            pb::message(11, e, |l| {
                pb::uint(1, line_primitive::Type::LineStrip as u32, l);
                pb::message(2, l, |p| {
                    put_doubles(1, &[0.0; 3], p);
                    put_doubles(2, &[z0.x, z0.y, z0.z, z0.w], p);
                });
                pb::double(3, CYLINDER_THICKNESS_M, l);
                put_doubles(5, &a, l);
                put_doubles(5, &b, l);
                put_doubles(6, &c, l);
            })
        });
    });
}

/// The contact at an impact, or while holding: a sphere at the point, an arrow along the normal
/// whose length grows with the impulse or the force, on the pictures' scales.
pub fn contact(t_s: f64, point: [f64; 3], normal: [f64; 3], length: f64, lifetime_s: f64) -> SceneUpdate {
    let mut e = entity(t_s, WORLD, CONTACT);
    e.frame_locked = false;
    let ns = time_ns(lifetime_s).max(1);
    e.lifetime = Some(foxglove::schemas::Duration::new((ns / 1_000_000_000) as i32, (ns % 1_000_000_000) as u32));
    let p = v3(point[0], point[1], point[2]);
    e.spheres.push(SpherePrimitive { pose: pose(p, about_z(0.0)), size: Some(v3(0.06, 0.06, 0.06)), color: color(0.1, 0.8, 0.2, 1.0) });
    let n = parry3d_f64::glamx::DVec3::from_array(normal);
    let r = DQuat::from_rotation_arc(parry3d_f64::glamx::DVec3::X, n.normalize_or(parry3d_f64::glamx::DVec3::X));
    let length = length.clamp(0.05, 3.0);
    e.arrows.push(ArrowPrimitive {
        pose: pose(p, quat(r)),
        shaft_length: 0.8 * length,
        shaft_diameter: 0.03,
        head_length: 0.2 * length,
        head_diameter: 0.08,
        color: color(0.1, 0.8, 0.2, 1.0),
    });
    SceneUpdate { entities: vec![e], ..Default::default() }
}

/// The contact marker's entity id, one for every contact (the pictures show one at a time too).
const CONTACT: &str = "contact";

pub fn impact_marker(e: &ImpactEvent, lifetime_s: f64) -> SceneUpdate {
    contact(e.t_s, e.point_m, e.normal, e.impulse_n_s / style::IMPULSE_PER_M, lifetime_s)
}

pub fn hold_marker(s: &Sample, lifetime_s: f64) -> SceneUpdate {
    contact(s.t_s, s.contact_point_m, s.contact_normal, s.contact_force_n / style::FORCE_PER_M, lifetime_s)
}

/// The contact has ended: its marker is deleted.
pub fn contact_gone(t_s: f64) -> SceneUpdate {
    SceneUpdate {
        deletions: vec![SceneEntityDeletion {
            timestamp: Some(stamp(t_s)),
            r#type: scene_entity_deletion::Type::MatchingId as i32,
            id: CONTACT.into(),
        }],
        ..Default::default()
    }
}

pub fn log_line(t_s: f64, level: log::Level, message: String) -> Log {
    Log { timestamp: Some(stamp(t_s)), level: level as i32, message, name: "koparka".into(), ..Default::default() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxglove::Encode;

    struct Keep(Vec<Sample>);

    impl koparka_sim::Observer for Keep {
        fn sample(&mut self, s: &Sample) {
            self.0.push(*s);
        }
    }

    /// A nested length widened to two or three bytes inside another widened one: the helpers
    /// write what prost writes (an entity of lines of many points, each line past 127 bytes).
    #[test]
    fn nested_lengths_widen_as_prost_writes_them() {
        for (lines, points) in [(1, 3), (2, 8), (40, 30)] {
            let pts: Vec<Point3> = (0..points).map(|k| Point3 { x: k as f64 - 1.5, y: -0.0, z: 1e300 / (k as f64 + 1.0) }).collect();
            let line = LinePrimitive { thickness: 0.5, points: pts.clone(), ..Default::default() };
            let e = SceneEntity { frame_id: WORLD.into(), lines: vec![line; lines], ..Default::default() };
            let mut theirs = Vec::new();
            SceneUpdate { entities: vec![e], ..Default::default() }.encode(&mut theirs).unwrap();
            let mut ours = Vec::new();
            pb::message(2, &mut ours, |e| {
                pb::string(2, WORLD, e);
                for _ in 0..lines {
                    pb::message(11, e, |l| {
                        pb::double(3, 0.5, l);
                        for p in &pts {
                            put_doubles(5, &[p.x, p.y, p.z], l);
                        }
                    });
                }
            });
            assert_eq!(ours, theirs, "{lines} lines of {points} points");
        }
    }

    /// The recorder's `/tf` and cylinder bytes are prost's for Foxglove's messages, on every
    /// bundled scene (fixed and wheeled chassis, the platform frame, every link count), at a
    /// state every 10 ms of each run and at its last: lengths past 127 bytes, zeros left out,
    /// negative values, all as prost has them.
    #[test]
    fn display_messages_are_the_bytes_prost_writes() {
        let scenes = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
        let (mut checked, mut long_entity) = (0, false);
        for entry in std::fs::read_dir(&scenes).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_none_or(|e| e != "toml") {
                continue;
            }
            let sets: Vec<koparka_scene::Override> = ["simulation.duration_s=0.05".parse().unwrap()].into();
            let model = koparka_scene::load(&path, &sets).unwrap();
            let mut keep = Keep(Vec::new());
            koparka_sim::run(&model, &mut keep).unwrap();
            let last = keep.0.len() - 1;
            for (i, s) in keep.0.iter().enumerate().filter(|(i, _)| i % 1000 == 0 || *i == last) {
                let poses = model.machine.tree.poses(&s.coordinates()).unwrap();
                let (mut ours, mut theirs) = (Vec::new(), Vec::new());
                encode_transforms(&model, s.t_s, &poses, &mut ours);
                transforms(&model, s.t_s, &poses).encode(&mut theirs).unwrap();
                assert_eq!(ours, theirs, "{}: /tf at sample {i}", path.display());
                let frames = model.machine.tree.bodies().len() + 1 + usize::from(model.machine.base.is_some());
                assert_eq!(transforms(&model, s.t_s, &poses).transforms.len(), frames, "{}: every frame is in /tf", path.display());
                ours.clear();
                theirs.clear();
                encode_cylinders(&model, s, &poses, &mut ours);
                cylinders(&model, s, &poses).encode(&mut theirs).unwrap();
                assert_eq!(ours, theirs, "{}: the cylinders at sample {i}", path.display());
                // The entity's length: two bytes (its first with the continuation bit) past 127.
                long_entity |= ours.len() > 1 && ours[1] & 0x80 != 0;
                checked += 1;
            }
        }
        assert!(checked > 40, "{checked} states checked");
        assert!(long_entity, "no nested message of 128 bytes or more was met");
    }
}
