//! Dynamics of a kinematic tree by Featherstone's spatial algorithms: mass matrix (composite rigid bodies), inverse dynamics
//! (recursive Newton–Euler), point Jacobians and energies, on fixed-size arrays for up to a handful of coordinates.
//!
//! Convention: Featherstone's spatial vectors, angular part first, all expressed in the world frame with the world origin
//! as the reference point (Plücker coordinates at O). A motion `(ω, v)` has `v` the velocity of the body point passing
//! through O; a force `(n, f)` has `n` the moment about O. Working in one frame makes every transform between bodies
//! the identity: composite inertias add as they are, and a joint column of a Jacobian is the joint's motion subspace.

use nalgebra::{Matrix3, Vector3};

use super::{Matrix, Vector};
use koparka_model::tree::{Body, JointKind, Tree};

/// A spatial motion vector (velocity, acceleration, motion subspace) in world Plücker coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Motion {
    w: Vector3<f64>,
    v: Vector3<f64>,
}

/// A spatial force vector: moment about the world origin, then force.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Force {
    n: Vector3<f64>,
    f: Vector3<f64>,
}

impl Motion {
    const ZERO: Motion = Motion { w: Vector3::new(0.0, 0.0, 0.0), v: Vector3::new(0.0, 0.0, 0.0) };

    #[inline]
    fn add_scaled(&self, m: &Motion, s: f64) -> Motion {
        Motion { w: self.w + m.w * s, v: self.v + m.v * s }
    }

    /// `self ×ₘ m`: the rate of change of a motion vector `m` fixed to a body moving with `self`.
    #[inline]
    fn cross_motion(&self, m: &Motion) -> Motion {
        Motion { w: self.w.cross(&m.w), v: self.w.cross(&m.v) + self.v.cross(&m.w) }
    }

    /// `self ×* f`: the rate of change of a force vector `f` fixed to a body moving with `self`.
    #[inline]
    fn cross_force(&self, f: &Force) -> Force {
        Force { n: self.w.cross(&f.n) + self.v.cross(&f.f), f: self.w.cross(&f.f) }
    }

    /// Power of force `f` on motion `self`.
    #[inline]
    fn dot(&self, f: &Force) -> f64 {
        self.w.dot(&f.n) + self.v.dot(&f.f)
    }
}

impl Force {
    const ZERO: Force = Force { n: Vector3::new(0.0, 0.0, 0.0), f: Vector3::new(0.0, 0.0, 0.0) };

    #[inline]
    fn add(&self, o: &Force) -> Force {
        Force { n: self.n + o.n, f: self.f + o.f }
    }
}

/// A rigid body's spatial inertia about the world origin, in the ten numbers that define it: mass, first moment
/// `h = m c`, and the rotational inertia about the origin `I_O = I_c + m (|c|² 1 − c cᵀ)`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Inertia {
    m: f64,
    h: Vector3<f64>,
    i_o: Matrix3<f64>,
}

impl Inertia {
    /// Momentum `I v`: angular about the origin `I_O ω + h × v`, linear `m v − h × ω` (`= m` times the mass centre's velocity).
    #[inline]
    fn apply(&self, m: &Motion) -> Force {
        Force { n: self.i_o * m.w + self.h.cross(&m.v), f: m.v * self.m - self.h.cross(&m.w) }
    }

    #[inline]
    fn add(&self, o: &Inertia) -> Inertia {
        Inertia { m: self.m + o.m, h: self.h + o.h, i_o: self.i_o + o.i_o }
    }
}

/// How a joint turns or slides its body, taken once from the tree: a coordinate axis of the body
/// frame, whose rotation changes two columns of the orientation with six products, or any other.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Axis {
    /// `e_a` (a = 0, 1, 2), with the two columns its turn mixes, `(a + 1) % 3` and `(a + 2) % 3`
    /// (taken once: the remainders were a twentieth of the kinematics).
    Unit { a: usize, b: usize, d: usize },
    /// Rodrigues' `c 1 + s [a]× + (1 − c) a aᵀ` from `[a]×` and `a aᵀ`.
    General { cross: Matrix3<f64>, outer: Matrix3<f64> },
}

/// The tree flattened into arrays for the dynamics, with gravity.
#[derive(Clone, Debug)]
pub struct TreeDynamics<const N: usize> {
    parent: [Option<usize>; N],
    /// Every body's parent is the body before it (a serial chain, as every bundled machine is,
    /// the undercarriage's frames included): the mass matrix then keeps its subtree inertias as
    /// one running sum, where a copy of every body's inertia to gather them in was a memcpy of
    /// 0.6 kB in each evaluation of the six-coordinate machine.
    chain: bool,
    /// `path[i][a]`: joint `a` is on body `i`'s path to the root (`a == i` included). Loops over
    /// every `a` with this as a test unroll whole, where walking the parents one load after
    /// another could not.
    path: [[bool; N]; N],
    kind: [JointKind; N],
    /// Joint axes in the body frames, and how each turns its body.
    axis: [Vector3<f64>; N],
    turn: [Axis; N],
    /// Each joint frame in its parent's frame: rotation matrix (`None` for none) and translation.
    place_rot: [Option<Matrix3<f64>>; N],
    place_pos: [Vector3<f64>; N],
    mass: [f64; N],
    com: [Vector3<f64>; N],
    inertia: [Matrix3<f64>; N],
    /// The inertia's diagonal where it is diagonal in the body frame (every bundled body's):
    /// `R I Rᵀ = Σ_k I_k r_k r_kᵀ` over R's columns, half the products of the full one.
    inertia_diag: [Option<Vector3<f64>>; N],
    gravity: Vector3<f64>,
}

