//! The simulation: state, fixed-step RK4 with dense output, contact events split inside the step, the impact map and the energy ledger.

pub mod chain;
pub mod collision;
pub mod cylinder;
pub mod dynamics;
mod factor;
pub mod geometry;
mod impact;
pub mod mechanism;
pub mod output;
mod rootfind;
pub mod stability;
pub mod statics;
pub mod tree;

use nalgebra::{SMatrix, SVector};

use chain::Chain;
use cylinder::valve;
use dynamics::{Derivative, DriveState, DynamicsError, Hold, Modes, Oil, Rates, SUPPORTS, State, SupportModes, Supports, System, Work};
use mechanism::{General, Mechanism};
pub use output::{
    BaseSample, Both, Cadence, CoordinateStats, CylinderStats, ImpactEvent, Ledger, NoObserver, Observer, PHASE_POST_IMPACT,
    PHASE_PRE_IMPACT, PHASE_STEP, RecordedEvent, ReleaseEvent, RunOutput, Sample, StabilityStats, StateRecord, StrokeEnd, SupportEvent,
    SupportEventKind, SupportStats,
};

use crate::collision::{Edge, EdgePlace, UnsupportedShape};
use koparka_model::{BASE_DOF, Dynamics, MAX_COORDINATES, MAX_LINKS, Model, SUPPORT_NAMES, Start, Strikes};

pub type Vector<const N: usize> = SVector<f64, N>;
pub type Matrix<const N: usize> = SMatrix<f64, N, N>;

#[inline]
pub fn dot3(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The first contact is located to this gap.
pub const GAP_TOL_M: f64 = 1e-10;

/// A valve's opening or closing is located to this pressure from its threshold: at the fastest
/// rates an oil column reaches (1e10 Pa/s) the instant to 1e-13 s, and far below any pressure
/// that matters (a relief cracks at tens of megapascals).
pub const PRESSURE_TOL_PA: f64 = 1e-3;

/// An end of stroke is located to this distance from it.
pub const STROKE_TOL_M: f64 = 1e-12;

/// A tipping (a margin turning negative) is located to this margin.
const MARGIN_TOL_M: f64 = 1e-12;

/// A mass centre that has left the polygon over a line is back inside it once its margin is
/// more than this: well above the located instant's leftover, so that the instant a tipping is
/// located at cannot count as a way back in.
const BACK_INSIDE_M: f64 = 1e-9;

/// Most impacts allowed inside one step before the run is called chattering.
const MAX_EVENTS_PER_STEP: usize = 32;

/// How often (in steps) the trigonometry at a step's end is computed exactly rather than by the
/// series from the last exact one: at 1e-5 s and ten radians a second the angles move 6.4 mrad in
/// that many steps, inside the series' reach; a faster joint falls back to libm by itself.
const ANCHOR_STEPS: u64 = 64;

#[derive(Clone, Debug, thiserror::Error, PartialEq)]
pub enum SimError {
    #[error("the state became non-finite at t = {t_s:.9} s: {quantity} is {value}; try a smaller simulation.dt_s")]
    NonFinite { t_s: f64, quantity: String, value: f64 },
    #[error("the cylinder of link `{link}` collapsed to zero length at t = {t_s:.9} s")]
    CylinderCollapsed { t_s: f64, link: String },
    #[error(
        "the cylinder of link `{link}` has no length at the start's working angles (its two attachment points coincide): move parent_point_m or child_point_m apart"
    )]
    CylinderWithoutLength { link: String },
    #[error("the mass matrix is not positive definite at t = {t_s:.9} s (is the state finite?)")]
    MassMatrix { t_s: f64 },
    #[error(transparent)]
    Unsupported(#[from] UnsupportedShape),
    #[error(
        "more than {MAX_EVENTS_PER_STEP} impacts inside the step ending at t = {t_s:.9} s: the edge is chattering; raise contact.rest_speed_m_per_s"
    )]
    Chattering { t_s: f64 },
    #[error(
        "link `{link}` has no cylinder or torsion spring, so nothing holds it against gravity and a static start is impossible; set simulation.start = \"rigid\""
    )]
    FreeJointStatic { link: String },
    #[error(
        "no static balance near the working angles (residual torque {residual_n_m:.3e} N·m): are the cylinders far too soft for the load?"
    )]
    NoBalance { residual_n_m: f64 },
    #[error(
        "a machine has 1 to {MAX_LINKS} links (and at most {MAX_COORDINATES} coordinates with its undercarriage); this one has {0} coordinates"
    )]
    LinkCount(usize),
    #[error("{got} joint values given for a machine of {expected} coordinates")]
    JointCount { expected: usize, got: usize },
    #[error(
        "no static balance on the supports at the working angles (residual {residual_n_m:.3e}): the machine tips over, or its supports are far too soft; standing level, its mass centre is {} its {line} tipping line, the nearest (smallest margin {margin}, docs/model.md §10); move the load in over the supports, or let the stabilizers down",
        if *margin_m < 0.0 { format!("{} outside", koparka_model::units::length(-*margin_m)) } else { format!("{} inside", koparka_model::units::length(*margin_m)) },
        margin = koparka_model::units::length(*margin_m)
    )]
    Tips { residual_n_m: f64, margin_m: f64, line: &'static str },
    #[error(
        "the oil columns cannot hold the start's pose (torque left over {residual_n_m:.3e} N·m): a joint a hydraulic cylinder spans needs a hydraulic cylinder of its own, or no cylinder may lie at a dead centre (no lever); or set simulation.start = \"rigid\""
    )]
    NoOilBalance { residual_n_m: f64 },
    #[error("the edge starts {depth} inside obstacle `{obstacle}`: move the obstacle or the pose", depth = koparka_model::units::length(*depth_m))]
    StartsInside { index: usize, obstacle: String, depth_m: f64 },
}

/// A step integrated but not yet taken: where it ends. The right-hand side at its start is the
/// simulation's `here`, at its end the simulation's `end`.
#[derive(Clone, Copy, Debug)]
struct Trial<const N: usize> {
    t_end: f64,
    h: f64,
    next: State<N>,
}

/// What happens inside a step.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Found {
    /// The edge reaches an obstacle.
    Contact(usize),
    /// A support's law changes branch.
    Support(usize),
    /// The mass centre leaves the support polygon over a tipping line.
    Tipping(usize),
    /// Coordinate `i`'s oil column's valve (a bit of [`valve`]) opens or closes.
    Valve(usize, u8),
    /// Coordinate `i`'s oil column reaches an end of its stroke: `true` the extended end.
    Stroke(usize, bool),
}

/// What must stay positive for support `state` to stay in its branch (`pressing` or not), in
/// newtons: while pressing, its force `−c y − d ẏ`; while lifted, `max(c y, c y + d ẏ)` — it
/// presses again once it is below the ground and its force would push.
fn switch_signal(pressing: bool, state: &dynamics::SupportState, c: f64) -> f64 {
    if pressing { state.pressing_n } else { (c * state.height_m).max(-state.pressing_n) }
}

/// An exactly computed gap and where the edge was when it was computed.
#[derive(Clone, Copy, Debug, PartialEq)]
struct GapRef {
    gap_m: f64,
    edge: EdgePlace,
}

impl GapRef {
    /// The gap cannot have shrunk by more than any point of the edge's axis has moved, since
    /// distance is 1-Lipschitz ([`EdgePlace::max_travel`]: a swept bound, exact for a turn about the axis).
    fn lower_bound(&self, edge: &EdgePlace, half_width: f64) -> f64 {
        self.gap_m - self.edge.max_travel(edge, half_width)
    }
}

/// What went wrong in the right-hand side at `t`, in the model's words.
#[cold]
fn dynamics_error(model: &Model, t: f64, e: DynamicsError) -> SimError {
    match e {
        DynamicsError::MassMatrix => SimError::MassMatrix { t_s: t },
        DynamicsError::CylinderCollapsed { link } => {
            SimError::CylinderCollapsed { t_s: t, link: model.machine.coordinate_names().get(link).cloned().unwrap_or_default() }
        }
    }
}

