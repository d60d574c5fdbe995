//! What a run reports: per-step samples, impact events, the energy ledger and the run's totals.

use super::cylinder::CylinderState;
use super::dynamics::{SUPPORTS, SupportState};
use super::stability::LINES;
use koparka_model::{BASE_DOF, MAX_LINKS, Model, SUPPORT_NAMES};

/// The energy ledger at one instant (docs/model.md §5). `total` must stay equal to its initial value.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Ledger {
    pub kinetic_j: f64,
    pub gravity_j: f64,
    pub spring_j: f64,
    /// Dissipated in the cylinders' dampers since the start.
    pub damper_loss_j: f64,
    /// Lost in impacts since the start.
    pub impact_loss_j: f64,
    /// Work the drive did on the machine since the start.
    pub drive_work_j: f64,
    /// Work of holding-contact forces since the start (zero but for constraint drift).
    pub contact_work_j: f64,
    /// The undercarriage's supports: spring energy `Σ ½ c min(y, 0)²` now, and lost since the start.
    pub support_spring_j: f64,
    pub support_loss_j: f64,
    /// The oil columns (docs/model.md §9): elastic energy `Σ V p²/(2β)` now; since the start the
    /// metering valves' flow work and the constant-`β` model's compressibility work (both put
    /// in), and the losses in the reliefs, the leakage, the make-up valves and the rods' friction.
    pub oil_j: f64,
    pub flow_work_j: f64,
    pub compressibility_work_j: f64,
    pub relief_loss_j: f64,
    pub leakage_loss_j: f64,
    pub makeup_loss_j: f64,
    pub friction_loss_j: f64,
}

impl Ledger {
    /// Kinetic + gravity + springs + dissipated + lost − work put in.
    pub fn total_j(&self) -> f64 {
        self.kinetic_j
            + self.gravity_j
            + self.spring_j
            + self.support_spring_j
            + self.damper_loss_j
            + self.support_loss_j
            + self.impact_loss_j
            - self.drive_work_j
            - self.contact_work_j
            + self.oil_j
            + self.relief_loss_j
            + self.leakage_loss_j
            + self.makeup_loss_j
            + self.friction_loss_j
            - self.flow_work_j
            - self.compressibility_work_j
    }

    /// The energy in motion and in the springs, plus what has flowed: the scale the ledger's error is judged against.
    pub fn scale_j(&self) -> f64 {
        self.kinetic_j
            + self.spring_j
            + self.support_spring_j
            + self.damper_loss_j
            + self.support_loss_j
            + self.impact_loss_j
            + self.drive_work_j.abs()
            + self.oil_j
            + self.relief_loss_j
            + self.leakage_loss_j
            + self.makeup_loss_j
            + self.friction_loss_j
            + self.flow_work_j.abs()
            + self.compressibility_work_j.abs()
    }
}

/// The undercarriage at one instant: its coordinates (heave m, roll rad, pitch rad) and supports.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BaseSample {
    pub q: [f64; BASE_DOF],
    pub qd: [f64; BASE_DOF],
    pub supports: [SupportState; SUPPORTS],
    /// Whether each support presses (its law's pressing branch is in force).
    pub pressing: [bool; SUPPORTS],
    /// The whole machine's mass centre (world), and its margin to each tipping line in
    /// [`LINES`] order (docs/model.md §10): positive inside the support polygon.
    pub mass_centre_m: [f64; 3],
    pub margins_m: [f64; SUPPORTS],
}

/// An event kind named by a word in summaries and recordings.
macro_rules! named_kind {
    ($(#[$m:meta])* pub enum $name:ident { $($(#[$vm:meta])* $variant:ident = $word:literal),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        pub enum $name {
            $($(#[$vm])* $variant),+
        }

        impl $name {
            pub const ALL: &'static [Self] = &[$(Self::$variant),+];

            pub fn name(self) -> &'static str {
                match self {
                    $(Self::$variant => $word),+
                }
            }
        }
    };
}

/// The machine's state at one instant, for observers (recording, viewer, tests).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    pub t_s: f64,
    pub n: usize,
    pub q: [f64; MAX_LINKS],
    pub qd: [f64; MAX_LINKS],
    pub a: [f64; MAX_LINKS],
    pub ad: [f64; MAX_LINKS],
    pub cylinders: [CylinderState; MAX_LINKS],
    /// Middle of the cutting edge, K (world), and the unit direction of its axis.
    pub edge_m: [f64; 3],
    pub edge_axis: [f64; 3],
    pub ledger: Ledger,
    /// Total normal force of the holding contacts.
    pub contact_force_n: f64,
    pub holds: usize,
    /// Where the first holding contact touches, and its normal (zero when none holds).
    pub contact_point_m: [f64; 3],
    pub contact_normal: [f64; 3],
    /// Whether the machine has oil columns (its cylinders' pressures and strokes mean something).
    pub oil: bool,
    /// The undercarriage, if the machine stands on one.
    pub base: Option<BaseSample>,
}