/// Everything the dynamics needs at one configuration, in the world frame, with the configuration
/// and its trigonometry (which the next configurations near it and the cylinders take). Only what
/// is read: each evaluation builds it, and the stepping core keeps copies.
#[derive(Clone, Copy, Debug)]
pub struct TreeKinematics<const N: usize> {
    pub q: [f64; N],
    /// `(sin q_i, cos q_i)` (of revolute joints; anything for prismatic ones).
    pub sc: [(f64, f64); N],
    /// World orientation of each body (its frame's axes, as columns) and the position of its origin.
    pub rot: [Matrix3<f64>; N],
    pub pos: [Vector3<f64>; N],
    /// Motion subspaces: the spatial velocity a unit rate of joint i gives body i (a joint's
    /// world axis is its `w`, or its `v` for a prismatic one).
    s: [Motion; N],
    /// Spatial inertias about the world origin.
    inertia: [Inertia; N],
}

impl<const N: usize> TreeKinematics<N> {
    /// The world position of the point `local` of `body` (in its frame).
    #[inline]
    pub fn point(&self, body: usize, local: &Vector3<f64>) -> Vector3<f64> {
        self.pos[body] + self.rot[body] * local
    }
}

impl<const N: usize> TreeDynamics<N> {
    /// `gravity` is the acceleration vector in the world (the project uses (0, −9.81, 0)).
    /// `None` if `tree.dof() != N` or gravity is not finite.
    pub fn new(tree: &Tree, gravity: Vector3<f64>) -> Option<Self> {
        if tree.dof() != N || !gravity.iter().all(|g| g.is_finite()) {
            return None;
        }
        let b: &[Body] = tree.bodies();
        let turn = |a: &Vector3<f64>| match (0..3).find(|&k| *a == Vector3::ith(k, 1.0)) {
            Some(a) => Axis::Unit { a, b: (a + 1) % 3, d: (a + 2) % 3 },
            None => Axis::General { cross: a.cross_matrix(), outer: a * a.transpose() },
        };
        let diagonal = |m: &Matrix3<f64>| (0..3).all(|r| (0..3).all(|c| r == c || m[(r, c)] == 0.0)).then(|| m.diagonal());
        let on_path = |i: usize, a: usize| std::iter::successors(Some(i), |&j| b[j].parent).any(|j| j == a);
        Some(Self {
            parent: std::array::from_fn(|i| b[i].parent),
            chain: (0..N).all(|i| b[i].parent == i.checked_sub(1)),
            path: std::array::from_fn(|i| std::array::from_fn(|a| on_path(i, a))),
            kind: std::array::from_fn(|i| b[i].kind),
            axis: std::array::from_fn(|i| b[i].axis.into_inner()),
            turn: std::array::from_fn(|i| turn(&b[i].axis.into_inner())),
            place_rot: std::array::from_fn(|i| {
                let r = b[i].placement.rotation.to_rotation_matrix().into_inner();
                (r != Matrix3::identity()).then_some(r)
            }),
            place_pos: std::array::from_fn(|i| b[i].placement.translation.vector),
            mass: std::array::from_fn(|i| b[i].mass_kg),
            com: std::array::from_fn(|i| b[i].com_m),
            inertia: std::array::from_fn(|i| b[i].inertia_kg_m2),
            inertia_diag: std::array::from_fn(|i| diagonal(&b[i].inertia_kg_m2)),
            gravity,
        })
    }

    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }

    /// Poses by the forward kinematics, then the world-frame motion subspaces and inertias.
    pub fn kinematics(&self, q: &Vector<N>) -> TreeKinematics<N> {
        let sc: [(f64, f64); N] = std::array::from_fn(|i| q[i].sin_cos());
        self.kinematics_trig(q, &sc)
    }

    /// [`Self::kinematics`] with each joint's `(sin q_i, cos q_i)` given (used by revolute joints). Orientations as
    /// rotation matrices, composed root to leaf: a turn about a frame axis is two columns' rotation, where unit
    /// quaternions needed a square root per joint to halve the angle and a conversion per body to rotate inertias.
    /// Inlined into each evaluation, so that the kinematics (a kilobyte and a half) is built where it is kept rather than copied there.
    #[inline(always)]
    pub fn kinematics_trig(&self, q: &Vector<N>, sc: &[(f64, f64); N]) -> TreeKinematics<N> {
        let mut k = TreeKinematics {
            q: std::array::from_fn(|i| q[i]),
            sc: *sc,
            rot: [Matrix3::identity(); N],
            pos: [Vector3::zeros(); N],
            s: [Motion::ZERO; N],
            inertia: [Inertia { m: 0.0, h: Vector3::zeros(), i_o: Matrix3::zeros() }; N],
        };
        for i in 0..N {
            let (parent_rot, parent_pos) = match self.parent[i] {
                Some(p) => (k.rot[p], k.pos[p]),
                None => (Matrix3::identity(), Vector3::zeros()),
            };
            // The joint frame in the world, then the joint's own motion in it, turned in place
            // (copies of the orientation between the steps were a sixth of the kinematics).
            let mut offset = self.place_pos[i];
            if self.kind[i] == JointKind::Prismatic {
                // The body slides along its axis, which the placement carries into the parent's frame.
                offset += self.place_rot[i].map_or(self.axis[i], |p| p * self.axis[i]) * q[i];
            }
            let p = parent_pos + parent_rot * offset;
            k.rot[i] = match &self.place_rot[i] {
                Some(r) => parent_rot * r,
                None => parent_rot,
            };
            if self.kind[i] == JointKind::Revolute {
                let (s, c) = sc[i];
                let r = &mut k.rot[i];
                match &self.turn[i] {
                    &Axis::Unit { b, d, .. } => {
                        // Turning by q about e_a mixes the other two columns.
                        let (cb, cd) = (r.column(b).into_owned(), r.column(d).into_owned());
                        r.set_column(b, &(cb * c + cd * s));
                        r.set_column(d, &(cd * c - cb * s));
                    }
                    Axis::General { cross, outer } => *r *= Matrix3::from_diagonal_element(c) + cross * s + outer * (1.0 - c),
                }
            }
            let r = k.rot[i];
            let u = match self.turn[i] {
                Axis::Unit { a, .. } => r.column(a).into_owned(),
                Axis::General { .. } => r * self.axis[i],
            };
            let m = self.mass[i];
            k.pos[i] = p;
            // A revolute joint's axis line passes through the body origin p: the point at O moves with ω × (O − p) = p × u.
            k.s[i] = match self.kind[i] {
                JointKind::Revolute => Motion { w: u, v: p.cross(&u) },
                JointKind::Prismatic => Motion { w: Vector3::zeros(), v: u },
            };
            if m == 0.0 {
                // A massless frame between joints (the base's heave and roll) carries no inertia
                // (the tree checks it): nothing to place.
                continue;
            }
            let c = p + r * self.com[i];
            let i_c = match &self.inertia_diag[i] {
                Some(d) => {
                    // Σ_k d_k r_k r_kᵀ, its six distinct entries.
                    let w = Matrix3::from_fn(|row, col| r[(row, col)] * d[col]);
                    let e = |a: usize, b: usize| w[(a, 0)] * r[(b, 0)] + w[(a, 1)] * r[(b, 1)] + w[(a, 2)] * r[(b, 2)];
                    let (xy, xz, yz) = (e(0, 1), e(0, 2), e(1, 2));
                    Matrix3::new(e(0, 0), xy, xz, xy, e(1, 1), yz, xz, yz, e(2, 2))
                }
                None => r * self.inertia[i] * r.transpose(),
            };
            // Parallel axes from the mass centre to the origin: I_O = I_c + m (|c|² 1 − c cᵀ), entry by entry.
            let c2 = c.norm_squared();
            let i_o = Matrix3::from_fn(|a, b| i_c[(a, b)] + m * (if a == b { c2 } else { 0.0 } - c[a] * c[b]));
            k.inertia[i] = Inertia { m, h: c * m, i_o };
        }
        k
    }

    /// The joint-space mass matrix by the composite-rigid-body algorithm: `M_ij = s_jᵀ I^c_i s_i` for j an ancestor of
    /// i (or i), with `I^c_i` the inertia of the subtree rooted at i; in one frame the subtree inertias simply add.
    #[inline(always)]
    pub fn mass_matrix(&self, k: &TreeKinematics<N>) -> Matrix<N> {
        // Plain arrays: nalgebra's checked indexing costs more than the arithmetic at this size.
        let mut m = [[0.0; N]; N];
        if self.chain {
            // The subtree at i is body i and the subtree at i + 1: the same sums, in the same
            // order, as gathering them in an array below.
            let mut ic = k.inertia[N - 1];
            for i in (0..N).rev() {
                if i + 1 < N {
                    ic = k.inertia[i].add(&ic);
                }
                self.mass_row(k, i, &ic, &mut m);
            }
        } else {
            let mut ic = k.inertia;
            for i in (0..N).rev() {
                self.mass_row(k, i, &ic[i], &mut m);
                // Children have higher indices, so the subtree at i is complete before it is added to its parent.
                if let Some(p) = self.parent[i] {
                    ic[p] = ic[p].add(&ic[i]);
                }
            }
        }
        Matrix::<N>::from_fn(|r, c| if r >= c { m[r][c] } else { m[c][r] })
    }

    /// Row i of the mass matrix from the subtree inertia at i: `I^c_i s_i` projected on every joint of i's path.
    #[inline(always)]
    fn mass_row(&self, k: &TreeKinematics<N>, i: usize, ic: &Inertia, m: &mut [[f64; N]; N]) {
        let f = ic.apply(&k.s[i]);
        for a in 0..N {
            if self.path[i][a] {
                m[i][a] = k.s[a].dot(&f);
            }
        }
    }

    /// Joint forces for accelerations `qdd` at rates `qd`: `M q̈ + h(q, q̇)`, gravity included (as the base
    /// accelerating at `−g`, which gives every body gravity's effect with no separate term).
    pub fn rnea(&self, k: &TreeKinematics<N>, qd: &Vector<N>, qdd: &Vector<N>) -> Vector<N> {
        self.inverse_dynamics(k, qd, Some(qdd))
    }

    /// [`Self::rnea`], `None` for `q̈ = 0` (the bias, on every evaluation: its products are left out).
    #[inline(always)]
    fn inverse_dynamics(&self, k: &TreeKinematics<N>, qd: &Vector<N>, qdd: Option<&Vector<N>>) -> Vector<N> {
        let base = Motion { w: Vector3::zeros(), v: -self.gravity };
        let mut v = [Motion::ZERO; N];
        let mut a = [Motion::ZERO; N];
        let mut f = [Force::ZERO; N];
        for i in 0..N {
            let (vp, ap) = match self.parent[i] {
                Some(p) => (v[p], a[p]),
                None => (Motion::ZERO, base),
            };
            let s = &k.s[i];
            v[i] = vp.add_scaled(s, qd[i]);
            // ṡ_i = v_i × s_i: the subspace is fixed to the body.
            let ap = qdd.map_or(ap, |qdd| ap.add_scaled(s, qdd[i]));
            a[i] = ap.add_scaled(&v[i].cross_motion(s), qd[i]);
            // A massless frame needs no force of its own; its children's reach its joint in the backward pass.
            if self.mass[i] != 0.0 {
                let momentum = k.inertia[i].apply(&v[i]);
                f[i] = k.inertia[i].apply(&a[i]).add(&v[i].cross_force(&momentum));
            }
        }
        self.joint_forces(k, f)
    }

    /// The joint forces that body forces `f` need: each summed over its body's subtree, root-wards,
    /// and projected on that body's joint (RNEA's backward pass).
    #[inline(always)]
    fn joint_forces(&self, k: &TreeKinematics<N>, mut f: [Force; N]) -> Vector<N> {
        let mut tau = [0.0; N];
        for i in (0..N).rev() {
            tau[i] = k.s[i].dot(&f[i]);
            if let Some(p) = self.parent[i] {
                f[p] = f[p].add(&f[i]);
            }
        }
        Vector::<N>::from_column_slice(&tau)
    }

    /// `h(q, q̇)`: Coriolis, centrifugal and gravity terms, the joint forces that give `q̈ = 0`.
    #[inline(always)]
    pub fn bias(&self, k: &TreeKinematics<N>, qd: &Vector<N>) -> Vector<N> {
        self.inverse_dynamics(k, qd, None)
    }

    /// `h(q, 0)`: the joint forces that hold the tree still against gravity (`= ∂V/∂q`).
    pub fn gravity_torque(&self, k: &TreeKinematics<N>) -> Vector<N> {
        // With no motion each body needs only I a_base = (h × (−g), −m g); sum them over subtrees.
        let base = Motion { w: Vector3::zeros(), v: -self.gravity };
        let f: [Force; N] = std::array::from_fn(|i| k.inertia[i].apply(&base));
        self.joint_forces(k, f)
    }

    /// Linear-velocity Jacobian of a point fixed to `body`, given in world coordinates: column j = ∂v_p/∂q̇_j (zero for
    /// joints not on body's path to the root). All zero if `body` is not a body of the tree.
    pub fn point_jacobian(&self, k: &TreeKinematics<N>, body: usize, point_world: &Vector3<f64>) -> [Vector3<f64>; N] {
        debug_assert!(body < N, "body {body} of {N}");
        let mut jac = [Vector3::zeros(); N];
        for a in 0..N {
            if body < N && self.path[body][a] {
                // The velocity at p of the motion s_a: v_O + ω × p.
                jac[a] = k.s[a].v + k.s[a].w.cross(point_world);
            }
        }
        jac
    }

    /// The world-`y` row of [`Self::point_jacobian`]: how fast the point rises for each joint's unit rate (what a
    /// support on the ground needs, at a third of the whole Jacobian's products).
    #[inline]
    pub fn point_height_row(&self, k: &TreeKinematics<N>, body: usize, p: &Vector3<f64>) -> [f64; N] {
        let mut row = [0.0; N];
        for a in 0..N {
            if body < N && self.path[body][a] {
                // The y component of v_O + ω × p.
                let s = &k.s[a];
                row[a] = s.v.y + (s.w.z * p.x - s.w.x * p.z);
            }
        }
        row
    }

    /// The point's acceleration from velocities alone, J̇ q̇ (so a_p = J q̈ + J̇ q̇). Zero if `body` is not a body of the tree.
    pub fn point_bias_accel(&self, k: &TreeKinematics<N>, qd: &Vector<N>, body: usize, point_world: &Vector3<f64>) -> Vector3<f64> {
        debug_assert!(body < N, "body {body} of {N}");
        if body >= N {
            return Vector3::zeros();
        }
        let v = self.velocities(k, qd, body + 1);
        // Spatial acceleration of the body with q̈ = 0: Σ over its path of ṡ_j q̇_j = (v_j × s_j) q̇_j.
        let mut acc = Motion::ZERO;
        let mut j = Some(body);
        while let Some(a) = j {
            acc = acc.add_scaled(&v[a].cross_motion(&k.s[a]), qd[a]);
            j = self.parent[a];
        }
        // A point moving with the body: a_p = v̇_O + ω̇ × p + ω × v_p (the last from p itself moving).
        let vb = &v[body];
        let vp = vb.v + vb.w.cross(point_world);
        acc.v + acc.w.cross(point_world) + vb.w.cross(&vp)
    }

    /// Kinetic energy as the sum of the bodies' `½ vᵀ I v`, independent of the mass matrix.
    pub fn kinetic_energy(&self, k: &TreeKinematics<N>, qd: &Vector<N>) -> f64 {
        let v = self.velocities(k, qd, N);
        (0..N).map(|i| 0.5 * v[i].dot(&k.inertia[i].apply(&v[i]))).sum()
    }

    /// The whole tree's mass centre (world): the sum of its first moments `h_i = m_i c_i` over its mass.
    pub fn mass_centre(&self, k: &TreeKinematics<N>) -> Vector3<f64> {
        let moment = (0..N).fold(Vector3::zeros(), |s, i| s + k.inertia[i].h);
        moment / self.mass.iter().sum::<f64>()
    }

    /// Gravity potential −Σ m_i g·c_i = −Σ g·h_i (the first moments), zero with every mass centre at the world origin.
    pub fn gravity_energy(&self, k: &TreeKinematics<N>) -> f64 {
        (0..N).map(|i| -self.gravity.dot(&k.inertia[i].h)).sum()
    }

    /// Spatial velocities of bodies `0..upto` (the rest left zero): each body's is its parent's plus its joint's.
    fn velocities(&self, k: &TreeKinematics<N>, qd: &Vector<N>, upto: usize) -> [Motion; N] {
        let mut v = [Motion::ZERO; N];
        for i in 0..upto.min(N) {
            let vp = self.parent[i].map_or(Motion::ZERO, |p| v[p]);
            v[i] = vp.add_scaled(&k.s[i], qd[i]);
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion};
    use std::f64::consts::FRAC_PI_2;

    const G: Vector3<f64> = Vector3::new(0.0, -9.81, 0.0);

    /// xorshift64*: a fixed, dependency-free stream of test states.
    struct Rng(u64);

    impl Rng {
        fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            let x = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d);
            lo + (hi - lo) * ((x >> 11) as f64 / (1u64 << 53) as f64)
        }

        fn vector<const N: usize>(&mut self, lo: f64, hi: f64) -> Vector<N> {
            Vector::<N>::from_fn(|_, _| self.uniform(lo, hi))
        }
    }

    /// docs/model.md §3: (l, m, B, c, ε) of boom, arm, bucket.
    const LINKS: [(f64, f64, f64, f64, f64); 3] =
        [(5.6, 4200.0, 5600.0, 2.96, 0.242), (2.7, 1950.0, 1500.0, 0.86, 0.210), (1.6, 1100.0, 250.0, 0.77, 0.690)];

    /// The linkage's bodies, the first placed at `mount` on `parent`; hinge axes along each link frame's z.
    fn links(parent: Option<usize>, mount: Isometry3<f64>) -> Vec<Body> {
        let first = parent.map_or(0, |p| p + 1);
        LINKS
            .iter()
            .enumerate()
            .map(|(i, &(_, m, b, c, e))| Body {
                name: ["boom", "arm", "bucket"][i].into(),
                parent: if i == 0 { parent } else { Some(first + i - 1) },
                placement: if i == 0 { mount } else { Isometry3::translation(LINKS[i - 1].0, 0.0, 0.0) },
                kind: JointKind::Revolute,
                axis: Vector3::z_axis(),
                mass_kg: m,
                com_m: Vector3::new(c * e.cos(), c * e.sin(), 0.0),
                inertia_kg_m2: Matrix3::from_diagonal(&Vector3::new(0.1 * b, b, b)),
            })
            .collect()
    }

    fn planar() -> Tree {
        Tree::new(links(None, Isometry3::identity())).unwrap()
    }

    /// docs/model.md §8's machine: heave along world y, roll about x, pitch about z, the platform (turned 90° about y) folded
    /// into the pitch body, and the linkage on the platform with its hinges along the platform's z.
    fn six() -> Tree {
        let swing = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), FRAC_PI_2);
        let base = |name: &str, parent, placement, kind, axis: Unit<Vector3<f64>>, mass_kg, com_m, inertia: Matrix3<f64>| Body {
            name: String::from(name),
            parent,
            placement,
            kind,
            axis,
            mass_kg,
            com_m,
            inertia_kg_m2: inertia,
        };
        let mut bodies = vec![
            base(
                "heave",
                None,
                Isometry3::translation(0.0, 0.95, 0.0),
                JointKind::Prismatic,
                Vector3::y_axis(),
                8500.0,
                Vector3::zeros(),
                Matrix3::from_diagonal(&Vector3::new(7000.0, 22000.0, 20000.0)),
            ),
            base(
                "roll",
                Some(0),
                Isometry3::identity(),
                JointKind::Revolute,
                Vector3::x_axis(),
                400.0,
                Vector3::new(0.0, -0.3, 0.0),
                Matrix3::from_diagonal(&Vector3::new(300.0, 250.0, 200.0)),
            ),
            base(
                "pitch",
                Some(1),
                Isometry3::identity(),
                JointKind::Revolute,
                Vector3::z_axis(),
                6500.0,
                swing * Vector3::new(-0.9, 0.8, 0.0),
                swing.to_rotation_matrix()
                    * Matrix3::from_diagonal(&Vector3::new(6000.0, 9000.0, 8000.0))
                    * swing.to_rotation_matrix().transpose(),
            ),
        ];
        let pin = Isometry3::from_parts(Translation3::from(swing * Vector3::new(0.6, 1.4, 0.0)), swing);
        bodies.extend(links(Some(2), pin));
        Tree::new(bodies).unwrap()
    }

    /// A tree off every fast path: a revolute joint about a skew axis under a rotated placement, a prismatic joint
    /// whose placement turns its axis, a branch, and inertias that are not diagonal in their body frames.
    fn skewed() -> Tree {
        let inertia = Matrix3::new(3.0, 0.4, -0.2, 0.4, 2.0, 0.3, -0.2, 0.3, 4.0);
        let body = |name: &str, parent, placement, kind, axis: Vector3<f64>, inertia_kg_m2| Body {
            name: String::from(name),
            parent,
            placement,
            kind,
            axis: Unit::new_normalize(axis),
            mass_kg: 7.0,
            com_m: Vector3::new(0.3, -0.2, 0.5),
            inertia_kg_m2,
        };
        let turned =
            |x: f64, y: f64, z: f64| Isometry3::from_parts(Translation3::new(0.4, 0.1, -0.3), UnitQuaternion::from_euler_angles(x, y, z));
        Tree::new(vec![
            body("skew", None, turned(0.3, -0.5, 1.1), JointKind::Revolute, Vector3::new(0.2, -0.4, 1.0), inertia),
            body("slide", Some(0), turned(-0.7, 0.2, 0.4), JointKind::Prismatic, Vector3::new(0.5, 1.0, -0.3), inertia),
            body(
                "hinge",
                Some(1),
                turned(0.1, 0.9, -0.6),
                JointKind::Revolute,
                Vector3::y(),
                Matrix3::from_diagonal(&Vector3::new(1.0, 2.0, 2.5)),
            ),
            body("branch", Some(0), Isometry3::translation(1.0, 0.0, 0.0), JointKind::Revolute, Vector3::x(), inertia),
        ])
        .unwrap()
    }

    #[test]
    fn a_skewed_tree_keeps_the_tree_poses_and_its_dynamics_agree() {
        let tree = skewed();
        let d = dynamics::<4>(&tree);
        let mut rng = Rng(41);
        for _ in 0..10 {
            let q = rng.vector::<4>(-3.0, 3.0);
            let k = d.kinematics(&q);
            for (i, b) in tree.poses(q.as_slice()).unwrap().iter().enumerate() {
                assert!((k.rot[i] - b.rotation.to_rotation_matrix().into_inner()).abs().max() < 1e-14, "body {i} at {q}");
                assert!((k.pos[i] - b.translation.vector).abs().max() < 1e-14, "body {i} at {q}");
            }
        }
        check_mass_matrix::<4>(&tree, 42);
        check_point::<4>(&tree, 43);
        // The diagonal inertias' shortcut against the full `R I Rᵀ`.
        check_diagonal_shortcut::<4>(&tree, 44);
        check_diagonal_shortcut::<6>(&six(), 45);
    }

    #[test]
    fn a_chain_gathers_its_subtree_inertias_to_the_same_bits_as_any_tree() {
        fn check<const N: usize>(tree: &Tree, seed: u64) {
            let d = dynamics::<N>(tree);
            assert!(d.chain);
            let mut general = d.clone();
            general.chain = false;
            let mut rng = Rng(seed);
            for _ in 0..10 {
                let k = d.kinematics(&rng.vector::<N>(-3.0, 3.0));
                assert_eq!(d.mass_matrix(&k), general.mass_matrix(&k));
            }
        }
        check::<3>(&planar(), 46);
        check::<6>(&six(), 47);
        // The skewed tree branches: its mass matrix is the general gathering's (checked against RNEA above).
        assert!(!dynamics::<4>(&skewed()).chain);
    }

    fn check_diagonal_shortcut<const N: usize>(tree: &Tree, seed: u64) {
        let d = dynamics::<N>(tree);
        let mut full = d.clone();
        full.inertia_diag = [None; N];
        assert!(d.inertia_diag.iter().any(Option::is_some));
        let mut rng = Rng(seed);
        for _ in 0..10 {
            let q = rng.vector::<N>(-3.0, 3.0);
            let (a, b) = (d.kinematics(&q), full.kinematics(&q));
            for i in 0..N {
                let (a, b) = (a.inertia[i].i_o, b.inertia[i].i_o);
                assert!((a - b).abs().max() < 1e-12 * b.abs().max(), "body {i}: {a} vs {b}");
            }
        }
    }

    fn dynamics<const N: usize>(tree: &Tree) -> TreeDynamics<N> {
        TreeDynamics::<N>::new(tree, G).unwrap()
    }

    fn rel(a: f64, b: f64, scale: f64) -> f64 {
        (a - b).abs() / scale
    }

    #[test]
    fn construction_checks_the_size() {
        assert!(TreeDynamics::<2>::new(&planar(), G).is_none());
        assert!(TreeDynamics::<3>::new(&planar(), Vector3::new(0.0, f64::NAN, 0.0)).is_none());
        assert!(TreeDynamics::<3>::new(&planar(), G).is_some());
        assert_eq!(planar().parallel_revolute_axis(), Some(Vector3::z_axis()));
        assert_eq!(six().parallel_revolute_axis(), None);
    }

    #[test]
    fn kinematics_uses_the_tree_poses() {
        let tree = six();
        let d = dynamics::<6>(&tree);
        let q = Vector::<6>::new(-0.05, 0.1, -0.2, 0.4, -1.5, 0.3);
        let k = d.kinematics(&q);
        // The same forward kinematics, by rotation matrices rather than quaternions: equal to round-off.
        for (i, b) in tree.poses(q.as_slice()).unwrap().iter().enumerate() {
            assert!((k.rot[i] - b.rotation.to_rotation_matrix().into_inner()).abs().max() < 1e-14);
            assert!((k.pos[i] - b.translation.vector).abs().max() < 1e-14);
        }
        // ψ = 90°: the linkage's hinges lie along the undercarriage's longitudinal axis, whatever the coordinates.
        let longitudinal = k.rot[2] * Vector3::x();
        assert!((longitudinal - Vector3::x()).norm() > 0.1);
        for i in 3..6 {
            assert!((k.s[i].w - longitudinal).norm() < 1e-14);
        }
        let edge = k.point(5, &Vector3::new(1.6, 0.0, 0.0));
        assert!((edge - k.pos[5]).norm() > 1.5);
    }

    /// `M` column by column from inverse dynamics: `M e_j = rnea(q, 0, e_j) − rnea(q, 0, 0)`, independent of the CRBA.
    fn mass_matrix_by_rnea<const N: usize>(d: &TreeDynamics<N>, k: &TreeKinematics<N>) -> Matrix<N> {
        let zero = Vector::<N>::zeros();
        let g = d.rnea(k, &zero, &zero);
        Matrix::<N>::from_fn(|r, c| {
            let mut e = Vector::<N>::zeros();
            e[c] = 1.0;
            d.rnea(k, &zero, &e)[r] - g[r]
        })
    }

    fn check_mass_matrix<const N: usize>(tree: &Tree, seed: u64) {
        let d = dynamics::<N>(tree);
        let mut rng = Rng(seed);
        for _ in 0..20 {
            let k = d.kinematics(&rng.vector::<N>(-3.0, 3.0));
            let m = d.mass_matrix(&k);
            let by_rnea = mass_matrix_by_rnea(&d, &k);
            let scale = m.norm();
            assert!((by_rnea - by_rnea.transpose()).norm() < 1e-12 * scale, "asymmetric M from RNEA");
            assert!((m - by_rnea).norm() < 1e-12 * scale, "CRBA {m} vs RNEA {by_rnea}");
            assert!(m.cholesky().is_some(), "M not positive definite: {m}");
        }
    }

    #[test]
    fn mass_matrix_is_symmetric_positive_definite() {
        check_mass_matrix::<3>(&planar(), 1);
        check_mass_matrix::<6>(&six(), 2);
    }

    fn check_rnea<const N: usize>(tree: &Tree, seed: u64) {
        let d = dynamics::<N>(tree);
        let mut rng = Rng(seed);
        for _ in 0..20 {
            let (q, qd, qdd) = (rng.vector::<N>(-3.0, 3.0), rng.vector::<N>(-2.0, 2.0), rng.vector::<N>(-5.0, 5.0));
            let k = d.kinematics(&q);
            let tau = d.rnea(&k, &qd, &qdd);
            let expect = d.mass_matrix(&k) * qdd + d.bias(&k, &qd);
            assert!((tau - expect).norm() <= 1e-9 * expect.norm(), "{tau} vs {expect}");
        }
    }

    #[test]
    fn rnea_is_mass_matrix_times_acceleration_plus_bias() {
        check_rnea::<3>(&planar(), 3);
        check_rnea::<6>(&six(), 4);
    }

    /// Euler–Lagrange by finite differences of the bodies' energies: `h_vel = d/dt(∂T/∂q̇)|_{q̈=0} − ∂T/∂q`, `h_grav = ∂V/∂q`.
    fn check_lagrange<const N: usize>(tree: &Tree, seed: u64) {
        let d = dynamics::<N>(tree);
        let t = |q: &Vector<N>, qd: &Vector<N>| d.kinetic_energy(&d.kinematics(q), qd);
        let v = |q: &Vector<N>| d.gravity_energy(&d.kinematics(q));
        let unit = |j: usize| Vector::<N>::from_fn(|r, _| if r == j { 1.0 } else { 0.0 });
        // T is quadratic in q̇, so a central difference in q̇ is exact for any step; differences in q are not.
        let dt_dqd = |q: &Vector<N>, qd: &Vector<N>, j: usize| (t(q, &(qd + unit(j))) - t(q, &(qd - unit(j)))) / 2.0;
        let eps = 1e-5;
        let mut rng = Rng(seed);
        for _ in 0..5 {
            let (q, qd) = (rng.vector::<N>(-3.0, 3.0), rng.vector::<N>(-2.0, 2.0));
            let k = d.kinematics(&q);
            let grav = d.gravity_torque(&k);
            let vel = d.bias(&k, &qd) - grav;
            assert!((grav - d.rnea(&k, &Vector::<N>::zeros(), &Vector::<N>::zeros())).norm() < 1e-12 * grav.norm());
            let (vel_scale, grav_scale) = (vel.norm(), grav.norm());
            for j in 0..N {
                let ddt = (dt_dqd(&(q + qd * eps), &qd, j) - dt_dqd(&(q - qd * eps), &qd, j)) / (2.0 * eps);
                let dtdq = (t(&(q + unit(j) * eps), &qd) - t(&(q - unit(j) * eps), &qd)) / (2.0 * eps);
                assert!(rel(vel[j], ddt - dtdq, vel_scale) < 1e-7, "h_vel[{j}] = {} vs {}", vel[j], ddt - dtdq);
                let dvdq = (v(&(q + unit(j) * eps)) - v(&(q - unit(j) * eps))) / (2.0 * eps);
                assert!(rel(grav[j], dvdq, grav_scale) < 1e-7, "g[{j}] = {} vs {dvdq}", grav[j]);
            }
        }
    }

    #[test]
    fn bias_matches_euler_lagrange_by_finite_differences() {
        check_lagrange::<3>(&planar(), 5);
        check_lagrange::<6>(&six(), 6);
    }

    /// The closed form of `sim/chain.rs` (`Chain::kinematics`, `mass_matrix`, `bias`), copied as the reference.
    fn closed_form(q: &Vector<3>, qd: &Vector<3>) -> (Matrix<3>, Vector<3>) {
        let sub = |a: [f64; 2], b: [f64; 2]| [a[0] - b[0], a[1] - b[1]];
        let dot = |a: [f64; 2], b: [f64; 2]| a[0] * b[0] + a[1] * b[1];
        let perp = |v: [f64; 2]| [-v[1], v[0]];
        let gravity = 9.81;
        let (mut joint, mut com, mut sc, mut sc_com) = ([[0.0; 2]; 3], [[0.0; 2]; 3], [(0.0, 0.0); 3], [(0.0, 0.0); 3]);
        let (mut acc, mut p) = (0.0, [0.0, 0.0]);
        for i in 0..3 {
            let (l, _, _, c, e) = LINKS[i];
            acc += q[i];
            let (s, co) = acc.sin_cos();
            let (se, ce) = e.sin_cos();
            sc[i] = (s, co);
            sc_com[i] = (s * ce + co * se, co * ce - s * se);
            joint[i] = p;
            com[i] = [p[0] + c * sc_com[i].1, p[1] + c * sc_com[i].0];
            p = [p[0] + l * co, p[1] + l * s];
        }
        let mut m = [[0.0; 3]; 3];
        for i in 0..3 {
            let (_, mass, b, _, _) = LINKS[i];
            let mut r = [[0.0; 2]; 3];
            for j in 0..=i {
                r[j] = sub(com[i], joint[j]);
            }
            for j in 0..=i {
                for l in 0..=j {
                    m[j][l] += mass * dot(r[j], r[l]) + b;
                }
            }
        }
        let m = Matrix::<3>::from_fn(|r, c| if r >= c { m[r][c] } else { m[c][r] });
        let mut h = [0.0; 3];
        let mut w = 0.0;
        let mut chain_acc = [0.0, 0.0];
        for i in 0..3 {
            let (l, mass, _, c, _) = LINKS[i];
            w += qd[i];
            let w2 = w * w;
            let (s, co) = sc_com[i];
            let a = [chain_acc[0] - c * w2 * co, chain_acc[1] - c * w2 * s + gravity];
            for (j, hj) in h.iter_mut().enumerate().take(i + 1) {
                *hj += mass * dot(perp(sub(com[i], joint[j])), a);
            }
            let (s, co) = sc[i];
            chain_acc[0] -= l * w2 * co;
            chain_acc[1] -= l * w2 * s;
        }
        (m, Vector::<3>::from_column_slice(&h))
    }

    #[test]
    fn planar_chain_matches_the_closed_form() {
        let d = dynamics::<3>(&planar());
        let mut rng = Rng(7);
        for _ in 0..20 {
            let (q, qd) = (rng.vector::<3>(-3.0, 3.0), rng.vector::<3>(-2.0, 2.0));
            let k = d.kinematics(&q);
            let (m, h) = closed_form(&q, &qd);
            let (m_tree, h_tree) = (d.mass_matrix(&k), d.bias(&k, &qd));
            let m_scale = m.norm();
            for r in 0..3 {
                assert!(rel(h_tree[r], h[r], h.norm()) < 1e-12, "h[{r}]: {} vs {}", h_tree[r], h[r]);
                for c in 0..3 {
                    assert!(rel(m_tree[(r, c)], m[(r, c)], m_scale) < 1e-12, "M[{r},{c}]: {} vs {}", m_tree[(r, c)], m[(r, c)]);
                }
            }
        }
    }

    fn check_point<const N: usize>(tree: &Tree, seed: u64) {
        let d = dynamics::<N>(tree);
        let mut rng = Rng(seed);
        let eps = 1e-6;
        let mut moving = 0;
        for n in 0..10 {
            let (q, qd) = (rng.vector::<N>(-3.0, 3.0), rng.vector::<N>(-2.0, 2.0));
            let body = n % N;
            let p_body = Vector3::new(rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0));
            // The point fixed to the body, in the world at configuration q.
            let at = |q: &Vector<N>| {
                let k = d.kinematics(q);
                let p = k.point(body, &p_body);
                (k, p)
            };
            let (k, p) = at(&q);
            let jac = d.point_jacobian(&k, body, &p);
            // The supports' shortcut is the Jacobian's `y` row, the same products.
            let row = d.point_height_row(&k, body, &p);
            for j in 0..N {
                assert!((row[j] - jac[j].y).abs() <= 1e-15 * (1.0 + jac[j].y.abs()), "height row [{j}] of body {body}");
            }
            for (j, col) in jac.iter().enumerate() {
                let mut e = Vector::<N>::zeros();
                e[j] = eps;
                let fd = (at(&(q + e)).1 - at(&(q - e)).1) / (2.0 * eps);
                assert!((col - fd).norm() < 1e-7 * (1.0 + fd.norm()), "J[{j}] of body {body}: {col} vs {fd}");
            }
            // J̇ q̇ = d/dt (J(q) q̇) along q̇ with q̈ = 0.
            let jq = |q: &Vector<N>| {
                let (k, p) = at(q);
                d.point_jacobian(&k, body, &p).iter().zip(qd.iter()).map(|(c, r)| c * *r).sum::<Vector3<f64>>()
            };
            let fd = (jq(&(q + qd * eps)) - jq(&(q - qd * eps))) / (2.0 * eps);
            let bias = d.point_bias_accel(&k, &qd, body, &p);
            assert!((bias - fd).norm() < 1e-6 * (1.0 + fd.norm()), "J̇q̇ of body {body}: {bias} vs {fd}");
            moving += usize::from(fd.norm() > 1e-3);
        }
        // Only a point on a prismatic root has no velocity-product acceleration; the rest must have checked something.
        assert!(moving >= 8, "{moving} of 10 states had J̇q̇ ≠ 0");
        // A point on the first body sees nothing of its descendants; out of range gives zeros.
        let k = d.kinematics(&Vector::<N>::zeros());
        assert!(d.point_jacobian(&k, 0, &Vector3::new(1.0, 2.0, 3.0))[1..].iter().all(|c| *c == Vector3::zeros()));
    }

    #[test]
    fn point_jacobian_and_bias_match_finite_differences() {
        check_point::<3>(&planar(), 8);
        check_point::<6>(&six(), 9);
    }

    /// RK4 on `M q̈ = −h` (gravity only); returns the largest energy drift relative to the energy scale.
    fn energy_drift<const N: usize>(tree: &Tree, q0: Vector<N>, qd0: Vector<N>, dt: f64, steps: usize) -> f64 {
        let d = dynamics::<N>(tree);
        let accel = |q: &Vector<N>, qd: &Vector<N>| {
            let k = d.kinematics(q);
            d.mass_matrix(&k).cholesky().expect("M is positive definite").solve(&-d.bias(&k, qd))
        };
        let energy = |q: &Vector<N>, qd: &Vector<N>| {
            let k = d.kinematics(q);
            (d.kinetic_energy(&k, qd), d.gravity_energy(&k))
        };
        let (t0, v0) = energy(&q0, &qd0);
        let (mut q, mut qd) = (q0, qd0);
        let (mut drift, mut scale) = (0.0_f64, (t0 + v0).abs().max(t0));
        for _ in 0..steps {
            let a1 = accel(&q, &qd);
            let (q2, qd2) = (q + qd * (dt / 2.0), qd + a1 * (dt / 2.0));
            let a2 = accel(&q2, &qd2);
            let (q3, qd3) = (q + qd2 * (dt / 2.0), qd + a2 * (dt / 2.0));
            let a3 = accel(&q3, &qd3);
            let (q4, qd4) = (q + qd3 * dt, qd + a3 * dt);
            let a4 = accel(&q4, &qd4);
            q += (qd + qd2 * 2.0 + qd3 * 2.0 + qd4) * (dt / 6.0);
            qd += (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (dt / 6.0);
            let (t, v) = energy(&q, &qd);
            scale = scale.max(t);
            drift = drift.max((t + v - t0 - v0).abs());
        }
        assert!(q.iter().chain(qd.iter()).all(|x| x.is_finite()));
        drift / scale
    }

    #[test]
    fn free_motion_conserves_energy() {
        let planar = energy_drift::<3>(&planar(), Vector::<3>::new(0.4, -1.9, -0.8), Vector::<3>::new(0.5, -0.7, 1.2), 1e-4, 10_000);
        let q6 = Vector::<6>::new(-0.02, 0.03, -0.01, 0.4, -1.9, -0.8);
        let qd6 = Vector::<6>::new(0.1, -0.2, 0.15, 0.5, -0.7, 1.2);
        let six = energy_drift::<6>(&six(), q6, qd6, 1e-4, 10_000);
        eprintln!("relative energy drift over 1 s, RK4 dt = 1e-4: planar {planar:.2e}, six {six:.2e}");
        assert!(planar < 1e-10, "planar chain drifted {planar:e}");
        assert!(six < 1e-10, "six-coordinate tree drifted {six:e}");
    }

    fn time<const N: usize>(tree: &Tree) -> f64 {
        let d = dynamics::<N>(tree);
        let mut rng = Rng(11);
        let (q, qd) = (rng.vector::<N>(-1.0, 1.0), rng.vector::<N>(-1.0, 1.0));
        let n = 1_000_000;
        let start = std::time::Instant::now();
        let mut sink = 0.0;
        for i in 0..n {
            let q = std::hint::black_box(q) * (1.0 + i as f64 * 1e-12);
            let k = d.kinematics(&q);
            let m = d.mass_matrix(&k);
            let h = d.bias(&k, std::hint::black_box(&qd));
            sink += m[(0, 0)] + h[0];
        }
        std::hint::black_box(sink);
        start.elapsed().as_secs_f64() / n as f64
    }

    /// Not a test: `cargo test --release -- --ignored --nocapture timing`.
    #[test]
    #[ignore]
    fn timing() {
        eprintln!("kinematics + mass_matrix + bias: N = 3 {:.0} ns, N = 6 {:.0} ns", time::<3>(&planar()) * 1e9, time::<6>(&six()) * 1e9);
    }
}
