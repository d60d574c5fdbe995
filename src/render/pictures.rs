//! The pictures a run takes: the states caught as the run passes their instants, then drawn to `<stem>-<name>.png`.

use std::path::{Path, PathBuf};

use super::{RenderError, Renderer, View, save_png};
use crate::frame::Frame;
use crate::model::{Model, Picture, PictureCamera, PictureTime};
use crate::record::messages::{PHASE_POST_IMPACT, PHASE_STEP, StateMsg};
use crate::sim::{ImpactEvent, Observer, Sample};

pub fn view_of(camera: PictureCamera) -> View {
    match camera {
        PictureCamera::Side => View::Side,
        PictureCamera::Contact => View::Contact,
        PictureCamera::Orbit { azimuth_rad, elevation_rad, distance_m } => {
            View::Orbit { azimuth_deg: azimuth_rad.to_degrees(), elevation_deg: elevation_rad.to_degrees(), distance_m }
        }
    }
}

/// Catches, during a run, the state each picture shows.
pub struct Snapshots {
    pictures: Vec<Picture>,
    dt_s: f64,
    initial_total_j: Option<f64>,
    caught: Vec<Option<(StateMsg, Option<ImpactEvent>, Vec<[f64; 2]>)>>,
    last: Option<StateMsg>,
    trail: Vec<[f64; 2]>,
    pub first_impact_s: Option<f64>,
}

impl Snapshots {
    pub fn new(model: &Model, pictures: Vec<Picture>) -> Self {
        let n = pictures.len();
        Self { pictures, dt_s: model.sim.dt_s, initial_total_j: None, caught: vec![None; n], last: None, trail: Vec::new(), first_impact_s: None }
    }

    /// Each picture with the state it shows, the impact that state directly follows, and the
    /// edge's trail up to it. A picture `at = impact` of a run without one shows its end.
    pub fn into_moments(self) -> Vec<Moment> {
        let last = self.last.map(|s| (s, None, crate::frame::thin_trail(&self.trail)));
        self.pictures
            .into_iter()
            .zip(self.caught)
            .filter_map(|(p, c)| c.or_else(|| last.clone()).map(|(s, e, t)| Moment { picture: p, state: s, impact: e, trail: t }))
            .collect()
    }
}

/// What one picture shows.
pub struct Moment {
    pub picture: Picture,
    pub state: StateMsg,
    pub impact: Option<ImpactEvent>,
    pub trail: Vec<[f64; 2]>,
}

impl Moment {
    pub fn frame(&self, model: &Model) -> Result<Frame, RenderError> {
        let mut f = Frame::from_state(model, &self.state, self.impact.as_ref())?;
        f.trail_m = self.trail.clone();
        Ok(f)
    }
}

impl Observer for Snapshots {
    fn sample(&mut self, s: &Sample) {
        let initial = *self.initial_total_j.get_or_insert(s.ledger.total_j());
        let msg = StateMsg::from_sample(s, PHASE_STEP, self.dt_s, initial);
        self.trail.push(s.edge_m);
        for (p, c) in self.pictures.iter().zip(self.caught.iter_mut()) {
            if let (None, PictureTime::Seconds(t)) = (&c, p.at)
                && s.t_s + 0.5 * self.dt_s >= t
            {
                *c = Some((msg.clone(), None, crate::frame::thin_trail(&self.trail)));
            }
        }
        self.last = Some(msg);
    }

    fn impact(&mut self, e: &ImpactEvent, _before: &Sample, after: &Sample) {
        if self.first_impact_s.is_some() {
            return;
        }
        self.first_impact_s = Some(e.t_s);
        let initial = self.initial_total_j.unwrap_or_else(|| after.ledger.total_j());
        let msg = StateMsg::from_sample(after, PHASE_POST_IMPACT, self.dt_s, initial);
        self.trail.push(after.edge_m);
        for (p, c) in self.pictures.iter().zip(self.caught.iter_mut()) {
            if c.is_none() && p.at == PictureTime::Impact {
                *c = Some((msg.clone(), Some(e.clone()), crate::frame::thin_trail(&self.trail)));
            }
        }
    }
}

/// Draws every caught picture next to the recording, as `<dir>/<stem>-<name>.png`.
pub fn render_all(renderer: &Renderer, model: &Model, shots: Snapshots, dir: &Path) -> Result<Vec<PathBuf>, RenderError> {
    let first = shots.first_impact_s;
    let moments = shots.into_moments();
    let mut written = Vec::new();
    for m in moments {
        let frame = m.frame(model)?;
        let p = &m.picture;
        let img = renderer.picture(model, &frame, view_of(p.camera), first, p.width, p.height)?;
        let path = dir.join(format!("{}-{}.png", model.name, p.name));
        save_png(&img, &path)?;
        written.push(path);
    }
    Ok(written)
}
