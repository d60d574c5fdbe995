//! The planar fast path: closed-form kinematics, mass matrix and bias forces of a serial chain of N hinges about `z` (docs/model.md §3–5), for machines whose kinematic tree is such a chain.

use super::{Matrix, Vector};
use koparka_model::Machine;

/// `ẑ × v` in the plane.
#[inline]
pub fn perp(v: [f64; 2]) -> [f64; 2] {
    [-v[1], v[0]]
}

#[inline]
pub fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

#[inline]
fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

/// How far from a known angle [`sin_cos_near`] updates rather than recomputes, and how near it
/// needs the shorter series and the shortest (one term of each).
const NEAR_RAD: f64 = 1e-2;
const NEAR_SHORT_RAD: f64 = 1e-3;
const NEAR_TINY_RAD: f64 = 1e-4;

/// sin and cos of `x`, from those of a nearby angle `near = (x0, (sin x0, cos x0))` when it is
/// within `NEAR_RAD`: the series for the difference, cut after d⁷ and d⁸, is exact to round-off
/// there (the next terms are below 1e-21 relative) and several times cheaper than libm's sincos,
/// which was a quarter of a step's work. The inner stages of a step are that close to its start.
/// The coefficients are constants in Horner's form, multiplications where `d² / 6` and the like
/// were divisions.
#[inline]
pub fn sin_cos_near(x: f64, near: Option<(f64, (f64, f64))>) -> (f64, f64) {
    const S3: f64 = -1.0 / 6.0;
    const S5: f64 = 1.0 / 120.0;
    const S7: f64 = -1.0 / 5040.0;
    const C2: f64 = -1.0 / 2.0;
    const C4: f64 = 1.0 / 24.0;
    const C6: f64 = -1.0 / 720.0;
    const C8: f64 = 1.0 / 40320.0;
    if let Some((x0, (s0, c0))) = near {
        let d = x - x0;
        if d.abs() < NEAR_TINY_RAD {
            // Within an inner stage's reach at any rate below 10 rad/s: cos's next term, d⁴/24,
            // is below 4.2e-18 and sin's, d⁵/120, below 1e-22, each times |sin x0| or |cos x0|:
            // under the rounding of the products that follow, so one term of each series is enough.
            let d2 = d * d;
            let sd = d + d * d2 * S3;
            let cd = 1.0 + d2 * C2;
            return (s0 * cd + c0 * sd, c0 * cd - s0 * sd);
        }
        if d.abs() < NEAR_SHORT_RAD {
            // Within a step's reach (every inner stage, the drive's midpoints): two terms fewer
            // of each series, whose next terms are still below 1e-21 relative there.
            let d2 = d * d;
            let sd = d + d * d2 * (S3 + d2 * S5);
            let cd = 1.0 + d2 * (C2 + d2 * C4);
            return (s0 * cd + c0 * sd, c0 * cd - s0 * sd);
        }
        if d.abs() < NEAR_RAD {
            let d2 = d * d;
            let sd = d + d * d2 * (S3 + d2 * (S5 + d2 * S7));
            let cd = 1.0 + d2 * (C2 + d2 * (C4 + d2 * (C6 + d2 * C8)));
            return (s0 * cd + c0 * sd, c0 * cd - s0 * sd);
        }
    }
    x.sin_cos()
}

/// The machine's links, flattened for the stepping core.
#[derive(Clone, Debug)]
pub struct Chain<const N: usize> {
    pub length: [f64; N],
    pub mass: [f64; N],
    pub inertia: [f64; N],
    pub com: [f64; N],
    pub com_angle: [f64; N],
    /// `(sin ε_i, cos ε_i)`.
    com_angle_sc: [(f64, f64); N],
    pub gravity: f64,
    /// The constants of the mass matrix's and the bias's sums from the tip (docs/model.md §3, §5):
    /// `m_i c_i`; the mass `C_i = Σ_{k ≥ i} m_k` beyond each joint; and the part of `M_ii` that
    /// no angle changes, `m_i c_i² + B_i + C_{i+1} l_i²`.
    mass_com: [f64; N],
    mass_beyond: [f64; N],
    diagonal_fixed: [f64; N],
}

