//! Hydraulic cylinders: length as a function of the joint angle; force, energy and power as Kelvin–Voigt elements (docs/model.md §4) or as oil columns with valves (§9).

use koparka_model::{Cylinder, CylinderLaw, Hydraulic};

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
    /// An oil column's (docs/model.md §9): cap- and rod-side gauge pressures, stroke `s = L − L0`,
    /// and elastic energy `Σ V p²/(2β)`; all zero for a Kelvin–Voigt cylinder.
    pub p_cap_pa: f64,
    pub p_rod_pa: f64,
    pub stroke_m: f64,
    pub oil_energy_j: f64,
}

/// The valves of an oil column, one bit each in a cylinder's valve mode: which branch of its law
/// is in force. Within a step the mode is held fixed, and changed only at an event located inside
/// the step, so that every step integrates a smooth right-hand side (docs/model.md §9).
pub mod valve {
    /// The cap side's relief valve is open (the rod side's is the next bit).
    pub const RELIEF_CAP: u8 = 1;
    pub const RELIEF_ROD: u8 = 2;
    /// The cap side's make-up check valve is open (the rod side's is the next bit).
    pub const MAKEUP_CAP: u8 = 4;
    pub const MAKEUP_ROD: u8 = 8;
    /// Every valve, in the order events name them.
    pub const ALL: [u8; 4] = [RELIEF_CAP, RELIEF_ROD, MAKEUP_CAP, MAKEUP_ROD];

    /// The valve's name in messages and summaries.
    pub fn name(bit: u8) -> &'static str {
        match bit {
            RELIEF_CAP => "cap-side relief",
            RELIEF_ROD => "rod-side relief",
            MAKEUP_CAP => "cap-side make-up",
            _ => "rod-side make-up",
        }
    }
}

/// An oil column folded for the right-hand side (docs/model.md §9): areas, volumes and valve
/// constants, each computed once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OilColumn {
    /// `A`, `a`.
    pub cap_area: f64,
    pub rod_area: f64,
    /// `L0`, `S`.
    pub closed: f64,
    pub stroke: f64,
    /// `V_A0`, `V_B0`.
    pub dead: [f64; 2],
    pub beta: f64,
    pub back_pressure: f64,
    /// Cracking pressures, `+∞` where there is no relief valve.
    pub relief: [f64; 2],
    pub relief_gain: f64,
    pub makeup_gain: f64,
    pub leakage: f64,
    pub friction: f64,
}

/// What an oil column does at one instant: the rod's force, the pressures' rates, and the
/// ledger's oil terms (docs/model.md §9).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct OilState {
    /// `F_rod = p_A A − p_B a − f ṡ`, positive extending.
    pub rod_force_n: f64,
    pub stroke_m: f64,
    /// `Σ V p²/(2β)`.
    pub energy_j: f64,
    /// `[ṗ_A, ṗ_B]`.
    pub dp: [f64; 2],
    /// `Σ V̇ p²/(2β)`: the constant-`β` model's compressibility power.
    pub compress_w: f64,
    /// `p_A Q_A − p_B Q_B`: the metering valve's power.
    pub flow_w: f64,
    /// `Σ p Q_r`, `G_L (p_A − p_B)²`, `−Σ p Q_m`, `f ṡ²`: each ≥ 0 on its branch.
    pub relief_w: f64,
    pub leakage_w: f64,
    pub makeup_w: f64,
    pub friction_w: f64,
}

impl OilColumn {
    pub fn new(h: &Hydraulic) -> Self {
        Self {
            cap_area: h.cap_area_m2(),
            rod_area: h.rod_area_m2(),
            closed: h.closed_length_m,
            stroke: h.stroke_m,
            dead: h.dead_volume_m3,
            beta: h.bulk_modulus_pa,
            back_pressure: h.back_pressure_pa,
            relief: h.relief_pa.unwrap_or([f64::INFINITY; 2]),
            relief_gain: h.relief_gain_m3_per_s_per_pa,
            makeup_gain: h.makeup_gain_m3_per_s_per_pa,
            leakage: h.leakage_m3_per_s_per_pa,
            friction: h.friction_n_s_per_m,
        }
    }

    /// `[V_A, V_B]` at stroke `s`.
    #[inline]
    pub fn volumes(&self, s: f64) -> [f64; 2] {
        [self.dead[0] + self.cap_area * s, self.dead[1] + self.rod_area * (self.stroke - s)]
    }

