//! A `Frame`: everything the renderer draws at one instant (link poses, cylinders, edge, contact), built the same way from a live sample or a recorded state.

use nalgebra::{Isometry3, Point3};

use koparka_model::{Model, Picture, PictureTime};
use koparka_sim::collision::EdgePlace;
use koparka_sim::{Cadence, ImpactEvent, Observer, PHASE_POST_IMPACT, PHASE_STEP, Sample, SimError, StateRecord};

#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub t_s: f64,
    pub links: Vec<LinkFrame>,
    /// One per link; `None` for a free hinge.
    pub cylinders: Vec<Option<CylinderFrame>>,
    /// The cutting edge: its middle K and its axis (world).
    pub edge: EdgePlace,
    pub contact: Option<ContactFrame>,
    /// Where K has been, oldest first, up to this instant (empty when not known).
    pub trail_m: Vec<[f64; 3]>,
    /// The deepest the edge's axis is inside an obstacle, if it is inside one by more than 1 µm.
    pub penetration: Option<Penetration>,
    /// The undercarriage and platform, for a machine on one.
    pub base: Option<BaseFrame>,
    /// Each obstacle within 1 m of the edge and not touching it: the gap before contact.
    pub gaps: Vec<GapFrame>,
    /// Each link whose drawn body lies inside an obstacle (by more than 1 cm).
    pub overlaps: Vec<Overlap>,
    /// The plane of motion's frame in the world (`x–y` its plane): the world's own for the paper's
    /// machine, the platform's at its swing on level ground for a machine on an undercarriage.
    pub plane: Isometry3<f64>,
    /// When and over which tipping line the run first tipped, if it had by this instant and
    /// whoever built the frame knows (a run's pictures, a recording's).
    pub tipped: Option<(f64, String)>,
}

/// The undercarriage, its platform and its supports at one instant (docs/model.md §8).
#[derive(Clone, Debug, PartialEq)]
pub struct BaseFrame {
    /// The undercarriage's frame in the world: origin O1, `x` forward, `y` up.
    pub undercarriage: Isometry3<f64>,
    /// The platform's frame in the world: origin O1, `x` along the manipulator.
    pub platform: Isometry3<f64>,
    /// The contour of the supports in use, `a` along x and `b` along z; the tyres' (where the
    /// wheels are drawn, whatever stands); and `h1`.
    pub spacing_m: [f64; 2],
    pub tyre_spacing_m: [f64; 2],
    pub com_height_m: f64,
    pub stabilizers: bool,
    /// Heave (m), roll and pitch (rad).
    pub coordinates: [f64; 3],
    /// Each support, in [`koparka_model::SUPPORT_NAMES`] order.
    pub supports: Vec<SupportFrame>,
    /// The support polygon: each support point's ground projection (world, `y = 0`), in
    /// [`koparka_model::SUPPORT_NAMES`] order; the whole machine's mass centre (world); and its
    /// margin to each tipping line, front, rear, left, right (docs/model.md §10).
    pub polygon_m: [[f64; 3]; 4],
    pub mass_centre_m: [f64; 3],
    pub margins_m: [f64; 4],
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SupportFrame {
    /// The support point (world).
    pub point_m: [f64; 3],
    /// Its upward force; 0 when lifted.
    pub force_n: f64,
}

/// How a link's body is drawn: what the pictures show and what is tested against the
/// obstacles for overlaps the model does not see (only the cutting edge collides).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LinkBody {
    /// A box section from the proximal pin (`h0` deep, `z0` half-wide) tapering to the distal one (`h1`, `z1`).
    Tapered { h0: f64, h1: f64, z0: f64, z1: f64 },
    /// The bucket's shell, bulging to `side` (±1 along the link's y), `z_half` half-wide.
    Bucket { side: f64, z_half: f64 },
    /// The bucket as the scene's mesh (`Machine::bucket_mesh`), `z_half` the edge's half-width.
    BucketMesh { z_half: f64 },
}

/// How deep the links but the last are drawn along their pins, for an edge `width_m` wide.
pub fn link_depth(width_m: f64) -> f64 {
    (0.35 * width_m).clamp(0.15, 0.6)
}

/// Segments of the bucket's back-plate profile.
pub const BUCKET_SEGMENTS: usize = 20;

