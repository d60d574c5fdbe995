//! The collision layer: the cutting edge as a capsule along its axis wherever the bucket's pose puts it, its signed gap to each obstacle, the contact point and normal (a half-space in closed form, any other shape from parry; docs/model.md §6).

use parry3d_f64::glamx::{DQuat, DVec3};
use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::query;
use parry3d_f64::shape::{Ball, Capsule};

use koparka_model::{Machine, Obstacle};

/// Where the cutting edge is: its middle K and the unit direction of its axis (world). A capsule
/// is the same turned about its own axis, so this is all of the bucket's pose the edge's
/// geometry depends on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgePlace {
    pub middle_m: [f64; 3],
    pub axis: [f64; 3],
}

impl Default for EdgePlace {
    fn default() -> Self {
        Self { middle_m: [0.0; 3], axis: [0.0, 0.0, 1.0] }
    }
}

impl EdgePlace {
    /// The edge of a body at world pose `pose` whose edge frame (K at the origin, axis along `z`) is `pose`.
    pub fn of_pose(pose: &nalgebra::Isometry3<f64>) -> Self {
        let t = pose.translation.vector;
        let e = pose.rotation * nalgebra::Vector3::z();
        Self { middle_m: [t.x, t.y, t.z], axis: [e.x, e.y, e.z] }
    }

    /// The point of the axis `s` metres from K.
    pub fn point_along(&self, s: f64) -> [f64; 3] {
        std::array::from_fn(|i| self.middle_m[i] + s * self.axis[i])
    }

    /// The farthest any point of the axis (of half-length `half_width`) moves from here to `to`.
    /// A point's displacement is affine along the axis, so the largest is at one of its ends:
    /// `|ΔK ± w/2 Δe|`, K's travel and the ends' turn together, whatever the rotation (a turn about
    /// the axis itself, as the paper's hinges make, moves neither end).
    pub fn max_travel(&self, to: &EdgePlace, half_width: f64) -> f64 {
        let end = |sign: f64| {
            let d: [f64; 3] =
                std::array::from_fn(|i| (to.middle_m[i] - self.middle_m[i]) + sign * half_width * (to.axis[i] - self.axis[i]));
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
        };
        end(1.0).max(end(-1.0))
    }

    /// The capsule's pose for parry: at K, its local `z` turned onto the axis (no turn at all for
    /// an axis along `z`, so the paper's machine queries exactly as it always did).
    fn pose(&self, along_m: f64) -> Pose {
        let axis = DVec3::from_array(self.axis);
        Pose::from_parts(DVec3::from_array(self.point_along(along_m)), DQuat::from_rotation_arc(DVec3::Z, axis))
    }
}

/// Obstacles farther than this from the edge are reported as far, without a contact point.
const PREDICTION_M: f64 = 1.0;

/// How far off a mesh's surface its side is tested: well above round-off, well below any feature.
const MESH_SIDE_PROBE_M: f64 = 1e-6;

/// The edge's relation to one obstacle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeContact {
    /// Signed distance from the edge's axis (the segment through K along the axis) to the obstacle; negative inside.
    pub gap_m: f64,
    /// Closest point on the obstacle's surface (world).
    pub point: [f64; 3],
    /// Unit normal from the obstacle towards the edge (world).
    pub normal: [f64; 3],
}

/// How deep the convex hull of `points` (world) lies inside `obstacle`, where it does: for a
/// drawn body the model does not collide (only the cutting edge does). A mesh counts where the
/// hull crosses its surface.
pub fn overlap_depth(points: &[[f64; 3]], obstacle: &Obstacle) -> Option<f64> {
    let pts: Vec<Vector> = points.iter().map(|p| Vector::new(p[0], p[1], p[2])).collect();
    let hull = parry3d_f64::shape::ConvexPolyhedron::from_convex_hull(&pts)?;
    let c = query::contact(&obstacle.pose, obstacle.shape.as_ref(), &Pose::IDENTITY, &hull, 0.0).ok()??;
    (c.dist < 0.0).then_some(-c.dist)
}