/// A slice of one value per joint as a vector, checked: slices come from files too.
fn joints<const N: usize>(v: &[f64]) -> Result<Vector<N>, SimError> {
    if v.len() == N { Ok(Vector::<N>::from_column_slice(v)) } else { Err(SimError::JointCount { expected: N, got: v.len() }) }
}

/// A mechanism built from a model: `None` when the model is not one it can describe.
pub trait FromModel: Sized {
    fn from_model(model: &Model) -> Option<Self>;
}

impl<const N: usize> FromModel for Chain<N> {
    fn from_model(model: &Model) -> Option<Self> {
        Chain::new(&model.machine, model.sim.gravity_m_per_s2)
    }
}

impl<const N: usize> FromModel for General<N> {
    fn from_model(model: &Model) -> Option<Self> {
        let m = &model.machine;
        let gravity = nalgebra::Vector3::new(0.0, -model.sim.gravity_m_per_s2, 0.0);
        let dynamics = tree::TreeDynamics::new(&m.tree, gravity)?;
        Some(Self { dynamics, edge_body: m.edge_body(), edge_offset: m.edge_in_body().translation.vector })
    }
}

/// Whether the planar chain's closed forms describe the model: its tree is the chain of its
/// links, every hinge about the world's `z`.
pub fn planar(model: &Model) -> bool {
    let tree = &model.machine.tree;
    model.sim.dynamics == Dynamics::Auto
        && tree.dof() == model.n_links()
        && tree.parallel_revolute_axis().is_some_and(|a| (a.into_inner() - nalgebra::Vector3::z()).norm() < 1e-15)
}

/// Calls `$f::<N, M>(args)` for the model's number of coordinates and its mechanism: the planar
/// fast path where [`planar`] holds, the general tree otherwise.
macro_rules! dispatch {
    ($model:expr, $f:ident ( $($arg:expr),* )) => {
        match ($model.machine.tree.dof(), planar($model)) {
            (1, true) => $f::<1, Chain<1>>($($arg),*),
            (2, true) => $f::<2, Chain<2>>($($arg),*),
            (3, true) => $f::<3, Chain<3>>($($arg),*),
            (4, true) => $f::<4, Chain<4>>($($arg),*),
            (1, false) => $f::<1, General<1>>($($arg),*),
            (2, false) => $f::<2, General<2>>($($arg),*),
            (3, false) => $f::<3, General<3>>($($arg),*),
            (4, false) => $f::<4, General<4>>($($arg),*),
            (5, false) => $f::<5, General<5>>($($arg),*),
            (6, false) => $f::<6, General<6>>($($arg),*),
            (7, false) => $f::<7, General<7>>($($arg),*),
            (n, _) => Err(SimError::LinkCount(n)),
        }
    };
}

/// The right-hand side of `model` with mechanism `M`.
fn system<const N: usize, M: Mechanism<N> + FromModel>(model: &Model) -> Result<System<N, M>, SimError> {
    let mech = M::from_model(model).ok_or(SimError::LinkCount(model.machine.tree.dof()))?;
    let machine = &model.machine;
    let base = machine.base_dof();
    let mut system = System {
        mech,
        actuators: dynamics::actuators::<N>(machine),
        supports: machine.base.as_ref().map(|b| Supports { points: b.support_points(), law: b.law() }),
        // The undercarriage's coordinates have no working angle: their deflection is the coordinate.
        drive: (0..base).map(|_| koparka_model::DriveProfile::still(0.0)).chain(model.drive.iter().cloned()).collect(),
        still: None,
        steady: None,
        // Drift of a held gap is closed on a time scale of a few steps, far from the step's stability limit.
        hold_stiffness_rad_per_s: 0.2 / model.sim.dt_s,
        hydraulic: false,
        held: [false; N],
    };
    system.hydraulic = (0..N).any(|i| system.oil_column(i).is_some());
    system.held = dynamics::oil_held(machine, &system.actuators);
    if system.drive.iter().all(koparka_model::DriveProfile::is_still) {
        system.still = Some(system.held_at(&Vector::<N>::from_fn(|i, _| system.drive[i].a0_rad)));
    } else if system.drive.iter().all(|d| d.keyframes.len() <= 1) {
        let d = &system.drive;
        system.steady = Some((Vector::<N>::from_fn(|i, _| d[i].a0_rad), Vector::<N>::from_fn(|i, _| d[i].rate(0.0))));
    }
    Ok(system)
}

/// Runs the whole scene, feeding every sample and event to `observer`.
pub fn run(model: &Model, observer: &mut dyn Observer) -> Result<RunOutput, SimError> {
    fn go<const N: usize, M: Mechanism<N> + FromModel>(model: &Model, observer: &mut dyn Observer) -> Result<RunOutput, SimError> {
        Simulation::<N, M>::new(model)?.run(observer)
    }
    dispatch!(model, go(model, observer))
}

/// Sets up the start state without stepping: the static balance, and the edge clear of every obstacle.
pub fn check_start(model: &Model) -> Result<(), SimError> {
    fn go<const N: usize, M: Mechanism<N> + FromModel>(model: &Model) -> Result<(), SimError> {
        Simulation::<N, M>::new(model).map(|_| ())
    }
    dispatch!(model, go(model))
}

/// Every coordinate of the statically deflected machine at the links' working angles `a`
/// (docs/model.md §2; on an undercarriage its heave, roll and pitch too, §8).
pub fn static_pose(model: &Model, a: &[f64]) -> Result<Vec<f64>, SimError> {
    fn go<const N: usize, M: Mechanism<N> + FromModel>(model: &Model, a: &[f64]) -> Result<Vec<f64>, SimError> {
        balance(model, &system::<N, M>(model)?, &joints::<N>(&with_base(model, a))?).map(|q| q.as_slice().to_vec())
    }
    dispatch!(model, go(model, a))
}

/// Every coordinate's acceleration at time `t` in the state `(q, q̇)` (every coordinate's, the
/// undercarriage's first), with the oil columns' pressures `p = (cap, rod)` per link (empty: none),
/// from the equations of motion: no holding contact, each support pressing and each valve open
/// where its law says. What a figure of a recording's accelerations draws.
pub fn accelerations(model: &Model, t: f64, q: &[f64], qd: &[f64], p: (&[f64], &[f64])) -> Result<Vec<f64>, SimError> {
    fn go<const N: usize, M: Mechanism<N> + FromModel>(
        model: &Model,
        t: f64,
        q: &[f64],
        qd: &[f64],
        p: (&[f64], &[f64]),
    ) -> Result<Vec<f64>, SimError> {
        let system = system::<N, M>(model)?;
        let mut y = State { q: joints::<N>(q)?, qd: joints::<N>(qd)?, work: Work::default(), oil: Oil::default() };
        let base = model.machine.base_dof();
        for (i, (&a, &b)) in p.0.iter().zip(p.1).enumerate().filter(|(i, _)| base + i < N) {
            (y.oil.p_cap[base + i], y.oil.p_rod[base + i]) = (a, b);
        }
        let mut modes = Modes::<N>::default();
        if let Some(s) = &system.supports {
            modes.supports = s.forces(&system.mech, &system.mech.kinematics(&y.q), &y.qd, None).0.map(|x| x.force_n > 0.0);
        }
        modes.valves = valves_at(&system, &y.oil);
        let d = system.derivative(&system.drive_state(t, None), &y, &[], &modes, None).map_err(|e| dynamics_error(model, t, e))?;
        Ok(d.rates.qdd.as_slice().to_vec())
    }
    dispatch!(model, go(model, t, q, qd, p))
}

/// Each oil column's valves in the branches their own laws say at the pressures `oil`.
fn valves_at<const N: usize, M: Mechanism<N>>(system: &System<N, M>, oil: &Oil<N>) -> [u8; N] {
    std::array::from_fn(|i| system.oil_column(i).map_or(0, |c| c.modes_at([oil.p_cap[i], oil.p_rod[i]])))
}

