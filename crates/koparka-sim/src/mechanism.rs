//! What the stepping core asks of a machine's dynamics, answered by the general kinematic tree (Featherstone's algorithms) and by the planar chain's closed forms.

use super::chain::Chain;
use super::tree::{TreeDynamics, TreeKinematics};
use super::{Matrix, Vector};

/// Kinematics and dynamics of one machine with `N` coordinates. Both implementations compute the
/// same quantities: the planar one only for a chain whose hinge axes are all parallel to `z`,
/// where its closed forms are several times cheaper; a test runs every bundled scene through both.
pub trait Mechanism<const N: usize> {
    /// Positions of every body at one configuration, with what the dynamics reuses.
    type Kin: Copy + std::fmt::Debug;
    /// The configuration `q`, taking trigonometry from a nearby configuration where it can.
    fn kinematics_near(&self, q: &Vector<N>, near: Option<&Self::Kin>) -> Self::Kin;
    fn kinematics(&self, q: &Vector<N>) -> Self::Kin {
        self.kinematics_near(q, None)
    }
    /// `(sin q_i, cos q_i)` of joint `i`, for its cylinder.
    fn joint_sin_cos(&self, k: &Self::Kin, i: usize) -> (f64, f64);
    /// K, the middle of the cutting edge (world).
    fn edge_point(&self, k: &Self::Kin) -> [f64; 3];
    /// Unit direction of the cutting edge's axis (world).
    fn edge_axis(&self, k: &Self::Kin) -> [f64; 3];
    /// Mass matrix `M(q)`.
    fn mass_matrix(&self, k: &Self::Kin) -> Matrix<N>;
    /// Coriolis, centrifugal and gravity terms `h(q, q̇)`.
    fn bias(&self, k: &Self::Kin, qd: &Vector<N>) -> Vector<N>;
    /// Velocity Jacobian of the point of the edge's body at `p` (world): column `j` is `∂ṗ/∂q̇_j`.
    fn edge_jacobian(&self, k: &Self::Kin, p: [f64; 3]) -> [[f64; 3]; N];
    /// That point's acceleration from the velocities alone, `J̇ q̇`.
    fn edge_bias_accel(&self, k: &Self::Kin, qd: &Vector<N>, p: [f64; 3]) -> [f64; 3];
    /// Gravity potential, zero at the world origin's height.
    fn gravity_energy(&self, k: &Self::Kin) -> f64;
    /// The whole machine's mass centre (world): what its stability is judged by (docs/model.md §10).
    fn mass_centre(&self, k: &Self::Kin) -> [f64; 3];
    /// A point given in `body`'s frame, in the world.
    fn body_point(&self, k: &Self::Kin, body: usize, local: [f64; 3]) -> [f64; 3];
    /// Velocity Jacobian of the point of `body` at `p` (world).
    fn body_jacobian(&self, k: &Self::Kin, body: usize, p: [f64; 3]) -> [[f64; 3]; N];
    /// The height (world `y`) of the point `local` of `body` and its row of the velocity Jacobian: what a support needs.
    /// Like every Jacobian here, the row is zero past `body`: only a body's joint and its ancestors, which come before it, move it.
    #[inline]
    fn body_height(&self, k: &Self::Kin, body: usize, local: [f64; 3]) -> (f64, [f64; N]) {
        let p = self.body_point(k, body, local);
        (p[1], self.body_jacobian(k, body, p).map(|c| c[1]))
    }
}

impl<const N: usize> Mechanism<N> for Chain<N> {
    type Kin = super::chain::Kinematics<N>;