/// Positions of every body at one configuration, with the trigonometry the dynamics reuses.
#[derive(Clone, Copy, Debug)]
pub struct Kinematics<const N: usize> {
    /// Absolute link angles θ.
    pub theta: [f64; N],
    /// `(sin θ_i, cos θ_i)`.
    pub sc: [(f64, f64); N],
    /// `(sin, cos)` of θ_i + ε_i, the direction of the centre of mass.
    pub sc_com: [(f64, f64); N],
    /// `(sin q_i, cos q_i)` of the relative joint angles.
    pub sc_joint: [(f64, f64); N],
    /// Proximal joint of each link (world x, y).
    pub joint: [[f64; 2]; N],
    pub com: [[f64; 2]; N],
    /// Tip of the last link: the middle of the cutting edge, K.
    pub edge: [f64; 2],
}

impl<const N: usize> Chain<N> {
    /// `None` unless the machine has `N` links.
    pub fn new(machine: &Machine, gravity: f64) -> Option<Self> {
        let links = &machine.links;
        if links.len() != N {
            return None;
        }
        let beyond = |i: usize| links[i..].iter().map(|l| l.mass_kg).sum::<f64>();
        Some(Self {
            length: std::array::from_fn(|i| links[i].length_m),
            mass: std::array::from_fn(|i| links[i].mass_kg),
            inertia: std::array::from_fn(|i| links[i].inertia_kg_m2),
            com: std::array::from_fn(|i| links[i].com_m),
            com_angle: std::array::from_fn(|i| links[i].com_angle_rad),
            com_angle_sc: std::array::from_fn(|i| links[i].com_angle_rad.sin_cos()),
            gravity,
            mass_com: std::array::from_fn(|i| links[i].mass_kg * links[i].com_m),
            mass_beyond: std::array::from_fn(beyond),
            diagonal_fixed: std::array::from_fn(|i| {
                let l = &links[i];
                let outer = if i + 1 < N { beyond(i + 1) * l.length_m * l.length_m } else { 0.0 };
                l.mass_kg * l.com_m * l.com_m + l.inertia_kg_m2 + outer
            }),
        })
    }

    pub fn kinematics(&self, q: &Vector<N>) -> Kinematics<N> {
        self.kinematics_near(q, None)
    }

    /// [`Self::kinematics`], taking the trigonometry from a nearby configuration where it can.
    /// This, the mass matrix and the bias are inlined into each evaluation of the right-hand side:
    /// called, their results went through memory and the stages waited on the calls.
    #[inline(always)]
    pub fn kinematics_near(&self, q: &Vector<N>, near: Option<&Kinematics<N>>) -> Kinematics<N> {
        let mut k = Kinematics {
            theta: [0.0; N],
            sc: [(0.0, 1.0); N],
            sc_com: [(0.0, 1.0); N],
            sc_joint: [(0.0, 1.0); N],
            joint: [[0.0; 2]; N],
            com: [[0.0; 2]; N],
            edge: [0.0; 2],
        };
        let mut acc = 0.0;
        let mut p = [0.0, 0.0];
        let mut prev = (0.0, 1.0);
        for i in 0..N {
            acc += q[i];
            let (s, c) = sin_cos_near(acc, near.map(|n| (n.theta[i], n.sc[i])));
            let (se, ce) = self.com_angle_sc[i];
            k.theta[i] = acc;
            k.sc[i] = (s, c);
            k.sc_com[i] = (s * ce + c * se, c * ce - s * se);
            // q_i = θ_i − θ_{i−1}, by the difference formulas rather than another sin_cos.
            k.sc_joint[i] = (s * prev.1 - c * prev.0, c * prev.1 + s * prev.0);
            prev = (s, c);
            k.joint[i] = p;
            k.com[i] = [p[0] + self.com[i] * k.sc_com[i].1, p[1] + self.com[i] * k.sc_com[i].0];
            p = [p[0] + self.length[i] * c, p[1] + self.length[i] * s];
        }
        k.edge = p;
        k
    }

