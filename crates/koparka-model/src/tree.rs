//! A kinematic tree of rigid bodies joined by one-coordinate joints, and its forward kinematics: the one place poses are computed.

use std::fmt;

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

/// How a body moves relative to its joint frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation by `q` radians about the axis, through the joint frame's origin.
    Revolute,
    /// Translation by `q` metres along the axis.
    Prismatic,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    pub name: String,
    /// Parent body index; `None`: the fixed base (the world).
    pub parent: Option<usize>,
    /// The joint frame in the parent's body frame (the world for a root); at q = 0 the body's frame is the joint frame.
    pub placement: Isometry3<f64>,
    pub kind: JointKind,
    /// Unit joint axis in the body's own frame (rotation about it, or translation along it, by q).
    pub axis: Unit<Vector3<f64>>,
    pub mass_kg: f64,
    /// Centre of mass in the body frame.
    pub com_m: Vector3<f64>,
    /// Inertia about the centre of mass, in the body frame (symmetric).
    pub inertia_kg_m2: Matrix3<f64>,
}

/// A validated tree: parents before children, one coordinate per body, in body order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tree {
    bodies: Vec<Body>,
}

/// Why a list of bodies is not a tree this program can simulate.
#[derive(Clone, Debug, PartialEq)]
pub enum TreeError {
    /// A parent index that does not come before its child (or does not exist): the order is what lets one pass compute every pose.
    ParentOrder { body: usize, name: String, parent: usize },
    /// A field with a NaN or infinite entry.
    NotFinite { body: usize, name: String, field: &'static str },
    /// An axis, or the placement's rotation quaternion, whose length is not 1 (within 1e-9).
    NotUnit { body: usize, name: String, field: &'static str, norm: f64 },
    /// A mass that is negative or not finite (zero is a massless frame between joints).
    Mass { body: usize, name: String, mass_kg: f64 },
    /// An inertia that no rigid body can have.
    Inertia { body: usize, name: String, reason: &'static str },
    /// A coordinate vector of the wrong length.
    Coordinates { expected: usize, got: usize },
}

impl fmt::Display for TreeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::ParentOrder { body, name, parent } => {
                write!(f, "body {body} (\"{name}\"): parent {parent} must be an earlier body (parents come before children)")
            }
            Self::NotFinite { body, name, field } => write!(f, "body {body} (\"{name}\"): {field} has a non-finite entry"),
            Self::NotUnit { body, name, field, norm } => {
                write!(f, "body {body} (\"{name}\"): {field} must have length 1 (it has {norm})")
            }
            Self::Mass { body, name, mass_kg } => {
                write!(f, "body {body} (\"{name}\"): mass must be finite and ≥ 0 (it is {mass_kg} kg)")
            }
            Self::Inertia { body, name, reason } => {
                write!(f, "body {body} (\"{name}\"): inertia {reason}")
            }
            Self::Coordinates { expected, got } => {
                write!(f, "the tree has {expected} coordinates, {got} were given")
            }
        }
    }
}

impl std::error::Error for TreeError {}

/// How far from 1 a unit vector's length may be before it is an error rather than round-off.
const UNIT_TOL: f64 = 1e-9;
/// Relative tolerance of the inertia checks (symmetry, semi-definiteness, triangle inequality).
const INERTIA_TOL: f64 = 1e-9;