    /// `K_h = β (A²/V_A + a²/V_B)` and `dK_h/ds = β (a³/V_B² − A³/V_A²)` at stroke `s`.
    #[inline]
    pub fn stiffness(&self, s: f64) -> (f64, f64) {
        let [va, vb] = self.volumes(s);
        let (big, small) = (self.cap_area, self.rod_area);
        let k = self.beta * (big * big / va + small * small / vb);
        let dk = self.beta * (small * small * small / (vb * vb) - big * big * big / (va * va));
        (k, dk)
    }

    /// The column at length `l`, rod rate `ṡ`, commanded rate `ṡ_cmd` (the metering valve passes
    /// `Q_A = A ṡ_cmd` in and `Q_B = a ṡ_cmd` out), pressures `p`, valves `valves` (bits of [`valve`]).
    #[inline(always)]
    pub fn state(&self, l: f64, sdot: f64, sdot_cmd: f64, p: [f64; 2], valves: u8) -> OilState {
        let s = l - self.closed;
        let [va, vb] = self.volumes(s);
        let (big, small) = (self.cap_area, self.rod_area);
        let (qa, qb) = (big * sdot_cmd, small * sdot_cmd);
        let ql = self.leakage * (p[0] - p[1]);
        let open = |bit: u8| valves & bit != 0;
        // Each valve's flow on the branch its mode holds: a branch is held across its own kink
        // until the event that switches it, so the law inside a step stays smooth.
        let relief = |k: usize, bit: u8| if open(bit) { self.relief_gain * (p[k] - self.relief[k]) } else { 0.0 };
        let makeup = |k: usize, bit: u8| if open(bit) { -self.makeup_gain * p[k] } else { 0.0 };
        let (qra, qrb) = (relief(0, valve::RELIEF_CAP), relief(1, valve::RELIEF_ROD));
        let (qma, qmb) = (makeup(0, valve::MAKEUP_CAP), makeup(1, valve::MAKEUP_ROD));
        let dpa = self.beta / va * (qa - big * sdot - qra - ql + qma);
        let dpb = self.beta / vb * (-qb + small * sdot - qrb + ql + qmb);
        let half = 0.5 / self.beta;
        let (pa2, pb2) = (p[0] * p[0], p[1] * p[1]);
        OilState {
            rod_force_n: p[0] * big - p[1] * small - self.friction * sdot,
            stroke_m: s,
            energy_j: (va * pa2 + vb * pb2) * half,
            dp: [dpa, dpb],
            // V̇_A = A ṡ, V̇_B = −a ṡ.
            compress_w: (big * pa2 - small * pb2) * sdot * half,
            flow_w: p[0] * qa - p[1] * qb,
            relief_w: p[0] * qra + p[1] * qrb,
            leakage_w: ql * (p[0] - p[1]),
            makeup_w: -(p[0] * qma + p[1] * qmb),
            friction_w: self.friction * sdot * sdot,
        }
    }

    /// What must stay positive for `bit`'s valve to stay in its branch, in pascals: a closed
    /// relief stays shut below cracking, an open one passes oil above it; a closed make-up valve
    /// stays shut above tank pressure, an open one passes oil below it.
    #[inline]
    pub fn valve_signal(&self, p: [f64; 2], valves: u8, bit: u8) -> f64 {
        let (k, relief) = match bit {
            valve::RELIEF_CAP => (0, true),
            valve::RELIEF_ROD => (1, true),
            valve::MAKEUP_CAP => (0, false),
            _ => (1, false),
        };
        let closed = match relief {
            true => self.relief[k] - p[k],
            false => p[k],
        };
        if valves & bit != 0 { -closed } else { closed }
    }

    /// The branch each valve's own law is in at pressures `p` (a relief open above cracking, a
    /// make-up valve open below tank): the modes at the start.
    pub fn modes_at(&self, p: [f64; 2]) -> u8 {
        valve::ALL.into_iter().filter(|&bit| self.valve_signal(p, 0, bit) < 0.0).fold(0, |m, bit| m | bit)
    }

    /// The start's pressures for a rod force `f` the load needs at rest (docs/model.md §9): the
    /// unloaded chamber at the back pressure, the other balancing it.
    pub fn start_pressures(&self, f: f64) -> [f64; 2] {
        let pb = self.back_pressure;
        if f >= 0.0 { [(f + pb * self.rod_area) / self.cap_area, pb] } else { [pb, (pb * self.cap_area - f) / self.rod_area] }
    }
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
            // A hydraulic law without its oil column is refused by the scene; here it is the exact law.
            CylinderLaw::Exact | CylinderLaw::Hydraulic => (now.l - rest.l, now.d1 * qd - rest.d1 * ad, now.d1, 0.0),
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
            ..Default::default()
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
        Cylinder {
            parent_body: None,
            parent_point_m: a,
            child_point_m: b,
            stiffness_n_per_m: 3.0e7,
            damping_n_s_per_m: 1.5e5,
            law: None,
            hydraulic: None,
        }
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

