//! Equations of motion `M q̈ + h = Q_cyl + Q_contact`, solved through a Cholesky factor, with holding contacts as unilateral constraints.

use super::chain::{Chain, DriveState, Kinematics, Vector, dot};
use super::cylinder::CylinderState;
use super::factor::Factor;
use crate::model::DriveProfile;

/// At most this many contacts hold at once: the edge is one point in the plane, so two normals span every constraint it can have.
pub const MAX_HOLDS: usize = 2;

/// A contact that holds (plastic, `v_n = 0`) until it would pull.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hold {
    pub obstacle: usize,
    /// Unit contact normal, obstacle towards edge (3D).
    pub normal: [f64; 3],
    /// Gap and edge position when the normal was last taken from the collision layer;
    /// within a step the gap is `gap0 + n·(K − K0)`.
    pub gap0: f64,
    pub edge0: [f64; 2],
    /// The point on the obstacle's surface (world).
    pub point: [f64; 3],
}

impl Hold {
    pub fn planar_normal(&self) -> [f64; 2] {
        [self.normal[0], self.normal[1]]
    }

    pub fn gap(&self, edge: [f64; 2]) -> f64 {
        let n = self.planar_normal();
        self.gap0 + dot(n, [edge[0] - self.edge0[0], edge[1] - self.edge0[1]])
    }
}

/// The integrated state: configuration, velocities and the energy ledger's running integrals.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State<const N: usize> {
    pub q: Vector<N>,
    pub qd: Vector<N>,
    /// ∫ damper power, ∫ drive power, ∫ contact-force power.
    pub work: [f64; 3],
}

impl<const N: usize> State<N> {
    pub fn axpy(&self, h: f64, d: &Rates<N>) -> Self {
        Self {
            q: self.q + d.qd * h,
            qd: self.qd + d.qdd * h,
            work: [self.work[0] + h * d.work_rate[0], self.work[1] + h * d.work_rate[1], self.work[2] + h * d.work_rate[2]],
        }
    }
}

/// The time derivative of the integrated state.
#[derive(Clone, Copy, Debug)]
pub struct Rates<const N: usize> {
    pub qd: Vector<N>,
    pub qdd: Vector<N>,
    pub work_rate: [f64; 3],
}

/// Everything the right-hand side computes at one instant.
#[derive(Clone, Copy, Debug)]
pub struct Derivative<const N: usize> {
    pub rates: Rates<N>,
    /// Normal force of each hold (≥ 0), in the order of the holds given.
    pub lambda: [f64; MAX_HOLDS],
    /// The hold would need to pull to stay closed: it must be released.
    pub pulling: [bool; MAX_HOLDS],
    pub cylinders: [CylinderState; N],
    pub kin: Kinematics<N>,
    pub kinetic_j: f64,
    /// The drive the derivative was taken with.
    pub drive: DriveState<N>,
}

/// Why the right-hand side could not be evaluated.
#[derive(Clone, Debug, PartialEq)]
pub enum DynamicsError {
    /// The mass matrix lost positive definiteness (only non-finite input does that).
    MassMatrix,
    /// A cylinder's length reached zero.
    CylinderCollapsed { link: usize },
}

/// The machine with its drive: the ODE right-hand side.
#[derive(Clone, Debug)]
pub struct System<const N: usize> {
    pub chain: Chain<N>,
    pub drive: Vec<DriveProfile>,
    /// Natural frequency of the constraint-drift correction for holding contacts.
    pub hold_stiffness_rad_per_s: f64,
}

impl<const N: usize> System<N> {
    pub fn drive_state(&self, t: f64, near: Option<&DriveState<N>>) -> DriveState<N> {
        self.chain.drive_state(&self.drive, t, near)
    }

    /// The full right-hand side, with the forces, kinematics and energies an observer reads.
    pub fn derivative(&self, drive: &DriveState<N>, y: &State<N>, holds: &[Hold]) -> Result<Derivative<N>, DynamicsError> {
        self.evaluate(drive, y, holds, None)
    }

    /// The rates alone, for the inner stages of a step, with the trigonometry taken from the
    /// step's start `near`: inlined, so nothing else is stored.
    pub fn rates(&self, drive: &DriveState<N>, y: &State<N>, holds: &[Hold], near: &Kinematics<N>) -> Result<Rates<N>, DynamicsError> {
        self.evaluate(drive, y, holds, Some(near)).map(|d| d.rates)
    }

