//! Locating the instant of first contact inside a step: cubic Hermite dense output and a bracketing (Illinois) root finder.

use super::Vector;

/// Position on the step's dense output at `s ∈ [0, h]`: the cubic Hermite interpolant through
/// `(q0, q̇0)` and `(q1, q̇1)`, accurate to O(h⁴) like the step itself.
pub fn hermite<const N: usize>(q0: &Vector<N>, v0: &Vector<N>, q1: &Vector<N>, v1: &Vector<N>, h: f64, s: f64) -> Vector<N> {
    let x = s / h;
    let x2 = x * x;
    let x3 = x2 * x;
    let h00 = 2.0 * x3 - 3.0 * x2 + 1.0;
    let h10 = x3 - 2.0 * x2 + x;
    let h01 = -2.0 * x3 + 3.0 * x2;
    let h11 = x3 - x2;
    q0 * h00 + v0 * (h10 * h) + q1 * h01 + v1 * (h11 * h)
}

/// A root of `f` in `[a, b]` where `f(a) > 0 ≥ f(b)`: returns an `x` with `|f(x)| < tol`, or the
/// side still positive once the bracket can shrink no further. `x0` is a first guess inside the bracket.
pub fn illinois<E>(
    mut f: impl FnMut(f64) -> Result<f64, E>,
    (mut a, mut fa): (f64, f64),
    (mut b, mut fb): (f64, f64),
    x0: Option<f64>,
    tol: f64,
) -> Result<f64, E> {
    let mut side = 0i8;
    let mut guess = x0.filter(|x| *x > a && *x < b);
    for _ in 0..200 {
        let x = match guess.take() {
            Some(x) => x,
            None => {
                let s = (a * fb - b * fa) / (fb - fa);
                if s > a && s < b { s } else { 0.5 * (a + b) }
            }
        };
        let fx = f(x)?;
        if fx.abs() < tol {
            return Ok(x);
        }
        if fx > 0.0 {
            a = x;
            fa = fx;
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        } else {
            b = x;
            fb = fx;
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        }
        if b - a <= f64::EPSILON * b.abs().max(1e-300) {
            break;
        }
    }
    Ok(a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_reproduces_cubics_exactly() {
        let p = |t: f64| 1.0 - 2.0 * t + 3.0 * t * t - 4.0 * t * t * t;
        let dp = |t: f64| -2.0 + 6.0 * t - 12.0 * t * t;
        let h = 0.3;
        let q0 = Vector::<1>::new(p(0.0));
        let q1 = Vector::<1>::new(p(h));
        let v0 = Vector::<1>::new(dp(0.0));
        let v1 = Vector::<1>::new(dp(h));
        for &s in &[0.0, 0.05, 0.17, 0.3] {
            assert!((hermite(&q0, &v0, &q1, &v1, h, s)[0] - p(s)).abs() < 1e-14);
        }
    }

    #[test]
    fn illinois_finds_roots_to_tolerance() {
        let f = |x: f64| Ok::<_, ()>((0.7 - x).powi(3) + 0.1 * (0.7 - x));
        let x = illinois(f, (0.0, f(0.0).unwrap()), (1.0, f(1.0).unwrap()), None, 1e-13).unwrap();
        assert!(f(x).unwrap().abs() < 1e-13);
        assert!((x - 0.7).abs() < 1e-11);
    }
}