/// The triangle of a mesh obstacle nearest to `point` (world): the face a contact there touches,
/// its corners in the world. `None` for other shapes.
pub fn touched_face(obstacle: &Obstacle, point: [f64; 3]) -> Option<[[f64; 3]; 3]> {
    use parry3d_f64::query::PointQueryWithLocation;
    let mesh = obstacle.shape.as_trimesh()?;
    let local = obstacle.pose.inverse_transform_point(Vector::new(point[0], point[1], point[2]));
    let (_, (face, _)) = mesh.project_local_point_and_get_location(local, false);
    let t = mesh.triangle(face);
    Some([t.a, t.b, t.c].map(|v| obstacle.pose.transform_point(v).to_array()))
}

/// The cutting edge: a capsule of the bucket's width whose axis passes through K.
#[derive(Clone, Copy, Debug)]
pub struct Edge {
    capsule: Capsule,
    radius: f64,
    half_width: f64,
}

/// A shape pair parry cannot answer for.
#[derive(Clone, Debug, thiserror::Error, PartialEq)]
#[error("parry has no contact query between the cutting edge (a capsule) and obstacle `{0}`'s shape")]
pub struct UnsupportedShape(pub String);

impl Edge {
    pub fn new(machine: &Machine) -> Self {
        Self {
            capsule: Capsule::new_z(0.5 * machine.edge_width_m, machine.edge_radius_m),
            radius: machine.edge_radius_m,
            half_width: 0.5 * machine.edge_width_m,
        }
    }

    pub fn half_width(&self) -> f64 {
        self.half_width
    }

    /// The edge's relation to `obstacle` with the edge at `edge`; `Ok(None)` when farther than the prediction distance.
    pub fn contact(&self, edge: &EdgePlace, obstacle: &Obstacle) -> Result<Option<EdgeContact>, UnsupportedShape> {
        self.contact_within(edge, obstacle, PREDICTION_M)
    }

    fn contact_within(&self, edge: &EdgePlace, obstacle: &Obstacle, prediction: f64) -> Result<Option<EdgeContact>, UnsupportedShape> {
        if let Some(h) = obstacle.shape.as_halfspace() {
            return Ok(self.half_space_contact(edge, obstacle, h.normal, prediction));
        }
        self.parry_contact(edge, obstacle, prediction)
    }

    /// A half-space, the bundled scenes' usual obstacle, in closed form: the end of the edge's
    /// axis deepest along the face's normal decides, as in parry's query for any convex shape (the
    /// capsule's support point), without a pose built for the capsule and the pair dispatched at
    /// every call (900 instructions, a sixth of what the recorder spent on a state besides zstd).
    /// A test holds it to parry's answer.
    fn half_space_contact(&self, edge: &EdgePlace, obstacle: &Obstacle, local_normal: Vector, prediction: f64) -> Option<EdgeContact> {
        let n = obstacle.pose.rotation * local_normal;
        let origin = obstacle.pose.translation;
        let depth = |s: f64| {
            let p = DVec3::from_array(edge.point_along(s));
            (p, n.dot(p - origin))
        };
        let ((pa, a), (pb, b)) = (depth(-self.half_width), depth(self.half_width));
        let (p, gap) = if b < a { (pb, b) } else { (pa, a) };
        (gap - self.radius <= prediction).then(|| EdgeContact { gap_m: gap, point: (p - n * gap).to_array(), normal: n.to_array() })
    }

    fn parry_contact(&self, edge: &EdgePlace, obstacle: &Obstacle, prediction: f64) -> Result<Option<EdgeContact>, UnsupportedShape> {
        let found = query::contact(&obstacle.pose, obstacle.shape.as_ref(), &edge.pose(0.0), &self.capsule, prediction)
            .map_err(|_| UnsupportedShape(obstacle.name.clone()))?;
        Ok(found.map(|c| {
            // parry's normals are unit to round-off; the impact law needs them unit to 1e-15.
            let mut n = c.normal1.normalize_or(Vector::Y);
            let mut gap = c.dist + self.radius;
            if obstacle.shape.as_trimesh().is_some() {
                // A mesh is a surface: parry's distance to it has no sign, and past the surface the
                // normal turns round. The mesh's orientation (pseudo-normals) tells whether the
                // normal points out: a point a little way along it from the surface must be outside.
                // (Testing the edge's own axis instead fails by round-off when it is on the surface.)
                let probe = c.point1 + n * MESH_SIDE_PROBE_M;
                if obstacle.shape.project_point(&obstacle.pose, probe, true).is_inside {
                    gap = -gap;
                    n = -n;
                }
            }
            EdgeContact { gap_m: gap, point: c.point1.to_array(), normal: n.to_array() }
        }))
    }

