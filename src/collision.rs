//! The collision layer: the cutting edge as a capsule along z, its signed gap to each obstacle, the contact point and normal from parry (MODEL.md §6).

use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::query;
use parry3d_f64::shape::{Ball, Capsule};

use crate::model::{Machine, Obstacle};

/// Obstacles farther than this from the edge are reported as far, without a contact point.
const PREDICTION_M: f64 = 1.0;

/// How far off a mesh's surface its side is tested: well above round-off, well below any feature.
const MESH_SIDE_PROBE_M: f64 = 1e-6;

/// The edge's relation to one obstacle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeContact {
    /// Signed distance from the edge's axis (the segment through K along z) to the obstacle; negative inside.
    pub gap_m: f64,
    /// Closest point on the obstacle's surface (world).
    pub point: [f64; 3],
    /// Unit normal from the obstacle towards the edge (world).
    pub normal: [f64; 3],
}

/// The cutting edge: a capsule of the bucket's width whose axis passes through K along z.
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

    /// The edge's relation to `obstacle` with K at `edge_xy`; `Ok(None)` when farther than the prediction distance.
    pub fn contact(&self, edge_xy: [f64; 2], obstacle: &Obstacle) -> Result<Option<EdgeContact>, UnsupportedShape> {
        let edge_pose = Pose::translation(edge_xy[0], edge_xy[1], 0.0);
        let found = query::contact(&obstacle.pose, obstacle.shape.as_ref(), &edge_pose, &self.capsule, PREDICTION_M)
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
    pub fn contact_for_report(&self, edge_xy: [f64; 2], obstacle: &Obstacle) -> Result<Option<EdgeContact>, UnsupportedShape> {
        let Some(mut c) = self.contact(edge_xy, obstacle)? else { return Ok(None) };
        let probe = Ball::new(self.radius);
        let gap_at = |z: f64| -> Result<Option<f64>, UnsupportedShape> {
            let at = Pose::translation(edge_xy[0], edge_xy[1], z);
            let found = query::contact(&obstacle.pose, obstacle.shape.as_ref(), &at, &probe, PREDICTION_M)
                .map_err(|_| UnsupportedShape(obstacle.name.clone()))?;
            Ok(found.map(|f| f.dist + self.radius))
        };
        let tol = 1e-9;
        if let (Some(g0), Some(g1), Some(gm)) = (gap_at(-self.half_width)?, gap_at(self.half_width)?, gap_at(0.0)?)
            && (g0 - c.gap_m).abs() < tol
            && (g1 - c.gap_m).abs() < tol
            && (gm - c.gap_m).abs() < tol
        {
            let middle = Pose::translation(edge_xy[0], edge_xy[1], 0.0);
            if let Ok(Some(f)) = query::contact(&obstacle.pose, obstacle.shape.as_ref(), &middle, &probe, PREDICTION_M) {
                c.point = f.point1.to_array();
            }
        }
        Ok(Some(c))
    }

    /// Signed gap only; when farther than the prediction distance, that distance (a lower bound).
    pub fn gap(&self, edge_xy: [f64; 2], obstacle: &Obstacle) -> Result<f64, UnsupportedShape> {
        Ok(self.contact(edge_xy, obstacle)?.map_or(PREDICTION_M, |c| c.gap_m))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::CylinderLaw;
    use parry3d_f64::shape::SharedShape;

    fn edge() -> Edge {
        Edge::new(&Machine { links: vec![], cylinder_law: CylinderLaw::Exact, edge_width_m: 1.0, edge_radius_m: 0.01 })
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
            let c = edge().contact(k, &o).unwrap().unwrap();
            assert!((c.gap_m - d).abs() < 1e-12, "gap {} for {d}", c.gap_m);
            let got = Vector::from_array(c.normal);
            assert!((got - n).length() < 1e-12);
            assert!((got.length() - 1.0).abs() < 1e-15);
        }
    }

    #[test]
    fn ball_normal_points_from_centre_to_edge() {
        let o = obstacle(SharedShape::ball(0.5), Pose::translation(2.0, 0.0, 0.3));
        let c = edge().contact([2.0, 0.8], &o).unwrap().unwrap();
        assert!((c.gap_m - 0.3).abs() < 1e-12);
        assert!((c.normal[1] - 1.0).abs() < 1e-12);
        assert!((c.point[2] - 0.3).abs() < 1e-12, "contact at the ball's z");
    }

    #[test]
    fn a_face_parallel_to_the_edge_is_reported_at_the_edge_middle() {
        let o = obstacle(SharedShape::halfspace(Vector::Y), Pose::translation(0.0, -1.0, 0.0));
        let c = edge().contact_for_report([0.3, -0.9], &o).unwrap().unwrap();
        assert!((c.point[0] - 0.3).abs() < 1e-12 && (c.point[1] + 1.0).abs() < 1e-12 && c.point[2].abs() < 1e-12, "{:?}", c.point);
        // A ball beside one end touches there, and keeps that point.
        let b = obstacle(SharedShape::ball(0.2), Pose::translation(0.0, -0.5, 0.45));
        let c = edge().contact_for_report([0.0, 0.0], &b).unwrap().unwrap();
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
            let c = edge().contact([0.1, y], &o).unwrap().unwrap();
            // GJK on a triangle is good to ~1e-11 m, well inside the 1e-9 m the events need.
            assert!((c.gap_m - y).abs() < 1e-10, "gap {} at y = {y}", c.gap_m);
            assert!((c.normal[1] - 1.0).abs() < 1e-12, "normal {:?} at y = {y}", c.normal);
        }
    }

    #[test]
    fn far_obstacles_report_the_prediction_distance_as_a_lower_bound() {
        let o = obstacle(SharedShape::cuboid(0.5, 0.5, 0.5), Pose::translation(10.0, 0.0, 0.0));
        assert_eq!(edge().gap([0.0, 0.0], &o).unwrap(), PREDICTION_M);
    }
}
