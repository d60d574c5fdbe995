//! Linearisation at the static balance and the machine's modes (docs/model.md §10): `M q̈ + C q̇ + K q = 0` from the right-hand side by central differences, the undamped frequencies, the modes of the first-order system, and the margins to tipping at rest.
//!
//! The oil columns of docs/model.md §9 (issue #25, not in this code yet) join here in two
//! places, marked where they go: each hydraulic cylinder's column is a spring `K_h L'²` on its
//! joint in the undamped problem ([`Linear::stiffness`] gains it), and its two pressures join
//! the first-order system as further states ([`first_order`] gains their rows and columns, and
//! `roots` drops their own zero eigenvalues). Nothing else here needs to change.

use nalgebra::{Complex, DMatrix, DVector, Schur, SymmetricEigen};

use crate::dynamics::{Stability, SupportModes, System};
use crate::mechanism::Mechanism;
use crate::{SimError, Vector};

/// The central differences' steps: in metres or radians for the coordinates, in metres or
/// radians a second for the rates. The forces are smooth there (each support held in its
/// branch); truncation is `h²` of the stiffness's own scale and round-off `ε |Q| / h`, both far
/// below the digits printed.
const STEP_Q: f64 = 1e-6;
const STEP_QD: f64 = 1e-4;

/// An eigenvalue whose imaginary part is below this share of its magnitude is real: an
/// overdamped root, not half of a pair.
const REAL_BELOW: f64 = 1e-9;

/// The machine linearised about its static balance, at rest with the drive held.
#[derive(Clone, Debug, PartialEq)]
pub struct Linear {
    /// Every coordinate at the balance, the undercarriage's first.
    pub q: Vec<f64>,
    /// `M(q*)`, `K = −∂(Q − h)/∂q` and `C = −∂(Q − h)/∂q̇` at rest, symmetrised.
    pub mass: DMatrix<f64>,
    pub stiffness: DMatrix<f64>,
    pub damping: DMatrix<f64>,
    /// How far the differenced `K` was from symmetric, `max |K − Kᵀ| / max |K|`: every force of
    /// the model is conservative or a damper, so this is round-off.
    pub asymmetry: f64,
    /// Which supports press at the balance (`None` on a fixed chassis): each held in its branch.
    pub pressing: Option<SupportModes>,
    /// The mass centre and the margins to the tipping lines at the balance (`None` on a fixed chassis).
    pub stability: Option<Stability>,
}

/// One undamped mode: `K v = ω² M v`.
#[derive(Clone, Debug, PartialEq)]
pub struct Undamped {
    /// `√(ω²)/2π`; negative, `−√(−ω²)/2π`, for a direction the balance does not hold (which a
    /// balance the static start found cannot have).
    pub frequency_hz: f64,
    /// `v`, normalised to `vᵀ M v = 1`: its modal coordinate is `vᵀ M (q − q*)`.
    pub vector: Vec<f64>,
}

/// One mode of the damped machine: a complex pair `λ, λ̄` of the first-order system.
#[derive(Clone, Debug, PartialEq)]
pub struct Mode {
    /// `λ` with `Im λ > 0`, in 1/s.
    pub eigenvalue: Complex<f64>,
    /// `|λ|/2π`.
    pub natural_frequency_hz: f64,
    /// `Im λ/2π`.
    pub frequency_hz: f64,
    /// `−Re λ/|λ|`.
    pub damping_ratio: f64,
    /// The coordinate with the largest share of the mode's kinetic energy.
    pub dominant: usize,
    /// Each coordinate's share of it, `Re(v̄_i (M v)_i) / vᴴ M v`, summing to 1.
    pub energy_share: Vec<f64>,
    /// The shape: each component's magnitude over the largest's (so the largest is 1), negative
    /// where it moves more than a quarter-period against the largest.
    pub shape: Vec<f64>,
}