impl Tree {
    /// Checks every body and keeps them, with axes and rotations renormalised and inertias made exactly symmetric,
    /// so that the dynamics can rely on both without re-checking.
    pub fn new(mut bodies: Vec<Body>) -> Result<Tree, TreeError> {
        for (i, b) in bodies.iter_mut().enumerate() {
            let name = || b.name.clone();
            if let Some(p) = b.parent
                && p >= i
            {
                return Err(TreeError::ParentOrder { body: i, name: name(), parent: p });
            }
            let not_finite = |field| TreeError::NotFinite { body: i, name: b.name.clone(), field };
            let t = &b.placement.translation.vector;
            let r = b.placement.rotation.as_ref().coords;
            if !t.iter().all(|x| x.is_finite()) {
                return Err(not_finite("placement translation"));
            }
            if !r.iter().all(|x| x.is_finite()) {
                return Err(not_finite("placement rotation"));
            }
            if !b.axis.iter().all(|x| x.is_finite()) {
                return Err(not_finite("axis"));
            }
            if !b.com_m.iter().all(|x| x.is_finite()) {
                return Err(not_finite("centre of mass"));
            }
            if !b.inertia_kg_m2.iter().all(|x| x.is_finite()) {
                return Err(not_finite("inertia"));
            }
            let rn = r.norm();
            if (rn - 1.0).abs() > UNIT_TOL {
                return Err(TreeError::NotUnit { body: i, name: name(), field: "placement rotation (quaternion)", norm: rn });
            }
            b.placement.rotation = UnitQuaternion::new_normalize(*b.placement.rotation.quaternion());
            let an = b.axis.norm();
            if (an - 1.0).abs() > UNIT_TOL {
                return Err(TreeError::NotUnit { body: i, name: name(), field: "axis", norm: an });
            }
            b.axis = Unit::new_normalize(b.axis.into_inner());
            if !(b.mass_kg.is_finite() && b.mass_kg >= 0.0) {
                return Err(TreeError::Mass { body: i, name: name(), mass_kg: b.mass_kg });
            }
            check_inertia(&b.inertia_kg_m2).map_err(|reason| TreeError::Inertia { body: i, name: name(), reason })?;
            // A massless body is a frame between joints (the base's heave and roll): it can carry no inertia either.
            if b.mass_kg == 0.0 && b.inertia_kg_m2.iter().any(|&x| x != 0.0) {
                return Err(TreeError::Inertia { body: i, name: name(), reason: "must be zero for a massless body" });
            }
            b.inertia_kg_m2 = (b.inertia_kg_m2 + b.inertia_kg_m2.transpose()) * 0.5;
        }
        Ok(Tree { bodies })
    }

    pub fn bodies(&self) -> &[Body] {
        &self.bodies
    }

    /// Number of coordinates: one per body.
    pub fn dof(&self) -> usize {
        self.bodies.len()
    }

    /// World pose of every body: `world_T_body = world_T_parent * placement * joint_transform(q_i)`.
    ///
    /// Both slices should have [`Self::dof`] entries; if either is shorter, only the leading bodies that both cover are
    /// written (they are complete, since parents come first) and the rest of `out` is left as it was.
    pub fn poses_into(&self, q: &[f64], out: &mut [Isometry3<f64>]) {
        debug_assert_eq!(q.len(), self.dof(), "one coordinate per body");
        debug_assert_eq!(out.len(), self.dof(), "one pose per body");
        let n = self.dof().min(q.len()).min(out.len());
        for i in 0..n {
            let b = &self.bodies[i];
            let local = b.placement * joint_transform(b.kind, &b.axis, q[i]);
            out[i] = match b.parent {
                Some(p) => out[p] * local,
                None => local,
            };
        }
    }

    /// [`Self::poses_into`] into a new vector; an error if `q` does not have one entry per body.
    pub fn poses(&self, q: &[f64]) -> Result<Vec<Isometry3<f64>>, TreeError> {
        if q.len() != self.dof() {
            return Err(TreeError::Coordinates { expected: self.dof(), got: q.len() });
        }
        let mut out = vec![Isometry3::identity(); self.dof()];
        self.poses_into(q, &mut out);
        Ok(out)
    }

    /// World position of the point `p_body` (in `body`'s frame), given the poses from [`Self::poses`].
    /// `body` must index `poses`.
    pub fn point_world(&self, poses: &[Isometry3<f64>], body: usize, p_body: Vector3<f64>) -> Vector3<f64> {
        debug_assert_eq!(poses.len(), self.dof(), "one pose per body");
        (poses[body] * Point3::from(p_body)).coords
    }

    /// The common world direction of all joint axes, when every joint is revolute and the axes stay parallel, with the
    /// same sense, for every `q`; `None` otherwise (and for an empty tree).
    ///
    /// Checked on the structure, not at a sample `q`: a joint's rotation leaves its own axis fixed, so the axes stay
    /// parallel for all `q` exactly when each placement's rotation carries the body's axis onto the parent's axis (in the
    /// parent frame), and every root's onto one world direction. Requiring the same sense, not just the same line, keeps
    /// absolute angles as sums of the coordinates, which is what a planar closed form assumes.
    pub fn parallel_revolute_axis(&self) -> Option<Unit<Vector3<f64>>> {
        let mut world: Option<Unit<Vector3<f64>>> = None;
        for b in &self.bodies {
            if b.kind != JointKind::Revolute {
                return None;
            }
            // The body's axis in its parent's frame (the world for a root).
            let in_parent = b.placement.rotation * b.axis.into_inner();
            let target = match b.parent {
                Some(p) => self.bodies[p].axis.into_inner(),
                None => match world {
                    Some(w) => w.into_inner(),
                    None => {
                        world = Some(Unit::new_normalize(in_parent));
                        continue;
                    }
                },
            };
            if (in_parent - target).norm() > UNIT_TOL {
                return None;
            }
        }
        world
    }
}

