//! Pose geometry for scenes: working angles from an edge position and bucket angle (inverse kinematics, docs/model.md §7).

use std::f64::consts::PI;

use super::file::Elbow;

/// Wraps an angle into (−π, π].
fn wrap(x: f64) -> f64 {
    let y = x.rem_euclid(2.0 * PI);
    if y > PI { y - 2.0 * PI } else { y }
}

/// Relative joint angles of a three-link chain with its tip at `edge` and its last link at
/// absolute angle `bucket_angle`.
pub fn inverse_kinematics(lengths: [f64; 3], edge: [f64; 2], bucket_angle: f64, elbow: Elbow) -> Result<[f64; 3], String> {
    let [l1, l2, l3] = lengths;
    let h = [edge[0] - l3 * bucket_angle.cos(), edge[1] - l3 * bucket_angle.sin()];
    let d = h[0].hypot(h[1]);
    let (near, far) = ((l1 - l2).abs(), l1 + l2);
    if d > far || d < near {
        return Err(format!(
            "the bucket pin for this edge and bucket angle is {d:.3} m from the boom foot, but boom and arm reach only {near:.3} to {far:.3} m: move the edge or change the bucket angle"
        ));
    }
    let cos_q2 = ((d * d - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)).clamp(-1.0, 1.0);
    let q2 = match elbow {
        Elbow::Up => -cos_q2.acos(),
        Elbow::Down => cos_q2.acos(),
    };
    let theta1 = h[1].atan2(h[0]) - (l2 * q2.sin()).atan2(l1 + l2 * q2.cos());
    let q3 = wrap(bucket_angle - theta1 - q2);
    Ok([wrap(theta1), q2, q3])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_case_a_working_angles() {
        // docs/model.md §7: Ψ = 155°, K = (1.2, −4.0) → q = (−23.70, −132.89, 1.58)°.
        let q = inverse_kinematics([5.6, 2.7, 1.6], [1.2, -4.0], (-155f64).to_radians(), Elbow::Up).unwrap();
        let deg: Vec<f64> = q.iter().map(|x| x.to_degrees()).collect();
        for (got, want) in deg.iter().zip([-23.70, -132.89, 1.58]) {
            assert!((got - want).abs() < 0.006, "{deg:?}");
        }
    }

    #[test]
    fn tip_lands_where_asked() {
        let l = [5.6, 2.7, 1.6];
        for elbow in [Elbow::Up, Elbow::Down] {
            let q = inverse_kinematics(l, [3.1, -2.9], (-125f64).to_radians(), elbow).unwrap();
            let mut th = 0.0;
            let mut p = [0.0, 0.0];
            for i in 0..3 {
                th += q[i];
                p = [p[0] + l[i] * th.cos(), p[1] + l[i] * th.sin()];
            }
            assert!((p[0] - 3.1).abs() < 1e-12 && (p[1] + 2.9).abs() < 1e-12);
            assert!((wrap(th) - (-125f64).to_radians()).abs() < 1e-12);
        }
    }

    #[test]
    fn unreachable_edge_says_how_far() {
        let e = inverse_kinematics([5.6, 2.7, 1.6], [20.0, 0.0], 0.0, Elbow::Up).unwrap_err();
        assert!(e.contains("reach only"), "{e}");
    }
}