/// A real (overdamped) root `λ < 0` of the first-order system: a motion that decays without
/// swinging, at the rate `−λ`.
#[derive(Clone, Debug, PartialEq)]
pub struct Root {
    pub rate_per_s: f64,
    pub dominant: usize,
    pub energy_share: Vec<f64>,
    pub shape: Vec<f64>,
}

/// What [`crate::modes()`] finds.
#[derive(Clone, Debug, PartialEq)]
pub struct Modes {
    /// Every coordinate's name, the undercarriage's first.
    pub coordinates: Vec<String>,
    pub linear: Linear,
    /// Ascending.
    pub undamped: Vec<Undamped>,
    /// Sorted by natural frequency.
    pub modes: Vec<Mode>,
    /// Sorted by rate.
    pub overdamped: Vec<Root>,
}

/// The machine of `system` linearised at its balance `q` (working angles `a`, held).
pub(crate) fn linearise<const N: usize, M: Mechanism<N>>(system: &System<N, M>, q: &Vector<N>, a: &Vector<N>) -> Linear {
    let drive = system.held_at(a);
    let zero = Vector::<N>::zeros();
    let kin = system.mech.kinematics(q);
    // Each support in the branch its law puts it in at rest, held there: the differences then
    // see the smooth law of that branch, as a step does.
    let pressing = system.supports.as_ref().map(|s| s.forces(&system.mech, &kin, &zero, None).0.map(|x| x.force_n > 0.0));
    let force = |q: &Vector<N>, qd: &Vector<N>| {
        let kin = system.mech.kinematics(q);
        let mut f = system.actuator_forces(&kin, q, qd, &drive).1 - system.mech.bias(&kin, qd);
        if let (Some(s), Some(modes)) = (&system.supports, &pressing) {
            f += s.forces(&system.mech, &kin, qd, Some(modes)).1;
        }
        f
    };
    let mut stiffness = DMatrix::<f64>::zeros(N, N);
    let mut damping = DMatrix::<f64>::zeros(N, N);
    for j in 0..N {
        let e = Vector::<N>::from_fn(|i, _| if i == j { 1.0 } else { 0.0 });
        let dq = (force(&(q + e * STEP_Q), &zero) - force(&(q - e * STEP_Q), &zero)) / (2.0 * STEP_Q);
        let dv = (force(q, &(e * STEP_QD)) - force(q, &(e * -STEP_QD))) / (2.0 * STEP_QD);
        for i in 0..N {
            stiffness[(i, j)] = -dq[i];
            damping[(i, j)] = -dv[i];
        }
    }
    let largest = stiffness.amax().max(f64::MIN_POSITIVE);
    let asymmetry = (&stiffness - stiffness.transpose()).amax() / largest;
    let symmetric = |m: &DMatrix<f64>| (m + m.transpose()) * 0.5;
    let mass = system.mech.mass_matrix(&kin);
    Linear {
        q: q.as_slice().to_vec(),
        mass: DMatrix::from_fn(N, N, |i, j| 0.5 * (mass[(i, j)] + mass[(j, i)])),
        stiffness: symmetric(&stiffness),
        damping: symmetric(&damping),
        asymmetry,
        pressing,
        stability: system.supports.is_some().then(|| system.stability(&kin)),
    }
}

/// Why the modes could not be found: only a linearisation that is not finite, or a mass matrix
/// that is not positive definite, comes here.
fn failed(what: &str) -> SimError {
    SimError::NoModes { what: what.to_string() }
}

