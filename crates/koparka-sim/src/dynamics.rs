//! Equations of motion `M q̈ + h = Q_cyl + Q_contact`, solved through a factor of the mass matrix, with holding contacts as unilateral constraints.

use super::chain::sin_cos_near;
use super::cylinder::{CylinderGeom, CylinderState, Length, OilColumn, OilState};
use super::factor::Factor;
use super::mechanism::Mechanism;
use super::{Vector, dot3};
use crate::collision::{EdgeContact, EdgePlace};
use koparka_model::{CHASSIS_BODY, CylinderLaw, DriveProfile, Machine, SupportLaw, TorsionSpring};

/// The undercarriage's four supports (docs/model.md §8).
pub const SUPPORTS: usize = 4;

/// The supports of an undercarriage: points on the chassis body and their law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Supports {
    /// In the chassis body's frame (origin O1).
    pub points: [[f64; 3]; SUPPORTS],
    pub law: SupportLaw,
}

/// Whether each support is pressing: the law's branch in force. Within a step it is held fixed,
/// and changed only at an event located inside the step, so that every step integrates a smooth
/// right-hand side.
pub type SupportModes = [bool; SUPPORTS];

/// One support at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SupportState {
    /// Height of the support point above the ground, and its rate.
    pub height_m: f64,
    pub height_rate_m_per_s: f64,
    /// The force it presses up with (the branch of its mode).
    pub force_n: f64,
    /// `−c y − d ẏ`: the pressing branch's force, whatever the mode (its sign decides lift-off and touch-down).
    pub pressing_n: f64,
}

impl Supports {
    /// Each support's state at `k` (rates `qd`) in `modes`, and the generalized force, spring energy
    /// `½ c min(y, 0)²` and loss rate `−f ẏ − d/dt(½ c min(y, 0)²)` of them all (≥ 0 in either branch:
    /// the damper's `d ẏ²` while pressing, the spring's energy that a lifted support lets go).
    /// `modes` `None`: the law's own branch, `f = max(0, −c y − d ẏ)` below the ground.
    #[inline(always)]
    pub fn forces<const N: usize, M: Mechanism<N>>(
        &self,
        mech: &M,
        k: &M::Kin,
        qd: &Vector<N>,
        modes: Option<&SupportModes>,
    ) -> ([SupportState; SUPPORTS], Vector<N>, f64, f64) {
        let (c, d) = (self.law.stiffness_n_per_m, self.law.damping_n_s_per_m);
        let mut out = [SupportState::default(); SUPPORTS];
        let mut force = Vector::<N>::zeros();
        let (mut energy, mut loss) = (0.0, 0.0);
        // Only the chassis's own joint and its ancestors (lower indices) move it: the rest of each row is zero.
        let moving = (CHASSIS_BODY + 1).min(N);
        for (s, point) in self.points.iter().enumerate() {
            let (y, jac) = mech.body_height(k, CHASSIS_BODY, *point);
            let yd = (0..moving).map(|j| jac[j] * qd[j]).sum::<f64>();
            let pressing = -c * y - d * yd;
            let pressed = match modes {
                Some(m) => m[s],
                None => y < 0.0 && pressing > 0.0,
            };
            let f = if pressed { pressing } else { 0.0 };
            for j in 0..moving {
                force[j] += jac[j] * f;
            }
            let sunk = y.min(0.0);
            energy += 0.5 * c * sunk * sunk;
            loss += -f * yd - c * sunk * yd;
            out[s] = SupportState { height_m: y, height_rate_m_per_s: yd, force_n: f, pressing_n: pressing };
        }
        (out, force, energy, loss)
    }
}

/// The whole machine's mass centre and its margin to each tipping line of the support polygon,
/// in [`crate::stability::LINES`] order (docs/model.md §10); all zero on a fixed chassis.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stability {
    pub margins_m: [f64; SUPPORTS],
    pub mass_centre_m: [f64; 3],
}

/// At most this many contacts hold at once: two normals span every constraint an edge held at
/// one point of its axis has in the plane of motion.
pub const MAX_HOLDS: usize = 2;

/// A contact that holds (plastic, `v_n = 0`) until it would pull.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hold {
    pub obstacle: usize,
    /// Unit contact normal, obstacle towards edge (3D).
    pub normal: [f64; 3],
    /// Gap and the held point of the edge's axis when the normal was last taken from the
    /// collision layer; within a step the gap is `gap0 + n·(p − p0)`, `p` that point now.
    pub gap0: f64,
    pub point0: [f64; 3],
    /// Where the held point lies on the edge's axis: its distance from K along the axis.
    pub along_m: f64,
    /// The point on the obstacle's surface (world).
    pub point: [f64; 3],
}

impl Hold {
    /// The hold of `obstacle` at contact `c` with the edge at `edge`: the held point is the point
    /// of the edge's axis the contact is measured from (the surface point plus the gap along the normal).
    pub fn at(obstacle: usize, c: &EdgeContact, edge: &EdgePlace) -> Self {
        let point0: [f64; 3] = std::array::from_fn(|i| c.point[i] + c.gap_m * c.normal[i]);
        let k = edge.middle_m;
        let along_m = dot3([point0[0] - k[0], point0[1] - k[1], point0[2] - k[2]], edge.axis);
        Self { obstacle, normal: c.normal, gap0: c.gap_m, point0: edge.point_along(along_m), along_m, point: c.point }
    }