impl LinkBody {
    /// Link `i`'s body: the last of several is the bucket, on the side of its centre of mass.
    pub fn of(model: &Model, i: usize) -> Self {
        let machine = &model.machine;
        let n = machine.links.len();
        let width = machine.edge_width_m;
        let depth = link_depth(width);
        if i + 1 == n && machine.bucket_mesh.is_some() {
            return LinkBody::BucketMesh { z_half: 0.5 * width };
        }
        if i + 1 == n && n > 1 {
            let side = if machine.links[i].com_angle_rad < 0.0 { -1.0 } else { 1.0 };
            return LinkBody::Bucket { side, z_half: 0.5 * width };
        }
        let thick = 0.14 + 0.06 * (n - i) as f64;
        let z = if i + 1 == n { 0.5 * width } else { 0.5 * depth };
        LinkBody::Tapered { h0: thick, h1: 0.65 * thick, z0: z, z1: 0.8 * z }
    }

    /// Its half-width along the pin.
    pub fn half_width(&self) -> f64 {
        match *self {
            LinkBody::Tapered { z0, .. } => z0,
            LinkBody::Bucket { z_half, .. } | LinkBody::BucketMesh { z_half } => z_half,
        }
    }

    /// The corners of its hull in the link's frame.
    pub fn points(&self, model: &Model, length_m: f64) -> Vec<[f64; 3]> {
        match *self {
            LinkBody::Tapered { h0, h1, z0, z1 } => {
                let mut v = Vec::with_capacity(8);
                for (x, h, z) in [(0.0, h0, z0), (length_m, h1, z1)] {
                    for (sy, sz) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                        v.push([x, 0.5 * h * sy, z * sz]);
                    }
                }
                v
            }
            LinkBody::Bucket { side, z_half } => {
                bucket_profile(length_m, side).iter().flat_map(|p| [[p[0], p[1], -z_half], [p[0], p[1], z_half]]).collect()
            }
            LinkBody::BucketMesh { .. } => model.machine.bucket_mesh.as_ref().map_or_else(Vec::new, |(v, _)| v.clone()),
        }
    }
}

/// The bucket's back plate in its link's x–y plane: from the pin, round, to the edge K, bulging
/// half the link's length to `side`.
pub fn bucket_profile(length_m: f64, side: f64) -> Vec<[f64; 2]> {
    let depth = 0.5 * length_m;
    (0..=BUCKET_SEGMENTS)
        .map(|k| {
            let t = k as f64 / BUCKET_SEGMENTS as f64;
            [length_m * t, side * depth * (std::f64::consts::PI * t).sin() * (1.0 - 0.35 * t)]
        })
        .collect()
}

/// A link's drawn body inside an obstacle: what the model does not see.
#[derive(Clone, Debug, PartialEq)]
pub struct Overlap {
    pub link: String,
    pub obstacle: String,
    pub depth_m: f64,
}

/// The shortest way from the edge to one obstacle.
#[derive(Clone, Debug, PartialEq)]
pub struct GapFrame {
    pub obstacle: String,
    /// The closest point of the edge's axis, and of the obstacle's surface (world).
    pub from_m: [f64; 3],
    pub to_m: [f64; 3],
    pub gap_m: f64,
}

/// A drawn body this far inside an obstacle is marked (the bucket's lip is always a hair inside
/// where the edge touches).
const OVERLAP_SHOWN_M: f64 = 0.01;

/// Gaps this small are a contact, not a gap to draw.
const TOUCHING_M: f64 = 1e-6;

#[derive(Clone, Debug, PartialEq)]
pub struct Penetration {
    pub obstacle: String,
    pub depth_m: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct LinkFrame {
    pub name: String,
    /// The link's frame in the world, from the tree's forward kinematics: origin at the proximal
    /// pin, `x` along the link line, `z` along the pin.
    pub pose: Isometry3<f64>,
    pub length_m: f64,
}

impl LinkFrame {
    /// A point given in the link's frame, in the world.
    pub fn point(&self, local: [f64; 3]) -> [f64; 3] {
        let p = self.pose * Point3::from(local);
        [p.x, p.y, p.z]
    }

    /// The proximal pin (world).
    pub fn origin(&self) -> [f64; 3] {
        self.point([0.0; 3])
    }