    /// The edge's relation to `obstacle` as an impact reports it: where the whole edge lies at one
    /// distance (a face parallel to it), the point is the one facing K, the edge's middle, rather
    /// than whichever end parry happened to pick.
    pub fn contact_for_report(&self, edge: &EdgePlace, obstacle: &Obstacle) -> Result<Option<EdgeContact>, UnsupportedShape> {
        let Some(mut c) = self.contact(edge, obstacle)? else {
            return Ok(None);
        };
        let probe = Ball::new(self.radius);
        let gap_at = |s: f64| -> Result<Option<f64>, UnsupportedShape> {
            let found = query::contact(&obstacle.pose, obstacle.shape.as_ref(), &edge.pose(s), &probe, PREDICTION_M)
                .map_err(|_| UnsupportedShape(obstacle.name.clone()))?;
            Ok(found.map(|f| f.dist + self.radius))
        };
        let tol = 1e-9;
        let touches = |s: f64| -> Result<bool, UnsupportedShape> { Ok(gap_at(s)?.is_some_and(|g| (g - c.gap_m).abs() < tol)) };
        let h = self.half_width;
        // The end where the touching part stops, between a point `out` that does not touch and
        // one `inside` that does: bisection, to far below any feature of the shapes.
        let boundary = |mut out: f64, mut inside: f64| -> Result<f64, UnsupportedShape> {
            for _ in 0..40 {
                let mid = 0.5 * (out + inside);
                if touches(mid)? { inside = mid } else { out = mid }
            }
            Ok(inside)
        };
        // A line contact with a face: the middle of the part of the edge that lies on it. A
        // point contact (a ball, a corner) keeps the point parry found.
        let middle = match (touches(-h)?, touches(0.0)?, touches(h)?) {
            (true, true, true) => Some(0.0),
            (false, true, true) => Some(0.5 * (boundary(-h, 0.0)? + h)),
            (true, true, false) => Some(0.5 * (boundary(h, 0.0)? - h)),
            _ => None,
        };
        if let Some(s) = middle
            && let Ok(Some(f)) = query::contact(&obstacle.pose, obstacle.shape.as_ref(), &edge.pose(s), &probe, PREDICTION_M)
        {
            c.point = f.point1.to_array();
        }
        Ok(Some(c))
    }

    /// Signed gap only; when farther than the prediction distance, that distance (a lower bound).
    pub fn gap(&self, edge: &EdgePlace, obstacle: &Obstacle) -> Result<f64, UnsupportedShape> {
        Ok(self.contact(edge, obstacle)?.map_or(PREDICTION_M, |c| c.gap_m))
    }