impl Sample {
    /// Every coordinate, in the tree's order: the undercarriage's, then the links' joint angles.
    pub fn coordinates(&self) -> Vec<f64> {
        self.base.iter().flat_map(|b| b.q).chain(self.q[..self.n].iter().copied()).collect()
    }

    /// Every coordinate's rate, in the same order.
    pub fn coordinate_rates(&self) -> Vec<f64> {
        self.base.iter().flat_map(|b| b.qd).chain(self.qd[..self.n].iter().copied()).collect()
    }

    pub fn phi(&self, i: usize) -> f64 {
        self.q[i] - self.a[i]
    }

    pub fn phidot(&self, i: usize) -> f64 {
        self.qd[i] - self.ad[i]
    }
}

/// One impact, at the instant located inside its step.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ImpactEvent {
    pub t_s: f64,
    #[serde(rename = "obstacle_index")]
    pub obstacle: usize,
    /// Contact point on the obstacle (world).
    pub point_m: [f64; 3],
    /// Unit normal, obstacle towards edge.
    pub normal: [f64; 3],
    /// Gap at the located instant (|gap| < 1e-9 m).
    pub gap_m: f64,
    pub vn_before_m_per_s: f64,
    pub vn_after_m_per_s: f64,
    /// The restitution this impact used (0 for a plastic impact below the rest speed).
    pub restitution: f64,
    pub effective_mass_kg: f64,
    pub impulse_n_s: f64,
    /// `½ (1 − k²) m_eff v_n²`.
    pub energy_lost_j: f64,
    pub kinetic_before_j: f64,
    pub kinetic_after_j: f64,
    #[serde(rename = "qd_before_rad_per_s")]
    pub qd_before: Vec<f64>,
    #[serde(rename = "qd_after_rad_per_s")]
    pub qd_after: Vec<f64>,
    /// Jump of every coordinate's rate, the undercarriage's first (docs/model.md §8).
    pub coordinate_rate_jump: Vec<f64>,
    /// The contact holds from here on.
    pub holds: bool,
}

impl ImpactEvent {
    /// The impact in one line, as the summary, `info` and the recording's log say it.
    pub fn describe(&self, obstacle: &str) -> String {
        format!(
            "on `{obstacle}` at t = {:.9} s: v_n {:+.6} → {:+.6} m/s (k = {}), impulse {:.4} N·s, energy lost {:.4} J{}",
            self.t_s,
            self.vn_before_m_per_s,
            self.vn_after_m_per_s,
            self.restitution,
            self.impulse_n_s,
            self.energy_lost_j,
            if self.holds { "; the contact holds" } else { "" }
        )
    }

    /// Jump of the deflection rates: the drive does not jump, so it is the jump of `q̇`.
    pub fn phidot_jump(&self) -> Vec<f64> {
        self.qd_after.iter().zip(&self.qd_before).map(|(a, b)| a - b).collect()
    }
}

/// A holding contact let go because it would have had to pull.
#[derive(Clone, Debug, PartialEq)]
pub struct ReleaseEvent {
    pub t_s: f64,
    pub obstacle: usize,
}

named_kind! {
    /// What happened to the undercarriage's supports.
    pub enum SupportEventKind {
        /// A support's force reached zero: it carries nothing from here on.
        LiftOff = "lift_off",
        /// A support's force became positive.
        TouchDown = "touch_down",
        /// Both supports of a side, or of the front or the rear, are off at once (docs/model.md §8):
        /// worth reporting, but it is the mass centre that decides whether the machine tips.
        PairLiftOff = "pair_lift_off",
        /// The whole machine's mass centre left the support polygon over one of its tipping
        /// lines: a margin turned negative (docs/model.md §10).
        Tipping = "tipping",
    }
}

