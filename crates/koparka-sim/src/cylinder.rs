//! Hydraulic cylinders as Kelvin–Voigt elements: length as a function of the joint angle, force, energy and power (docs/model.md §4).

use koparka_model::{Cylinder, CylinderLaw};

/// A cylinder's geometry in its parent's frame, so that its length depends on its own joint angle only.
///
/// With the joint frame placed at `(t, R_p)` in the parent and the child point `b` turning about
/// the unit axis `ω` by `q`, Rodrigues' formula gives the cylinder's vector in the parent's frame
/// as `r(q) = (p + u cos q + v sin q) − a`: `p = t + R_p ω(ω·b)`, `u = R_p (b − ω(ω·b))`,
/// `v = R_p (ω × b)`, `a` the parent's point. Everything that does not depend on `q` is folded in
/// once, and for the paper's machine (no rotation, nothing along the axis) the sums are the
/// planar formula's, in its order, so the fast path's numbers do not move.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CylinderGeom {
    p: [f64; 3],
    a: [f64; 3],
    u: [f64; 3],
    v: [f64; 3],
    /// Every point and direction in the `x–y` plane (the paper's machine): the `z` terms, all
    /// zero, are left out, which changes no bit of the sums and spares a third of them.
    planar: bool,
    pub stiffness: f64,
    pub damping: f64,
}

/// `L(q)` and its first two derivatives with respect to the joint angle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Length {
    pub l: f64,
    pub d1: f64,
    pub d2: f64,
}

/// What one cylinder does at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CylinderState {
    /// Current length `L(q)`.
    pub length_m: f64,
    /// Extension `δ` beyond the rest length the drive sets.
    pub delta_m: f64,
    pub delta_rate_m_per_s: f64,
    /// Axial force, positive resisting extension.
    pub force_n: f64,
    /// Generalized force on the joint.
    pub torque_n_m: f64,
    pub spring_energy_j: f64,
    /// Power lost in the damper (≥ 0).
    pub damper_power_w: f64,
    /// Power the drive puts into the system through this cylinder.
    pub drive_power_w: f64,
}

