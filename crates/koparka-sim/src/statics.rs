//! Static balance: the joint angles at which the cylinders hold the machine against gravity at given working angles (Newton iteration), and the oil columns' pressures that hold it there.

use super::dynamics::{Actuator, DriveState, Oil, System};
use super::factor::Factor;
use super::mechanism::Mechanism;
use super::{Matrix, Vector};

/// Generalized force left over at rest at `q` with the drive held: cylinders minus gravity.
fn residual<const N: usize, M: Mechanism<N>>(system: &System<N, M>, q: &Vector<N>, drive: &DriveState<N>) -> Vector<N> {
    let zero = Vector::<N>::zeros();
    let kin = system.mech.kinematics(q);
    // The oil at zero pressure: its columns' forces are what [`start_oil`] solves for.
    let mut r = system.actuator_forces(&kin, q, &zero, drive, &Oil::default(), &[0; N]).1 - system.mech.bias(&kin, &zero);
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
/// the supports, the links' by their actuators; a coordinate an oil column holds stays at its
/// `q0` (its working angle, docs/model.md §9), and [`start_oil`] finds the pressures that hold it.
pub fn balance<const N: usize, M: Mechanism<N>>(
    system: &System<N, M>,
    a: &Vector<N>,
    q0: &Vector<N>,
    base: usize,
    scale_n_m: f64,
) -> Result<Vector<N>, BalanceError> {
    let held = system.held;
    if let Some(i) = (base..N).find(|&i| system.actuators[i].is_none() && !held[i]) {
        return Err(BalanceError::FreeJoint(i));
    }
    let scale = scale_n_m.max(1.0);
    let drive = system.held_at(a);
    // A cylinder of no length has no direction, and its force no lever: say which, before the
    // iteration turns it into a residual of NaN.
    let zero = Vector::<N>::zeros();
    let (states, ..) = system.actuator_forces(&system.mech.kinematics(&drive.a), &drive.a, &zero, &drive, &Oil::default(), &[0; N]);
    for (i, s) in states.iter().enumerate() {
        if system.actuators[i].as_ref().is_some_and(Actuator::has_length) && !(s.length_m > 1e-9) {
            return Err(BalanceError::Collapsed(i));
        }
    }
    let a = &drive;
    // The coordinates the oil holds take no part: their rows of the residual are the oil's to
    // balance, and their columns stay put.
    let free = |mut r: Vector<N>| {
        for j in 0..N {
            if held[j] {
                r[j] = 0.0;
            }
        }
        r
    };
    let mut q = *q0;
    let mut r = free(residual(system, &q, a));
    for _ in 0..60 {
        let h = 1e-7;
        let mut jac = Matrix::<N>::zeros();
        for j in (0..N).filter(|&j| !held[j]) {
            let mut e = Vector::<N>::zeros();
            e[j] = h;
            let col = (free(residual(system, &(q + e), a)) - free(residual(system, &(q - e), a))) / (2.0 * h);
            jac.set_column(j, &col);
        }
        // At a stable balance the stiffness −∂r/∂q is symmetric positive definite; the
        // symmetrised difference quotient is a Newton matrix good to round-off.
        let mut stiffness = -(jac + jac.transpose()) * 0.5;
        for j in (0..N).filter(|&j| held[j]) {
            stiffness[(j, j)] = 1.0;
        }
        let Some(chol) = Factor::new(&stiffness) else {
            return Err(BalanceError::NoConvergence(r.norm()));
        };
        let dq = chol.solve(&r);
        q += dq;
        r = free(residual(system, &q, a));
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

/// The oil columns' pressures at the start (docs/model.md §9): at `q` at rest with the drive
/// held at `a`, each column's rod force `F_i` solves `Σ_i F_i ∂L_i/∂q_j = −r_j` on every
/// coordinate `j` the oil holds (`r` the rest of the generalized force: gravity, the other
/// actuators, the supports); the unloaded chamber is at the back pressure and the other balances
/// it. A held coordinate without a column of its own (a joint a column spans) takes a stand-in
/// unknown, the torque left over there; with `strict` (a static start) any beyond round-off of
/// `scale_n_m` means the oil cannot hold the pose, and so does a column with no lever.
pub fn start_oil<const N: usize, M: Mechanism<N>>(
    system: &System<N, M>,
    q: &Vector<N>,
    a: &Vector<N>,
    strict: bool,
    scale_n_m: f64,
) -> Result<Oil<N>, BalanceError> {
    let mut oil = Oil::<N>::default();
    if !system.hydraulic {
        return Ok(oil);
    }
    let drive = system.held_at(a);
    let kin = system.mech.kinematics(q);
    let r = residual(system, q, &drive);
    let held = system.held;
    let mut m = Matrix::<N>::identity();
    let mut b = Vector::<N>::zeros();
    for i in 0..N {
        if system.oil_column(i).is_some() {
            let g = system.oil_gradient(&kin, i);
            for j in 0..N {
                m[(j, i)] = if held[j] { g[j] } else { 0.0 };
            }
        }
        if held[i] {
            b[i] = -r[i];
        }
    }
    let x = solve(m, b).ok_or(BalanceError::NoConvergence(r.norm()))?;
    let left = (0..N).filter(|&j| held[j] && system.oil_column(j).is_none()).map(|j| x[j].abs()).fold(0.0, f64::max);
    if strict && left > 1e-9 * scale_n_m.max(1.0) {
        return Err(BalanceError::NoConvergence(left));
    }
    for i in 0..N {
        if let Some(column) = system.oil_column(i) {
            [oil.p_cap[i], oil.p_rod[i]] = column.start_pressures(x[i]);
        }
    }
    Ok(oil)
}

/// `m x = b` by Gaussian elimination with partial pivoting (`m` need not be symmetric: a column
/// across several joints couples them one way); `None` when `m` is singular.
fn solve<const N: usize>(mut m: Matrix<N>, mut b: Vector<N>) -> Option<Vector<N>> {
    let scale = m.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    for c in 0..N {
        let p = (c..N).max_by(|&i, &j| m[(i, c)].abs().total_cmp(&m[(j, c)].abs()))?;
        if !(m[(p, c)].abs() > 1e-12 * scale) {
            return None;
        }
        m.swap_rows(p, c);
        b.swap_rows(p, c);
        for r in c + 1..N {
            let f = m[(r, c)] / m[(c, c)];
            for k in c..N {
                m[(r, k)] -= f * m[(c, k)];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = Vector::<N>::zeros();
    for c in (0..N).rev() {
        let tail: f64 = (c + 1..N).map(|k| m[(c, k)] * x[k]).sum();
        x[c] = (b[c] - tail) / m[(c, c)];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}
