//! Foxglove's well-known messages for a run: `/tf` link frames, `/scene` bodies, cylinders and obstacles, `/contacts` markers, `/log` lines.

use foxglove::schemas::{
    ArrowPrimitive, Color, CubePrimitive, FrameTransform, FrameTransforms, LinePrimitive, Log, Point3, Pose, Quaternion, SceneEntity,
    SceneEntityDeletion, SceneUpdate, SpherePrimitive, Timestamp, TriangleListPrimitive, Vector3, line_primitive, log,
    scene_entity_deletion,
};
use parry3d_f64::glamx::DQuat;

use crate::model::Model;
use crate::sim::{ImpactEvent, Sample};
use crate::style;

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
/// tree's forward kinematics gives (a link's frame at its proximal pin, x along the link line).
pub fn transforms(model: &Model, t_s: f64, poses: &[nalgebra::Isometry3<f64>]) -> FrameTransforms {
    let tree = &model.machine.tree;
    let mut out = vec![FrameTransform {
        timestamp: Some(stamp(t_s)),
        parent_frame_id: WORLD.into(),
        child_frame_id: CHASSIS.into(),
        translation: Some(v3(0.0, 0.0, 0.0)),
        rotation: Some(about_z(0.0)),
    }];
    if poses.len() != tree.dof() {
        return FrameTransforms { transforms: out };
    }
    let machine = &model.machine;
    // On an undercarriage the platform is a frame fixed on it, and the links hang from the platform.
    let platform = machine.base.as_ref().map(|b| (poses[crate::model::CHASSIS_BODY] * b.platform_frame(), b.platform_frame()));
    if let Some((_, fixed)) = &platform {
        let (t, r) = (fixed.translation.vector, fixed.rotation);
        out.push(FrameTransform {
            timestamp: Some(stamp(t_s)),
            parent_frame_id: tree.bodies()[crate::model::CHASSIS_BODY].name.clone(),
            child_frame_id: PLATFORM.into(),
            translation: Some(v3(t.x, t.y, t.z)),
            rotation: Some(Quaternion { x: r.i, y: r.j, z: r.k, w: r.w }),
        });
    }
    for (i, body) in tree.bodies().iter().enumerate() {
        let (parent, relative) = match (body.parent, &platform) {
            (Some(crate::model::CHASSIS_BODY), Some((world, _))) if i == machine.link_body(0) => {
                (PLATFORM.to_string(), world.inv_mul(&poses[i]))
            }
            (Some(p), _) => (tree.bodies()[p].name.clone(), poses[p].inv_mul(&poses[i])),
            (None, _) => (CHASSIS.to_string(), poses[i]),
        };
        let (t, r) = (relative.translation.vector, relative.rotation);
        out.push(FrameTransform {
            timestamp: Some(stamp(t_s)),
            parent_frame_id: parent,
            child_frame_id: body.name.clone(),
            translation: Some(v3(t.x, t.y, t.z)),
            rotation: Some(Quaternion { x: r.i, y: r.j, z: r.k, w: r.w }),
        });
    }
    FrameTransforms { transforms: out }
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
        // The undercarriage in its own frame (origin O1), its wheels at the supports; the
        // platform's deck, counterweight and cab in the platform's.
        let u = &b.undercarriage;
        let mut e = entity(0.0, &model.machine.tree.bodies()[crate::model::CHASSIS_BODY].name, "undercarriage");
        let grey = color(0.35, 0.36, 0.4, 1.0);
        let (ha, hb, h1) = (0.5 * u.support_spacing_m[0], 0.5 * u.support_spacing_m[1], u.com_height_m);
        e.cubes.push(CubePrimitive {
            pose: pose(v3(0.0, -h1 + 0.55, 0.0), about_z(0.0)),
            size: Some(v3(2.0 * ha + 1.2, 0.56, 2.0 * hb - 0.6)),
            color: grey,
        });
        for p in b.support_points() {
            // A wheel: a short cylinder about z (Foxglove's cylinders stand along their z).
            e.cylinders.push(foxglove::schemas::CylinderPrimitive {
                pose: pose(v3(p[0], p[1] + 0.5, p[2]), about_z(0.0)),
                size: Some(v3(1.0, 1.0, 0.45)),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: color(0.12, 0.12, 0.13, 1.0),
            });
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
        } else if let Some((vertices, triangles)) = crate::geometry::triangles(shape) {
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
pub fn cylinders(model: &Model, s: &Sample, poses: &[nalgebra::Isometry3<f64>]) -> SceneUpdate {
    let mut e = entity(s.t_s, WORLD, "cylinders");
    e.frame_locked = false;
    let point = |p: [f64; 3]| Point3 { x: p[0], y: p[1], z: p[2] };
    for (i, ends) in model.machine.cylinder_ends(poses).into_iter().enumerate() {
        let Some((a, b)) = ends else { continue };
        let c = style::diverging(s.cylinders[i].delta_m / style::EXTENSION_SCALE_M);
        e.lines.push(LinePrimitive {
            r#type: line_primitive::Type::LineStrip as i32,
            pose: pose(v3(0.0, 0.0, 0.0), about_z(0.0)),
            thickness: 0.08,
            points: vec![point(a), point(b)],
            color: color(c[0] as f64, c[1] as f64, c[2] as f64, 1.0),
            ..Default::default()
        });
    }
    SceneUpdate { entities: vec![e], ..Default::default() }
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