/// A support's lift-off or touch-down, a pair's lift-off, or the machine tipping, at the instant
/// located inside its step.
#[derive(Clone, Debug, PartialEq)]
pub struct SupportEvent {
    pub t_s: f64,
    pub kind: SupportEventKind,
    /// The support ([`SUPPORT_NAMES`]); for a pair lift-off the pair, for tipping the line:
    /// `front`, `rear`, `left` or `right` ([`LINES`]).
    pub support: &'static str,
}

/// Receives the run as it happens.
pub trait Observer {
    /// Whether the state at `t_s` (after a step, or at the start) is wanted: a sample is most
    /// of a kilobyte, so a run builds it only for the steps some observer wants (the summary's
    /// extremes and ledger are taken on every step whatever this says). Must not change the observer.
    fn wants(&self, _t_s: f64) -> bool {
        true
    }
    /// The state after a step (or at the start), for a step whose time some observer wanted:
    /// an observer beside others may be handed more than it wanted.
    fn sample(&mut self, _sample: &Sample) {}
    /// An impact, with the state just before and just after it.
    fn impact(&mut self, _event: &ImpactEvent, _before: &Sample, _after: &Sample) {}
    fn release(&mut self, _event: &ReleaseEvent) {}
    /// A support event, with the state at its instant.
    fn support(&mut self, _event: &SupportEvent, _at: &Sample) {}
}

/// Two observers watching one run, each handed every sample either wants (so each may be
/// handed more than it wanted, as [`Observer::sample`] allows), and every event.
pub struct Both<'a, 'b>(pub &'a mut dyn Observer, pub &'b mut dyn Observer);

impl Observer for Both<'_, '_> {
    fn wants(&self, t_s: f64) -> bool {
        self.0.wants(t_s) || self.1.wants(t_s)
    }
    fn sample(&mut self, s: &Sample) {
        self.0.sample(s);
        self.1.sample(s);
    }
    fn impact(&mut self, e: &ImpactEvent, before: &Sample, after: &Sample) {
        self.0.impact(e, before, after);
        self.1.impact(e, before, after);
    }
    fn release(&mut self, e: &ReleaseEvent) {
        self.0.release(e);
        self.1.release(e);
    }
    fn support(&mut self, e: &SupportEvent, at: &Sample) {
        self.0.support(e, at);
        self.1.support(e, at);
    }
}

/// One coordinate over a run (docs/model.md §8): its value after the static start, its range and its rate's.
#[derive(Clone, Debug, PartialEq)]
pub struct CoordinateStats {
    pub start: f64,
    pub min: f64,
    pub max: f64,
    pub rate_min: f64,
    pub rate_max: f64,
}

/// The run's stability (docs/model.md §10): the margins at the start, the smallest over every
/// step, and the first tipping.
#[derive(Clone, Debug, PartialEq)]
pub struct StabilityStats {
    /// In [`LINES`] order.
    pub start_margins_m: [f64; SUPPORTS],
    pub min_margin_m: f64,
    pub min_line: &'static str,
    pub min_at_s: f64,
    /// When and over which line the mass centre first left the polygon.
    pub tipped: Option<(f64, &'static str)>,
}

/// One support over a run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SupportStats {
    pub force_max_n: f64,
    pub time_lifted_s: f64,
}

/// Which of a run's states fall due at a fixed interval: the first at or past each multiple of
/// it (to half a step), starting at t = 0. The recorder's states, its `/tf`, and the pictures'
/// trail each keep one.
#[derive(Clone, Debug)]
pub struct Cadence {
    interval_s: f64,
    next_s: f64,
    half_step_s: f64,
    end_s: f64,
}

impl Cadence {
    pub fn new(model: &Model, interval_s: f64) -> Self {
        Self { interval_s, next_s: 0.0, half_step_s: 0.5 * model.sim.dt_s, end_s: model.sim.duration_s }
    }

    pub fn interval_s(&self) -> f64 {
        self.interval_s
    }

    /// Whether the state at `t_s` is due.
    #[inline]
    pub fn due(&self, t_s: f64) -> bool {
        t_s + self.half_step_s >= self.next_s
    }

    /// Whether `t_s` is the run's last state.
    #[inline]
    pub fn last(&self, t_s: f64) -> bool {
        t_s >= self.end_s - self.half_step_s
    }

    /// The state at `t_s` was taken: the next is due one interval on.
    pub fn taken(&mut self, t_s: f64) {
        while self.next_s <= t_s + self.half_step_s {
            self.next_s += self.interval_s;
        }
    }
}