    /// The edge's planar Jacobian: column j is `ẑ × (K − J_j)`.
    pub fn edge_jacobian(&self, k: &Kinematics<N>) -> [[f64; 2]; N] {
        std::array::from_fn(|j| perp(sub(k.edge, k.joint[j])))
    }

    /// The edge's acceleration from velocities alone, `J̇ q̇`.
    pub fn edge_bias_accel(&self, k: &Kinematics<N>, qd: &Vector<N>) -> [f64; 2] {
        let mut w = 0.0;
        let mut a = [0.0, 0.0];
        for i in 0..N {
            w += qd[i];
            let (s, c) = k.sc[i];
            a[0] -= self.length[i] * w * w * c;
            a[1] -= self.length[i] * w * w * s;
        }
        a
    }

    /// Mass matrix: `M_jk = Σ_{i ≥ max(j,k)} m_i (c_i − J_j)·(c_i − J_k) + B_i`, summed from the
    /// tip through the first moment `S_j = Σ_{i ≥ j} m_i (c_i − J_j)` of the bodies beyond each
    /// joint: `S_j = m_j c_j e_j + S_{j+1} + C_{j+1} l_j u_j`,
    /// `M_jj = M_{j+1,j+1} + 2 l_j u_j·S_{j+1} + (m_j c_j² + B_j + C_{j+1} l_j²)`, and for `k < j`
    /// `M_jk = M_{j,k+1} + l_k u_k·S_j` (`u_i`, `e_i` the unit vectors along link `i` and to its
    /// centre of mass). The definition's sums regrouped so that they read only the links'
    /// directions: under half its arithmetic (about 30 operations for three links where it took
    /// about 70), and no body's position.
    #[inline(always)]
    pub fn mass_matrix(&self, k: &Kinematics<N>) -> Matrix<N> {
        // Plain arrays: nalgebra's checked indexing costs more than the arithmetic at this size.
        let mut moment = [[0.0; 2]; N];
        let mut diagonal = [0.0; N];
        for j in (0..N).rev() {
            let (s, c) = k.sc_com[j];
            let own = [self.mass_com[j] * c, self.mass_com[j] * s];
            if j + 1 < N {
                let (s, c) = k.sc[j];
                let outer = self.mass_beyond[j + 1] * self.length[j];
                let next = moment[j + 1];
                moment[j] = [own[0] + next[0] + outer * c, own[1] + next[1] + outer * s];
                diagonal[j] = self.diagonal_fixed[j] + diagonal[j + 1] + 2.0 * self.length[j] * dot([c, s], next);
            } else {
                moment[j] = own;
                diagonal[j] = self.diagonal_fixed[j];
            }
        }
        let mut m = [[0.0; N]; N];
        for j in 0..N {
            m[j][j] = diagonal[j];
            let mut sum = diagonal[j];
            for l in (0..j).rev() {
                let (s, c) = k.sc[l];
                sum += self.length[l] * dot([c, s], moment[j]);
                m[j][l] = sum;
            }
        }
        Matrix::<N>::from_fn(|r, c| if r >= c { m[r][c] } else { m[c][r] })
    }

