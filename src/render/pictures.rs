//! The pictures a run takes, drawn to `<stem>-<name>.png` from the instants the run caught ([`Snapshots`]).

use std::path::{Path, PathBuf};

use super::{RenderError, Renderer, View, save_png};
use crate::frame::Snapshots;
use crate::model::{Model, PictureCamera};

pub fn view_of(camera: PictureCamera) -> View {
    match camera {
        PictureCamera::Side => View::Side,
        PictureCamera::Contact => View::Contact,
        PictureCamera::Orbit { azimuth_rad, elevation_rad, distance_m } => {
            View::Orbit { azimuth_deg: azimuth_rad.to_degrees(), elevation_deg: elevation_rad.to_degrees(), distance_m }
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