/// Observes nothing.
pub struct NoObserver;
impl Observer for NoObserver {
    fn wants(&self, _t_s: f64) -> bool {
        false
    }
}

/// One oil column over a run (docs/model.md §9).
#[derive(Clone, Debug, PartialEq)]
pub struct CylinderStats {
    pub p_cap_max_pa: f64,
    pub p_rod_max_pa: f64,
    /// The lowest pressure in either chamber.
    pub p_min_pa: f64,
    pub stroke_start_m: f64,
    pub stroke_min_m: f64,
    pub stroke_max_m: f64,
    /// `K_h` at the start's stroke.
    pub stiffness_start_n_per_m: f64,
    /// How long any of its reliefs was open, and the energy they let go.
    pub relief_open_s: f64,
    pub relief_loss_j: f64,
}

impl CylinderStats {
    /// A chamber went below −0.1 MPa gauge.
    pub fn cavitated(&self) -> bool {
        self.p_min_pa < koparka_model::CAVITATION_PA
    }
}

/// An oil column reached an end of its stroke, which ends the run (docs/model.md §9).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StrokeEnd {
    pub t_s: f64,
    /// The link whose cylinder it is.
    pub link: usize,
    /// The extended end (`s = S`), else the retracted one (`s = 0`).
    pub extended: bool,
}

impl StrokeEnd {
    pub fn end(&self) -> &'static str {
        if self.extended { "extended" } else { "retracted" }
    }
}

/// The totals of a finished run.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOutput {
    /// Per link, its oil column over the run (`None` for a link without one).
    pub cylinders: Vec<Option<CylinderStats>>,
    /// The run ended early, a cylinder at an end of its stroke.
    pub stroke_end: Option<StrokeEnd>,
    pub steps: u64,
    pub impacts: Vec<ImpactEvent>,
    pub releases: Vec<ReleaseEvent>,
    pub phidot_min: Vec<f64>,
    pub phidot_max: Vec<f64>,
    /// Largest |axial force| of each cylinder over the run (0 for a free hinge).
    pub force_max_n: Vec<f64>,
    pub initial: Sample,
    pub last: Sample,
    /// Largest |total − initial total| over the run.
    pub max_ledger_error_j: f64,
    /// Largest ledger scale over the run (see [`Ledger::scale_j`]).
    pub ledger_scale_j: f64,
    /// Every coordinate, the undercarriage's first.
    pub coordinates: Vec<CoordinateStats>,
    /// Each support, in [`SUPPORT_NAMES`] order (empty without an undercarriage).
    pub supports: Vec<SupportStats>,
    pub support_events: Vec<SupportEvent>,
    /// On an undercarriage, the margins to tipping over the run.
    pub stability: Option<StabilityStats>,
}

impl RunOutput {
    pub fn relative_ledger_error(&self) -> f64 {
        self.max_ledger_error_j / self.ledger_scale_j.max(f64::MIN_POSITIVE)
    }
}

/// A recorded state's phase: after a step, or just before or just after an impact at its instant.
pub const PHASE_STEP: u32 = 0;
pub const PHASE_PRE_IMPACT: u32 = 1;
pub const PHASE_POST_IMPACT: u32 = 2;

