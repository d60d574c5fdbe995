//! Static balance: the joint angles at which the cylinders hold the machine against gravity at given working angles (Newton iteration).

use super::chain::{Chain, DriveState, Matrix, Vector};
use super::factor::Factor;

/// Generalized force left over at rest at `q` with the drive held: cylinders minus gravity.
fn residual<const N: usize>(chain: &Chain<N>, q: &Vector<N>, drive: &DriveState<N>) -> Vector<N> {
    let zero = Vector::<N>::zeros();
    let kin = chain.kinematics(q);
    let mut r = -chain.bias(&kin, &zero);
    for (i, c) in chain.cylinders(&kin, q, &zero, drive).iter().enumerate() {
        r[i] += c.torque_n_m;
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
}

/// Solves `Q_cyl(q; a) = g(q)` by Newton's method with a central-difference stiffness, starting at `q = a`.
pub fn balance<const N: usize>(chain: &Chain<N>, a: &Vector<N>) -> Result<Vector<N>, BalanceError> {
    if let Some(i) = chain.cylinders.iter().position(Option::is_none) {
        return Err(BalanceError::FreeJoint(i));
    }
    let scale = (0..N).map(|i| chain.mass[i] * chain.gravity * chain.length[i]).sum::<f64>().max(1.0);
    let drive = chain.held_at(a);
    let a = &drive;
    let mut q = drive.a;
    let mut r = residual(chain, &q, a);
    for _ in 0..60 {
        let h = 1e-7;
        let mut jac = Matrix::<N>::zeros();
        for j in 0..N {
            let mut e = Vector::<N>::zeros();
            e[j] = h;
            let col = (residual(chain, &(q + e), a) - residual(chain, &(q - e), a)) / (2.0 * h);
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
        r = residual(chain, &q, a);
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