    /// The far end of the link line (world).
    pub fn tip(&self) -> [f64; 3] {
        self.point([self.length_m, 0.0, 0.0])
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CylinderFrame {
    /// The attachment on the parent body (world).
    pub parent_end_m: [f64; 3],
    /// The attachment on the link (world).
    pub child_end_m: [f64; 3],
    pub extension_m: f64,
    pub force_n: f64,
}

/// A contact being drawn: an impact at its instant, or a holding contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactFrame {
    pub point_m: [f64; 3],
    /// Unit normal, obstacle towards edge.
    pub normal: [f64; 3],
    /// The impact's impulse (0 while holding).
    pub impulse_n_s: f64,
    /// The holding force (0 at an impact).
    pub force_n: f64,
    /// The obstacle touched (its index in the model), when known (an impact's).
    pub obstacle: Option<usize>,
    /// For a mesh, the triangle touched (world corners).
    pub face: Option<[[f64; 3]; 3]>,
}

/// Keeps a trail to at most this many points, evenly thinned.
pub const TRAIL_POINTS: usize = 400;

/// `points` thinned to at most [`TRAIL_POINTS`], keeping the last.
pub fn thin_trail(points: &[[f64; 3]]) -> Vec<[f64; 3]> {
    if points.len() <= TRAIL_POINTS {
        return points.to_vec();
    }
    let step = points.len().div_ceil(TRAIL_POINTS);
    let mut out: Vec<[f64; 3]> = points.iter().step_by(step).copied().collect();
    if out.last() != points.last() {
        out.extend(points.last());
    }
    out
}

/// The impact that `s` directly follows, if it is a post-impact state.
pub fn impact_of<'a>(s: &StateRecord, impacts: &'a [ImpactEvent]) -> Option<&'a ImpactEvent> {
    impacts.iter().find(|e| e.t_s == s.t_s)
}

/// The state an instant names: at `impact`, the one just after the first impact (at
/// `first_impact_s`); at `end`, the last; at a time, the last at or before it (the first, if
/// all come after); at `tipping`, see [`index_at_tipping`] (here, none).
pub fn index_at(states: &[StateRecord], first_impact_s: Option<f64>, at: koparka_model::PictureTime) -> Option<usize> {
    index_at_tipping(states, first_impact_s, None, at)
}

/// [`index_at`], with `tipping` the state at the first tipping (at `first_tipping_s`, which a
/// recording records).
pub fn index_at_tipping(
    states: &[StateRecord],
    first_impact_s: Option<f64>,
    first_tipping_s: Option<f64>,
    at: koparka_model::PictureTime,
) -> Option<usize> {
    let at_or_before = |t: f64| states.iter().rposition(|s| s.t_s <= t + 1e-12).or((!states.is_empty()).then_some(0));
    match at {
        koparka_model::PictureTime::Impact => {
            let t = first_impact_s?;
            states.iter().position(|s| s.t_s == t && s.phase == PHASE_POST_IMPACT)
        }
        koparka_model::PictureTime::Tipping => at_or_before(first_tipping_s?),
        koparka_model::PictureTime::End => states.len().checked_sub(1),
        koparka_model::PictureTime::Seconds(t) => at_or_before(t),
    }
}

/// The frame of `states[i]` with the edge's trail up to it: random access into a run, for the
/// viewer's timeline ([`crate::Recording::frames`] walks them in order).
pub fn frame_at(model: &Model, states: &[StateRecord], impacts: &[ImpactEvent], i: usize) -> Result<Option<Frame>, SimError> {
    let Some(s) = states.get(i) else {
        return Ok(None);
    };
    let mut f = Frame::from_state(model, s, impact_of(s, impacts))?;
    let trail: Vec<[f64; 3]> = states[..=i].iter().filter_map(StateRecord::edge).collect();
    f.trail_m = thin_trail(&trail);
    Ok(Some(f))
}

/// A picture's state, the impact it directly follows, and the edge's trail up to it.
type Caught = (StateRecord, Option<ImpactEvent>, Vec<[f64; 3]>, Option<(f64, String)>);

/// Where the edge has been, kept to a bounded number of evenly spaced points however long the
/// run: memory stays flat, and a picture's trail is thinned from it to [`TRAIL_POINTS`] anyway.
#[derive(Debug, Default)]
struct Trail {
    points: Vec<[f64; 3]>,
    /// Every `stride`-th point is kept; the stride doubles whenever the points fill up.
    stride: usize,
    seen: usize,
    last: Option<[f64; 3]>,
}

impl Trail {
    fn push(&mut self, p: [f64; 3]) {
        self.stride = self.stride.max(1);
        if self.seen.is_multiple_of(self.stride) {
            self.points.push(p);
            if self.points.len() >= 4 * TRAIL_POINTS {
                // Every other point, and every other one from now on.
                let kept: Vec<[f64; 3]> = self.points.iter().step_by(2).copied().collect();
                self.points = kept;
                self.stride *= 2;
                self.seen = 0;
                self.last = Some(p);
                return;
            }
        }
        self.seen += 1;
        self.last = Some(p);
    }