#[inline]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl CylinderGeom {
    /// The cylinder across a joint placed at `placement = (translation, rotation)` in the parent's
    /// frame and turning about the unit `axis` (in the joint's frame).
    pub fn new(c: &Cylinder, translation: [f64; 3], rotation: &nalgebra::Rotation3<f64>, axis: [f64; 3]) -> Self {
        let (a, b) = (c.parent_point_m, c.child_point_m);
        let ab = dot(axis, b);
        let along = axis.map(|w| w * ab);
        let perp = [b[0] - along[0], b[1] - along[1], b[2] - along[2]];
        let cross = [axis[1] * b[2] - axis[2] * b[1], axis[2] * b[0] - axis[0] * b[2], axis[0] * b[1] - axis[1] * b[0]];
        let rot = |p: [f64; 3]| -> [f64; 3] {
            let m = rotation.matrix();
            std::array::from_fn(|i| m[(i, 0)] * p[0] + m[(i, 1)] * p[1] + m[(i, 2)] * p[2])
        };
        let along = rot(along);
        let p: [f64; 3] = std::array::from_fn(|i| translation[i] + along[i]);
        let (u, v) = (rot(perp), rot(cross));
        let planar = [p, a, u, v].iter().all(|x| x[2] == 0.0);
        Self { p, a, u, v, planar, stiffness: c.stiffness_n_per_m, damping: c.damping_n_s_per_m }
    }

    /// Length at joint angle `q`.
    pub fn length(&self, q: f64) -> Length {
        let (s, c) = q.sin_cos();
        self.length_trig(s, c)
    }

    /// [`Self::length`] from `sin q` and `cos q`.
    #[inline]
    pub fn length_trig(&self, s: f64, c: f64) -> Length {
        if self.planar { self.length_in::<2>(s, c, true) } else { self.length_in::<3>(s, c, true) }
    }

    /// [`Self::length_trig`] without `L''` (zero), which only the linearized law reads.
    #[inline]
    pub fn length_d1(&self, s: f64, c: f64) -> Length {
        if self.planar { self.length_in::<2>(s, c, false) } else { self.length_in::<3>(s, c, false) }
    }

    /// The length from the first `D` components (2 when the rest are zero).
    #[inline(always)]
    fn length_in<const D: usize>(&self, s: f64, c: f64, second: bool) -> Length {
        let dot = |a: &[f64; D], b: &[f64; D]| (0..D).map(|i| a[i] * b[i]).sum::<f64>();
        let (u, v) = (self.u, self.v);
        // The turning part R(q)·b and its derivative ω × R(q)·b, in the parent's frame.
        let rb: [f64; D] = std::array::from_fn(|i| c * u[i] + s * v[i]);
        let rbp: [f64; D] = std::array::from_fn(|i| c * v[i] - s * u[i]);
        let r: [f64; D] = std::array::from_fn(|i| (self.p[i] + rb[i]) - self.a[i]);
        let l2 = dot(&r, &r);
        let l = l2.sqrt();
        // 1/L as L · (1/L²): the square root and the division go on side by side rather than one
        // after the other, and they are the longest chain in a cylinder's force.
        let inv = l * (1.0 / l2);
        let d1 = dot(&r, &rbp) * inv;
        // r'' = −R(q)·b's part across the axis, which is `rb` itself.
        let d2 = if second { (dot(&rbp, &rbp) - dot(&r, &rb) - d1 * d1) * inv } else { 0.0 };
        Length { l, d1, d2 }
    }

    /// Forces, energy and power with the cylinder at `now = L(q)` and its rest length `rest = L(a)`,
    /// the joint at `q`, rate `qd`, the drive at `a`, rate `ad`.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn state(&self, law: CylinderLaw, now: Length, rest: Length, q: f64, qd: f64, a: f64, ad: f64) -> CylinderState {
        let (delta, delta_rate, lever, drive_extra) = match law {
            CylinderLaw::Exact => (now.l - rest.l, now.d1 * qd - rest.d1 * ad, now.d1, 0.0),
            CylinderLaw::Linearized => {
                let phi = q - a;
                let delta = rest.d1 * phi;
                // The stiffness seen by the joint, K·L'(a)², changes as the drive moves;
                // that is work the drive does, and the ledger must count it.
                let extra = self.stiffness * delta * rest.d2 * ad * phi;
                (delta, rest.d1 * (qd - ad), rest.d1, extra)
            }
        };
        let force = self.stiffness * delta + self.damping * delta_rate;
        CylinderState {
            length_m: now.l,
            delta_m: delta,
            delta_rate_m_per_s: delta_rate,
            force_n: force,
            torque_n_m: -force * lever,
            spring_energy_j: 0.5 * self.stiffness * delta * delta,
            damper_power_w: self.damping * delta_rate * delta_rate,
            drive_power_w: -force * rest.d1 * ad + drive_extra,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Vector3};

    /// The state at joint angle `q` with the drive at `a`.
    fn at(g: &CylinderGeom, law: CylinderLaw, q: f64, qd: f64, a: f64, ad: f64) -> CylinderState {
        g.state(law, g.length(q), g.length(a), q, qd, a, ad)
    }

    fn cylinder(a: [f64; 3], b: [f64; 3]) -> Cylinder {
        Cylinder { parent_body: None, parent_point_m: a, child_point_m: b, stiffness_n_per_m: 3.0e7, damping_n_s_per_m: 1.5e5 }
    }

    fn geom() -> CylinderGeom {
        CylinderGeom::new(&cylinder([3.2, 1.1, 0.0], [-0.6, 0.45, 0.0]), [5.6, 0.0, 0.0], &Rotation3::identity(), [0.0, 0.0, 1.0])
    }

    /// A tilted joint: placement rotated, axis off the coordinate axes, points out of any plane.
    fn tilted() -> (CylinderGeom, Cylinder, [f64; 3], Rotation3<f64>, Vector3<f64>) {
        let c = cylinder([0.4, -0.9, 0.3], [1.1, 0.2, -0.25]);
        let t = [0.7, 0.1, -0.2];
        let rot = Rotation3::from_euler_angles(0.3, -0.5, 1.1);
        let axis = Vector3::new(0.2, -0.4, 1.0).normalize();
        (CylinderGeom::new(&c, t, &rot, [axis.x, axis.y, axis.z]), c, t, rot, axis)
    }

    #[test]
    fn length_is_the_distance_between_the_attachments() {
        let (g, c, t, rot, axis) = tilted();
        for &q in &[-2.0, -0.3, 0.0, 0.9, 2.5] {
            // The child point carried through the joint into the parent's frame, the straight way.
            let b = rot * (Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), q) * Vector3::from(c.child_point_m));
            let r = Vector3::from(t) + b - Vector3::from(c.parent_point_m);
            assert!((g.length(q).l - r.norm()).abs() < 1e-14, "q = {q}");
        }
    }

    #[test]
    fn length_derivatives_match_finite_differences() {
        let h = 1e-5;
        for g in [geom(), tilted().0] {
            for &q in &[-2.3, -0.7, 0.1, 1.4] {
                let l = g.length(q);
                let lp = g.length(q + h);
                let lm = g.length(q - h);
                assert!((l.d1 - (lp.l - lm.l) / (2.0 * h)).abs() < 1e-8, "L' at {q}");
                assert!((l.d2 - (lp.d1 - lm.d1) / (2.0 * h)).abs() < 1e-7, "L'' at {q}");
            }
        }
    }

    #[test]
    fn laws_agree_to_first_order_in_phi() {
        let g = geom();
        let a = -1.1;
        for &phi in &[1e-3, 1e-4, 1e-5] {
            let e = at(&g, CylinderLaw::Exact, a + phi, 0.0, a, 0.0);
            let l = at(&g, CylinderLaw::Linearized, a + phi, 0.0, a, 0.0);
            let rel = (e.torque_n_m - l.torque_n_m).abs() / l.torque_n_m.abs();
            // The difference is second order: relative error shrinks linearly with φ.
            assert!(rel < 20.0 * phi, "φ = {phi}: relative torque difference {rel}");
        }
    }

    #[test]
    fn exact_power_balance_holds_pointwise() {
        // The cylinder's power balance, dU/dt + damper power + Q·q̇ = drive power (Q·q̇ is the
        // power it takes from the bodies), with dU/dt by differentiating U numerically.
        let (q0, qd, a0, ad) = (-1.0, 0.3, -1.002, -0.2);
        let h = 1e-6;
        for g in [geom(), tilted().0] {
            for law in [CylinderLaw::Exact, CylinderLaw::Linearized] {
                let s = at(&g, law, q0, qd, a0, ad);
                let u = |t: f64| at(&g, law, q0 + qd * t, qd, a0 + ad * t, ad).spring_energy_j;
                let dudt_law = (u(h) - u(-h)) / (2.0 * h);
                let residual = dudt_law + s.damper_power_w + s.torque_n_m * qd - s.drive_power_w;
                assert!(residual.abs() < 1e-4 * s.damper_power_w.abs().max(1.0), "{law:?}: {residual}");
            }
        }
    }
}