/// The links' values `v` with the undercarriage's coordinates (zero) before them: a full coordinate vector.
pub fn with_base(model: &Model, v: &[f64]) -> Vec<f64> {
    std::iter::repeat_n(0.0, model.machine.base_dof()).chain(v.iter().copied()).collect()
}

/// The edge's middle K (world) and the Jacobian columns of that point at coordinates `q` (all of them).
pub fn edge_at(model: &Model, q: &[f64]) -> Result<([f64; 3], Vec<[f64; 3]>), SimError> {
    fn go<const N: usize, M: Mechanism<N> + FromModel>(model: &Model, q: &[f64]) -> Result<([f64; 3], Vec<[f64; 3]>), SimError> {
        let mech = M::from_model(model).ok_or(SimError::LinkCount(model.machine.tree.dof()))?;
        let kin = mech.kinematics(&joints::<N>(q)?);
        let k = mech.edge_point(&kin);
        Ok((k, mech.edge_jacobian(&kin, k).to_vec()))
    }
    dispatch!(model, go(model, q))
}

/// Cylinder lengths `L(q)` at the links' joint angles `q` (`None` for a link without one; the
/// undercarriage level), from the tree's poses.
pub fn cylinder_lengths(model: &Model, q: &[f64]) -> Result<Vec<Option<f64>>, SimError> {
    let machine = &model.machine;
    let q = with_base(model, q);
    let poses = machine.tree.poses(&q).map_err(|_| SimError::JointCount { expected: machine.tree.dof(), got: q.len() })?;
    Ok(machine
        .cylinder_ends(&poses)
        .into_iter()
        .map(|e| e.map(|(a, b)| ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt()))
        .collect())
}

/// Gravity's torque on the whole machine about O at full reach: the scale static residuals are judged by.
fn torque_scale(model: &Model) -> f64 {
    model.machine.links.iter().map(|l| l.mass_kg * model.sim.gravity_m_per_s2 * l.length_m).sum()
}

/// The static balance at working angles `a` (every coordinate's; the undercarriage's are 0).
fn balance<const N: usize, M: Mechanism<N>>(model: &Model, system: &System<N, M>, a: &Vector<N>) -> Result<Vector<N>, SimError> {
    let base = model.machine.base_dof();
    let link = |i: usize| model.machine.links[i - base].name.clone();
    let mut q0 = *a;
    if let (Some(s), true) = (&system.supports, base > 0) {
        // Start sunk as if the four supports shared the weight: every support pressing, away from the law's kink at y = 0.
        let weight: f64 = model.machine.tree.bodies().iter().map(|b| b.mass_kg).sum::<f64>() * model.sim.gravity_m_per_s2;
        q0[0] = -weight / (SUPPORTS as f64 * s.law.stiffness_n_per_m);
    }
    let q = statics::balance(system, a, &q0, base, torque_scale(model)).map_err(|e| match e {
        statics::BalanceError::FreeJoint(i) => SimError::FreeJointStatic { link: link(i) },
        statics::BalanceError::NoConvergence(r) => SimError::NoBalance { residual_n_m: r },
        statics::BalanceError::Collapsed(i) => SimError::CylinderWithoutLength { link: link(i) },
    });
    match q {
        // On supports the usual reason: too few of them press to hold the machine up. How far
        // from standing it is, said by its margins standing level at the working angles.
        Err(SimError::NoBalance { residual_n_m }) if base > 0 => {
            let (line, margin_m) = stability::smallest(&system.stability(&system.mech.kinematics(a)).margins_m);
            Err(SimError::Tips { residual_n_m, margin_m, line: stability::line_name(line) })
        }
        q => q,
    }
}

/// One run in progress, for a machine of `N` coordinates whose dynamics `M` computes.
pub struct Simulation<'m, const N: usize, M: Mechanism<N>> {
    model: &'m Model,
    system: System<N, M>,
    edge: Edge,
    t: f64,
    step: u64,
    y: State<N>,
    /// The right-hand side at `(t, y)` while `here_valid`: the next step's first stage, and the
    /// kinematics and drive its inner stages take their trigonometry from. `end` is the trial
    /// step's end, evaluated in place; taking the step swaps the two boxes (pointers) where it
    /// copied a kilobyte out and back, which was a twentieth of a step.
    here: Box<Derivative<N, M::Kin>>,
    here_valid: bool,
    end: Box<Derivative<N, M::Kin>>,
    /// [`Model::steps`], taken once.
    steps: u64,
    /// Kinematics and drive with their trigonometry computed exactly, at most [`ANCHOR_STEPS`]
    /// steps ago: each step's end takes its sines and cosines from these by the short series
    /// ([`chain::sin_cos_near`]), never from a chain of earlier series, so nothing accumulates.
    anchor: Option<(M::Kin, DriveState<N>)>,
    holds: Vec<Hold>,
    /// Which of the undercarriage's supports press, and which of the oil columns' valves are
    /// open; changed only at located events.
    modes: Modes<N>,
    /// When each oil column's valve last switched (so that it cannot switch back at the same
    /// instant), in [`valve::ALL`]'s order, and how long each column has had a relief open.
    valve_switched_at: [[f64; 4]; N],
    relief_open_s: [f64; N],
    /// Where the run ended before its duration: an oil column at an end of its stroke.
    stroke_end: Option<StrokeEnd>,
    /// How long each support has carried nothing, and when it last switched (so that it cannot switch back at the same instant).
    lifted_s: [f64; SUPPORTS],
    switched_at: [f64; SUPPORTS],
    /// The tipping lines the mass centre is outside of now (each tipping over one, located,
    /// sets it; coming back inside by [`BACK_INSIDE_M`] clears it).
    outside: [bool; SUPPORTS],
    /// Obstacles that take no further part (`first` strikes, once struck).
    retired: Vec<bool>,
    /// The last gap to each obstacle computed exactly, and where the edge was then: the gap can
    /// have shrunk since by no more than the edge has moved, which spares most queries.
    gaps: Vec<GapRef>,
    impact_loss_j: f64,
    initial_total_j: f64,
    /// The run's extremes and the ledger's worst error so far, from every step's end.
    extremes: Extremes,
}

/// The run's extremes and its ledger's worst error, taken at every step's end (and the start),
/// straight from the right-hand side there: the summary's numbers cover every step, though the
/// observers are handed only the samples they want.
#[derive(Clone, Debug)]
struct Extremes {
    /// Per coordinate: min and max of the value, then of the rate.
    range: [[f64; 4]; MAX_COORDINATES],
    /// Per link: min and max of the deflection rate, and the largest cylinder force's magnitude.
    phidot: [(f64, f64); MAX_LINKS],
    force: [f64; MAX_LINKS],
    /// Per link's oil column: largest cap- and rod-side pressure, smallest of either, and the
    /// stroke's min and max (taken only on a machine with one).
    oil: [[f64; 5]; MAX_LINKS],
    support_force: [f64; SUPPORTS],
    max_error_j: f64,
    scale_j: f64,
    /// The smallest margin to tipping so far, its line and when (docs/model.md §10).
    margin_min_m: f64,
    margin_line: usize,
    margin_at_s: f64,
}