    /// The trail up to now, thinned for a picture, its last point the edge's latest.
    fn thinned(&self) -> Vec<[f64; 3]> {
        let mut all = self.points.clone();
        if let Some(p) = self.last
            && all.last() != Some(&p)
        {
            all.push(p);
        }
        thin_trail(&all)
    }
}

/// Catches, during a run, the state each picture shows. It keeps the samples themselves (they
/// are `Copy`) and makes the records only for the states a picture shows, so that catching costs
/// next to nothing per step.
pub struct Snapshots {
    pictures: Vec<Picture>,
    dt_s: f64,
    /// The trail takes the edge at the recording's interval, as a picture made from the
    /// recording does: a point every step was a hundred times more than a picture draws.
    trail_points: Cadence,
    initial_total_j: Option<f64>,
    caught: Vec<Option<Caught>>,
    last: Option<Sample>,
    trail: Trail,
    pub first_impact_s: Option<f64>,
    /// When and over which line the run first tipped (docs/model.md §10).
    pub tipped: Option<(f64, String)>,
}

impl Snapshots {
    pub fn new(model: &Model, pictures: Vec<Picture>) -> Self {
        let n = pictures.len();
        Self {
            pictures,
            dt_s: model.sim.dt_s,
            trail_points: Cadence::new(model, model.output_interval_s()),
            initial_total_j: None,
            caught: vec![None; n],
            last: None,
            trail: Trail::default(),
            first_impact_s: None,
            tipped: None,
        }
    }

    fn record(&self, s: &Sample, phase: u32) -> StateRecord {
        StateRecord::from_sample(s, phase, self.dt_s, self.initial_total_j.unwrap_or_else(|| s.ledger.total_j()))
    }

    /// Each picture with the state it shows, the impact that state directly follows, and the
    /// edge's trail up to it. A picture `at = impact` of a run without one shows its end.
    pub fn into_moments(self) -> Vec<Moment> {
        let last = self.last.map(|s| (self.record(&s, PHASE_STEP), None, self.trail.thinned(), self.tipped.clone()));
        self.pictures
            .into_iter()
            .zip(self.caught)
            .filter_map(|(p, c)| {
                c.or_else(|| last.clone()).map(|(s, e, t, tipped)| Moment { picture: p, state: s, impact: e, trail: t, tipped })
            })
            .collect()
    }
}

/// What one picture shows.
pub struct Moment {
    pub picture: Picture,
    pub state: StateRecord,
    pub impact: Option<ImpactEvent>,
    pub trail: Vec<[f64; 3]>,
    /// When and over which line the run had tipped by then.
    pub tipped: Option<(f64, String)>,
}

impl Moment {
    pub fn frame(&self, model: &Model) -> Result<Frame, SimError> {
        let mut f = Frame::from_state(model, &self.state, self.impact.as_ref())?;
        f.trail_m = self.trail.clone();
        f.tipped = self.tipped.clone();
        Ok(f)
    }
}

/// The first tipping among `events` at or before `t_s`: when and over which line.
pub fn tipped_by(events: &[koparka_sim::RecordedEvent], t_s: f64) -> Option<(f64, String)> {
    events.iter().find_map(|e| match e {
        koparka_sim::RecordedEvent::Support(s) if s.kind == koparka_sim::SupportEventKind::Tipping && s.t_s <= t_s + 1e-12 => {
            Some((s.t_s, s.support.to_string()))
        }
        _ => None,
    })
}

impl Snapshots {
    fn uncaught(&self) -> bool {
        self.caught.iter().any(Option::is_none)
    }

    /// Whether picture `i`, at a time, is still to be caught and due at `t_s`.
    fn picture_due(&self, i: usize, t_s: f64) -> bool {
        matches!((&self.caught[i], self.pictures[i].at), (None, PictureTime::Seconds(t)) if t_s + 0.5 * self.dt_s >= t)
    }
}

impl Observer for Snapshots {
    /// The trail's next point, a picture's moment, and the run's end while a picture is uncaught.
    fn wants(&self, t_s: f64) -> bool {
        let trail = &self.trail_points;
        trail.due(t_s) || (0..self.pictures.len()).any(|i| self.picture_due(i, t_s)) || (trail.last(t_s) && self.uncaught())
    }