    /// The held point of the edge's axis with the edge at `edge` (K) along `axis`.
    pub fn held_point(&self, edge: [f64; 3], axis: [f64; 3]) -> [f64; 3] {
        std::array::from_fn(|i| edge[i] + self.along_m * axis[i])
    }

    pub fn gap(&self, edge: [f64; 3], axis: [f64; 3]) -> f64 {
        let p = self.held_point(edge, axis);
        self.gap0 + dot3(self.normal, [p[0] - self.point0[0], p[1] - self.point0[1], p[2] - self.point0[2]])
    }
}

/// The integrated state: configuration, velocities, the energy ledger's running integrals, and
/// the oil columns' pressures with their own integrals (docs/model.md §9; all zero, and not
/// integrated, on a machine without one).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State<const N: usize> {
    pub q: Vector<N>,
    pub qd: Vector<N>,
    pub work: Work,
    pub oil: Oil<N>,
}

/// The oil columns' integrated state, per coordinate (a link's cylinder on the link's
/// coordinate; zero where none is hydraulic): the two gauge pressures, and the ledger's oil
/// integrals (docs/model.md §9). Its time derivative has the same shape, the pressures' rates in
/// the pressures' places and powers in the integrals'.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Oil<const N: usize> {
    /// `p_A`, `p_B`.
    pub p_cap: Vector<N>,
    pub p_rod: Vector<N>,
    /// `∫ Σ p Q_r dt`, per cylinder (the summary and the sweeps name it per link).
    pub relief_j: Vector<N>,
    /// `∫ (p_A Q_A − p_B Q_B) dt`, the metering valves' work.
    pub flow_j: f64,
    /// `∫ Σ V̇ p²/(2β) dt`, work the constant-`β` model puts in.
    pub compress_j: f64,
    /// `∫ G_L (p_A − p_B)² dt`, `−∫ Σ p Q_m dt`, `∫ f ṡ² dt`.
    pub leakage_j: f64,
    pub makeup_j: f64,
    pub friction_j: f64,
}

impl<const N: usize> Default for Oil<N> {
    fn default() -> Self {
        let z = Vector::<N>::zeros();
        Self { p_cap: z, p_rod: z, relief_j: z, flow_j: 0.0, compress_j: 0.0, leakage_j: 0.0, makeup_j: 0.0, friction_j: 0.0 }
    }
}

impl<const N: usize> Oil<N> {
    /// `self + h · rate`.
    #[inline]
    pub fn axpy(&self, h: f64, r: &Oil<N>) -> Self {
        Self {
            p_cap: self.p_cap + r.p_cap * h,
            p_rod: self.p_rod + r.p_rod * h,
            relief_j: self.relief_j + r.relief_j * h,
            flow_j: self.flow_j + h * r.flow_j,
            compress_j: self.compress_j + h * r.compress_j,
            leakage_j: self.leakage_j + h * r.leakage_j,
            makeup_j: self.makeup_j + h * r.makeup_j,
            friction_j: self.friction_j + h * r.friction_j,
        }
    }

    /// The RK4 weighted sum of four stage rates over a step `h`.
    #[inline]
    pub fn rk4(&self, h: f64, k: [&Oil<N>; 4]) -> Self {
        let v = |f: fn(&Oil<N>) -> Vector<N>| (f(k[0]) + (f(k[1]) + f(k[2])) * 2.0 + f(k[3])) * (h / 6.0);
        let w = |f: fn(&Oil<N>) -> f64| (f(k[0]) + 2.0 * (f(k[1]) + f(k[2])) + f(k[3])) * (h / 6.0);
        Self {
            p_cap: self.p_cap + v(|r| r.p_cap),
            p_rod: self.p_rod + v(|r| r.p_rod),
            relief_j: self.relief_j + v(|r| r.relief_j),
            flow_j: self.flow_j + w(|r| r.flow_j),
            compress_j: self.compress_j + w(|r| r.compress_j),
            leakage_j: self.leakage_j + w(|r| r.leakage_j),
            makeup_j: self.makeup_j + w(|r| r.makeup_j),
            friction_j: self.friction_j + w(|r| r.friction_j),
        }
    }

    pub fn is_finite(&self) -> bool {
        (self.p_cap.sum()
            + self.p_rod.sum()
            + self.relief_j.sum()
            + self.flow_j
            + self.compress_j
            + self.leakage_j
            + self.makeup_j
            + self.friction_j)
            .is_finite()
    }

    /// Coordinate `i`'s column's part of a rate: its pressures' rates and its powers, added in.
    #[inline(always)]
    fn add(&mut self, i: usize, o: &OilState) {
        self.p_cap[i] = o.dp[0];
        self.p_rod[i] = o.dp[1];
        self.relief_j[i] = o.relief_w;
        self.flow_j += o.flow_w;
        self.compress_j += o.compress_w;
        self.leakage_j += o.leakage_w;
        self.makeup_j += o.makeup_w;
        self.friction_j += o.friction_w;
    }
}

