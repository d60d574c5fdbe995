//! The collision layer: the cutting edge as a capsule along z, its signed gap to each obstacle, the contact point and normal from parry (MODEL.md §6).

use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::query;
use parry3d_f64::shape::Capsule;

use crate::model::{Machine, Obstacle};

/// Obstacles farther than this from the edge are reported as far, without a contact point.
const PREDICTION_M: f64 = 1.0;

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
        }
    }

    /// The edge's relation to `obstacle` with K at `edge_xy`; `Ok(None)` when farther than the prediction distance.
    pub fn contact(&self, edge_xy: [f64; 2], obstacle: &Obstacle) -> Result<Option<EdgeContact>, UnsupportedShape> {
        let edge_pose = Pose::translation(edge_xy[0], edge_xy[1], 0.0);
        let found = query::contact(&obstacle.pose, obstacle.shape.as_ref(), &edge_pose, &self.capsule, PREDICTION_M)
            .map_err(|_| UnsupportedShape(obstacle.name.clone()))?;
        Ok(found.map(|c| {
            // parry's normals are unit to round-off; the impact law needs them unit to 1e-15.
            let n = c.normal1.normalize_or(Vector::Y);
            EdgeContact {
                gap_m: c.dist + self.radius,
                point: c.point1.to_array(),
                normal: n.to_array(),
            }
        }))
    }

    /// Signed gap only, `+∞` when far.
    pub fn gap(&self, edge_xy: [f64; 2], obstacle: &Obstacle) -> Result<f64, UnsupportedShape> {
        Ok(self.contact(edge_xy, obstacle)?.map_or(f64::INFINITY, |c| c.gap_m))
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
    fn far_obstacles_have_infinite_gap() {
        let o = obstacle(SharedShape::cuboid(0.5, 0.5, 0.5), Pose::translation(10.0, 0.0, 0.0));
        assert_eq!(edge().gap([0.0, 0.0], &o).unwrap(), f64::INFINITY);
    }
}
