//! Solves with a small symmetric positive definite matrix: its inverse by cofactors for 3×3, a factor `M = L D Lᵀ` otherwise.
//!
//! nalgebra's generic `Cholesky` costs about 85 ns to factor and solve a 3×3 here, as much as the
//! rest of the right-hand side; this fixed-size one takes a fraction of that. For the paper's
//! three links the inverse by cofactors is cheaper still: one division and no square root, where
//! Cholesky's three square roots and three divisions, one after another, were the longest chain
//! of dependent operations in a step. Both agree with nalgebra's Cholesky to round-off on the
//! tests below, and every bundled scene gives the summary it gave with Cholesky
//! (`tests/tree_core.rs`).

use super::{Matrix, Vector};

#[derive(Clone, Copy, Debug)]
pub struct Factor<const N: usize> {
    /// For N = 3, the adjugate, whole (the inverse times the determinant). Otherwise the strictly
    /// lower triangle of the unit lower triangular L, row-major, with 1 / D_i on the diagonal.
    l: [[f64; N]; N],
    /// For N = 3, 1 / det: a solve scales the adjugate's product by it, three multiplications
    /// where scaling the adjugate took nine. Otherwise 1.
    inv_det: f64,
}

impl<const N: usize> Factor<N> {
    /// `None` unless `m` is symmetric positive definite (to round-off) and finite.
    #[inline(always)]
    pub fn new(m: &Matrix<N>) -> Option<Self> {
        if N == 3 {
            return Self::inverse3(m);
        }
        // LDLᵀ: one division a column and no square root, which Cholesky's `L Lᵀ` puts on the
        // chain from each column to the next. `w[i][k]` is `L_ik D_k`.
        let mut l = [[0.0; N]; N];
        let mut w = [[0.0; N]; N];
        // Every loop runs over all of 0..N with the triangle's bound as a test, so that the
        // compiler unrolls them whole (their trip counts are then constants) and drops the tests.
        for j in 0..N {
            let mut d = m[(j, j)];
            for k in 0..N {
                if k < j {
                    d -= w[j][k] * l[j][k];
                }
            }
            if !(d > 0.0) {
                return None;
            }
            let inv = 1.0 / d;
            l[j][j] = inv;
            for i in 0..N {
                if i > j {
                    let mut s = m[(i, j)];
                    for k in 0..N {
                        if k < j {
                            s -= w[i][k] * l[j][k];
                        }
                    }
                    w[i][j] = s;
                    l[i][j] = s * inv;
                }
            }
        }
        Some(Self { l, inv_det: 1.0 })
    }

    /// The 3×3 inverse by cofactors (the adjugate and 1 / det), from the lower triangle; positive definite by Sylvester's
    /// criterion (every leading minor positive), which also refuses NaN.
    #[inline]
    fn inverse3(m: &Matrix<N>) -> Option<Self> {
        let (a, b, c) = (m[(0, 0)], m[(1, 0)], m[(2, 0)]);
        let (d, e, f) = (m[(1, 1)], m[(2, 1)], m[(2, 2)]);
        let (c00, c01, c02) = (d * f - e * e, c * e - b * f, b * e - c * d);
        let det = a * c00 + b * c01 + c * c02;
        if !(a > 0.0 && a * d - b * b > 0.0 && det > 0.0 && det.is_finite()) {
            return None;
        }
        let (c11, c12, c22) = (a * f - c * c, b * c - a * e, a * d - b * b);
        let mut l = [[0.0; N]; N];
        let rows = [[c00, c01, c02], [c01, c11, c12], [c02, c12, c22]];
        for i in 0..3 {
            l[i][..3].copy_from_slice(&rows[i]);
        }
        Some(Self { l, inv_det: 1.0 / det })
    }

    /// `M⁻¹ b`: by the inverse for 3×3 (`adj(M) b / det M`), else by forward and back substitution.
    #[inline]
    pub fn solve(&self, b: &Vector<N>) -> Vector<N> {
        let l = &self.l;
        if N == 3 {
            let inv = self.inv_det;
            return Vector::<N>::from_fn(|i, _| (l[i][0] * b[0] + l[i][1] * b[1] + l[i][2] * b[2]) * inv);
        }
        // L y = b, then Lᵀ x = D⁻¹ y (L has a unit diagonal; the stored diagonal is D⁻¹).
        let mut y = [0.0; N];
        for i in 0..N {
            let mut s = b[i];
            for k in 0..N {
                if k < i {
                    s -= l[i][k] * y[k];
                }
            }
            y[i] = s;
        }
        for i in (0..N).rev() {
            let mut s = y[i] * l[i][i];
            for k in 0..N {
                if k > i {
                    s -= l[k][i] * y[k];
                }
            }
            y[i] = s;
        }
        Vector::<N>::from_column_slice(&y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_like_nalgebra() {
        let a = Matrix::<4>::from_fn(|i, j| ((i * 7 + j * 3) % 5) as f64 - 2.0);
        let m = a * a.transpose() + Matrix::<4>::identity() * 0.5;
        let b = Vector::<4>::new(1.0, -2.0, 0.5, 3.0);
        let ours = Factor::new(&m).unwrap().solve(&b);
        let theirs = m.cholesky().unwrap().solve(&b);
        assert!((ours - theirs).norm() < 1e-12 * theirs.norm());
        assert!((m * ours - b).norm() < 1e-12);
    }

    #[test]
    fn solves_6x6_and_7x7_like_nalgebra() {
        fn check<const N: usize>() {
            let a = Matrix::<N>::from_fn(|i, j| ((i * 7 + j * 3 + i * j) % 9) as f64 - 4.0);
            let m = a * a.transpose() + Matrix::<N>::identity() * 0.1;
            let b = Vector::<N>::from_fn(|i, _| (i as f64 * 0.7).sin());
            let ours = Factor::new(&m).unwrap().solve(&b);
            let theirs = m.cholesky().unwrap().solve(&b);
            assert!((ours - theirs).norm() < 1e-10 * theirs.norm(), "{N}: {ours} against {theirs}");
            assert!((m * ours - b).norm() < 1e-10 * b.norm());
        }
        check::<6>();
        check::<7>();
    }

    #[test]
    fn solves_3x3_by_its_inverse_like_nalgebra() {
        let a = Matrix::<3>::from_fn(|i, j| ((i * 5 + j * 7) % 4) as f64 - 1.5);
        let m = a * a.transpose() + Matrix::<3>::identity() * 0.25;
        let b = Vector::<3>::new(2.0, -1.0, 0.75);
        let ours = Factor::new(&m).unwrap().solve(&b);
        let theirs = m.cholesky().unwrap().solve(&b);
        assert!((ours - theirs).norm() < 1e-12 * theirs.norm());
        assert!((m * ours - b).norm() < 1e-12);
    }

    #[test]
    fn rejects_indefinite_and_non_finite() {
        let m = Matrix::<2>::new(1.0, 2.0, 2.0, 1.0);
        assert!(Factor::new(&m).is_none());
        assert!(Factor::new(&Matrix::<2>::new(f64::NAN, 0.0, 0.0, 1.0)).is_none());
        // 3×3: indefinite in the second minor, in the determinant alone, and NaN.
        assert!(Factor::new(&Matrix::<3>::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0)).is_none());
        assert!(Factor::new(&Matrix::<3>::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0)).is_none());
        assert!(Factor::new(&Matrix::<3>::new(1.0, 0.0, 0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0, 1.0)).is_none());
    }
}