    /// The signed gap at any distance (slower than [`Self::gap`] far away: every feature of the
    /// obstacle is looked at), for the start, where an edge deep inside must be found too.
    pub fn signed_gap(&self, edge: &EdgePlace, obstacle: &Obstacle) -> Result<f64, UnsupportedShape> {
        Ok(self.contact_within(edge, obstacle, f64::MAX)?.map_or(f64::INFINITY, |c| c.gap_m))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use koparka_model::CylinderLaw;
    use parry3d_f64::shape::SharedShape;

    fn edge() -> Edge {
        Edge::new(&Machine::new(vec![], CylinderLaw::Exact, 1.0, 0.01, None).unwrap())
    }

    /// The edge at K = (x, y, 0) along z, as the paper's machine holds it.
    fn at([x, y]: [f64; 2]) -> EdgePlace {
        EdgePlace { middle_m: [x, y, 0.0], axis: [0.0, 0.0, 1.0] }
    }

    fn obstacle(shape: SharedShape, pose: Pose) -> Obstacle {
        Obstacle { name: "o".into(), shape, pose }
    }

    #[test]
    fn half_space_gap_is_measured_from_the_edge_axis() {
        let n = Vector::new(-0.6, 0.8, 0.0);
        let o = obstacle(SharedShape::halfspace(n), Pose::translation(1.0, -2.0, 0.0));
        for &d in &[0.3, 0.0, -0.004] {
            let k = [1.0 + d * n.x, -2.0 + d * n.y];
            let c = edge().contact(&at(k), &o).unwrap().unwrap();
            assert!((c.gap_m - d).abs() < 1e-12, "gap {} for {d}", c.gap_m);
            let got = Vector::from_array(c.normal);
            assert!((got - n).length() < 1e-12);
            assert!((got.length() - 1.0).abs() < 1e-15);
        }
    }

    #[test]
    fn a_half_space_in_closed_form_is_what_parry_finds() {
        let mut x = 7u64;
        let mut next = || {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let e = edge();
        let mut near = 0;
        for _ in 0..500 {
            let n = DVec3::new(next(), next(), next()).normalize();
            let turn = DQuat::from_scaled_axis(DVec3::new(next(), next(), next()));
            let o = obstacle(SharedShape::halfspace(n), Pose::from_parts(DVec3::new(next(), next(), next()), turn));
            let axis = DVec3::new(next(), next(), next()).normalize().to_array();
            let place = EdgePlace { middle_m: [next(), next(), next()], axis };
            let (ours, theirs) = (e.contact_within(&place, &o, PREDICTION_M).unwrap(), e.parry_contact(&place, &o, PREDICTION_M).unwrap());
            assert_eq!(ours.is_some(), theirs.is_some(), "{place:?}: {ours:?} against {theirs:?}");
            if let (Some(a), Some(b)) = (ours, theirs) {
                near += 1;
                assert!((a.gap_m - b.gap_m).abs() < 1e-12, "{a:?} against {b:?}");
                assert!((0..3).all(|i| (a.normal[i] - b.normal[i]).abs() < 1e-12), "{a:?} against {b:?}");
                assert!((0..3).all(|i| (a.point[i] - b.point[i]).abs() < 1e-12), "{a:?} against {b:?}");
            }
        }
        assert!(near > 100 && near < 500, "{near} of 500 within the prediction distance");
    }

    #[test]
    fn ball_normal_points_from_centre_to_edge() {
        let o = obstacle(SharedShape::ball(0.5), Pose::translation(2.0, 0.0, 0.3));
        let c = edge().contact(&at([2.0, 0.8]), &o).unwrap().unwrap();
        assert!((c.gap_m - 0.3).abs() < 1e-12);
        assert!((c.normal[1] - 1.0).abs() < 1e-12);
        assert!((c.point[2] - 0.3).abs() < 1e-12, "contact at the ball's z");
    }

    #[test]
    fn a_face_parallel_to_the_edge_is_reported_at_the_edge_middle() {
        let o = obstacle(SharedShape::halfspace(Vector::Y), Pose::translation(0.0, -1.0, 0.0));
        let c = edge().contact_for_report(&at([0.3, -0.9]), &o).unwrap().unwrap();
        assert!((c.point[0] - 0.3).abs() < 1e-12 && (c.point[1] + 1.0).abs() < 1e-12 && c.point[2].abs() < 1e-12, "{:?}", c.point);
        // A ball beside one end touches there, and keeps that point.
        let b = obstacle(SharedShape::ball(0.2), Pose::translation(0.0, -0.5, 0.45));
        let c = edge().contact_for_report(&at([0.0, 0.0]), &b).unwrap().unwrap();
        assert!((c.point[2] - 0.45).abs() < 1e-9, "{:?}", c.point);
    }

    #[test]
    fn a_mesh_gap_turns_negative_behind_its_faces() {
        // One square facing +y at y = 0, wound counter-clockwise seen from above.
        let v = vec![Vector::new(-2.0, 0.0, 2.0), Vector::new(2.0, 0.0, 2.0), Vector::new(2.0, 0.0, -2.0), Vector::new(-2.0, 0.0, -2.0)];
        let flags = parry3d_f64::shape::TriMeshFlags::ORIENTED;
        let mesh = SharedShape::trimesh_with_flags(v, vec![[0, 1, 2], [0, 2, 3]], flags).unwrap();
        let o = obstacle(mesh, Pose::IDENTITY);
        // (With the axis exactly in the face parry's answer is degenerate; 1e-11 m either side is not.)
        for &y in &[0.3, 0.004, 1e-11, -1e-11, -0.004, -0.02] {
            let c = edge().contact(&at([0.1, y]), &o).unwrap().unwrap();
            // GJK on a triangle is good to ~1e-11 m, well inside the 1e-9 m the events need.
            assert!((c.gap_m - y).abs() < 1e-10, "gap {} at y = {y}", c.gap_m);
            assert!((c.normal[1] - 1.0).abs() < 1e-12, "normal {:?} at y = {y}", c.normal);
        }
    }

    #[test]
    fn a_line_contact_over_part_of_the_edge_is_reported_at_the_middle_of_that_part() {
        // The edge lies along z, 0.1 m above the top face (y = −0.9) of a box that spans z from
        // −0.2 to 2: the edge (z from −0.5 to 0.5) faces it on z ∈ [−0.2, 0.5], whose middle is 0.15.
        let b = obstacle(SharedShape::cuboid(1.0, 0.05, 1.1), Pose::translation(0.0, -0.95, 0.9));
        let c = edge().contact_for_report(&at([0.0, -0.8]), &b).unwrap().unwrap();
        assert!((c.gap_m - 0.1).abs() < 1e-9, "gap {}", c.gap_m);
        // The part's end is where the gap first exceeds the contact's by 1e-9 m: past the box's
        // edge by sqrt(2 · 0.1 · 1e-9) ≈ 1.4e-5 m, so the middle is good to about that.
        assert!((c.point[2] - 0.15).abs() < 2e-5, "{:?}", c.point);
        assert!((c.point[1] + 0.9).abs() < 1e-9, "{:?}", c.point);
    }

    #[test]
    fn a_turned_edge_meets_a_face_at_its_lower_end() {
        // The edge turned 30° out of z about x: its axis leans towards −y, so its end at −z
        // reaches lower... and the gap is from the lowest point of the axis.
        let o = obstacle(SharedShape::halfspace(Vector::Y), Pose::translation(0.0, -1.0, 0.0));
        let (s, c) = (30f64.to_radians()).sin_cos();
        let edge = EdgePlace { middle_m: [0.0, 0.0, 0.0], axis: [0.0, s, c] };
        let got = edge_contact(&edge, &o);
        assert!((got.gap_m - (1.0 - 0.5 * s)).abs() < 1e-12, "gap {}", got.gap_m);
        assert!((got.point[2] + 0.5 * c).abs() < 1e-9, "touches at the −z end: {:?}", got.point);
    }

    fn edge_contact(edge: &EdgePlace, o: &Obstacle) -> EdgeContact {
        self::edge().contact(edge, o).unwrap().unwrap()
    }

    #[test]
    fn the_swept_bound_holds_while_the_edge_turns() {
        // A face below the edge: any motion of K and any turn of the axis may close the gap by no
        // more than the largest travel of an end of the axis.
        let o = obstacle(SharedShape::halfspace(Vector::new(0.3, 1.0, -0.2).normalize()), Pose::translation(0.0, -1.0, 0.0));
        let e = self::edge();
        let mut x = 12345u64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x % 2000) as f64 / 1000.0 - 1.0
        };
        for _ in 0..200 {
            let mut axis = [next(), next(), next()];
            let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt().max(1e-3);
            axis = axis.map(|a| a / n);
            let a = EdgePlace { middle_m: [0.1 * next(), 0.1 * next(), 0.1 * next()], axis };
            let mut axis2 = [axis[0] + 0.2 * next(), axis[1] + 0.2 * next(), axis[2] + 0.2 * next()];
            let n2 = (axis2[0] * axis2[0] + axis2[1] * axis2[1] + axis2[2] * axis2[2]).sqrt();
            axis2 = axis2.map(|v| v / n2);
            let b = EdgePlace {
                middle_m: [a.middle_m[0] + 0.05 * next(), a.middle_m[1] + 0.05 * next(), a.middle_m[2] + 0.05 * next()],
                axis: axis2,
            };
            let (ga, gb) = (e.gap(&a, &o).unwrap(), e.gap(&b, &o).unwrap());
            let bound = ga - a.max_travel(&b, e.half_width());
            assert!(gb >= bound - 1e-12, "{ga} → {gb}, bound {bound}");
            // And it is not vacuous: a pure turn about the axis moves nothing.
            assert_eq!(a.max_travel(&a, e.half_width()), 0.0);
        }
    }

    #[test]
    fn far_obstacles_report_the_prediction_distance_as_a_lower_bound() {
        let o = obstacle(SharedShape::cuboid(0.5, 0.5, 0.5), Pose::translation(10.0, 0.0, 0.0));
        assert_eq!(edge().gap(&at([0.0, 0.0]), &o).unwrap(), PREDICTION_M);
    }
}
