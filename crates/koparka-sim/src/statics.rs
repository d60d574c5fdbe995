//! Static balance: the joint angles at which the cylinders hold the machine against gravity at given working angles (Newton iteration).

use super::dynamics::{DriveState, System};
use super::factor::Factor;
use super::mechanism::Mechanism;
use super::{Matrix, Vector};

/// Generalized force left over at rest at `q` with the drive held: cylinders minus gravity.
fn residual<const N: usize, M: Mechanism<N>>(system: &System<N, M>, q: &Vector<N>, drive: &DriveState<N>) -> Vector<N> {
    let zero = Vector::<N>::zeros();
    let kin = system.mech.kinematics(q);
    let mut r = system.actuator_forces(&kin, q, &zero, drive).1 - system.mech.bias(&kin, &zero);
    if let Some(s) = &system.supports {
        // The supports' own law at rest: a lifted support carries nothing.
        r += s.forces(&system.mech, &kin, &zero, None).1;
    }
    r
}

/// Why no balance was found.
#[derive(Clone, Debug, PartialEq)]
pub enum BalanceError {
    /// A joint with no cylinder cannot be held against gravity.
    FreeJoint(usize),
    /// Newton's iteration did not settle: the residual torque it was left with.
    NoConvergence(f64),
    /// A cylinder has no length at the working angles (its ends coincide).
    Collapsed(usize),
}

/// Solves `Q_cyl(q; a) + Q_supports(q) = g(q)` by Newton's method with a central-difference
/// stiffness, starting at `q0` (the links' at `a`); `scale_n_m` is the size of the torques in play
/// (gravity's on the whole machine). The undercarriage's coordinates, `base` of them, are held by
/// the supports, the links' by their actuators.
pub fn balance<const N: usize, M: Mechanism<N>>(
    system: &System<N, M>,
    a: &Vector<N>,
    q0: &Vector<N>,
    base: usize,
    scale_n_m: f64,
) -> Result<Vector<N>, BalanceError> {
    if let Some(i) = system.actuators.iter().skip(base).position(Option::is_none) {
        return Err(BalanceError::FreeJoint(base + i));
    }
    let scale = scale_n_m.max(1.0);
    let drive = system.held_at(a);
    // A cylinder of no length has no direction, and its force no lever: say which, before the
    // iteration turns it into a residual of NaN.
    let (states, _) = system.actuator_forces(&system.mech.kinematics(&drive.a), &drive.a, &Vector::<N>::zeros(), &drive);
    for (i, s) in states.iter().enumerate() {
        if system.actuators[i].as_ref().is_some_and(|a| !matches!(a, super::dynamics::Actuator::Torsion { .. })) && !(s.length_m > 1e-9) {
            return Err(BalanceError::Collapsed(i));
        }
    }
    let a = &drive;
    let mut q = *q0;
    let mut r = residual(system, &q, a);
    for _ in 0..60 {
        let h = 1e-7;
        let mut jac = Matrix::<N>::zeros();
        for j in 0..N {
            let mut e = Vector::<N>::zeros();
            e[j] = h;
            let col = (residual(system, &(q + e), a) - residual(system, &(q - e), a)) / (2.0 * h);
            jac.set_column(j, &col);
        }
        // At a stable balance the stiffness −∂r/∂q is symmetric positive definite; the
        // symmetrised difference quotient is a Newton matrix good to round-off.
        let stiffness = -(jac + jac.transpose()) * 0.5;
        let Some(chol) = Factor::new(&stiffness) else {
            return Err(BalanceError::NoConvergence(r.norm()));
        };
        let dq = chol.solve(&r);
        q += dq;
        r = residual(system, &q, a);
        if !r.iter().all(|x| x.is_finite()) {
            return Err(BalanceError::NoConvergence(f64::INFINITY));
        }
        // Converged once the step is at round-off: the residual cannot get smaller than that.
        if dq.norm() < 1e-15 * (1.0 + q.norm()) || r.norm() < 1e-13 * scale {
            return Ok(q);
        }
    }
    if r.norm() < 1e-9 * scale { Ok(q) } else { Err(BalanceError::NoConvergence(r.norm())) }
}