impl Extremes {
    /// Widens them by the state `y`, `d` the right-hand side there and `ledger` its ledger;
    /// the first `base` coordinates are the undercarriage's.
    ///
    /// Plain comparisons rather than `f64::min`/`max`, whose NaN handling tripled the work: the
    /// state is finite (every step checks it), and the ledger's terms are sums of its parts.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn widen<const N: usize, K>(
        &mut self,
        y: &State<N>,
        d: &Derivative<N, K>,
        ledger: &Ledger,
        initial_total_j: f64,
        base: usize,
        supports: bool,
        hydraulic: bool,
    ) {
        let lower = |m: &mut f64, x: f64| *m = if x < *m { x } else { *m };
        let upper = |m: &mut f64, x: f64| *m = if x > *m { x } else { *m };
        for j in 0..N {
            let (q, qd) = (y.q[j], y.qd[j]);
            let r = &mut self.range[j];
            lower(&mut r[0], q);
            upper(&mut r[1], q);
            lower(&mut r[2], qd);
            upper(&mut r[3], qd);
        }
        for i in base..N {
            let phidot = y.qd[i] - d.drive.ad[i];
            let p = &mut self.phidot[i - base];
            lower(&mut p.0, phidot);
            upper(&mut p.1, phidot);
            upper(&mut self.force[i - base], d.cylinders[i].force_n.abs());
        }
        if supports {
            for k in 0..SUPPORTS {
                upper(&mut self.support_force[k], d.supports[k].force_n);
            }
        }
        if hydraulic {
            for i in base..N {
                let c = &d.cylinders[i];
                let o = &mut self.oil[i - base];
                upper(&mut o[0], c.p_cap_pa);
                upper(&mut o[1], c.p_rod_pa);
                lower(&mut o[2], c.p_cap_pa.min(c.p_rod_pa));
                lower(&mut o[3], c.stroke_m);
                upper(&mut o[4], c.stroke_m);
            }
        }
        upper(&mut self.max_error_j, (ledger.total_j() - initial_total_j).abs());
        upper(&mut self.scale_j, ledger.scale_j());
    }

    /// Widens the smallest margin by those at `t_s`.
    #[inline(always)]
    fn widen_stability(&mut self, t_s: f64, margins_m: &[f64; SUPPORTS]) {
        for (line, &m) in margins_m.iter().enumerate() {
            if m < self.margin_min_m {
                (self.margin_min_m, self.margin_line, self.margin_at_s) = (m, line, t_s);
            }
        }
    }
}

impl Default for Extremes {
    fn default() -> Self {
        Self {
            range: [[f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY]; MAX_COORDINATES],
            phidot: [(f64::INFINITY, f64::NEG_INFINITY); MAX_LINKS],
            force: [0.0; MAX_LINKS],
            oil: [[f64::NEG_INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY]; MAX_LINKS],
            support_force: [0.0; SUPPORTS],
            max_error_j: 0.0,
            scale_j: 0.0,
            margin_min_m: f64::INFINITY,
            margin_line: 0,
            margin_at_s: 0.0,
        }
    }
}

impl<'m, const N: usize, M: Mechanism<N> + FromModel> Simulation<'m, N, M> {
    pub fn new(model: &'m Model) -> Result<Self, SimError> {
        if model.machine.tree.dof() != N {
            return Err(SimError::LinkCount(model.machine.tree.dof()));
        }
        let system = system::<N, M>(model)?;
        let start = system.drive_state(0.0, None);
        let (a0, ad0) = (start.a, start.ad);
        let q0 = match model.sim.start {
            Start::Static => balance(model, &system, &a0)?,
            Start::Rigid => a0,
        };
        // The oil holds the pose: the pressures that balance the load there (docs/model.md §9).
        let strict = model.sim.start == Start::Static;
        let oil = statics::start_oil(&system, &q0, &a0, strict, torque_scale(model))
            .map_err(|e| SimError::NoOilBalance { residual_n_m: if let statics::BalanceError::NoConvergence(r) = e { r } else { 0.0 } })?;
        let base = model.machine.base_dof();
        let qd0 = ad0 + Vector::<N>::from_fn(|i, _| i.checked_sub(base).and_then(|l| model.initial_phidot.get(l)).copied().unwrap_or(0.0));
        // The supports press, and the valves are open, where their laws themselves say so at the start.
        let mut modes = Modes::<N>::default();
        if let Some(s) = &system.supports {
            let (states, ..) = s.forces(&system.mech, &system.mech.kinematics(&q0), &qd0, None);
            modes.supports = states.map(|x| x.force_n > 0.0);
        }
        modes.valves = valves_at(&system, &oil);
        let y = State { q: q0, qd: qd0, work: Work::default(), oil };
        let here = Box::new(system.derivative(&start, &y, &[], &modes, None).map_err(|e| dynamics_error(model, 0.0, e))?);
        let mut sim = Self {
            model,
            system,
            edge: Edge::new(&model.machine),
            t: 0.0,
            step: 0,
            y,
            end: here.clone(),
            here,
            here_valid: true,
            steps: model.steps(),
            anchor: None,
            holds: Vec::new(),
            modes,
            valve_switched_at: [[f64::NEG_INFINITY; 4]; N],
            relief_open_s: [0.0; N],
            stroke_end: None,
            lifted_s: [0.0; SUPPORTS],
            switched_at: [f64::NEG_INFINITY; SUPPORTS],
            outside: [false; SUPPORTS],
            retired: vec![false; model.obstacles.len()],
            gaps: vec![GapRef { gap_m: f64::INFINITY, edge: EdgePlace::default() }; model.obstacles.len()],
            impact_loss_j: 0.0,
            initial_total_j: 0.0,
            extremes: Extremes::default(),
        };
        let edge0 = sim.place(&sim.here.kin);
        for (i, o) in model.obstacles.iter().enumerate() {
            // At any distance: an edge that starts deep inside a large obstacle is as wrong as one just inside.
            let gap = sim.edge.signed_gap(&edge0, o)?;
            if gap < 0.0 {
                return Err(SimError::StartsInside { index: i, obstacle: o.name.clone(), depth_m: -gap });
            }
            sim.gaps[i] = GapRef { gap_m: sim.edge.gap(&edge0, o)?, edge: edge0 };
        }
        sim.initial_total_j = sim.ledger_of(&sim.here).total_j();
        Ok(sim)
    }
}

