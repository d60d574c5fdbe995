//! Colours, the colour map and the arrow scales, in one place for the pictures, the viewer and the recording's Foxglove scene alike.

/// A colour: linear red, green and blue, and alpha (opacity), each in [0, 1]. The pictures
/// encode it to sRGB per vertex (`shaders/mesh.wgsl`), [`srgb8`] for 8-bit pixels.
pub type Rgba = [f32; 4];

/// The links' box sections (the boom and the arm), and the stabilizers' pads and legs.
pub const STEEL: Rgba = [0.93, 0.66, 0.12, 1.0];
/// Pins, cylinder ends, wheel hubs, the bucket's wear strip and its teeth.
pub const PIN: Rgba = [0.18, 0.18, 0.2, 1.0];
/// The cutting edge, along its axis through K.
pub const EDGE: Rgba = [0.85, 0.08, 0.08, 1.0];
/// Obstacles with a body: cuboids, balls, convex polyhedra and meshes.
pub const ROCK: Rgba = [0.56, 0.52, 0.47, 1.0];
/// A half-space's face: a translucent patch, so that the machine behind it shows.
pub const FACE: Rgba = [0.5, 0.46, 0.42, 0.45];
/// The contact: its point, its arrow, a touched mesh face's outline; the supports' force arrows.
pub const CONTACT: Rgba = [0.05, 0.75, 0.2, 1.0];
/// Grid lines, 1 m apart.
pub const GRID: Rgba = [0.78, 0.8, 0.84, 1.0];
/// The cutting edge's trail.
pub const TRAIL: Rgba = [0.45, 0.1, 0.55, 1.0];
/// The undercarriage's body and the platform's counterweight.
pub const CHASSIS: Rgba = [0.35, 0.36, 0.4, 1.0];
/// The platform's deck.
pub const STEEL_DARK: Rgba = [0.8, 0.56, 0.1, 1.0];
/// The cab.
pub const CAB: Rgba = [0.45, 0.6, 0.72, 1.0];
/// The tyres.
pub const TYRE: Rgba = [0.12, 0.12, 0.13, 1.0];
/// The bucket's shell: its back plate.
pub const BUCKET: Rgba = [0.86, 0.6, 0.1, 1.0];
/// The bucket's side plates.
pub const BUCKET_SIDE: Rgba = [0.74, 0.5, 0.08, 1.0];
/// Obstacle meshes as wireframes: their edges and face normals.
pub const WIRE: Rgba = [0.1, 0.1, 0.12, 1.0];
/// A mesh face wound against its neighbours, filled translucent (its normal drawn in [`OVERLAP`]).
pub const MISORIENTED: Rgba = [0.95, 0.1, 0.1, 0.6];
/// A drawn body inside an obstacle: its outline.
pub const OVERLAP: Rgba = [0.9, 0.08, 0.08, 1.0];
/// The contact frame's two tangent directions.
pub const TANGENT: Rgba = [0.15, 0.15, 0.17, 1.0];
/// The gap before contact: its line and label.
pub const GAP_LINE: Rgba = [0.1, 0.35, 0.85, 1.0];
/// An obstacle's section in the side views: its cut solid.
pub const SECTION: Rgba = [0.62, 0.55, 0.47, 1.0];
/// The outline of an obstacle's section in the side views.
pub const SECTION_LINE: Rgba = [0.2, 0.16, 0.12, 1.0];
/// The ground's section in the side views: earth below y = 0.
pub const EARTH: Rgba = [0.76, 0.66, 0.5, 1.0];
/// The ground in perspective: see-through, for a bucket working below it.
pub const EARTH_SEE_THROUGH: Rgba = [0.76, 0.66, 0.5, 0.45];
/// The ground's surface line over its section in the side views.
pub const GROUND_LINE: Rgba = [0.42, 0.3, 0.18, 1.0];
/// The support polygon's tipping lines on the ground (docs/model.md §10); a line the mass centre
/// is outside of, and the centre then, in [`OVERLAP`]'s red.
pub const SUPPORT_POLYGON: Rgba = [0.0, 0.55, 0.6, 1.0];
/// The whole machine's mass centre, with its plumb line to the ground.
pub const MASS_CENTRE: Rgba = [0.05, 0.1, 0.45, 1.0];

/// Linear light to the sRGB curve, as `encode_srgb` in `mesh.wgsl`.
pub fn encode_srgb(c: f64) -> f64 {
    if c <= 0.0031308 { 12.92 * c } else { 1.055 * c.powf(1.0 / 2.4) - 0.055 }
}

/// A linear colour as the 8-bit sRGB bytes the picture holds.
pub fn srgb8(c: Rgba) -> [u8; 3] {
    [0, 1, 2].map(|k| (encode_srgb(c[k].clamp(0.0, 1.0) as f64) * 255.0).round() as u8)
}

/// Blue (compressed) through white to red (stretched), for `x` in [−1, 1].
pub fn diverging(x: f64) -> Rgba {
    let x = x.clamp(-1.0, 1.0) as f32;
    if x >= 0.0 { [1.0, 1.0 - 0.8 * x, 1.0 - 0.85 * x, 1.0] } else { [1.0 + 0.85 * x, 1.0 + 0.6 * x, 1.0, 1.0] }
}

/// An impact's arrow is drawn 1 m long per this many N·s of impulse (capped to stay in the
/// picture: [`arrow_length`]).
pub const IMPULSE_PER_M: f64 = 2.0e3;
/// A holding contact's arrow is drawn 1 m long per this many N of normal force (capped as
/// [`IMPULSE_PER_M`]'s).
pub const FORCE_PER_M: f64 = 2.0e5;
/// A cylinder's colour is fully saturated at this extension, either way.
pub const EXTENSION_SCALE_M: f64 = 2.0e-3;
/// An oil column's barrel is coloured by its cap-side pressure, fully red at this (the bundled
/// scenes' reliefs crack at 35 MPa) and blue below tank, on the same diverging map.
pub const PRESSURE_SCALE_PA: f64 = 3.5e7;
/// An open relief valve, marked at its port.
pub const RELIEF_OPEN: Rgba = [1.0, 0.62, 0.0, 1.0];

/// The contact arrow's length: the impulse, or else the holding force, on its scale, kept
/// between 0.3 and 4 m so it stays visible and in the picture.
pub fn arrow_length(impulse_n_s: f64, force_n: f64) -> f64 {
    let len = if impulse_n_s > 0.0 { impulse_n_s / IMPULSE_PER_M } else { force_n / FORCE_PER_M };
    len.clamp(0.3, 4.0)
}
