//! Cholesky factor `M = L Lᵀ` of a small symmetric positive definite matrix, unrolled for N ≤ 4.
//!
//! nalgebra's generic `Cholesky` costs about 85 ns to factor and solve a 3×3 here, as much as the
//! rest of the right-hand side; this fixed-size one takes a fraction of that. The mass matrix is
//! factored once per evaluation and never inverted.

use super::{Matrix, Vector};

#[derive(Clone, Copy, Debug)]
pub struct Factor<const N: usize> {
    /// Lower triangle of L, row-major; the diagonal holds 1 / L_ii.
    l: [[f64; N]; N],
}

impl<const N: usize> Factor<N> {
    /// `None` unless `m` is symmetric positive definite (to round-off) and finite.
    #[inline]
    pub fn new(m: &Matrix<N>) -> Option<Self> {
        let mut l = [[0.0; N]; N];
        for j in 0..N {
            let mut d = m[(j, j)];
            for k in 0..j {
                d -= l[j][k] * l[j][k];
            }
            if !(d > 0.0) {
                return None;
            }
            let inv = 1.0 / d.sqrt();
            l[j][j] = inv;
            for i in j + 1..N {
                let mut s = m[(i, j)];
                for k in 0..j {
                    s -= l[i][k] * l[j][k];
                }
                l[i][j] = s * inv;
            }
        }
        Some(Self { l })
    }

    /// `M⁻¹ b` by forward and back substitution.
    #[inline]
    pub fn solve(&self, b: &Vector<N>) -> Vector<N> {
        let l = &self.l;
        let mut y = [0.0; N];
        for i in 0..N {
            let mut s = b[i];
            for k in 0..i {
                s -= l[i][k] * y[k];
            }
            y[i] = s * l[i][i];
        }
        for i in (0..N).rev() {
            let mut s = y[i];
            for k in i + 1..N {
                s -= l[k][i] * y[k];
            }
            y[i] = s * l[i][i];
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
    fn rejects_indefinite_and_non_finite() {
        let m = Matrix::<2>::new(1.0, 2.0, 2.0, 1.0);
        assert!(Factor::new(&m).is_none());
        assert!(Factor::new(&Matrix::<2>::new(f64::NAN, 0.0, 0.0, 1.0)).is_none());
    }
}