    /// Coriolis, centrifugal and gravity terms `h(q, q̇)`: `h_j = Σ_{i ≥ j} m_i (c_i − J_j) × a_i`,
    /// `a_i` the acceleration of body `i`'s centre of mass with `q̈ = 0` and gravity's taken as the
    /// base's, upwards. Summed from the tip as the mass matrix is, through the bodies' force beyond
    /// each joint `F_j = Σ_{i ≥ j} m_i a_i`: `h_j = m_j c_j e_j × a_j + h_{j+1} + l_j u_j × F_{j+1}`.
    #[inline(always)]
    pub fn bias(&self, k: &Kinematics<N>, qd: &Vector<N>) -> Vector<N> {
        // Velocity-product acceleration of each centre of mass, plus gravity's "acceleration".
        let mut acc = [[0.0; 2]; N];
        let mut w = 0.0;
        let mut chain_acc = [0.0, 0.0];
        for i in 0..N {
            w += qd[i];
            let w2 = w * w;
            let (s, c) = k.sc_com[i];
            acc[i] = [chain_acc[0] - self.com[i] * w2 * c, chain_acc[1] - self.com[i] * w2 * s + self.gravity];
            let (s, c) = k.sc[i];
            chain_acc[0] -= self.length[i] * w2 * c;
            chain_acc[1] -= self.length[i] * w2 * s;
        }
        let mut h = [0.0; N];
        let mut force = [0.0, 0.0];
        for j in (0..N).rev() {
            let (s, c) = k.sc_com[j];
            // `perp(a)·b` is `a × b`.
            let mut hj = self.mass_com[j] * dot(perp([c, s]), acc[j]);
            if j + 1 < N {
                let (s, c) = k.sc[j];
                hj += h[j + 1] + self.length[j] * dot(perp([c, s]), force);
            }
            h[j] = hj;
            force = [force[0] + self.mass[j] * acc[j][0], force[1] + self.mass[j] * acc[j][1]];
        }
        Vector::<N>::from_column_slice(&h)
    }

    pub fn kinetic_energy(&self, k: &Kinematics<N>, qd: &Vector<N>) -> f64 {
        0.5 * qd.dot(&(self.mass_matrix(k) * qd))
    }

    /// Gravity potential, zero at the height of the boom foot pin.
    pub fn gravity_energy(&self, k: &Kinematics<N>) -> f64 {
        (0..N).map(|i| self.mass[i] * self.gravity * k.com[i][1]).sum()
    }