/// The energy ledger's running integrals (docs/model.md §5).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Work {
    /// ∫ damper power: dissipated in the cylinders' dampers.
    pub damper_j: f64,
    /// ∫ drive power: put in by the drive.
    pub drive_j: f64,
    /// ∫ power of the holding-contact forces (zero but for constraint drift).
    pub contact_j: f64,
    /// ∫ the supports' loss rate: their dampers', and spring energy a lifting support lets go.
    pub support_j: f64,
}

impl Work {
    /// `self + h · rate`.
    #[inline]
    pub fn axpy(&self, h: f64, rate: &Work) -> Self {
        Self {
            damper_j: self.damper_j + h * rate.damper_j,
            drive_j: self.drive_j + h * rate.drive_j,
            contact_j: self.contact_j + h * rate.contact_j,
            support_j: self.support_j + h * rate.support_j,
        }
    }

    /// The RK4 weighted sum of four stage rates over a step `h`.
    #[inline]
    pub fn rk4(&self, h: f64, k: [&Work; 4]) -> Self {
        let w = |f: fn(&Work) -> f64| (f(k[0]) + 2.0 * (f(k[1]) + f(k[2])) + f(k[3])) * (h / 6.0);
        Self {
            damper_j: self.damper_j + w(|r| r.damper_j),
            drive_j: self.drive_j + w(|r| r.drive_j),
            contact_j: self.contact_j + w(|r| r.contact_j),
            support_j: self.support_j + w(|r| r.support_j),
        }
    }

    pub fn is_finite(&self) -> bool {
        (self.damper_j + self.drive_j + self.contact_j + self.support_j).is_finite()
    }
}

impl<const N: usize> State<N> {
    /// `self + h · d`; the oil's part only where `oil` (a machine with an oil column), since
    /// elsewhere it is zero and stays so.
    #[inline]
    pub fn axpy(&self, h: f64, d: &Rates<N>, oil: bool) -> Self {
        Self {
            q: self.q + d.qd * h,
            qd: self.qd + d.qdd * h,
            work: self.work.axpy(h, &d.work_rate),
            oil: if oil { self.oil.axpy(h, &d.oil) } else { self.oil },
        }
    }
}

/// The time derivative of the integrated state.
#[derive(Clone, Copy, Debug)]
pub struct Rates<const N: usize> {
    pub qd: Vector<N>,
    pub qdd: Vector<N>,
    pub work_rate: Work,
    pub oil: Oil<N>,
}

/// The branches in force of the laws with kinks: the supports' (pressing or lifted) and each oil
/// column's valves (bits of [`crate::cylinder::valve`], per coordinate). Held fixed within a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Modes<const N: usize> {
    pub supports: SupportModes,
    pub valves: [u8; N],
}

impl<const N: usize> Default for Modes<N> {
    fn default() -> Self {
        Self { supports: [false; SUPPORTS], valves: [0; N] }
    }
}

/// Everything the right-hand side computes at one instant.
#[derive(Clone, Copy, Debug)]
pub struct Derivative<const N: usize, K> {
    pub rates: Rates<N>,
    /// Normal force of each hold (≥ 0), in the order of the holds given.
    pub lambda: [f64; MAX_HOLDS],
    /// The hold would need to pull to stay closed: it must be released.
    pub pulling: [bool; MAX_HOLDS],
    pub cylinders: [CylinderState; N],
    /// The supports' states (all zero without an undercarriage), and their spring energy.
    pub supports: [SupportState; SUPPORTS],
    pub support_energy_j: f64,
    /// The margins to tipping (taken by [`System::derivative`], not by the inner stages' [`System::rates`]).
    pub stability: Stability,
    pub kin: K,
    pub kinetic_j: f64,
    /// The drive the derivative was taken with.
    pub drive: DriveState<N>,
}

/// Why the right-hand side could not be evaluated.
#[derive(Clone, Debug, PartialEq)]
pub enum DynamicsError {
    /// The mass matrix lost positive definiteness (only non-finite input does that).
    MassMatrix,
    /// A cylinder's length reached zero.
    CylinderCollapsed { link: usize },
}

/// The drive at one instant, with what the cylinders need of it.
#[derive(Clone, Copy, Debug)]
pub struct DriveState<const N: usize> {
    pub a: Vector<N>,
    pub ad: Vector<N>,
    /// `(sin a_i, cos a_i)`.
    pub sc: [(f64, f64); N],
    /// Each cylinder's rest length `L(a)` and its derivatives.
    pub rest: [Length; N],
    /// For a cylinder across several joints: its rest length `L(a)` and the rate the drive moves
    /// it at, `∇L(a)·ȧ` (taken here once per drive state, not in every evaluation: it needs the
    /// whole tree's kinematics at the working angles).
    pub span_rest: [(f64, f64); N],
}