/// The undamped frequencies and modes, the damped modes and the overdamped roots of `linear`.
pub(crate) fn analyse(coordinates: Vec<String>, linear: Linear) -> Result<Modes, SimError> {
    let (m, k, c) = (&linear.mass, &linear.stiffness, &linear.damping);
    if ![m, k, c].iter().all(|x| x.iter().all(|v| v.is_finite())) {
        return Err(failed("the linearisation is not finite"));
    }
    let undamped = undamped(m, k)?;
    // The first-order system's velocities scaled by a frequency of the machine's own, so that
    // its blocks are of one size (Schur's iteration does not balance a matrix).
    let (lo, hi) = undamped.iter().map(|u| u.frequency_hz.abs()).fold((f64::INFINITY, 0.0f64), |(a, b), f| (a.min(f), b.max(f)));
    let scale = if lo > 0.0 && hi.is_finite() { 2.0 * std::f64::consts::PI * (lo * hi).sqrt() } else { 1.0 };
    let a = first_order(m, k, c, scale)?;
    let (modes, overdamped) = roots(&a, m, k, c)?;
    Ok(Modes { coordinates, linear, undamped, modes, overdamped })
}

/// `K v = ω² M v` as a symmetric problem: with `M = L Lᵀ`, `L⁻¹ K L⁻ᵀ u = ω² u` and `v = L⁻ᵀ u`.
fn undamped(m: &DMatrix<f64>, k: &DMatrix<f64>) -> Result<Vec<Undamped>, SimError> {
    let l = m.clone().cholesky().ok_or_else(|| failed("the mass matrix is not positive definite"))?.l();
    let lk = l.solve_lower_triangular(k).ok_or_else(|| failed("the mass matrix is singular"))?;
    let a = l.solve_lower_triangular(&lk.transpose()).ok_or_else(|| failed("the mass matrix is singular"))?;
    let a = (&a + a.transpose()) * 0.5;
    let eig = SymmetricEigen::try_new(a, f64::EPSILON, 10_000).ok_or_else(|| failed("the undamped problem did not converge"))?;
    let lt = l.transpose();
    let mut out: Vec<Undamped> = (0..m.nrows())
        .map(|i| {
            let w2 = eig.eigenvalues[i];
            let v = lt.solve_upper_triangular(&eig.eigenvectors.column(i).into_owned()).unwrap_or_else(|| DVector::zeros(m.nrows()));
            Undamped { frequency_hz: w2.signum() * w2.abs().sqrt() / (2.0 * std::f64::consts::PI), vector: v.as_slice().to_vec() }
        })
        .collect();
    out.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    Ok(out)
}

/// The first-order system `ẋ = A x` in `x = (q, q̇/s)`, `s` a frequency the velocities are
/// scaled by: `[[0, s I], [−M⁻¹K/s, −M⁻¹C]]`, similar to `[[0, I], [−M⁻¹K, −M⁻¹C]]` and so of
/// the same eigenvalues, its blocks all of the size of the machine's frequencies. With oil columns (docs/model.md §9) their pressures join here as further rows
/// and columns: the pressure rates `β/V (…)` and the rod forces `p A − p a` on the joints.
pub fn first_order(m: &DMatrix<f64>, k: &DMatrix<f64>, c: &DMatrix<f64>, s: f64) -> Result<DMatrix<f64>, SimError> {
    let n = m.nrows();
    let chol = m.clone().cholesky().ok_or_else(|| failed("the mass matrix is not positive definite"))?;
    let (mk, mc) = (chol.solve(k), chol.solve(c));
    let mut a = DMatrix::<f64>::zeros(2 * n, 2 * n);
    for i in 0..n {
        a[(i, n + i)] = s;
        for j in 0..n {
            a[(n + i, j)] = -mk[(i, j)] / s;
            a[(n + i, n + j)] = -mc[(i, j)];
        }
    }
    Ok(a)
}