    fn sample(&mut self, s: &Sample) {
        if !self.wants(s.t_s) {
            return;
        }
        self.initial_total_j.get_or_insert(s.ledger.total_j());
        self.trail.push(s.edge_m);
        self.trail_points.taken(s.t_s);
        for i in 0..self.pictures.len() {
            if self.picture_due(i, s.t_s) {
                self.caught[i] = Some((self.record(s, PHASE_STEP), None, self.trail.thinned(), self.tipped.clone()));
            }
        }
        // The last state stands in for a picture not caught; once every one is, it is not kept
        // (a sample is most of a kilobyte, and this runs every step).
        if self.uncaught() {
            self.last = Some(*s);
        }
    }

    fn impact(&mut self, e: &ImpactEvent, _before: &Sample, after: &Sample) {
        if self.first_impact_s.is_some() {
            return;
        }
        self.first_impact_s = Some(e.t_s);
        self.initial_total_j.get_or_insert(after.ledger.total_j());
        self.trail.push(after.edge_m);
        for i in 0..self.pictures.len() {
            if self.caught[i].is_none() && self.pictures[i].at == PictureTime::Impact {
                self.caught[i] = Some((self.record(after, PHASE_POST_IMPACT), Some(e.clone()), self.trail.thinned(), self.tipped.clone()));
            }
        }
    }

    /// The first tipping: when and over which line, and the pictures `at = "tipping"` show.
    fn support(&mut self, e: &koparka_sim::SupportEvent, at: &Sample) {
        if e.kind != koparka_sim::SupportEventKind::Tipping || self.tipped.is_some() {
            return;
        }
        self.tipped = Some((e.t_s, e.support.to_string()));
        self.initial_total_j.get_or_insert(at.ledger.total_j());
        self.trail.push(at.edge_m);
        for i in 0..self.pictures.len() {
            if self.caught[i].is_none() && self.pictures[i].at == PictureTime::Tipping {
                self.caught[i] = Some((self.record(at, PHASE_STEP), None, self.trail.thinned(), self.tipped.clone()));
            }
        }
    }
}