/// What holds a joint at its working angle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Actuator {
    /// A cylinder across the joint, by the law given (the scene's, or linearized for a cylinder
    /// replaced by its equivalent torsion spring).
    Cylinder { geom: CylinderGeom, law: CylinderLaw },
    /// A torsion spring and damper on the deflection `φ = q − a`.
    Torsion { stiffness: f64, damping: f64 },
    /// A cylinder from a body nearer the root than the link's parent (the world for `None`) to
    /// the link, across several joints: its length from its ends' world positions, the exact law.
    Spanning(Span),
    /// An oil column across the joint (docs/model.md §9): its pressures are part of the state.
    Hydraulic { geom: CylinderGeom, oil: OilColumn },
    /// An oil column across several joints.
    HydraulicSpan(Span, OilColumn),
    /// An oil column replaced by its equivalent torsion spring at the working angle (docs/model.md
    /// §8, §9): the linearized law with `K = K_h(s(a))` and the rod's friction as its damper.
    OilSpring { geom: CylinderGeom, oil: OilColumn },
}

impl Actuator {
    /// Whether it is a cylinder (with a length that must not reach zero).
    pub fn has_length(&self) -> bool {
        !matches!(self, Actuator::Torsion { .. })
    }
}

/// A cylinder across several joints: `L(q) = |p_b(q) − p_a(q)|`, rest length `L(a)` with every
/// joint at its working angle (only the joints between its ends move it), `∂L/∂q_j = u·(J_b − J_a)_j`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Span {
    pub parent_body: Option<usize>,
    pub parent_point: [f64; 3],
    pub child_body: usize,
    pub child_point: [f64; 3],
    pub stiffness: f64,
    pub damping: f64,
}

impl Span {
    /// Length and its gradient over the coordinates at configuration `k`.
    fn length<const N: usize, M: Mechanism<N>>(&self, mech: &M, k: &M::Kin) -> (f64, Vector<N>) {
        let b = mech.body_point(k, self.child_body, self.child_point);
        let (a, ja) = match self.parent_body {
            Some(p) => {
                let a = mech.body_point(k, p, self.parent_point);
                (a, mech.body_jacobian(k, p, a))
            }
            None => (self.parent_point, [[0.0; 3]; N]),
        };
        let jb = mech.body_jacobian(k, self.child_body, b);
        let r = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let l = dot3(r, r).sqrt();
        let u = r.map(|x| x / l);
        (l, Vector::<N>::from_fn(|j, _| dot3(u, [jb[j][0] - ja[j][0], jb[j][1] - ja[j][1], jb[j][2] - ja[j][2]])))
    }
}

/// Each coordinate's actuator: a link's across its own joint, placed from the tree (`None` for a
/// free hinge and for the undercarriage's coordinates, which the supports hold).
pub fn actuators<const N: usize>(machine: &Machine) -> [Option<Actuator>; N] {
    let bodies = machine.tree.bodies();
    std::array::from_fn(|coordinate| {
        let i = coordinate.checked_sub(machine.base_dof())?;
        let (link, body) = (machine.links.get(i)?, bodies.get(coordinate)?);
        let t = body.placement.translation.vector;
        let axis = body.axis.into_inner();
        // The first end in its body's frame: the chassis's ends are given in the linkage's frame.
        let anchor = machine.cylinder_anchor(i);
        let geom = link.cylinder.as_ref().zip(anchor).map(|(c, (_, point))| {
            let c = koparka_model::Cylinder { parent_point_m: point, ..*c };
            CylinderGeom::new(&c, [t.x, t.y, t.z], &body.placement.rotation.to_rotation_matrix(), [axis.x, axis.y, axis.z])
        });
        let oil = machine.hydraulic(i).map(OilColumn::new);
        if let (true, Some(c), Some((parent_body, parent_point))) = (machine.cylinder_spans(i), link.cylinder, anchor) {
            let span = Span {
                parent_body,
                parent_point,
                child_body: coordinate,
                child_point: c.child_point_m,
                stiffness: c.stiffness_n_per_m,
                damping: c.damping_n_s_per_m,
            };
            return Some(match oil {
                Some(oil) => Actuator::HydraulicSpan(span, oil),
                None => Actuator::Spanning(span),
            });
        }
        let law = machine.cylinder_law_of(i).unwrap_or_default();
        match (link.torsion_spring, geom, oil) {
            (Some(TorsionSpring::Constant { stiffness_n_m_per_rad, damping_n_m_s_per_rad }), _, _) => {
                Some(Actuator::Torsion { stiffness: stiffness_n_m_per_rad, damping: damping_n_m_s_per_rad })
            }
            // `K_h L'(a)² φ`, `f L'(a)² φ̇` at the working angle's stroke (docs/model.md §8, §9).
            (Some(TorsionSpring::FromCylinder), Some(geom), Some(oil)) => Some(Actuator::OilSpring { geom, oil }),
            // `K L'(a)² φ`, `C L'(a)² φ̇`: exactly the linearized cylinder's torque (docs/model.md §4, §8).
            (Some(TorsionSpring::FromCylinder), Some(geom), None) => Some(Actuator::Cylinder { geom, law: CylinderLaw::Linearized }),
            (_, Some(geom), Some(oil)) => Some(Actuator::Hydraulic { geom, oil }),
            (_, Some(geom), None) => Some(Actuator::Cylinder { geom, law }),
            (_, None, _) => None,
        }
    })
}

