//! Hydraulic cylinders as Kelvin–Voigt elements: length as a function of the joint angle, force, energy and power (MODEL.md §4).

use crate::model::{Cylinder, CylinderLaw};

/// A cylinder's geometry in its parent's frame, so that its length depends on its own joint angle only.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CylinderGeom {
    /// The joint (the child link's proximal pin) in the parent's frame.
    pub pivot: [f64; 2],
    pub parent_point: [f64; 2],
    pub child_point: [f64; 2],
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

impl CylinderGeom {
    pub fn new(c: &Cylinder, pivot: [f64; 2]) -> Self {
        Self {
            pivot,
            parent_point: c.parent_point_m,
            child_point: c.child_point_m,
            stiffness: c.stiffness_n_per_m,
            damping: c.damping_n_s_per_m,
        }
    }

    /// Length at joint angle `q`: `r(q) = pivot + R(q)·b − a`, `L = |r|`.
    pub fn length(&self, q: f64) -> Length {
        let (s, c) = q.sin_cos();
        self.length_trig(s, c)
    }

    /// [`Self::length`] from `sin q` and `cos q`.
    pub fn length_trig(&self, s: f64, c: f64) -> Length {
        let [bx, by] = self.child_point;
        // R(q)·b and its derivative ẑ × R(q)·b.
        let rbx = c * bx - s * by;
        let rby = s * bx + c * by;
        let rx = self.pivot[0] + rbx - self.parent_point[0];
        let ry = self.pivot[1] + rby - self.parent_point[1];
        let l = (rx * rx + ry * ry).sqrt();
        // r' = (−rby, rbx), r'' = −R(q)·b.
        let rdot_r = -rby * rx + rbx * ry;
        let d1 = rdot_r / l;
        let rp2 = rbx * rbx + rby * rby;
        let r_rpp = -(rbx * rx + rby * ry);
        let d2 = (rp2 + r_rpp - d1 * d1) / l;
        Length { l, d1, d2 }
    }

    /// Forces, energy and power with the cylinder at `now = L(q)` and its rest length `rest = L(a)`,
    /// the joint at `q`, rate `qd`, the drive at `a`, rate `ad`.
    #[allow(clippy::too_many_arguments)]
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

    /// The state at joint angle `q` with the drive at `a`.
    fn at(g: &CylinderGeom, law: CylinderLaw, q: f64, qd: f64, a: f64, ad: f64) -> CylinderState {
        g.state(law, g.length(q), g.length(a), q, qd, a, ad)
    }

    fn geom() -> CylinderGeom {
        CylinderGeom {
            pivot: [5.6, 0.0],
            parent_point: [3.2, 1.1],
            child_point: [-0.6, 0.45],
            stiffness: 3.0e7,
            damping: 1.5e5,
        }
    }

    #[test]
    fn length_derivatives_match_finite_differences() {
        let g = geom();
        let h = 1e-5;
        for &q in &[-2.3, -0.7, 0.1, 1.4] {
            let l = g.length(q);
            let lp = g.length(q + h);
            let lm = g.length(q - h);
            assert!((l.d1 - (lp.l - lm.l) / (2.0 * h)).abs() < 1e-8, "L' at {q}");
            assert!((l.d2 - (lp.d1 - lm.d1) / (2.0 * h)).abs() < 1e-7, "L'' at {q}");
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
        let g = geom();
        let (q0, qd, a0, ad) = (-1.0, 0.3, -1.002, -0.2);
        let h = 1e-6;
        for law in [CylinderLaw::Exact, CylinderLaw::Linearized] {
            let s = at(&g, law, q0, qd, a0, ad);
            let u = |t: f64| at(&g, law, q0 + qd * t, qd, a0 + ad * t, ad).spring_energy_j;
            let dudt_law = (u(h) - u(-h)) / (2.0 * h);
            let residual = dudt_law + s.damper_power_w + s.torque_n_m * qd - s.drive_power_w;
            assert!(residual.abs() < 1e-4 * s.damper_power_w.abs().max(1.0), "{law:?}: {residual}");
        }
    }
}
