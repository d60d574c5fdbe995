//! The pictures a run takes, drawn to `<stem>-<name>.png` from the instants the run caught ([`Snapshots`]).

use std::path::{Path, PathBuf};

use super::{RenderError, Renderer};
use koparka_model::Model;
use koparka_record::frame::Snapshots;
use koparka_record::output::save_png;

/// Draws every caught picture next to the recording, as `<dir>/<stem>-<name>.png`.
pub fn render_all(renderer: &mut Renderer, model: &Model, shots: Snapshots, dir: &Path) -> Result<Vec<PathBuf>, RenderError> {
    let first = shots.first_impact_s;
    let moments = shots.into_moments();
    let mut written = Vec::new();
    for m in moments {
        let frame = m.frame(model)?;
        let p = &m.picture;
        let layers = super::meshes::Layers { wireframe: p.wireframe, ..Default::default() };
        let img = renderer.picture_with(model, &frame, p.camera, first, (p.width, p.height), &layers)?;
        let path = dir.join(format!("{}-{}.png", model.name, p.name));
        save_png(&img, &path, &[])?;
        written.push(path);
    }
    Ok(written)
}