/// The coordinates an oil column holds at the start (docs/model.md §9): its own link's, and for a
/// column across several joints every joint between its two ends.
pub fn oil_held<const N: usize>(machine: &Machine, actuators: &[Option<Actuator>; N]) -> [bool; N] {
    let mut held = [false; N];
    let bodies = machine.tree.bodies();
    for (c, a) in actuators.iter().enumerate() {
        match a {
            Some(Actuator::Hydraulic { .. }) => held[c] = true,
            Some(Actuator::HydraulicSpan(span, _)) => {
                // From the link's body up the tree to the body its first end is on.
                let mut body = Some(c);
                while let Some(b) = body.filter(|&b| Some(b) != span.parent_body && b < N) {
                    held[b] = true;
                    body = bodies.get(b).and_then(|x| x.parent);
                }
            }
            _ => {}
        }
    }
    held
}

/// The machine with its drive and cylinders: the ODE right-hand side.
#[derive(Clone, Debug)]
pub struct System<const N: usize, M> {
    pub mech: M,
    pub actuators: [Option<Actuator>; N],
    /// The undercarriage's supports, if the machine stands on one.
    pub supports: Option<Supports>,
    /// One profile per coordinate (the undercarriage's are still at 0: their deflection is the coordinate).
    pub drive: Vec<DriveProfile>,
    /// The drive's one state when no working angle moves (no drive, or every rate zero), taken
    /// once: two drive states a step were a twentieth of the six-coordinate machine's step.
    pub still: Option<DriveState<N>>,
    /// `(a(0), ȧ)` when every working angle moves at a constant rate (a profile of at most one
    /// keyframe, the bundled scenes' kind): `a(t) = a(0) + ȧ t`, the same sum each profile
    /// computes, without a walk over the profiles at every drive state.
    pub steady: Option<(Vector<N>, Vector<N>)>,
    /// Natural frequency of the constraint-drift correction for holding contacts.
    pub hold_stiffness_rad_per_s: f64,
    /// Whether any actuator is an oil column whose pressures are state: only then is the oil's
    /// part of the state integrated.
    pub hydraulic: bool,
    /// The coordinates the oil columns hold at the start ([`oil_held`]).
    pub held: [bool; N],
}

impl<const N: usize, M: Mechanism<N>> System<N, M> {
    /// Working angles, their rates and the cylinders' rest lengths at time `t`, taking the
    /// trigonometry from the drive at a nearby instant where it can.
    #[inline(always)]
    pub fn drive_state(&self, t: f64, near: Option<&DriveState<N>>) -> DriveState<N> {
        if let Some(still) = &self.still {
            return *still;
        }
        let (a, ad) = match &self.steady {
            Some((a0, rate)) => (a0 + rate * t, *rate),
            None => (Vector::<N>::from_fn(|i, _| self.drive[i].angle(t)), Vector::<N>::from_fn(|i, _| self.drive[i].rate(t))),
        };
        self.drive_at(a, ad, near)
    }

    /// The drive frozen at working angles `a`: no motion.
    pub fn held_at(&self, a: &Vector<N>) -> DriveState<N> {
        self.drive_at(*a, Vector::<N>::zeros(), None)
    }

    #[inline(always)]
    fn drive_at(&self, a: Vector<N>, ad: Vector<N>, near: Option<&DriveState<N>>) -> DriveState<N> {
        let mut d = DriveState { a, ad, sc: [(0.0, 1.0); N], rest: [Length::default(); N], span_rest: [(0.0, 0.0); N] };
        let mut rest: Option<M::Kin> = None;
        for i in 0..N {
            d.sc[i] = sin_cos_near(a[i], near.map(|n| (n.a[i], n.sc[i])));
            match &self.actuators[i] {
                // L''(a) only where the linearized law's stiffness reads it.
                Some(Actuator::Cylinder { geom, law: CylinderLaw::Linearized }) => d.rest[i] = geom.length_trig(d.sc[i].0, d.sc[i].1),
                Some(Actuator::Cylinder { geom, law: CylinderLaw::Exact | CylinderLaw::Hydraulic } | Actuator::Hydraulic { geom, .. }) => {
                    d.rest[i] = geom.length_d1(d.sc[i].0, d.sc[i].1)
                }
                Some(Actuator::OilSpring { geom, .. }) => d.rest[i] = geom.length_trig(d.sc[i].0, d.sc[i].1),
                Some(Actuator::Spanning(span) | Actuator::HydraulicSpan(span, _)) => {
                    let rest = rest.get_or_insert_with(|| self.mech.kinematics(&a));
                    let (l0, g0) = span.length(&self.mech, rest);
                    d.span_rest[i] = (l0, g0.dot(&ad));
                }
                Some(Actuator::Torsion { .. }) | None => {}
            }
        }
        d
    }