impl Frame {
    /// The frame for recorded state `s`; `impact` is the impact this state directly follows, if any.
    pub fn from_state(model: &Model, s: &StateRecord, impact: Option<&ImpactEvent>) -> Result<Self, SimError> {
        let machine = &model.machine;
        let q = s.coordinates();
        let poses = machine.tree.poses(&q).map_err(|_| SimError::JointCount { expected: machine.tree.dof(), got: q.len() })?;
        let frames: Vec<LinkFrame> = machine
            .links
            .iter()
            .zip(&poses[machine.base_dof()..])
            .map(|(l, &pose)| LinkFrame { name: l.name.clone(), pose, length_m: l.length_m })
            .collect();
        let base = machine.base.as_ref().map(|b| {
            let undercarriage = poses[koparka_model::CHASSIS_BODY];
            let supports: Vec<SupportFrame> = b
                .support_points()
                .iter()
                .enumerate()
                .map(|(k, p)| {
                    let w = undercarriage * Point3::from(*p);
                    SupportFrame { point_m: [w.x, w.y, w.z], force_n: s.support_force_n.get(k).copied().unwrap_or(0.0) }
                })
                .collect();
            // The whole machine's mass centre from every body's pose, and the margins as the run
            // takes them (docs/model.md §10): a recording made before they were recorded draws them too.
            let bodies = machine.tree.bodies();
            let mass: f64 = bodies.iter().map(|b| b.mass_kg).sum();
            let moment =
                bodies.iter().zip(&poses).fold(nalgebra::Vector3::zeros(), |m, (b, p)| m + (p * Point3::from(b.com_m)).coords * b.mass_kg);
            let centre = moment / mass.max(f64::MIN_POSITIVE);
            let mass_centre_m = [centre.x, centre.y, centre.z];
            let points: [[f64; 3]; 4] = std::array::from_fn(|k| supports.get(k).map_or([0.0; 3], |s| s.point_m));
            let margins_m = koparka_sim::stability::margins(&points, mass_centre_m);
            BaseFrame {
                undercarriage,
                platform: undercarriage * b.platform_frame(),
                spacing_m: b.law().spacing_m,
                tyre_spacing_m: b.undercarriage.tyres.spacing_m,
                com_height_m: b.undercarriage.com_height_m,
                stabilizers: b.undercarriage.supports == koparka_model::SupportKind::Stabilizers,
                coordinates: std::array::from_fn(|k| q[k]),
                supports,
                polygon_m: points.map(|p| [p[0], 0.0, p[2]]),
                mass_centre_m,
                margins_m,
            }
        });
        let cylinders = machine
            .cylinder_ends(&poses)
            .into_iter()
            .enumerate()
            .map(|(i, ends)| {
                ends.map(|(parent_end_m, child_end_m)| CylinderFrame {
                    parent_end_m,
                    child_end_m,
                    extension_m: s.cylinder_extension_m.get(i).copied().unwrap_or(0.0),
                    force_n: s.cylinder_force_n.get(i).copied().unwrap_or(0.0),
                })
            })
            .collect();
        let contact = match impact {
            Some(e) if s.phase == PHASE_POST_IMPACT => Some(ContactFrame {
                point_m: e.point_m,
                normal: e.normal,
                impulse_n_s: e.impulse_n_s,
                force_n: 0.0,
                obstacle: Some(e.obstacle),
                face: model.obstacles.get(e.obstacle).and_then(|o| koparka_sim::collision::touched_face(o, e.point_m)),
            }),
            _ if s.holds > 0 && s.contact_point_m.len() == 3 && s.contact_normal.len() == 3 => Some(ContactFrame {
                point_m: [s.contact_point_m[0], s.contact_point_m[1], s.contact_point_m[2]],
                normal: [s.contact_normal[0], s.contact_normal[1], s.contact_normal[2]],
                impulse_n_s: 0.0,
                force_n: s.contact_force_n,
                obstacle: None,
                face: None,
            }),
            _ => None,
        };
        // The edge where the tree puts it: the recorded K is the same point, to round-off.
        let edge_place = EdgePlace::of_pose(&machine.edge_pose(&poses));
        let edge = koparka_sim::collision::Edge::new(machine);
        let gaps = model
            .obstacles
            .iter()
            .filter_map(|o| {
                // Within the collision layer's 1 m prediction distance, or nothing.
                let c = edge.contact(&edge_place, o).ok()??;
                (c.gap_m > TOUCHING_M).then(|| GapFrame {
                    obstacle: o.name.clone(),
                    from_m: std::array::from_fn(|k| c.point[k] + c.gap_m * c.normal[k]),
                    to_m: c.point,
                    gap_m: c.gap_m,
                })
            })
            .collect();
        let penetration = model
            .obstacles
            .iter()
            .filter_map(|o| edge.gap(&edge_place, o).ok().map(|g| (o, g)))
            .filter(|(_, g)| *g < -1e-6)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(o, g)| Penetration { obstacle: o.name.clone(), depth_m: -g });
        let overlaps = frames
            .iter()
            .enumerate()
            .flat_map(|(i, l)| {
                let hull: Vec<[f64; 3]> = LinkBody::of(model, i).points(model, l.length_m).into_iter().map(|p| l.point(p)).collect();
                let carries_edge = i + 1 == frames.len();
                model.obstacles.iter().filter_map(move |o| {
                    // A half-space is the paper's idealised face, endless behind: the links far
                    // from the edge are "inside" it only through that idealisation.
                    if o.shape.as_halfspace().is_some() && !carries_edge {
                        return None;
                    }
                    let depth = koparka_sim::collision::overlap_depth(&hull, o)?;
                    (depth > OVERLAP_SHOWN_M).then(|| Overlap { link: l.name.clone(), obstacle: o.name.clone(), depth_m: depth })
                })
            })
            .collect();
        let plane = machine.base.as_ref().map_or_else(Isometry3::identity, |b| b.platform_frame());
        Ok(Self {
            t_s: s.t_s,
            links: frames,
            cylinders,
            edge: edge_place,
            contact,
            trail_m: Vec::new(),
            penetration,
            base,
            plane,
            gaps,
            overlaps,
            tipped: None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trail_stays_bounded_and_keeps_its_ends() {
        let mut t = Trail::default();
        for i in 0..1_000_000 {
            t.push([i as f64, 0.0, 0.0]);
            assert!(t.points.len() < 4 * TRAIL_POINTS);
        }
        let thin = t.thinned();
        assert!(thin.len() <= TRAIL_POINTS + 1);
        assert_eq!(thin.first(), Some(&[0.0, 0.0, 0.0]));
        assert_eq!(thin.last(), Some(&[999_999.0, 0.0, 0.0]));
        // Evenly spaced: no gap much wider than the mean.
        let gaps: Vec<f64> = thin.windows(2).map(|w| w[1][0] - w[0][0]).collect();
        let mean = 1e6 / gaps.len() as f64;
        assert!(gaps[..gaps.len() - 1].iter().all(|g| *g < 2.5 * mean), "{gaps:?}");
    }
}
