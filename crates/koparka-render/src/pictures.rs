//! The pictures a run takes, drawn from the instants the run caught ([`Snapshots`]); [`crate::run`] saves them as `<stem>-<name>.png`.

use image::RgbaImage;

use super::{RenderError, Renderer};
use koparka_model::Model;
use koparka_record::frame::Snapshots;

/// Draws every caught picture: its name in the scene and the image, in the scene's order.
pub fn draw_all(renderer: &mut Renderer, model: &Model, shots: Snapshots) -> Result<Vec<(String, RgbaImage)>, RenderError> {
    let first = shots.first_impact_s;
    let moments = shots.into_moments();
    let mut drawn = Vec::new();
    for m in moments {
        let frame = m.frame(model)?;
        let p = &m.picture;
        let layers = super::meshes::Layers { wireframe: p.wireframe, ..Default::default() };
        let img = renderer.picture_with(model, &frame, p.camera, first, (p.width, p.height), &layers)?;
        drawn.push((p.name.clone(), img));
    }
    Ok(drawn)
}