/// One state as it is recorded and as every stage above the simulation reads it back (frames,
/// plots, figures, the viewer), live or from a file: the recording's wire message is made from
/// it and read back into it, and no stage but `record` sees the wire. Repeated fields hold one
/// value per link, in link order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StateRecord {
    pub t_s: f64,
    pub step: u64,
    /// [`PHASE_STEP`], [`PHASE_PRE_IMPACT`] or [`PHASE_POST_IMPACT`].
    pub phase: u32,
    pub q_rad: Vec<f64>,
    pub qd_rad_per_s: Vec<f64>,
    pub a_rad: Vec<f64>,
    pub ad_rad_per_s: Vec<f64>,
    pub phi_rad: Vec<f64>,
    pub phidot_rad_per_s: Vec<f64>,
    pub cylinder_length_m: Vec<f64>,
    pub cylinder_extension_m: Vec<f64>,
    pub cylinder_extension_rate_m_per_s: Vec<f64>,
    pub cylinder_force_n: Vec<f64>,
    /// Each link's oil column's cap- and rod-side gauge pressures and stroke (docs/model.md §9;
    /// zero for a link without one); empty on a machine without oil columns, and in a recording
    /// made before them.
    pub cylinder_p_cap_pa: Vec<f64>,
    pub cylinder_p_rod_pa: Vec<f64>,
    pub cylinder_stroke_m: Vec<f64>,
    /// K, the edge's middle (world x, y, z; a recording made before the kinematic tree holds x, y).
    pub edge_m: Vec<f64>,
    pub kinetic_j: f64,
    pub gravity_j: f64,
    pub spring_j: f64,
    pub damper_loss_j: f64,
    pub impact_loss_j: f64,
    pub drive_work_j: f64,
    pub contact_work_j: f64,
    /// The ledger's total minus its initial value.
    pub ledger_error_j: f64,
    pub contact_force_n: f64,
    pub holds: u32,
    /// The first hold's contact point and normal (empty when none holds).
    pub contact_point_m: Vec<f64>,
    pub contact_normal: Vec<f64>,
    /// The undercarriage's heave (m), roll and pitch (rad), and their rates (empty without one).
    pub base_q: Vec<f64>,
    pub base_qd: Vec<f64>,
    /// Each support's force and height, in [`SUPPORT_NAMES`] order (empty without an undercarriage).
    pub support_force_n: Vec<f64>,
    pub support_height_m: Vec<f64>,
    pub support_spring_j: f64,
    pub support_loss_j: f64,
    /// The oil's terms of the ledger ([`Ledger`]'s); zero without oil columns.
    pub oil_j: f64,
    pub flow_work_j: f64,
    pub compressibility_work_j: f64,
    pub relief_loss_j: f64,
    pub leakage_loss_j: f64,
    pub makeup_loss_j: f64,
    pub friction_loss_j: f64,
    /// The gap from the edge's axis to each obstacle, in the scene's order; `+∞` for one farther
    /// than 1 m (the collision layer's prediction distance). Empty when not taken.
    pub obstacle_gap_m: Vec<f64>,
    /// The mass centre's margin to each tipping line (front, rear, left, right; docs/model.md
    /// §10), and the mass centre (world x, y, z); empty on a fixed chassis and in recordings made
    /// before they were recorded.
    pub stability_margin_m: Vec<f64>,
    pub mass_centre_m: Vec<f64>,
}

impl StateRecord {
    /// A sample as recorded; `dt_s` numbers the step, `initial_total_j` is the ledger's start.
    pub fn from_sample(s: &Sample, phase: u32, dt_s: f64, initial_total_j: f64) -> Self {
        let mut r = Self::default();
        r.set_from_sample(s, phase, dt_s, initial_total_j);
        r
    }