    /// Every actuator's state at configuration `k` (rates `qd`) with the drive at `drive` and
    /// the oil at `oil` with its valves in `valves`, the generalized force they put on the joints
    /// together, and the oil's rates; a free hinge gives all zero, a torsion spring its torque,
    /// energy and powers (no length or force). Inlined into every evaluation: an inner stage uses
    /// three of its outputs, and the rest is then never computed.
    #[inline(always)]
    pub fn actuator_forces(
        &self,
        k: &M::Kin,
        q: &Vector<N>,
        qd: &Vector<N>,
        drive: &DriveState<N>,
        oil: &Oil<N>,
        valves: &[u8; N],
    ) -> ([CylinderState; N], Vector<N>, Oil<N>) {
        // Loops rather than `array::from_fn`, whose per-element closure calls were not inlined here.
        let mut out = [CylinderState::default(); N];
        let mut force = Vector::<N>::zeros();
        let mut rates = Oil::<N>::default();
        for i in 0..N {
            match &self.actuators[i] {
                Some(Actuator::Cylinder { geom, law }) => {
                    let (s, co) = self.mech.joint_sin_cos(k, i);
                    // L''(q) is read by neither law.
                    let now = geom.length_d1(s, co);
                    out[i] = geom.state(*law, now, drive.rest[i], q[i], qd[i], drive.a[i], drive.ad[i]);
                    force[i] += out[i].torque_n_m;
                }
                Some(Actuator::Torsion { stiffness, damping }) => {
                    let (stiffness, damping) = (*stiffness, *damping);
                    let (phi, phidot) = (q[i] - drive.a[i], qd[i] - drive.ad[i]);
                    let torque = -stiffness * phi - damping * phidot;
                    out[i] = CylinderState {
                        torque_n_m: torque,
                        spring_energy_j: 0.5 * stiffness * phi * phi,
                        damper_power_w: damping * phidot * phidot,
                        // The spring's rest angle moves with the drive: what it pushes through ȧ.
                        drive_power_w: torque * drive.ad[i],
                        ..Default::default()
                    };
                    force[i] += torque;
                }
                Some(Actuator::Spanning(span)) => {
                    let (l, g) = span.length(&self.mech, k);
                    let (l0, rest_rate) = drive.span_rest[i];
                    let delta = l - l0;
                    let delta_rate = g.dot(qd) - rest_rate;
                    let f = span.stiffness * delta + span.damping * delta_rate;
                    force -= g * f;
                    out[i] = CylinderState {
                        length_m: l,
                        delta_m: delta,
                        delta_rate_m_per_s: delta_rate,
                        force_n: f,
                        torque_n_m: -f * g[i],
                        spring_energy_j: 0.5 * span.stiffness * delta * delta,
                        damper_power_w: span.damping * delta_rate * delta_rate,
                        drive_power_w: -f * rest_rate,
                        ..Default::default()
                    };
                }
                Some(Actuator::Hydraulic { geom, oil: column }) => {
                    let (s, co) = self.mech.joint_sin_cos(k, i);
                    let (now, rest) = (geom.length_d1(s, co), drive.rest[i]);
                    let (sdot, cmd) = (now.d1 * qd[i], rest.d1 * drive.ad[i]);
                    let o = column.state(now.l, sdot, cmd, [oil.p_cap[i], oil.p_rod[i]], valves[i]);
                    let torque = o.rod_force_n * now.d1;
                    force[i] += torque;
                    rates.add(i, &o);
                    out[i] = oil_cylinder(&o, now.l, now.l - rest.l, sdot - cmd, torque, [oil.p_cap[i], oil.p_rod[i]]);
                }
                Some(Actuator::HydraulicSpan(span, column)) => {
                    let (l, g) = span.length(&self.mech, k);
                    let (l0, cmd) = drive.span_rest[i];
                    let sdot = g.dot(qd);
                    let o = column.state(l, sdot, cmd, [oil.p_cap[i], oil.p_rod[i]], valves[i]);
                    force += g * o.rod_force_n;
                    rates.add(i, &o);
                    out[i] = oil_cylinder(&o, l, l - l0, sdot - cmd, o.rod_force_n * g[i], [oil.p_cap[i], oil.p_rod[i]]);
                }
                Some(Actuator::OilSpring { geom, oil: column }) => {
                    let (s, co) = self.mech.joint_sin_cos(k, i);
                    let (now, rest) = (geom.length_d1(s, co), drive.rest[i]);
                    let (stiffness, slope) = column.stiffness(rest.l - column.closed);
                    let damping = column.friction;
                    let (phi, ad) = (q[i] - drive.a[i], drive.ad[i]);
                    let delta = rest.d1 * phi;
                    let delta_rate = rest.d1 * (qd[i] - ad);
                    let f = stiffness * delta + damping * delta_rate;
                    // As the linearized law's (docs/model.md §4), and the spring's own change with
                    // the stroke, ½ (dK_h/ds) L'(a) ȧ δ², which is the drive's work too.
                    let extra = stiffness * delta * rest.d2 * ad * phi + 0.5 * slope * rest.d1 * ad * delta * delta;
                    out[i] = CylinderState {
                        length_m: now.l,
                        delta_m: delta,
                        delta_rate_m_per_s: delta_rate,
                        force_n: f,
                        torque_n_m: -f * rest.d1,
                        spring_energy_j: 0.5 * stiffness * delta * delta,
                        damper_power_w: damping * delta_rate * delta_rate,
                        drive_power_w: -f * rest.d1 * ad + extra,
                        stroke_m: now.l - column.closed,
                        ..Default::default()
                    };
                    force[i] += out[i].torque_n_m;
                }
                None => {}
            }
        }
        (out, force, rates)
    }