    #[inline(always)]
    fn kinematics_near(&self, q: &Vector<N>, near: Option<&Self::Kin>) -> Self::Kin {
        Chain::kinematics_near(self, q, near)
    }
    #[inline]
    fn joint_sin_cos(&self, k: &Self::Kin, i: usize) -> (f64, f64) {
        k.sc_joint[i]
    }
    #[inline]
    fn edge_point(&self, k: &Self::Kin) -> [f64; 3] {
        [k.edge[0], k.edge[1], 0.0]
    }
    #[inline]
    fn edge_axis(&self, _: &Self::Kin) -> [f64; 3] {
        [0.0, 0.0, 1.0]
    }
    #[inline(always)]
    fn mass_matrix(&self, k: &Self::Kin) -> Matrix<N> {
        Chain::mass_matrix(self, k)
    }
    #[inline(always)]
    fn bias(&self, k: &Self::Kin, qd: &Vector<N>) -> Vector<N> {
        Chain::bias(self, k, qd)
    }
    /// Every point on the edge's axis moves as K does: the hinges turn about `z`, along the axis.
    #[inline]
    fn edge_jacobian(&self, k: &Self::Kin, _: [f64; 3]) -> [[f64; 3]; N] {
        Chain::edge_jacobian(self, k).map(|[x, y]| [x, y, 0.0])
    }
    #[inline]
    fn edge_bias_accel(&self, k: &Self::Kin, qd: &Vector<N>, _: [f64; 3]) -> [f64; 3] {
        let [x, y] = Chain::edge_bias_accel(self, k, qd);
        [x, y, 0.0]
    }
    #[inline]
    fn gravity_energy(&self, k: &Self::Kin) -> f64 {
        Chain::gravity_energy(self, k)
    }
    fn mass_centre(&self, k: &Self::Kin) -> [f64; 3] {
        let [x, y] = Chain::mass_centre(self, k);
        [x, y, 0.0]
    }
    fn body_point(&self, k: &Self::Kin, body: usize, [x, y, z]: [f64; 3]) -> [f64; 3] {
        let ([ox, oy], (s, c)) = (k.joint[body], k.sc[body]);
        [ox + c * x - s * y, oy + s * x + c * y, z]
    }
    /// Hinges about `z` at each joint up to the body's own: `ẑ × (p − J_j)`.
    fn body_jacobian(&self, k: &Self::Kin, body: usize, p: [f64; 3]) -> [[f64; 3]; N] {
        std::array::from_fn(|j| if j <= body { [-(p[1] - k.joint[j][1]), p[0] - k.joint[j][0], 0.0] } else { [0.0; 3] })
    }
}

/// The general core with where its cutting edge sits.
#[derive(Clone, Debug)]
pub struct General<const N: usize> {
    pub dynamics: TreeDynamics<N>,
    /// The body carrying the edge, and K in that body's frame.
    pub edge_body: usize,
    pub edge_offset: nalgebra::Vector3<f64>,
}

impl<const N: usize> Mechanism<N> for General<N> {
    type Kin = TreeKinematics<N>;

    /// The inner stages of a step take their trigonometry from its start, as the planar chain does.
    #[inline(always)]
    fn kinematics_near(&self, q: &Vector<N>, near: Option<&Self::Kin>) -> Self::Kin {
        // A loop rather than `array::from_fn`, whose closure was called, not inlined, here.
        let mut sc = [(0.0, 1.0); N];
        for (i, sc) in sc.iter_mut().enumerate() {
            *sc = super::chain::sin_cos_near(q[i], near.map(|k| (k.q[i], k.sc[i])));
        }
        self.dynamics.kinematics_trig(q, &sc)
    }
    fn joint_sin_cos(&self, k: &Self::Kin, i: usize) -> (f64, f64) {
        k.sc[i]
    }
    fn edge_point(&self, k: &Self::Kin) -> [f64; 3] {
        let p = k.point(self.edge_body, &self.edge_offset);
        [p.x, p.y, p.z]
    }
    fn edge_axis(&self, k: &Self::Kin) -> [f64; 3] {
        let e = k.rot[self.edge_body].column(2);
        [e.x, e.y, e.z]
    }
    #[inline(always)]
    fn mass_matrix(&self, k: &Self::Kin) -> Matrix<N> {
        self.dynamics.mass_matrix(k)
    }
    #[inline(always)]
    fn bias(&self, k: &Self::Kin, qd: &Vector<N>) -> Vector<N> {
        self.dynamics.bias(k, qd)
    }
    fn edge_jacobian(&self, k: &Self::Kin, p: [f64; 3]) -> [[f64; 3]; N] {
        self.dynamics.point_jacobian(k, self.edge_body, &p.into()).map(|c| [c.x, c.y, c.z])
    }
    fn edge_bias_accel(&self, k: &Self::Kin, qd: &Vector<N>, p: [f64; 3]) -> [f64; 3] {
        let a = self.dynamics.point_bias_accel(k, qd, self.edge_body, &p.into());
        [a.x, a.y, a.z]
    }
    fn gravity_energy(&self, k: &Self::Kin) -> f64 {
        self.dynamics.gravity_energy(k)
    }
    fn mass_centre(&self, k: &Self::Kin) -> [f64; 3] {
        let c = self.dynamics.mass_centre(k);
        [c.x, c.y, c.z]
    }
    fn body_point(&self, k: &Self::Kin, body: usize, local: [f64; 3]) -> [f64; 3] {
        let p = k.point(body, &local.into());
        [p.x, p.y, p.z]
    }
    fn body_jacobian(&self, k: &Self::Kin, body: usize, p: [f64; 3]) -> [[f64; 3]; N] {
        self.dynamics.point_jacobian(k, body, &p.into()).map(|c| [c.x, c.y, c.z])
    }
    #[inline]
    fn body_height(&self, k: &Self::Kin, body: usize, local: [f64; 3]) -> (f64, [f64; N]) {
        let p = k.point(body, &local.into());
        (p.y, self.dynamics.point_height_row(k, body, &p))
    }
}