    /// The links' common mass centre (world x, y).
    pub fn mass_centre(&self, k: &Kinematics<N>) -> [f64; 2] {
        let m: f64 = self.mass.iter().sum();
        let moment = |c: usize| (0..N).map(|i| self.mass[i] * k.com[i][c]).sum::<f64>() / m;
        [moment(0), moment(1)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use koparka_model::{Cylinder, CylinderLaw, Link};

    fn machine() -> Machine {
        let link = |name: &str, l: f64, m: f64, b: f64, c: f64, e: f64| Link {
            name: name.into(),
            length_m: l,
            mass_kg: m,
            inertia_kg_m2: b,
            inertia_3d_kg_m2: None,
            com_m: c,
            com_angle_rad: e,
            cylinder: Some(Cylinder {
                parent_body: None,
                parent_point_m: [0.5, -0.8, 0.0],
                child_point_m: [1.0, 0.2, 0.0],
                stiffness_n_per_m: 1e7,
                damping_n_s_per_m: 1e4,
            }),
            torsion_spring: None,
        };
        let links = vec![
            link("boom", 5.6, 4200.0, 5600.0, 2.96, 0.242),
            link("arm", 2.7, 1950.0, 1500.0, 0.86, 0.210),
            link("bucket", 1.6, 1100.0, 250.0, 0.77, 0.690),
        ];
        Machine::new(links, CylinderLaw::Exact, 1.0, 0.005, None).unwrap()
    }

    /// Lagrangian of the free chain at (q, q̇), by direct summation over bodies.
    fn lagrangian(ch: &Chain<3>, q: &Vector<3>, qd: &Vector<3>) -> f64 {
        // Velocities by differentiating positions numerically along q̇: independent of the mass matrix.
        let h = 1e-6;
        let kp = ch.kinematics(&(q + qd * h));
        let km = ch.kinematics(&(q - qd * h));
        let mut t = 0.0;
        let mut w = 0.0;
        for i in 0..3 {
            w += qd[i];
            let v = [(kp.com[i][0] - km.com[i][0]) / (2.0 * h), (kp.com[i][1] - km.com[i][1]) / (2.0 * h)];
            t += 0.5 * ch.mass[i] * dot(v, v) + 0.5 * ch.inertia[i] * w * w;
        }
        t - ch.gravity_energy(&ch.kinematics(q))
    }

    #[test]
    fn kinetic_energy_matches_body_velocities() {
        let ch = Chain::<3>::new(&machine(), 9.81).unwrap();
        let q = Vector::<3>::new(-0.4, -2.3, 0.05);
        let qd = Vector::<3>::new(0.2, -0.5, -1.0);
        let k = ch.kinematics(&q);
        let t = ch.kinetic_energy(&k, &qd);
        let t_bodies = lagrangian(&ch, &q, &qd) + ch.gravity_energy(&k);
        assert!((t - t_bodies).abs() < 1e-6 * t, "{t} vs {t_bodies}");
    }

    #[test]
    fn bias_matches_euler_lagrange_by_finite_differences() {
        // h = d/dt(∂T/∂q̇) − M q̈ − ∂L/∂q evaluated with q̈ = 0: h_j = Σ_k ∂M_jk/∂q · q̇ q̇ terms − ∂L/∂q_j.
        let ch = Chain::<3>::new(&machine(), 9.81).unwrap();
        let q = Vector::<3>::new(0.3, -2.0, -0.6);
        let qd = Vector::<3>::new(0.7, -1.1, 2.0);
        let k = ch.kinematics(&q);
        let h = ch.bias(&k, &qd);
        let eps = 1e-5;
        for j in 0..3 {
            let mut e = Vector::<3>::zeros();
            e[j] = 1.0;
            // d/dt (M q̇)_j with q̈ = 0 is (dM/dt q̇)_j, dM/dt = Σ_i ∂M/∂q_i q̇_i.
            let mp = ch.mass_matrix(&ch.kinematics(&(q + qd * eps)));
            let mm = ch.mass_matrix(&ch.kinematics(&(q - qd * eps)));
            let ddt = ((mp - mm) / (2.0 * eps) * qd)[j];
            let dl = (lagrangian(&ch, &(q + e * eps), &qd) - lagrangian(&ch, &(q - e * eps), &qd)) / (2.0 * eps);
            let expect = ddt - dl;
            assert!((h[j] - expect).abs() < 1e-3 * h.norm(), "h[{j}] = {} vs {expect}", h[j]);
        }
    }

    #[test]
    fn near_trigonometry_matches_libm() {
        for &(x0, d) in &[
            (0.3, 1e-6),
            (1.4, 9.9e-5),
            (-0.6, -1.01e-4),
            (2e-5, -9e-5),
            (0.7, -9.9e-4),
            (-1.2, 1.01e-3),
            (-2.0, 9e-3),
            (3.1, -5e-3),
            (1.0, 0.5),
        ] {
            let x = x0 + d;
            let (s, c) = sin_cos_near(x, Some((x0, f64::sin_cos(x0))));
            assert!((s - x.sin()).abs() < 4e-16 && (c - x.cos()).abs() < 4e-16, "{x0} + {d}");
        }
        let ch = Chain::<3>::new(&machine(), 9.81).unwrap();
        let q = Vector::<3>::new(-0.41, -2.32, 0.03);
        let k0 = ch.kinematics(&q);
        let q1 = q + Vector::<3>::new(1e-4, -3e-4, 2e-3);
        let (a, b) = (ch.kinematics(&q1), ch.kinematics_near(&q1, Some(&k0)));
        for i in 0..3 {
            assert!((a.sc[i].0 - b.sc[i].0).abs() < 1e-15 && (a.sc[i].1 - b.sc[i].1).abs() < 1e-15);
        }
    }

    /// The mass matrix and the bias by their definitions, body by body and joint by joint.
    fn by_definition<const N: usize>(ch: &Chain<N>, k: &Kinematics<N>, qd: &Vector<N>) -> (Matrix<N>, Vector<N>) {
        let mut m = Matrix::<N>::zeros();
        let mut h = Vector::<N>::zeros();
        let mut w = 0.0;
        let mut chain_acc = [0.0, 0.0];
        for i in 0..N {
            for j in 0..=i {
                for l in 0..=i {
                    m[(j, l)] += ch.mass[i] * dot(sub(k.com[i], k.joint[j]), sub(k.com[i], k.joint[l])) + ch.inertia[i];
                }
            }
            w += qd[i];
            let (s, c) = k.sc_com[i];
            let a = [chain_acc[0] - ch.com[i] * w * w * c, chain_acc[1] - ch.com[i] * w * w * s + ch.gravity];
            for j in 0..=i {
                h[j] += ch.mass[i] * dot(perp(sub(k.com[i], k.joint[j])), a);
            }
            chain_acc = [chain_acc[0] - ch.length[i] * w * w * k.sc[i].1, chain_acc[1] - ch.length[i] * w * w * k.sc[i].0];
        }
        (m, h)
    }

    fn agree_with_definition<const N: usize>(links: Vec<Link>, seed: u64) {
        let machine = Machine::new(links, CylinderLaw::Exact, 1.0, 0.005, None).unwrap();
        let ch = Chain::<N>::new(&machine, 9.81).unwrap();
        let mut x = seed;
        let mut next = || {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64 * 6.0 - 3.0
        };
        for _ in 0..50 {
            let q = Vector::<N>::from_fn(|_, _| next());
            let qd = Vector::<N>::from_fn(|_, _| next());
            let k = ch.kinematics(&q);
            let (m, h) = by_definition(&ch, &k, &qd);
            let (m_tip, h_tip) = (ch.mass_matrix(&k), ch.bias(&k, &qd));
            assert!((m_tip - m).norm() <= 1e-13 * m.norm(), "q = {q}: {m_tip} against {m}");
            assert!((h_tip - h).norm() <= 1e-12 * h.norm(), "q = {q}, q̇ = {qd}: {h_tip} against {h}");
        }
    }

    #[test]
    fn mass_matrix_and_bias_summed_from_the_tip_equal_their_definitions() {
        let links = machine().links;
        agree_with_definition::<3>(links.clone(), 1);
        agree_with_definition::<1>(links[..1].to_vec(), 2);
        agree_with_definition::<2>(links[1..].to_vec(), 3);
        let mut four = links.clone();
        four.push(Link { name: "tooth".into(), com_angle_rad: -0.4, ..links[2].clone() });
        agree_with_definition::<4>(four, 4);
    }

    #[test]
    fn mass_matrix_is_symmetric_positive_definite() {
        let ch = Chain::<3>::new(&machine(), 9.81).unwrap();
        let m = ch.mass_matrix(&ch.kinematics(&Vector::<3>::new(0.1, -1.5, 0.4)));
        assert_eq!(m, m.transpose());
        assert!(m.cholesky().is_some());
    }

    #[test]
    fn edge_jacobian_matches_finite_differences() {
        let ch = Chain::<3>::new(&machine(), 9.81).unwrap();
        let q = Vector::<3>::new(-0.41, -2.32, 0.03);
        let jac = ch.edge_jacobian(&ch.kinematics(&q));
        for j in 0..3 {
            let mut e = Vector::<3>::zeros();
            e[j] = 1e-6;
            let kp = ch.kinematics(&(q + e)).edge;
            let km = ch.kinematics(&(q - e)).edge;
            for d in 0..2 {
                assert!(((kp[d] - km[d]) / 2e-6 - jac[j][d]).abs() < 1e-7);
            }
        }
    }
}