    /// The length of coordinate `i`'s oil column at configuration `k` (0 where there is none).
    pub fn oil_length(&self, k: &M::Kin, i: usize) -> f64 {
        match &self.actuators[i] {
            Some(Actuator::Hydraulic { geom, .. }) => {
                let (s, co) = self.mech.joint_sin_cos(k, i);
                geom.length_d1(s, co).l
            }
            Some(Actuator::HydraulicSpan(span, _)) => span.length(&self.mech, k).0,
            _ => 0.0,
        }
    }

    /// Coordinate `i`'s oil column, if its pressures are state.
    pub fn oil_column(&self, i: usize) -> Option<&OilColumn> {
        match &self.actuators[i] {
            Some(Actuator::Hydraulic { oil, .. } | Actuator::HydraulicSpan(_, oil)) => Some(oil),
            _ => None,
        }
    }

    /// The gradient `∂L/∂q` of coordinate `i`'s oil column at configuration `k` (zero where there is none).
    pub fn oil_gradient(&self, k: &M::Kin, i: usize) -> Vector<N> {
        match &self.actuators[i] {
            Some(Actuator::Hydraulic { geom, .. }) => {
                let (s, co) = self.mech.joint_sin_cos(k, i);
                let mut g = Vector::<N>::zeros();
                g[i] = geom.length_d1(s, co).d1;
                g
            }
            Some(Actuator::HydraulicSpan(span, _)) => span.length(&self.mech, k).1,
            _ => Vector::<N>::zeros(),
        }
    }

    /// The full right-hand side, with the forces, kinematics and energies an observer reads; the
    /// trigonometry from the nearby configuration `near` where it can (exact to round-off either way).
    #[inline(always)]
    pub fn derivative(
        &self,
        drive: &DriveState<N>,
        y: &State<N>,
        holds: &[Hold],
        modes: &Modes<N>,
        near: Option<&M::Kin>,
    ) -> Result<Derivative<N, M::Kin>, DynamicsError> {
        let mut d = self.evaluate(drive, y, holds, modes, near)?;
        if self.supports.is_some() {
            d.stability = self.stability(&d.kin);
        }
        Ok(d)
    }

    /// The mass centre and its margins to the tipping lines at configuration `k`: the support
    /// polygon is the ground projection of the four support points where they are now, turned
    /// with the undercarriage (docs/model.md §10); zero without supports.
    pub fn stability(&self, k: &M::Kin) -> Stability {
        let Some(s) = &self.supports else {
            return Stability::default();
        };
        let centre = self.mech.mass_centre(k);
        let points = s.points.map(|p| self.mech.body_point(k, CHASSIS_BODY, p));
        Stability { margins_m: crate::stability::margins(&points, centre), mass_centre_m: centre }
    }

    /// The rates alone, for the inner stages of a step, with the trigonometry taken from the
    /// step's start `near`: inlined, so nothing else is stored.
    #[inline(always)]
    pub fn rates(
        &self,
        drive: &DriveState<N>,
        y: &State<N>,
        holds: &[Hold],
        modes: &Modes<N>,
        near: &M::Kin,
    ) -> Result<Rates<N>, DynamicsError> {
        self.evaluate(drive, y, holds, modes, Some(near)).map(|d| d.rates)
    }

    #[inline(always)]
    fn evaluate(
        &self,
        drive: &DriveState<N>,
        y: &State<N>,
        holds: &[Hold],
        modes: &Modes<N>,
        near: Option<&M::Kin>,
    ) -> Result<Derivative<N, M::Kin>, DynamicsError> {
        let mech = &self.mech;
        let kin = mech.kinematics_near(&y.q, near);
        let (cylinders, actuated, oil) = self.actuator_forces(&kin, &y.q, &y.qd, drive, &y.oil, &modes.valves);
        let mut force = actuated - mech.bias(&kin, &y.qd);
        let (mut supports, mut support_energy_j, mut support_loss) = ([SupportState::default(); SUPPORTS], 0.0, 0.0);
        if let Some(s) = &self.supports {
            let pushed;
            (supports, pushed, support_energy_j, support_loss) = s.forces(mech, &kin, &y.qd, Some(&modes.supports));
            force += pushed;
        }
        let mut damper = 0.0;
        let mut drive_power = 0.0;
        for (i, c) in cylinders.iter().enumerate() {
            // The length first: a cylinder's is in hand, and its kind is read only where it is short (or a torsion spring's zero).
            if !(c.length_m > 1e-9) && self.actuators[i].as_ref().is_some_and(Actuator::has_length) {
                return Err(DynamicsError::CylinderCollapsed { link: i });
            }
            damper += c.damper_power_w;
            drive_power += c.drive_power_w;
        }
        let mass = mech.mass_matrix(&kin);
        let kinetic_j = 0.5 * y.qd.dot(&(mass * y.qd));
        let chol = Factor::new(&mass).ok_or(DynamicsError::MassMatrix)?;
        let mut qdd = chol.solve(&force);
        let mut lambda = [0.0; MAX_HOLDS];
        let mut pulling = [false; MAX_HOLDS];
        let mut contact_power = 0.0;
        if !holds.is_empty() {
            let rows = self.hold_rows(&kin, holds);
            let solved = self.hold_forces(&chol, &kin, y, &qdd, holds, &rows);
            lambda = solved.0;
            pulling = solved.1;
            let mut generalized = Vector::<N>::zeros();
            for (k, row) in rows.iter().enumerate().take(holds.len().min(MAX_HOLDS)) {
                generalized += row * lambda[k];
                contact_power += lambda[k] * row.dot(&y.qd);
            }
            qdd += chol.solve(&generalized);
        }
        Ok(Derivative {
            rates: Rates {
                qd: y.qd,
                qdd,
                work_rate: Work { damper_j: damper, drive_j: drive_power, contact_j: contact_power, support_j: support_loss },
                oil,
            },
            lambda,
            pulling,
            cylinders,
            supports,
            support_energy_j,
            stability: Stability::default(),
            kin,
            kinetic_j,
            drive: *drive,
        })
    }