    fn column() -> OilColumn {
        let h = Hydraulic {
            bore_m: 0.14,
            rod_m: 0.1,
            closed_length_m: 1.5,
            stroke_m: 1.2,
            dead_volume_m3: [1.5e-3, 2.0e-3],
            bulk_modulus_pa: 1.4e9,
            back_pressure_pa: 1e6,
            relief_pa: Some([3.5e7, 3.5e7]),
            relief_gain_m3_per_s_per_pa: 1e-9,
            makeup_gain_m3_per_s_per_pa: 1e-7,
            leakage_m3_per_s_per_pa: 1e-12,
            friction_n_s_per_m: 2e4,
        };
        OilColumn::new(&h)
    }

    #[test]
    fn the_oil_energy_balance_holds_on_every_branch() {
        // d/dt Σ V p²/(2β) = compressibility + flow − (p_A A − p_B a) ṡ − relief − leakage − make-up
        // (docs/model.md §9), with the derivative taken along the column's own rates.
        let o = column();
        let (l, sdot, cmd) = (2.1, 0.05, 0.03);
        for valves in 0..16u8 {
            for p in [[3.6e7, 2e6], [-3e5, 3.6e7], [1.2e7, -2e5]] {
                let st = o.state(l, sdot, cmd, p, valves);
                let h = 1e-7;
                let e = |t: f64| o.state(l + sdot * t, sdot, cmd, [p[0] + st.dp[0] * t, p[1] + st.dp[1] * t], valves).energy_j;
                let de = (e(h) - e(-h)) / (2.0 * h);
                let to_rod = (p[0] * o.cap_area - p[1] * o.rod_area) * sdot;
                let rhs = st.compress_w + st.flow_w - to_rod - st.relief_w - st.leakage_w - st.makeup_w;
                assert!((de - rhs).abs() < 1e-6 * rhs.abs().max(1.0), "valves {valves:04b}, p {p:?}: {de} vs {rhs}");
            }
        }
    }

    #[test]
    fn the_oil_column_is_stiffest_at_its_ends_and_softest_where_the_spec_says() {
        let o = column();
        let h = Hydraulic {
            bore_m: 0.14,
            rod_m: 0.1,
            closed_length_m: 1.5,
            stroke_m: 1.2,
            dead_volume_m3: [1.5e-3, 2.0e-3],
            bulk_modulus_pa: 1.4e9,
            back_pressure_pa: 1e6,
            relief_pa: None,
            relief_gain_m3_per_s_per_pa: 0.0,
            makeup_gain_m3_per_s_per_pa: 0.0,
            leakage_m3_per_s_per_pa: 0.0,
            friction_n_s_per_m: 0.0,
        };
        let s_min = h.softest_stroke_m();
        assert!(s_min > 0.0 && s_min < 1.2, "{s_min}");
        let [va, vb] = o.volumes(s_min);
        assert!((va / vb - (o.cap_area / o.rod_area).powf(1.5)).abs() < 1e-12);
        assert!(o.stiffness(s_min).1.abs() < 1e-6 * o.stiffness(s_min).0);
        assert!(o.stiffness(0.0).0 > o.stiffness(s_min).0 && o.stiffness(1.2).0 > o.stiffness(s_min).0);
        assert_eq!(o.stiffness(0.7).0, h.stiffness_n_per_m(0.7));
        let d = 1e-6;
        let slope = (o.stiffness(0.7 + d).0 - o.stiffness(0.7 - d).0) / (2.0 * d);
        assert!((slope - o.stiffness(0.7).1).abs() < 1e-6 * slope.abs());
    }

    #[test]
    fn valve_signals_turn_negative_where_each_valve_changes_branch() {
        let o = column();
        assert_eq!(o.modes_at([1e7, 1e6]), 0);
        assert_eq!(o.modes_at([3.6e7, -1.0]), valve::RELIEF_CAP | valve::MAKEUP_ROD);
        assert!(o.valve_signal([3.6e7, 0.0], valve::RELIEF_CAP, valve::RELIEF_CAP) > 0.0);
        assert!(o.valve_signal([3.4e7, 0.0], valve::RELIEF_CAP, valve::RELIEF_CAP) < 0.0);
        // The start holds a load on the cap side, or pulls on the rod side, the other chamber at p_back.
        let p = o.start_pressures(2e5);
        assert!((p[0] * o.cap_area - p[1] * o.rod_area - 2e5).abs() < 1e-6 && p[1] == 1e6);
        let p = o.start_pressures(-2e5);
        assert!((p[0] * o.cap_area - p[1] * o.rod_area + 2e5).abs() < 1e-6 && p[0] == 1e6);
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
