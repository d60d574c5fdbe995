//! A `Frame`: everything the renderer draws at one instant (link poses, cylinders, edge, contact), built the same way from a live sample or a recorded state.

use crate::model::Model;
use crate::record::messages::{PHASE_POST_IMPACT, StateMsg};
use crate::sim::{self, ImpactEvent, SimError};

#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub t_s: f64,
    pub links: Vec<LinkFrame>,
    /// One per link; `None` for a free hinge.
    pub cylinders: Vec<Option<CylinderFrame>>,
    /// Middle of the cutting edge, K (world x, y).
    pub edge_m: [f64; 2],
    pub contact: Option<ContactFrame>,
    /// Where the edge has been, oldest first, up to this instant (empty when not known).
    pub trail_m: Vec<[f64; 2]>,
    /// The deepest the edge's axis is inside an obstacle, if it is inside one by more than 1 µm.
    pub penetration: Option<Penetration>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Penetration {
    pub obstacle: String,
    pub depth_m: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct LinkFrame {
    pub name: String,
    /// The proximal pin (world x, y): the link frame's origin.
    pub origin_m: [f64; 2],
    /// Absolute angle of the link line.
    pub angle_rad: f64,
    pub length_m: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CylinderFrame {
    /// The attachment on the parent body (world x, y).
    pub parent_end_m: [f64; 2],
    /// The attachment on the link (world x, y).
    pub child_end_m: [f64; 2],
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
}

/// Keeps a trail to at most this many points, evenly thinned.
pub const TRAIL_POINTS: usize = 400;

/// `points` thinned to at most [`TRAIL_POINTS`], keeping the last.
pub fn thin_trail(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    if points.len() <= TRAIL_POINTS {
        return points.to_vec();
    }
    let step = points.len().div_ceil(TRAIL_POINTS);
    let mut out: Vec<[f64; 2]> = points.iter().step_by(step).copied().collect();
    if out.last() != points.last() {
        out.extend(points.last());
    }
    out
}

/// Each cylinder's attachments in the world (parent end, child end), from the links' poses
/// (proximal pin and absolute angle, as [`sim::link_frames`] gives them); `None` for a free hinge.
pub fn cylinder_ends(model: &Model, poses: &[([f64; 2], f64)]) -> Vec<Option<([f64; 2], [f64; 2])>> {
    model
        .machine
        .links
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let (&(o, a), c) = (poses.get(i)?, l.cylinder?);
            let (po, pa) = if i == 0 { ([0.0, 0.0], 0.0) } else { *poses.get(i - 1)? };
            Some((to_world(po, pa, c.parent_point_m), to_world(o, a, c.child_point_m)))
        })
        .collect()
}

fn to_world(origin: [f64; 2], angle: f64, p: [f64; 2]) -> [f64; 2] {
    let (s, c) = angle.sin_cos();
    [origin[0] + c * p[0] - s * p[1], origin[1] + s * p[0] + c * p[1]]
}

/// The impact that `s` directly follows, if it is a post-impact state.
pub fn impact_of<'a>(s: &StateMsg, impacts: &'a [ImpactEvent]) -> Option<&'a ImpactEvent> {
    impacts.iter().find(|e| e.t_s == s.t_s)
}

/// The state an instant names: at `impact`, the one just after the first impact (at
/// `first_impact_s`); at a time, the last at or before it (the first, if all come after).
pub fn index_at(states: &[StateMsg], first_impact_s: Option<f64>, at: crate::model::PictureTime) -> Option<usize> {
    match at {
        crate::model::PictureTime::Impact => {
            let t = first_impact_s?;
            states.iter().position(|s| s.t_s == t && s.phase == PHASE_POST_IMPACT)
        }
        crate::model::PictureTime::Seconds(t) => states.iter().rposition(|s| s.t_s <= t + 1e-12).or((!states.is_empty()).then_some(0)),
    }
}

/// The frame of `states[i]` with the edge's trail up to it: random access into a run, for the
/// viewer's timeline ([`crate::record::Recording::frames`] walks them in order).
pub fn frame_at(model: &Model, states: &[StateMsg], impacts: &[ImpactEvent], i: usize) -> Result<Option<Frame>, SimError> {
    let Some(s) = states.get(i) else { return Ok(None) };
    let mut f = Frame::from_state(model, s, impact_of(s, impacts))?;
    let trail: Vec<[f64; 2]> = states[..=i].iter().filter_map(|s| if let [x, y] = s.edge_m[..] { Some([x, y]) } else { None }).collect();
    f.trail_m = thin_trail(&trail);
    Ok(Some(f))
}

impl Frame {
    /// The frame for recorded state `s`; `impact` is the impact this state directly follows, if any.
    pub fn from_state(model: &Model, s: &StateMsg, impact: Option<&ImpactEvent>) -> Result<Self, SimError> {
        let poses = sim::link_frames(model, &s.q_rad)?;
        let links = &model.machine.links;
        let frames: Vec<LinkFrame> = links
            .iter()
            .zip(&poses)
            .map(|(l, &(origin, angle))| LinkFrame { name: l.name.clone(), origin_m: origin, angle_rad: angle, length_m: l.length_m })
            .collect();
        let cylinders = cylinder_ends(model, &poses)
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
            Some(e) if s.phase == PHASE_POST_IMPACT => {
                Some(ContactFrame { point_m: e.point_m, normal: e.normal, impulse_n_s: e.impulse_n_s, force_n: 0.0 })
            }
            _ if s.holds > 0 && s.contact_point_m.len() == 3 && s.contact_normal.len() == 3 => Some(ContactFrame {
                point_m: [s.contact_point_m[0], s.contact_point_m[1], s.contact_point_m[2]],
                normal: [s.contact_normal[0], s.contact_normal[1], s.contact_normal[2]],
                impulse_n_s: 0.0,
                force_n: s.contact_force_n,
            }),
            _ => None,
        };
        let edge_m = match s.edge_m[..] {
            [x, y] => [x, y],
            _ => sim::edge_at(model, &s.q_rad)?.0,
        };
        let edge = crate::collision::Edge::new(&model.machine);
        let penetration = model
            .obstacles
            .iter()
            .filter_map(|o| edge.gap(edge_m, o).ok().map(|g| (o, g)))
            .filter(|(_, g)| *g < -1e-6)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(o, g)| Penetration { obstacle: o.name.clone(), depth_m: -g });
        Ok(Self { t_s: s.t_s, links: frames, cylinders, edge_m, contact, trail_m: Vec::new(), penetration })
    }
}