/// The eigenvalues of the first-order system `a`, as modes (complex pairs, one of each) and
/// overdamped roots, each with its shape from `(λ² M + λ C + K) v = 0`. With
/// oil columns the pressures' own zero eigenvalues (a pressure that nothing but a leak moves)
/// are dropped here.
fn roots(a: &DMatrix<f64>, m: &DMatrix<f64>, k: &DMatrix<f64>, c: &DMatrix<f64>) -> Result<(Vec<Mode>, Vec<Root>), SimError> {
    let schur =
        Schur::try_new(a.clone(), f64::EPSILON, 100_000).ok_or_else(|| failed("the first-order system's eigenvalues did not converge"))?;
    let mut modes = Vec::new();
    let mut overdamped = Vec::new();
    for &lambda in schur.complex_eigenvalues().iter() {
        let magnitude = lambda.norm();
        let real = lambda.im.abs() <= REAL_BELOW * magnitude;
        if !real && lambda.im < 0.0 {
            // The other half of a pair: its mode is the conjugate's.
            continue;
        }
        let lambda = if real { Complex::new(lambda.re, 0.0) } else { lambda };
        let v = null_vector(m, c, k, lambda)?;
        let (dominant, energy_share, shape) = describe(m, &v);
        if real {
            overdamped.push(Root { rate_per_s: -lambda.re, dominant, energy_share, shape });
        } else {
            modes.push(Mode {
                eigenvalue: lambda,
                natural_frequency_hz: magnitude / (2.0 * std::f64::consts::PI),
                frequency_hz: lambda.im / (2.0 * std::f64::consts::PI),
                damping_ratio: -lambda.re / magnitude,
                dominant,
                energy_share,
                shape,
            });
        }
    }
    modes.sort_by(|a, b| a.natural_frequency_hz.total_cmp(&b.natural_frequency_hz));
    overdamped.sort_by(|a, b| a.rate_per_s.total_cmp(&b.rate_per_s));
    Ok((modes, overdamped))
}

/// The vector `v` with `(λ² M + λ C + K) v = 0`: the right singular vector of the smallest
/// singular value, the matrix first scaled by `D = diag(M_ii)^(−1/2)` on both sides so that its
/// entries are all of the size `λ²` (a heave's support stiffness and a bucket's inertia are
/// eight orders apart otherwise).
fn null_vector(m: &DMatrix<f64>, c: &DMatrix<f64>, k: &DMatrix<f64>, lambda: Complex<f64>) -> Result<DVector<Complex<f64>>, SimError> {
    let n = m.nrows();
    let d: Vec<f64> = (0..n).map(|i| 1.0 / m[(i, i)].sqrt()).collect();
    let p = DMatrix::from_fn(n, n, |i, j| (lambda * lambda * m[(i, j)] + lambda * c[(i, j)] + k[(i, j)]) * (d[i] * d[j]));
    let svd = nalgebra::SVD::try_new(p, false, true, f64::EPSILON, 10_000).ok_or_else(|| failed("a mode's shape did not converge"))?;
    let v_t = svd.v_t.ok_or_else(|| failed("a mode's shape was not computed"))?;
    let smallest = svd.singular_values.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1)).map_or(0, |(i, _)| i);
    Ok(DVector::from_fn(n, |j, _| v_t[(smallest, j)].conj() * d[j]))
}

/// A mode's dominant coordinate, each coordinate's share of its kinetic energy, and its shape
/// with the largest component 1 (docs/model.md §10).
fn describe(m: &DMatrix<f64>, v: &DVector<Complex<f64>>) -> (usize, Vec<f64>, Vec<f64>) {
    let n = v.len();
    let mv: Vec<Complex<f64>> = (0..n).map(|i| (0..n).map(|j| v[j] * m[(i, j)]).sum()).collect();
    let parts: Vec<f64> = (0..n).map(|i| (v[i].conj() * mv[i]).re).collect();
    let total: f64 = parts.iter().sum();
    let share: Vec<f64> = parts.iter().map(|p| if total > 0.0 { p / total } else { 0.0 }).collect();
    let dominant = share.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map_or(0, |(i, _)| i);
    let largest = v.iter().enumerate().max_by(|a, b| a.1.norm().total_cmp(&b.1.norm())).map_or(0, |(i, _)| i);
    let shape = (0..n)
        .map(|i| {
            let r = v[i] / v[largest];
            let magnitude = if i == largest { 1.0 } else { r.norm() };
            if r.re < 0.0 { -magnitude } else { magnitude }
        })
        .collect();
    (dominant, share, shape)
}