    /// [`Self::from_sample`] into this record, reusing its vectors: a recorder that writes one
    /// state after another allocates nothing once they have grown.
    pub fn set_from_sample(&mut self, s: &Sample, phase: u32, dt_s: f64, initial_total_j: f64) {
        let n = s.n;
        // Generic, where a `dyn Iterator` made a call per value (a tenth of the recorder's time).
        fn put(v: &mut Vec<f64>, values: impl Iterator<Item = f64>) {
            v.clear();
            v.extend(values);
        }
        fn copy(v: &mut Vec<f64>, values: &[f64]) {
            v.clear();
            v.extend_from_slice(values);
        }
        let cyl = |f: fn(&CylinderState) -> f64| s.cylinders[..n].iter().map(f);
        let holding = s.holds > 0;
        self.t_s = s.t_s;
        self.step = (s.t_s / dt_s).round() as u64;
        self.phase = phase;
        copy(&mut self.q_rad, &s.q[..n]);
        copy(&mut self.qd_rad_per_s, &s.qd[..n]);
        copy(&mut self.a_rad, &s.a[..n]);
        copy(&mut self.ad_rad_per_s, &s.ad[..n]);
        put(&mut self.phi_rad, (0..n).map(|i| s.phi(i)));
        put(&mut self.phidot_rad_per_s, (0..n).map(|i| s.phidot(i)));
        put(&mut self.cylinder_length_m, cyl(|c| c.length_m));
        put(&mut self.cylinder_extension_m, cyl(|c| c.delta_m));
        put(&mut self.cylinder_extension_rate_m_per_s, cyl(|c| c.delta_rate_m_per_s));
        put(&mut self.cylinder_force_n, cyl(|c| c.force_n));
        // Pressures and strokes only from a machine with oil columns: the others' recordings stay as they were.
        let oil = |f: fn(&CylinderState) -> f64| s.cylinders[..if s.oil { n } else { 0 }].iter().map(f);
        put(&mut self.cylinder_p_cap_pa, oil(|c| c.p_cap_pa));
        put(&mut self.cylinder_p_rod_pa, oil(|c| c.p_rod_pa));
        put(&mut self.cylinder_stroke_m, oil(|c| c.stroke_m));
        copy(&mut self.edge_m, &s.edge_m);
        self.kinetic_j = s.ledger.kinetic_j;
        self.gravity_j = s.ledger.gravity_j;
        self.spring_j = s.ledger.spring_j;
        self.damper_loss_j = s.ledger.damper_loss_j;
        self.impact_loss_j = s.ledger.impact_loss_j;
        self.drive_work_j = s.ledger.drive_work_j;
        self.contact_work_j = s.ledger.contact_work_j;
        self.ledger_error_j = s.ledger.total_j() - initial_total_j;
        self.contact_force_n = s.contact_force_n;
        self.holds = s.holds as u32;
        let held = if holding { 3 } else { 0 };
        copy(&mut self.contact_point_m, &s.contact_point_m[..held]);
        copy(&mut self.contact_normal, &s.contact_normal[..held]);
        let base = s.base.iter();
        put(&mut self.base_q, base.clone().flat_map(|b| b.q));
        put(&mut self.base_qd, base.clone().flat_map(|b| b.qd));
        put(&mut self.support_force_n, base.clone().flat_map(|b| b.supports.map(|x| x.force_n)));
        put(&mut self.support_height_m, base.clone().flat_map(|b| b.supports.map(|x| x.height_m)));
        put(&mut self.stability_margin_m, base.clone().flat_map(|b| b.margins_m));
        put(&mut self.mass_centre_m, base.flat_map(|b| b.mass_centre_m));
        self.support_spring_j = s.ledger.support_spring_j;
        self.support_loss_j = s.ledger.support_loss_j;
        let l = &s.ledger;
        self.oil_j = l.oil_j;
        self.flow_work_j = l.flow_work_j;
        self.compressibility_work_j = l.compressibility_work_j;
        self.relief_loss_j = l.relief_loss_j;
        self.leakage_loss_j = l.leakage_loss_j;
        self.makeup_loss_j = l.makeup_loss_j;
        self.friction_loss_j = l.friction_loss_j;
    }

    /// Every coordinate in the tree's order: the undercarriage's, then the links' joint angles.
    pub fn coordinates(&self) -> Vec<f64> {
        self.base_q.iter().chain(&self.q_rad).copied().collect()
    }

    /// Every coordinate's rate, in the same order.
    pub fn coordinate_rates(&self) -> Vec<f64> {
        self.base_qd.iter().chain(&self.qd_rad_per_s).copied().collect()
    }

    /// K as (x, y, z): a recording made before the kinematic tree holds (x, y), read as z = 0.
    pub fn edge(&self) -> Option<[f64; 3]> {
        match self.edge_m[..] {
            [x, y, z] => Some([x, y, z]),
            [x, y] => Some([x, y, 0.0]),
            _ => None,
        }
    }
}

/// An event as recorded: an impact or a release, with its obstacle's name, or a support event.
#[derive(Clone, Debug, PartialEq)]
pub enum RecordedEvent {
    Impact { obstacle: String, event: ImpactEvent },
    Release { obstacle: String, event: ReleaseEvent },
    Support(SupportEvent),
}

impl RecordedEvent {
    pub fn t_s(&self) -> f64 {
        match self {
            Self::Impact { event, .. } => event.t_s,
            Self::Release { event, .. } => event.t_s,
            Self::Support(e) => e.t_s,
        }
    }

    /// The obstacle's name; for a support event, the support's.
    pub fn obstacle(&self) -> &str {
        match self {
            Self::Impact { obstacle, .. } | Self::Release { obstacle, .. } => obstacle,
            Self::Support(e) => e.support,
        }
    }

    pub fn impact(&self) -> Option<&ImpactEvent> {
        match self {
            Self::Impact { event, .. } => Some(event),
            Self::Release { .. } | Self::Support(_) => None,
        }
    }
}

/// A support's, pair's or line's name as `&'static str`, from a recording's text; `None` if unknown.
pub fn support_name(name: &str) -> Option<&'static str> {
    SUPPORT_NAMES.iter().chain(LINES.iter().map(|(n, _)| n)).find(|n| **n == name).copied()
}