/// The body frame relative to its joint frame after coordinate `q`.
pub fn joint_transform(kind: JointKind, axis: &Unit<Vector3<f64>>, q: f64) -> Isometry3<f64> {
    match kind {
        JointKind::Revolute => Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_axis_angle(axis, q)),
        JointKind::Prismatic => Isometry3::from_parts(Translation3::from(axis.into_inner() * q), UnitQuaternion::identity()),
    }
}

/// Whether `inertia` (about the centre of mass) is one a rigid body can have; the reason if not.
///
/// A body's inertia is `I = tr(S)·1 − S` with `S = Σ m r rᵀ` its second moment of mass, positive semi-definite; the
/// principal moments are then `λ_i = σ_j + σ_k ≥ 0` and obey `λ_i ≤ λ_j + λ_k`. Conversely both hold exactly when
/// `S = tr(I)/2·1 − I` is positive semi-definite, so one eigenvalue check covers them together.
fn check_inertia(inertia: &Matrix3<f64>) -> Result<(), &'static str> {
    let scale = inertia.iter().fold(0.0_f64, |a, x| a.max(x.abs()));
    if (inertia - inertia.transpose()).iter().any(|x| x.abs() > INERTIA_TOL * scale) {
        return Err("must be symmetric");
    }
    let sym = (inertia + inertia.transpose()) * 0.5;
    if sym.symmetric_eigenvalues().iter().any(|&l| l < -INERTIA_TOL * scale) {
        return Err("must be positive semi-definite");
    }
    let second_moment = Matrix3::identity() * (sym.trace() * 0.5) - sym;
    if second_moment.symmetric_eigenvalues().iter().any(|&s| s < -INERTIA_TOL * scale) {
        return Err("principal moments must obey the triangle inequality (each at most the sum of the other two)");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn body(name: &str, parent: Option<usize>, placement: Isometry3<f64>, kind: JointKind, axis: Vector3<f64>) -> Body {
        Body {
            name: name.into(),
            parent,
            placement,
            kind,
            axis: Unit::new_normalize(axis),
            mass_kg: 1.0,
            com_m: Vector3::zeros(),
            inertia_kg_m2: Matrix3::identity(),
        }
    }

    fn at(x: f64, y: f64, z: f64) -> Isometry3<f64> {
        Isometry3::translation(x, y, z)
    }

    fn planar(lengths: [f64; 3]) -> Tree {
        Tree::new(vec![
            body("boom", None, Isometry3::identity(), JointKind::Revolute, Vector3::z()),
            body("arm", Some(0), at(lengths[0], 0.0, 0.0), JointKind::Revolute, Vector3::z()),
            body("bucket", Some(1), at(lengths[1], 0.0, 0.0), JointKind::Revolute, Vector3::z()),
        ])
        .unwrap()
    }

    fn close(a: &Vector3<f64>, b: &Vector3<f64>, tol: f64) -> bool {
        (a - b).norm() <= tol
    }

    #[test]
    fn planar_chain_matches_closed_form() {
        let l = [5.6, 2.7, 1.6];
        let tree = planar(l);
        for q in [[0.3, -1.2, 0.4], [-0.7, 2.1, -2.9], [0.0, 0.0, 0.0]] {
            let poses = tree.poses(&q).unwrap();
            let u = |t: f64| Vector3::new(t.cos(), t.sin(), 0.0);
            let th = [q[0], q[0] + q[1], q[0] + q[1] + q[2]];
            let e = u(th[0]) * l[0];
            let h = e + u(th[1]) * l[1];
            let k = h + u(th[2]) * l[2];
            assert!(close(&poses[0].translation.vector, &Vector3::zeros(), 1e-15));
            assert!(close(&poses[1].translation.vector, &e, 1e-14));
            assert!(close(&poses[2].translation.vector, &h, 1e-14));
            assert!(close(&tree.point_world(&poses, 2, Vector3::new(l[2], 0.0, 0.0)), &k, 1e-14));
            for i in 0..3 {
                // The body's x axis is its link line, at the absolute angle.
                assert!(close(&(poses[i].rotation * Vector3::x()), &u(th[i]), 1e-15));
                assert!(close(&(poses[i].rotation * Vector3::z()), &Vector3::z(), 1e-15));
            }
        }
    }

    /// Rotation about a unit axis by Rodrigues' formula, written out independently of nalgebra's quaternions.
    fn rodrigues(a: Vector3<f64>, t: f64) -> Matrix3<f64> {
        let k = a.cross_matrix();
        Matrix3::identity() + k * t.sin() + k * k * (1.0 - t.cos())
    }

    #[test]
    fn prismatic_and_skew_axes_match_hand_composition() {
        let tilt = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.4);
        let p1 = Isometry3::from_parts(Translation3::new(0.2, 1.0, -0.5), tilt);
        let a2 = Vector3::new(1.0, 2.0, -0.5).normalize();
        let tree = Tree::new(vec![
            body("slide", None, at(0.0, 0.95, 0.0), JointKind::Prismatic, Vector3::y()),
            body("roll", Some(0), p1, JointKind::Revolute, Vector3::x()),
            body("skew", Some(1), at(1.5, 0.0, 0.3), JointKind::Revolute, a2),
            body("side", Some(0), at(-1.0, 0.0, 0.0), JointKind::Prismatic, Vector3::new(0.0, 0.6, 0.8)),
        ])
        .unwrap();
        let q = [0.25, -0.6, 1.3, 0.4];
        let poses = tree.poses(&q).unwrap();
        // Hand composition as (R, p) pairs: p_child = p_parent + R_parent t, R_child = R_parent R_place R_joint.
        let (r0, p0) = (Matrix3::identity(), Vector3::new(0.0, 0.95 + q[0], 0.0));
        let r_tilt = rodrigues(Vector3::y(), 0.4);
        let (r1, p1v) = (r0 * r_tilt * rodrigues(Vector3::x(), q[1]), p0 + r0 * Vector3::new(0.2, 1.0, -0.5));
        let (r2, p2) = (r1 * rodrigues(a2, q[2]), p1v + r1 * Vector3::new(1.5, 0.0, 0.3));
        let (r3, p3) = (r0, p0 + r0 * (Vector3::new(-1.0, 0.0, 0.0) + Vector3::new(0.0, 0.6, 0.8) * q[3]));
        for (i, (r, p)) in [(r0, p0), (r1, p1v), (r2, p2), (r3, p3)].iter().enumerate() {
            assert!((poses[i].rotation.to_rotation_matrix().into_inner() - r).norm() < 1e-14, "rotation of body {i}");
            assert!(close(&poses[i].translation.vector, p, 1e-14), "position of body {i}");
        }
        let pt = Vector3::new(0.3, -0.2, 0.9);
        assert!(close(&tree.point_world(&poses, 2, pt), &(p2 + r2 * pt), 1e-14));
        assert_eq!(tree.poses(&q[..3]), Err(TreeError::Coordinates { expected: 4, got: 3 }));
    }

    #[test]
    fn parallel_axes_are_recognised_structurally() {
        assert_eq!(planar([5.6, 2.7, 1.6]).parallel_revolute_axis().map(|a| a.into_inner()), Some(Vector3::z()));
        // Mounted turned by 90° about y, with each later frame turned about the hinge: still one direction, world x.
        let turn = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), FRAC_PI_2);
        let about_hinge = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.7);
        let mounted = Tree::new(vec![
            body("boom", None, Isometry3::from_parts(Translation3::new(0.6, 1.4, 0.0), turn), JointKind::Revolute, Vector3::z()),
            body("arm", Some(0), Isometry3::from_parts(Translation3::new(5.6, 0.0, 1.0), about_hinge), JointKind::Revolute, Vector3::z()),
        ])
        .unwrap();
        let axis = mounted.parallel_revolute_axis().unwrap();
        assert!(close(&axis, &Vector3::x(), 1e-15));
        // A placement that tilts the child's axis off the parent's.
        let tilt = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 1e-3);
        let tilted = Tree::new(vec![
            body("boom", None, Isometry3::identity(), JointKind::Revolute, Vector3::z()),
            body("arm", Some(0), Isometry3::from_parts(Translation3::new(5.6, 0.0, 0.0), tilt), JointKind::Revolute, Vector3::z()),
        ])
        .unwrap();
        assert_eq!(tilted.parallel_revolute_axis(), None);
        // Opposite sense, two roots in different directions, and a prismatic joint.
        let flipped = Tree::new(vec![
            body("boom", None, Isometry3::identity(), JointKind::Revolute, Vector3::z()),
            body("arm", Some(0), at(5.6, 0.0, 0.0), JointKind::Revolute, -Vector3::z()),
        ])
        .unwrap();
        assert_eq!(flipped.parallel_revolute_axis(), None);
        let roots = Tree::new(vec![
            body("a", None, Isometry3::identity(), JointKind::Revolute, Vector3::z()),
            body("b", None, Isometry3::identity(), JointKind::Revolute, Vector3::x()),
        ])
        .unwrap();
        assert_eq!(roots.parallel_revolute_axis(), None);
        let slide = Tree::new(vec![body("s", None, Isometry3::identity(), JointKind::Prismatic, Vector3::z())]).unwrap();
        assert_eq!(slide.parallel_revolute_axis(), None);
        assert_eq!(Tree::new(vec![]).unwrap().parallel_revolute_axis(), None);
    }

    #[test]
    fn invalid_bodies_are_rejected_by_name() {
        let good = || body("arm", None, Isometry3::identity(), JointKind::Revolute, Vector3::z());
        let reject = |b: Body| {
            let e = Tree::new(vec![good(), b]).unwrap_err();
            assert!(e.to_string().contains("body 1 (\"bad\")"), "{e}");
            e
        };
        let bad = || Body { name: "bad".into(), parent: Some(0), ..good() };
        assert!(matches!(reject(Body { parent: Some(1), ..bad() }), TreeError::ParentOrder { parent: 1, .. }));
        assert!(matches!(reject(Body { parent: Some(7), ..bad() }), TreeError::ParentOrder { .. }));
        assert!(matches!(reject(Body { placement: at(f64::NAN, 0.0, 0.0), ..bad() }), TreeError::NotFinite { .. }));
        assert!(matches!(reject(Body { com_m: Vector3::new(0.0, f64::INFINITY, 0.0), ..bad() }), TreeError::NotFinite { .. }));
        let long = Unit::new_unchecked(Vector3::new(0.0, 0.0, 1.0 + 1e-6));
        assert!(matches!(reject(Body { axis: long, ..bad() }), TreeError::NotUnit { field: "axis", .. }));
        let zero = Unit::new_unchecked(Vector3::zeros());
        assert!(matches!(reject(Body { axis: zero, ..bad() }), TreeError::NotUnit { .. }));
        for m in [-3.0, f64::NAN] {
            assert!(matches!(reject(Body { mass_kg: m, ..bad() }), TreeError::Mass { .. }));
        }
        // A massless frame between joints is a body too, but only without inertia.
        let massless = Body { mass_kg: 0.0, inertia_kg_m2: Matrix3::zeros(), ..bad() };
        assert!(Tree::new(vec![good(), massless.clone()]).is_ok());
        assert!(matches!(reject(Body { inertia_kg_m2: Matrix3::identity(), ..massless }), TreeError::Inertia { .. }));
        let mut skew = Matrix3::identity();
        skew[(0, 1)] = 0.1;
        assert!(matches!(reject(Body { inertia_kg_m2: skew, ..bad() }), TreeError::Inertia { reason: "must be symmetric", .. }));
        let negative = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -0.5));
        assert!(matches!(reject(Body { inertia_kg_m2: negative, ..bad() }), TreeError::Inertia { .. }));
        let triangle = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 2.5));
        let e = reject(Body { inertia_kg_m2: triangle, ..bad() });
        assert!(e.to_string().contains("triangle"), "{e}");
        // Round-off is tolerated and cleaned: a nearly unit axis, a nearly symmetric inertia, a thin rod (λ = 0, B, B).
        let mut nearly = Matrix3::from_diagonal(&Vector3::new(0.0, 5.0, 5.0));
        nearly[(1, 2)] = 1e-12;
        let ok = Body { axis: Unit::new_unchecked(Vector3::new(0.0, 0.0, 1.0 + 1e-12)), inertia_kg_m2: nearly, ..bad() };
        let tree = Tree::new(vec![good(), ok]).unwrap();
        let b = &tree.bodies()[1];
        assert_eq!(b.inertia_kg_m2, b.inertia_kg_m2.transpose());
        assert!((b.axis.norm() - 1.0).abs() < 1e-15);
        assert_eq!(tree.dof(), 2);
    }
}