    #[inline(always)]
    fn evaluate(&self, drive: &DriveState<N>, y: &State<N>, holds: &[Hold], near: Option<&Kinematics<N>>) -> Result<Derivative<N>, DynamicsError> {
        let ch = &self.chain;
        let kin = ch.kinematics_near(&y.q, near);
        let cylinders = ch.cylinders(&kin, &y.q, &y.qd, drive);
        let mut force = -ch.bias(&kin, &y.qd);
        let mut damper = 0.0;
        let mut drive_power = 0.0;
        for (i, c) in cylinders.iter().enumerate() {
            if ch.cylinders[i].is_some() && !(c.length_m > 1e-9) {
                return Err(DynamicsError::CylinderCollapsed { link: i });
            }
            force[i] += c.torque_n_m;
            damper += c.damper_power_w;
            drive_power += c.drive_power_w;
        }
        let mass = ch.mass_matrix(&kin);
        let kinetic_j = 0.5 * y.qd.dot(&(mass * y.qd));
        let chol = Factor::new(&mass).ok_or(DynamicsError::MassMatrix)?;
        let mut qdd = chol.solve(&force);
        let mut lambda = [0.0; MAX_HOLDS];
        let mut pulling = [false; MAX_HOLDS];
        let mut contact_power = 0.0;
        if !holds.is_empty() {
            let solved = self.hold_forces(&chol, &kin, y, &qdd, holds);
            lambda = solved.0;
            pulling = solved.1;
            let jac = ch.edge_jacobian(&kin);
            let mut generalized = Vector::<N>::zeros();
            for (k, hold) in holds.iter().enumerate() {
                let g = Self::normal_row(&jac, hold.planar_normal());
                generalized += g * lambda[k];
                contact_power += lambda[k] * g.dot(&y.qd);
            }
            qdd += chol.solve(&generalized);
        }
        Ok(Derivative {
            rates: Rates { qd: y.qd, qdd, work_rate: [damper, drive_power, contact_power] },
            lambda,
            pulling,
            cylinders,
            kin,
            kinetic_j,
            drive: *drive,
        })
    }

    /// `Jᵀ n`: the generalized force of a unit normal force at the edge.
    fn normal_row(jac: &[[f64; 2]; N], n: [f64; 2]) -> Vector<N> {
        Vector::<N>::from_fn(|j, _| dot(jac[j], n))
    }

    /// Non-negative normal forces that keep the held gaps closed, by enumerating active sets
    /// (at most two holds, so at most three sets to try).
    fn hold_forces(
        &self,
        chol: &Factor<N>,
        kin: &Kinematics<N>,
        y: &State<N>,
        qdd_free: &Vector<N>,
        holds: &[Hold],
    ) -> ([f64; MAX_HOLDS], [bool; MAX_HOLDS]) {
        let ch = &self.chain;
        let jac = ch.edge_jacobian(kin);
        let bias = ch.edge_bias_accel(kin, &y.qd);
        let w = self.hold_stiffness_rad_per_s;
        let m = holds.len().min(MAX_HOLDS);
        let rows: [Vector<N>; MAX_HOLDS] =
            std::array::from_fn(|k| if k < m { Self::normal_row(&jac, holds[k].planar_normal()) } else { Vector::<N>::zeros() });
        let minv_rows: [Vector<N>; MAX_HOLDS] = std::array::from_fn(|k| chol.solve(&rows[k]));
        // Right-hand side: the normal acceleration that closes drift, minus what happens without the holds.
        let rhs: [f64; MAX_HOLDS] = std::array::from_fn(|k| {
            if k >= m {
                return 0.0;
            }
            let n = holds[k].planar_normal();
            let vn = rows[k].dot(&y.qd);
            let gap = holds[k].gap(kin.edge);
            -2.0 * w * vn - w * w * gap - rows[k].dot(qdd_free) - dot(n, bias)
        });
        let a = |i: usize, j: usize| rows[i].dot(&minv_rows[j]);
        let mut lambda = [0.0; MAX_HOLDS];
        let mut pulling = [true; MAX_HOLDS];
        if m == 2 {
            let det = a(0, 0) * a(1, 1) - a(0, 1) * a(1, 0);
            if det.abs() > 1e-12 * a(0, 0) * a(1, 1) {
                let l0 = (rhs[0] * a(1, 1) - a(0, 1) * rhs[1]) / det;
                let l1 = (a(0, 0) * rhs[1] - a(1, 0) * rhs[0]) / det;
                if l0 >= 0.0 && l1 >= 0.0 {
                    return ([l0, l1], [false, false]);
                }
            }
        }
        // One hold active: the one whose force, alone, is largest and non-negative.
        let mut best: Option<(usize, f64)> = None;
        for k in 0..m {
            let l = rhs[k] / a(k, k);
            let others_ok = (0..m).filter(|&o| o != k).all(|o| {
                // The other contact must not be pushed into: its gap acceleration stays ≥ the target.
                a(o, k) * l >= rhs[o]
            });
            if l >= 0.0 && others_ok && best.is_none_or(|(_, b)| l > b) {
                best = Some((k, l));
            }
        }
        if let Some((k, l)) = best {
            // The other hold, if any, is left separating: it is released.
            lambda[k] = l;
            pulling[k] = false;
        }
        (lambda, pulling)
    }
}