impl<const N: usize, M: Mechanism<N>> Simulation<'_, N, M> {
    pub fn time(&self) -> f64 {
        self.t
    }

    pub fn finished(&self) -> bool {
        self.step >= self.steps || self.stroke_end.is_some()
    }

    /// Where the cutting edge is at configuration `k`.
    fn place(&self, k: &M::Kin) -> EdgePlace {
        EdgePlace { middle_m: self.system.mech.edge_point(k), axis: self.system.mech.edge_axis(k) }
    }

    /// Inlined, so that the derivative is built where the trial holds it rather than copied there.
    #[inline(always)]
    fn rhs(&self, t: f64, drive: &DriveState<N>, y: &State<N>, near: Option<&M::Kin>) -> Result<Derivative<N, M::Kin>, SimError> {
        self.system.derivative(drive, y, &self.holds, &self.modes, near).map_err(|e| dynamics_error(self.model, t, e))
    }

    #[inline(always)]
    fn stage(&self, t: f64, drive: &DriveState<N>, y: &State<N>, near: &M::Kin) -> Result<Rates<N>, SimError> {
        self.system.rates(drive, y, &self.holds, &self.modes, near).map_err(|e| dynamics_error(self.model, t, e))
    }

    /// Makes `here` the right-hand side at `(t, y)` if it is not already.
    #[inline(always)]
    fn ensure_here(&mut self) -> Result<(), SimError> {
        if !self.here_valid {
            *self.here = self.rhs(self.t, &self.system.drive_state(self.t, None), &self.y, None)?;
            self.here_valid = true;
        }
        Ok(())
    }

    /// One classical RK4 step of size `h` from `(t, y)`, whose right-hand side is `here`; returns
    /// the new state and the drive at its end, its trigonometry from `near` where it can.
    #[inline(always)]
    fn rk4(
        &self,
        t: f64,
        y: &State<N>,
        here: &Derivative<N, M::Kin>,
        h: f64,
        near: Option<&DriveState<N>>,
    ) -> Result<(State<N>, DriveState<N>), SimError> {
        let mid = self.system.drive_state(t + 0.5 * h, Some(&here.drive));
        let end = self.system.drive_state(t + h, near);
        let (k1, near) = (&here.rates, &here.kin);
        let oil = self.system.hydraulic;
        let k2 = self.stage(t + 0.5 * h, &mid, &y.axpy(0.5 * h, k1, oil), near)?;
        let k3 = self.stage(t + 0.5 * h, &mid, &y.axpy(0.5 * h, &k2, oil), near)?;
        let k4 = self.stage(t + h, &end, &y.axpy(h, &k3, oil), near)?;
        let next = State {
            q: y.q + (k1.qd + (k2.qd + k3.qd) * 2.0 + k4.qd) * (h / 6.0),
            qd: y.qd + (k1.qdd + (k2.qdd + k3.qdd) * 2.0 + k4.qdd) * (h / 6.0),
            work: y.work.rk4(h, [&k1.work_rate, &k2.work_rate, &k3.work_rate, &k4.work_rate]),
            oil: if oil { y.oil.rk4(h, [&k1.oil, &k2.oil, &k3.oil, &k4.oil]) } else { y.oil },
        };
        self.check_finite(t + h, &next)?;
        Ok((next, end))
    }

    #[inline(always)]
    fn check_finite(&self, t: f64, y: &State<N>) -> Result<(), SimError> {
        // Any NaN or infinity makes the sum non-finite: one test on the hot path, the search only on failure.
        if (y.q.sum() + y.qd.sum()).is_finite() && y.work.is_finite() && (!self.system.hydraulic || y.oil.is_finite()) {
            return Ok(());
        }
        let names = self.model.machine.coordinate_names();
        let base = self.model.machine.base_dof();
        let what = |i: usize| {
            if i < base { format!("the undercarriage's {}", names[i]) } else { format!("the joint angle q of link `{}`", names[i]) }
        };
        let bad = |quantity: String, value: f64| Err(SimError::NonFinite { t_s: t, quantity, value });
        for i in 0..N {
            if !y.q[i].is_finite() {
                return bad(what(i), y.q[i]);
            }
            if !y.qd[i].is_finite() {
                return bad(format!("the rate of {}", what(i)), y.qd[i]);
            }
            for (side, p) in [("cap", y.oil.p_cap[i]), ("rod", y.oil.p_rod[i])] {
                if !p.is_finite() {
                    return bad(format!("the {side}-side pressure of link `{}`'s cylinder", names[i]), p);
                }
            }
        }
        let w = &y.work;
        for (name, v) in [
            ("the damper loss", w.damper_j),
            ("the drive work", w.drive_j),
            ("the contact work", w.contact_j),
            ("the supports' loss", w.support_j),
        ] {
            if !v.is_finite() {
                return bad(name.to_string(), v);
            }
        }
        // Finite terms whose sum overflowed: nothing is wrong yet.
        Ok(())
    }

    /// Advances one step of `dt_s` (shorter at the end), splitting it at every impact inside,
    /// in the phases of `mj_step`'s kind: integrate to the step's end; locate the first contact
    /// inside it, and if there is one, strike there and integrate the rest; else release the
    /// holds that would pull, and emit the sample.
    #[inline(always)]
    pub fn step(&mut self, observer: &mut dyn Observer) -> Result<(), SimError> {
        let dt = self.model.sim.dt_s;
        let t_end = ((self.step + 1) as f64 * dt).min(self.model.sim.duration_s);
        for _ in 0..MAX_EVENTS_PER_STEP {
            self.refresh_holds()?;
            let trial = self.integrate(t_end)?;
            if let Some((found, tau)) = self.locate(&trial)? {
                let done = match found {
                    Found::Contact(obstacle) => self.strike(&trial, obstacle, tau, observer)?,
                    Found::Support(k) => self.switch(&trial, k, tau, observer)?,
                    Found::Tipping(line) => self.tip(&trial, line, tau, observer)?,
                    Found::Valve(i, bit) => self.switch_valve(&trial, i, bit, tau, observer)?,
                    Found::Stroke(i, extended) => self.end_of_stroke(i, extended, tau, observer)?,
                };
                if done {
                    return Ok(());
                }
                continue;
            }
            self.accept(&trial);
            self.release_pulling(observer)?;
            self.emit(observer);
            return Ok(());
        }
        Err(SimError::Chattering { t_s: t_end })
    }

    /// Integrate: one RK4 step from now to `t_end`, not yet taken. Its end takes its trigonometry
    /// from the anchor, refreshed exactly every [`ANCHOR_STEPS`] steps.
    #[inline(always)]
    fn integrate(&mut self, t_end: f64) -> Result<Trial<N>, SimError> {
        let h = t_end - self.t;
        self.ensure_here()?;
        let anchor = self.anchor.as_ref().filter(|_| !self.step.is_multiple_of(ANCHOR_STEPS));
        let (next, drive_end) = self.rk4(self.t, &self.y, &self.here, h, anchor.map(|a| &a.1))?;
        // Matched rather than mapped and `?`-ed: each change of the result's type copied the
        // derivative's kilobyte once more.
        match self.system.derivative(&drive_end, &next, &self.holds, &self.modes, anchor.map(|a| &a.0)) {
            Ok(d) => *self.end = d,
            Err(e) => return Err(dynamics_error(self.model, t_end, e)),
        }
        if anchor.is_none() {
            self.anchor = Some((self.end.kin, self.end.drive));
        }
        Ok(Trial { t_end, h, next })
    }

    /// Locate: the earliest event inside the trial step — an obstacle it passes into, a
    /// support that lifts off or touches down, or the mass centre leaving the support polygon —
    /// and how far into the step.
    #[inline(always)]
    fn locate(&mut self, trial: &Trial<N>) -> Result<Option<(Found, f64)>, SimError> {
        let contact = self.first_crossing(&trial.next, trial.h)?.map(|(i, t)| (Found::Contact(i), t));
        let support = self.first_switch(trial)?.map(|(k, t)| (Found::Support(k), t));
        let tipping = self.first_tipping(trial)?.map(|(l, t)| (Found::Tipping(l), t));
        // The oil columns' valves and strokes (docs/model.md §9), only on a machine with one.
        let oil = if self.system.hydraulic { self.first_valve(trial)? } else { None };
        Ok([contact, support, tipping, oil].into_iter().flatten().fold(None, |best: Option<(Found, f64)>, e| match best {
            Some(b) if b.1 <= e.1 => Some(b),
            _ => Some(e),
        }))
    }

    /// The earliest tipping line the mass centre passes outside of inside the trial step, and
    /// when: its margin, positive at the step's start and negative at its end, located to
    /// [`MARGIN_TOL_M`] on true RK4 sub-steps as a support's switch is.
    #[inline(always)]
    fn first_tipping(&self, trial: &Trial<N>) -> Result<Option<(usize, f64)>, SimError> {
        if self.system.supports.is_none() {
            return Ok(None);
        }
        let mut best: Option<(usize, f64)> = None;
        for line in 0..SUPPORTS {
            let end = self.end.stability.margins_m[line];
            if self.outside[line] || !(end < 0.0) {
                continue;
            }
            let start = self.here.stability.margins_m[line];
            let tau = if start > 0.0 {
                let at = |s: f64| -> Result<f64, SimError> {
                    let (y, _) = self.rk4(self.t, &self.y, &self.here, s, Some(&self.here.drive))?;
                    Ok(self.system.stability(&self.system.mech.kinematics(&y.q)).margins_m[line])
                };
                rootfind::illinois(at, (0.0, start), (trial.h, end), None, MARGIN_TOL_M)?
            } else {
                0.0
            };
            if best.is_none_or(|(_, b)| tau < b) {
                best = Some((line, tau));
            }
        }
        Ok(best)
    }

    /// The mass centre leaves the support polygon over `line` `tau` into the trial: steps there
    /// and reports the tipping (docs/model.md §10); `true` when that finished the step.
    fn tip(&mut self, trial: &Trial<N>, line: usize, tau: f64, observer: &mut dyn Observer) -> Result<bool, SimError> {
        self.step_into(tau)?;
        self.outside[line] = true;
        let at = self.sample()?;
        observer.support(&SupportEvent { t_s: self.t, kind: SupportEventKind::Tipping, support: stability::line_name(line) }, &at);
        self.end_split(trial, tau, observer)
    }

    /// The earliest oil-column event inside the trial step — a valve that opens or closes, or an
    /// end of stroke — and when (docs/model.md §9), located on true RK4 sub-steps.
    fn first_valve(&self, trial: &Trial<N>) -> Result<Option<(Found, f64)>, SimError> {
        let mut best: Option<(Found, f64)> = None;
        let mut consider = |found: Found, tau: f64| {
            if best.is_none_or(|(_, b)| tau < b) {
                best = Some((found, tau));
            }
        };
        let sub = |s: f64| -> Result<State<N>, SimError> { Ok(self.rk4(self.t, &self.y, &self.here, s, Some(&self.here.drive))?.0) };
        for i in 0..N {
            let Some(column) = self.system.oil_column(i) else { continue };
            let valves = self.modes.valves[i];
            let p = |y: &State<N>| [y.oil.p_cap[i], y.oil.p_rod[i]];
            for (b, bit) in valve::ALL.into_iter().enumerate() {
                let end = column.valve_signal(p(&trial.next), valves, bit);
                if !(end < 0.0) {
                    continue;
                }
                let start = column.valve_signal(p(&self.y), valves, bit);
                let tau = if start > 0.0 {
                    let at = |s: f64| -> Result<f64, SimError> { Ok(column.valve_signal(p(&sub(s)?), valves, bit)) };
                    rootfind::illinois(at, (0.0, start), (trial.h, end), None, PRESSURE_TOL_PA)?
                } else if self.valve_switched_at[i][b] == self.t {
                    // It switched at this very instant and would switch straight back (a graze): keep its branch.
                    continue;
                } else {
                    0.0
                };
                consider(Found::Valve(i, bit), tau);
            }
            // The stroke's two ends, `s ≥ 0` and `S − s ≥ 0`.
            let stroke = |kin: &M::Kin| self.system.oil_length(kin, i) - column.closed;
            let s_end = self.end.cylinders[i].stroke_m;
            for (extended, signal) in [(false, s_end), (true, column.stroke - s_end)] {
                if !(signal < 0.0) {
                    continue;
                }
                let room = |s: f64| if extended { column.stroke - s } else { s };
                let start = room(self.here.cylinders[i].stroke_m);
                let tau = if start > 0.0 {
                    let at = |h: f64| -> Result<f64, SimError> {
                        let y = sub(h)?;
                        Ok(room(stroke(&self.system.mech.kinematics(&y.q))))
                    };
                    rootfind::illinois(at, (0.0, start), (trial.h, signal), None, STROKE_TOL_M)?
                } else {
                    0.0
                };
                consider(Found::Stroke(i, extended), tau);
            }
        }
        Ok(best)
    }

    /// Coordinate `i`'s oil column's valve `bit` opens or closes `tau` into the trial: steps
    /// there and switches it; `true` when that finished the step.
    fn switch_valve(&mut self, trial: &Trial<N>, i: usize, bit: u8, tau: f64, observer: &mut dyn Observer) -> Result<bool, SimError> {
        self.step_into(tau)?;
        self.modes.valves[i] ^= bit;
        if let Some(b) = valve::ALL.iter().position(|&v| v == bit) {
            self.valve_switched_at[i][b] = self.t;
        }
        self.end_split(trial, tau, observer)
    }

    /// Coordinate `i`'s oil column reaches an end of its stroke `tau` into the step: the run
    /// steps there and ends cleanly (docs/model.md §9), the state there its last sample.
    fn end_of_stroke(&mut self, i: usize, extended: bool, tau: f64, observer: &mut dyn Observer) -> Result<bool, SimError> {
        self.step_into(tau)?;
        self.step += 1;
        let base = self.model.machine.base_dof();
        self.stroke_end = Some(StrokeEnd { t_s: self.t, link: i - base, extended });
        let d = self.now()?;
        let t = self.t;
        self.offer(Some(&d), observer);
        // The last state is recorded whether or not its instant fell due.
        if !observer.wants(t) {
            observer.sample(&self.sample_of(&d));
        }
        Ok(true)
    }

    /// The earliest support whose law changes branch inside the trial step, and when.
    fn first_switch(&self, trial: &Trial<N>) -> Result<Option<(usize, f64)>, SimError> {
        let Some(supports) = &self.system.supports else {
            return Ok(None);
        };
        let c = supports.law.stiffness_n_per_m;
        let mut best: Option<(usize, f64)> = None;
        for k in 0..SUPPORTS {
            let end = switch_signal(self.modes.supports[k], &self.end.supports[k], c);
            if !(end < 0.0) {
                continue;
            }
            let mech = &self.system.mech;
            let signal = |y: &State<N>, kin: &M::Kin| {
                let (states, ..) = supports.forces(mech, kin, &y.qd, Some(&self.modes.supports));
                switch_signal(self.modes.supports[k], &states[k], c)
            };
            let start = signal(&self.y, &self.here.kin);
            let tau = if start > 0.0 {
                let at = |s: f64| -> Result<f64, SimError> {
                    let (y, _) = self.rk4(self.t, &self.y, &self.here, s, Some(&self.here.drive))?;
                    Ok(signal(&y, &mech.kinematics(&y.q)))
                };
                // To a force of c × 1e-12 m: the instant to well under 1e-8 s at any rate the support moves with.
                rootfind::illinois(at, (0.0, start), (trial.h, end), None, c * 1e-12)?
            } else if self.switched_at[k] == self.t {
                // It switched at this very instant and would switch straight back (a graze): keep its branch.
                continue;
            } else {
                0.0
            };
            if best.is_none_or(|(_, b)| tau < b) {
                best = Some((k, tau));
            }
        }
        Ok(best)
    }

    /// Support `k` changes branch `tau` into the trial: steps there, switches it, and reports it
    /// (and a pair lift-off, if its pair is now off); `true` when that finished the step.
    fn switch(&mut self, trial: &Trial<N>, k: usize, tau: f64, observer: &mut dyn Observer) -> Result<bool, SimError> {
        self.step_into(tau)?;
        let was = self.modes.supports;
        self.modes.supports[k] = !self.modes.supports[k];
        self.switched_at[k] = self.t;
        let at = self.sample()?;
        let kind = if self.modes.supports[k] { SupportEventKind::TouchDown } else { SupportEventKind::LiftOff };
        observer.support(&SupportEvent { t_s: self.t, kind, support: SUPPORT_NAMES[k] }, &at);
        let off = |m: &SupportModes, pair: &[usize; 2]| pair.iter().all(|&i| !m[i]);
        for (name, pair) in &stability::LINES {
            if off(&self.modes.supports, pair) && !off(&was, pair) {
                observer.support(&SupportEvent { t_s: self.t, kind: SupportEventKind::PairLiftOff, support: name }, &at);
            }
        }
        self.end_split(trial, tau, observer)
    }

    /// Steps `tau` into the trial, to an event located there.
    fn step_into(&mut self, tau: f64) -> Result<(), SimError> {
        self.y = if tau > 0.0 { self.rk4(self.t, &self.y, &self.here, tau, Some(&self.here.drive))?.0 } else { self.y };
        self.advance_lifted(tau);
        self.t += tau;
        self.here_valid = false;
        Ok(())
    }

    /// After an event `tau` into the trial: `true`, with the step done and its sample emitted,
    /// when the event fell on the step's end; else `false`, the rest of the step still to go.
    fn end_split(&mut self, trial: &Trial<N>, tau: f64, observer: &mut dyn Observer) -> Result<bool, SimError> {
        if tau < trial.h {
            return Ok(false);
        }
        self.t = trial.t_end;
        self.step += 1;
        let d = self.now()?;
        self.offer(Some(&d), observer);
        Ok(true)
    }

    /// Time passes by `dt` with the supports' branches and the valves as they are.
    #[inline(always)]
    fn advance_lifted(&mut self, dt: f64) {
        if self.system.supports.is_some() {
            for k in 0..SUPPORTS {
                if !self.modes.supports[k] {
                    self.lifted_s[k] += dt;
                }
            }
        }
        if self.system.hydraulic {
            for i in 0..N {
                if self.modes.valves[i] & (valve::RELIEF_CAP | valve::RELIEF_ROD) != 0 {
                    self.relief_open_s[i] += dt;
                }
            }
        }
    }

    /// Impact: steps to the contact `tau` into the trial and applies the impact map there;
    /// `true` when that finished the step (the contact fell on its end).
    fn strike(&mut self, trial: &Trial<N>, obstacle: usize, tau: f64, observer: &mut dyn Observer) -> Result<bool, SimError> {
        self.step_into(tau)?;
        let before = self.sample()?;
        if let Some(event) = self.impact(obstacle)? {
            observer.impact(&event, &before, &self.sample()?);
        }
        self.end_split(trial, tau, observer)
    }

    /// The trial step is taken: its end is now, and the right-hand side there the next step's start.
    #[inline(always)]
    fn accept(&mut self, trial: &Trial<N>) {
        self.advance_lifted(trial.h);
        self.t = trial.t_end;
        self.y = trial.next;
        std::mem::swap(&mut self.here, &mut self.end);
        self.here_valid = true;
    }

    /// Emit: the step is done; its end (the right-hand side there, now `here`) is tallied and offered to the observer.
    #[inline(always)]
    fn emit(&mut self, observer: &mut dyn Observer) {
        self.step += 1;
        self.offer(None, observer);
    }

    /// The state now: into the extremes, and to the observer if it wants it. `fresh` is the
    /// right-hand side now where it is not `here`.
    #[inline(always)]
    fn offer(&mut self, fresh: Option<&Derivative<N, M::Kin>>, observer: &mut dyn Observer) {
        let d = fresh.unwrap_or(&self.here);
        let ledger = self.ledger_of(d);
        let (base, supports) = (self.model.machine.base_dof(), self.system.supports.is_some());
        self.extremes.widen(&self.y, d, &ledger, self.initial_total_j, base, supports, self.system.hydraulic);
        if supports {
            let margins = &d.stability.margins_m;
            self.extremes.widen_stability(self.t, margins);
            for (outside, &m) in self.outside.iter_mut().zip(margins) {
                *outside &= !(m > BACK_INSIDE_M);
            }
        }
        if observer.wants(self.t) {
            observer.sample(&self.sample_of(d));
        }
    }

    /// The gap to obstacle `i` with the edge at `edge`; `+∞` for an obstacle out of play (held or retired).
    fn gap_now(&self, i: usize, edge: &EdgePlace) -> Result<f64, SimError> {
        if self.retired[i] || self.holds.iter().any(|h| h.obstacle == i) {
            return Ok(f64::INFINITY);
        }
        Ok(self.edge.gap(edge, &self.model.obstacles[i])?)
    }

    /// Takes every obstacle's gap afresh with the edge at `edge`.
    fn refresh_gaps(&mut self, edge: &EdgePlace) -> Result<(), SimError> {
        for i in 0..self.gaps.len() {
            self.gaps[i] = GapRef { gap_m: self.gap_now(i, edge)?, edge: *edge };
        }
        Ok(())
    }

    /// The earliest obstacle whose gap turns negative within the step, and the time into the step.
    #[inline(always)]
    fn first_crossing(&mut self, next: &State<N>, h: f64) -> Result<Option<(usize, f64)>, SimError> {
        let mut best: Option<(usize, f64)> = None;
        let (start, end) = (self.place(&self.here.kin), self.place(&self.end.kin));
        let half_width = self.edge.half_width();
        for i in 0..self.gaps.len() {
            if self.gaps[i].lower_bound(&end, half_width) > 0.0 {
                continue;
            }
            let g1 = self.gap_now(i, &end)?;
            if !(g1 < 0.0) {
                self.gaps[i] = GapRef { gap_m: g1, edge: end };
                continue;
            }
            let g0 = if self.gaps[i].edge == start { self.gaps[i].gap_m } else { self.gap_now(i, &start)? };
            if g0 < -GAP_TOL_M {
                continue;
            }
            let tau = if g0 <= GAP_TOL_M { 0.0 } else { self.contact_time(i, next, h, g0, g1)? };
            if best.is_none_or(|(_, b)| tau < b) {
                best = Some((i, tau));
            }
        }
        Ok(best)
    }

    /// Time into the step at which the gap to obstacle `i` closes: first on the dense output,
    /// then polished on true RK4 sub-steps so the state the impact acts on has `|gap| < GAP_TOL_M`.
    fn contact_time(&self, i: usize, next: &State<N>, h: f64, g0: f64, g1: f64) -> Result<f64, SimError> {
        let here = &*self.here;
        let obstacle = &self.model.obstacles[i];
        let mech = &self.system.mech;
        let dense_gap = |s: f64| {
            let q = rootfind::hermite(&self.y.q, &self.y.qd, &next.q, &next.qd, h, s);
            self.edge.gap(&self.place(&mech.kinematics(&q)), obstacle)
        };
        let guess = rootfind::illinois(dense_gap, (0.0, g0), (h, g1), None, 0.1 * GAP_TOL_M)?;
        let true_gap = |s: f64| -> Result<f64, SimError> {
            let (y, _) = self.rk4(self.t, &self.y, here, s, Some(&here.drive))?;
            Ok(self.edge.gap(&self.place(&mech.kinematics(&y.q)), obstacle)?)
        };
        rootfind::illinois(true_gap, (0.0, g0), (h, g1), Some(guess), GAP_TOL_M)
    }

    /// Re-reads each held contact's normal and gap from the collision layer at the step's start.
    #[inline(always)]
    fn refresh_holds(&mut self) -> Result<(), SimError> {
        if self.holds.is_empty() {
            return Ok(());
        }
        self.ensure_here()?;
        let edge = self.place(&self.here.kin);
        let mut kept = Vec::with_capacity(self.holds.len());
        let mut changed = false;
        for hold in &self.holds {
            // The reported point, like an impact's, is the middle of an edge lying flat on a face.
            if let Some(c) = self.edge.contact_for_report(&edge, &self.model.obstacles[hold.obstacle])? {
                let fresh = Hold::at(hold.obstacle, &c, &edge);
                // On a flat face the constraint is the same one: keep the derivative already taken.
                let same_normal = (0..3).all(|k| (fresh.normal[k] - hold.normal[k]).abs() < 1e-13);
                changed |= !same_normal || (fresh.gap0 - hold.gap(edge.middle_m, edge.axis)).abs() > 1e-13;
                kept.push(fresh);
            } else {
                changed = true;
            }
        }
        self.holds = kept;
        if changed {
            self.here_valid = false;
        }
        Ok(())
    }

    /// Lets go of every hold that would have to pull at the step's end.
    #[inline(always)]
    fn release_pulling(&mut self, observer: &mut dyn Observer) -> Result<(), SimError> {
        let d = &*self.here;
        if !d.pulling.iter().take(self.holds.len()).any(|&p| p) {
            return Ok(());
        }
        let (pulling, edge) = (d.pulling, self.place(&d.kin));
        let mut k = 0;
        let t = self.t;
        self.holds.retain(|h| {
            let keep = !pulling[k];
            k += 1;
            if !keep {
                observer.release(&ReleaseEvent { t_s: t, obstacle: h.obstacle });
            }
            keep
        });
        self.here_valid = false;
        // The released obstacles are in play again.
        self.refresh_gaps(&edge)
    }

    /// The right-hand side now, taken afresh.
    fn now(&self) -> Result<Derivative<N, M::Kin>, SimError> {
        self.rhs(self.t, &self.system.drive_state(self.t, None), &self.y, None)
    }

    /// The state now, with its energy ledger.
    pub fn sample(&mut self) -> Result<Sample, SimError> {
        Ok(self.sample_of(&self.now()?))
    }

    /// The energy ledger at `(t, y)` from the right-hand side `d` taken there (docs/model.md §5).
    #[inline]
    fn ledger_of(&self, d: &Derivative<N, M::Kin>) -> Ledger {
        Ledger {
            kinetic_j: d.kinetic_j,
            gravity_j: self.system.mech.gravity_energy(&d.kin),
            spring_j: d.cylinders.iter().map(|c| c.spring_energy_j).sum(),
            damper_loss_j: self.y.work.damper_j,
            impact_loss_j: self.impact_loss_j,
            drive_work_j: self.y.work.drive_j,
            contact_work_j: self.y.work.contact_j,
            support_spring_j: d.support_energy_j,
            support_loss_j: self.y.work.support_j,
            oil_j: if self.system.hydraulic { d.cylinders.iter().map(|c| c.oil_energy_j).sum() } else { 0.0 },
            flow_work_j: self.y.oil.flow_j,
            compressibility_work_j: self.y.oil.compress_j,
            relief_loss_j: self.y.oil.relief_j.sum(),
            leakage_loss_j: self.y.oil.leakage_j,
            makeup_loss_j: self.y.oil.makeup_j,
            friction_loss_j: self.y.oil.friction_j,
        }
    }

    /// The sample at `(t, y)` from the right-hand side `d` taken there.
    fn sample_of(&self, d: &Derivative<N, M::Kin>) -> Sample {
        let mech = &self.system.mech;
        let base = self.model.machine.base_dof();
        let mut s = Sample {
            t_s: self.t,
            n: N - base,
            q: [0.0; MAX_LINKS],
            qd: [0.0; MAX_LINKS],
            a: [0.0; MAX_LINKS],
            ad: [0.0; MAX_LINKS],
            cylinders: Default::default(),
            edge_m: mech.edge_point(&d.kin),
            edge_axis: mech.edge_axis(&d.kin),
            ledger: self.ledger_of(d),
            contact_force_n: d.lambda.iter().sum(),
            holds: self.holds.len(),
            contact_point_m: self.holds.first().map_or([0.0; 3], |h| h.point),
            contact_normal: self.holds.first().map_or([0.0; 3], |h| h.normal),
            oil: self.system.hydraulic,
            base: (base == BASE_DOF).then(|| BaseSample {
                q: std::array::from_fn(|i| self.y.q[i]),
                qd: std::array::from_fn(|i| self.y.qd[i]),
                supports: d.supports,
                pressing: self.modes.supports,
                mass_centre_m: d.stability.mass_centre_m,
                margins_m: d.stability.margins_m,
            }),
        };
        for i in base..N {
            s.q[i - base] = self.y.q[i];
            s.qd[i - base] = self.y.qd[i];
            s.a[i - base] = d.drive.a[i];
            s.ad[i - base] = d.drive.ad[i];
            s.cylinders[i - base] = d.cylinders[i];
        }
        s
    }

    /// Steps to the end, collecting the run's totals.
    pub fn run(mut self, observer: &mut dyn Observer) -> Result<RunOutput, SimError> {
        /// The run's events, on their way to the observer.
        struct Collect<'o> {
            inner: &'o mut dyn Observer,
            impacts: Vec<ImpactEvent>,
            releases: Vec<ReleaseEvent>,
            support_events: Vec<SupportEvent>,
        }
        impl Observer for Collect<'_> {
            fn wants(&self, t_s: f64) -> bool {
                self.inner.wants(t_s)
            }
            fn sample(&mut self, s: &Sample) {
                self.inner.sample(s);
            }
            fn impact(&mut self, e: &ImpactEvent, before: &Sample, after: &Sample) {
                self.impacts.push(e.clone());
                self.inner.impact(e, before, after);
            }
            fn release(&mut self, e: &ReleaseEvent) {
                self.releases.push(e.clone());
                self.inner.release(e);
            }
            fn support(&mut self, e: &SupportEvent, at: &Sample) {
                self.support_events.push(e.clone());
                self.inner.support(e, at);
            }
        }
        // `here` is the right-hand side now (made with the simulation, or taken afresh).
        self.ensure_here()?;
        let initial = self.sample_of(&self.here);
        let mut c = Collect { inner: observer, impacts: Vec::new(), releases: Vec::new(), support_events: Vec::new() };
        self.offer(None, &mut c);
        self.step_to_end(&mut c)?;
        let q0 = initial.coordinates();
        let x = &self.extremes;
        let coordinates = (0..N)
            .map(|j| {
                let [min, max, rate_min, rate_max] = x.range[j];
                CoordinateStats { start: q0[j], min, max, rate_min, rate_max }
            })
            .collect();
        let supports = match self.system.supports {
            Some(_) => (0..SUPPORTS).map(|k| SupportStats { force_max_n: x.support_force[k], time_lifted_s: self.lifted_s[k] }).collect(),
            None => Vec::new(),
        };
        let links = self.model.n_links();
        let base = self.model.machine.base_dof();
        let cylinders = (base..N)
            .map(|i| {
                let column = self.system.oil_column(i)?;
                let o = &x.oil[i - base];
                let stroke_start = initial.cylinders[i - base].stroke_m;
                Some(CylinderStats {
                    p_cap_max_pa: o[0],
                    p_rod_max_pa: o[1],
                    p_min_pa: o[2],
                    stroke_start_m: stroke_start,
                    stroke_min_m: o[3],
                    stroke_max_m: o[4],
                    stiffness_start_n_per_m: column.stiffness(stroke_start).0,
                    relief_open_s: self.relief_open_s[i],
                    relief_loss_j: self.y.oil.relief_j[i],
                })
            })
            .collect();
        let stability = self.system.supports.map(|_| StabilityStats {
            start_margins_m: initial.base.map_or([0.0; SUPPORTS], |b| b.margins_m),
            min_margin_m: x.margin_min_m,
            min_line: stability::line_name(x.margin_line),
            min_at_s: x.margin_at_s,
            tipped: c.support_events.iter().find(|e| e.kind == SupportEventKind::Tipping).map(|e| (e.t_s, e.support)),
        });
        Ok(RunOutput {
            cylinders,
            stroke_end: self.stroke_end,
            coordinates,
            supports,
            support_events: c.support_events,
            stability,
            steps: self.step,
            impacts: c.impacts,
            releases: c.releases,
            phidot_min: x.phidot[..links].iter().map(|p| p.0).collect(),
            phidot_max: x.phidot[..links].iter().map(|p| p.1).collect(),
            force_max_n: x.force[..links].to_vec(),
            max_ledger_error_j: x.max_error_j,
            ledger_scale_j: x.scale_j,
            initial,
            last: self.sample()?,
        })
    }

    /// Steps until the run is finished. On x86-64 the loop, with every step's hot path inlined
    /// into it, is compiled a second time for AVX2 and that copy taken where the processor has
    /// it: the three-operand instructions spare the register copies that were a fifth of a
    /// step's instructions. The arithmetic is the same IEEE operations in the same order (Rust
    /// never fuses a multiply and an add), so both copies give the same bits.
    fn step_to_end(&mut self, observer: &mut dyn Observer) -> Result<(), SimError> {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has just been found to have AVX2.
            return unsafe { self.step_to_end_avx2(observer) };
        }
        self.step_loop(observer)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn step_to_end_avx2(&mut self, observer: &mut dyn Observer) -> Result<(), SimError> {
        self.step_loop(observer)
    }

    #[inline(always)]
    fn step_loop(&mut self, observer: &mut dyn Observer) -> Result<(), SimError> {
        while !self.finished() {
            self.step(observer)?;
        }
        Ok(())
    }

    /// Whether `strikes` keeps this obstacle in play after an impact.
    fn strikes_all(&self) -> bool {
        self.model.contact.strikes == Strikes::All
    }
}