    /// `J_pᵀ n` at the held point of every hold: the generalized force of a unit normal force there.
    fn hold_rows(&self, kin: &M::Kin, holds: &[Hold]) -> [Vector<N>; MAX_HOLDS] {
        let (edge, axis) = (self.mech.edge_point(kin), self.mech.edge_axis(kin));
        std::array::from_fn(|k| match holds.get(k) {
            Some(h) => normal_row(&self.mech.edge_jacobian(kin, h.held_point(edge, axis)), h.normal),
            None => Vector::<N>::zeros(),
        })
    }

    /// Non-negative normal forces that keep the held gaps closed, by enumerating active sets
    /// (at most two holds, so at most three sets to try).
    fn hold_forces(
        &self,
        chol: &Factor<N>,
        kin: &M::Kin,
        y: &State<N>,
        qdd_free: &Vector<N>,
        holds: &[Hold],
        rows: &[Vector<N>; MAX_HOLDS],
    ) -> ([f64; MAX_HOLDS], [bool; MAX_HOLDS]) {
        let mech = &self.mech;
        let (edge, axis) = (mech.edge_point(kin), mech.edge_axis(kin));
        let w = self.hold_stiffness_rad_per_s;
        let m = holds.len().min(MAX_HOLDS);
        let minv_rows: [Vector<N>; MAX_HOLDS] = std::array::from_fn(|k| chol.solve(&rows[k]));
        // Right-hand side: the normal acceleration that closes drift, minus what happens without the holds.
        let rhs: [f64; MAX_HOLDS] = std::array::from_fn(|k| {
            if k >= m {
                return 0.0;
            }
            let hold = &holds[k];
            let bias = mech.edge_bias_accel(kin, &y.qd, hold.held_point(edge, axis));
            let vn = rows[k].dot(&y.qd);
            let gap = hold.gap(edge, axis);
            -2.0 * w * vn - w * w * gap - rows[k].dot(qdd_free) - dot3(hold.normal, bias)
        });
        let a = |i: usize, j: usize| rows[i].dot(&minv_rows[j]);
        let mut lambda = [0.0; MAX_HOLDS];
        let mut pulling = [true; MAX_HOLDS];
        if m == 2 {
            let det = a(0, 0) * a(1, 1) - a(0, 1) * a(1, 0);
            if det.abs() > 1e-12 * a(0, 0) * a(1, 1) {
                let l0 = (rhs[0] * a(1, 1) - a(0, 1) * rhs[1]) / det;
                let l1 = (a(0, 0) * rhs[1] - a(1, 0) * rhs[0]) / det;
                if l0 >= 0.0 && l1 >= 0.0 {
                    return ([l0, l1], [false, false]);
                }
            }
        }
        // One hold active: the one whose force, alone, is largest and non-negative.
        let mut best: Option<(usize, f64)> = None;
        for k in 0..m {
            let l = rhs[k] / a(k, k);
            let others_ok = (0..m).filter(|&o| o != k).all(|o| {
                // The other contact must not be pushed into: its gap acceleration stays ≥ the target.
                a(o, k) * l >= rhs[o]
            });
            if l >= 0.0 && others_ok && best.is_none_or(|(_, b)| l > b) {
                best = Some((k, l));
            }
        }
        if let Some((k, l)) = best {
            // The other hold, if any, is left separating: it is released.
            lambda[k] = l;
            pulling[k] = false;
        }
        (lambda, pulling)
    }
}

/// An oil column's cylinder state: its length, its extension beyond the drive's rest length and
/// that extension's rate (the rod's rate less the command's), the axial force `F = −F_rod`
/// (docs/model.md §9) and its generalized force on its own joint, pressures, stroke and energy.
#[inline(always)]
fn oil_cylinder(o: &OilState, l: f64, delta: f64, delta_rate: f64, torque: f64, p: [f64; 2]) -> CylinderState {
    CylinderState {
        length_m: l,
        delta_m: delta,
        delta_rate_m_per_s: delta_rate,
        force_n: -o.rod_force_n,
        torque_n_m: torque,
        p_cap_pa: p[0],
        p_rod_pa: p[1],
        stroke_m: o.stroke_m,
        oil_energy_j: o.energy_j,
        ..Default::default()
    }
}

/// `Jᵀ n`: the generalized force of a unit force along `n` at the point whose Jacobian is `jac`.
pub fn normal_row<const N: usize>(jac: &[[f64; 3]; N], n: [f64; 3]) -> Vector<N> {
    Vector::<N>::from_fn(|j, _| dot3(jac[j], n))
}
