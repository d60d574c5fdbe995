//! The scene file's structure as serde sees it, after `_deg` keys became `_rad` (every unknown key is an error).

use std::collections::BTreeMap;

use koparka_model::{CylinderLaw, Dynamics, Integrator, RecordingCompression, Start, Strikes, SupportKind};
use serde::Deserialize;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub title: Option<String>,
    pub description: Option<String>,
    pub simulation: SimulationSection,
    pub machine: MachineSection,
    pub pose: PoseSection,
    #[serde(default)]
    pub drive: BTreeMap<String, DriveSection>,
    #[serde(default)]
    pub obstacle: Vec<ObstacleSection>,
    #[serde(default)]
    pub contact: ContactSection,
    #[serde(default)]
    pub recording: RecordingSection,
    #[serde(default)]
    pub picture: Vec<PictureSection>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PictureSection {
    pub name: String,
    #[serde(default)]
    pub at: AtValue,
    /// As `--camera` takes it: `side`, `contact`, `orbit` or `orbit:AZIMUTH_DEG,ELEVATION_DEG[,DISTANCE_M]`.
    #[serde(default = "default_camera")]
    pub camera: String,
    pub size: Option<[u32; 2]>,
    pub azimuth_rad: Option<f64>,
    pub elevation_rad: Option<f64>,
    pub distance_m: Option<f64>,
    #[serde(default)]
    pub wireframe: bool,
}

/// `"impact"` or a time in seconds.
#[derive(Debug, Deserialize, Clone, PartialEq)]
#[serde(untagged)]
pub enum AtValue {
    Word(String),
    Seconds(f64),
}

impl Default for AtValue {
    fn default() -> Self {
        AtValue::Word("impact".into())
    }
}

fn default_camera() -> String {
    "side".into()
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordingSection {
    pub interval_s: Option<f64>,
    #[serde(default)]
    pub compression: RecordingCompression,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSection {
    pub duration_s: f64,
    #[serde(default = "default_dt")]
    pub dt_s: f64,
    #[serde(default)]
    pub integrator: Integrator,
    #[serde(default = "default_gravity")]
    pub gravity_m_per_s2: f64,
    #[serde(default)]
    pub start: Start,
    #[serde(default)]
    pub dynamics: Dynamics,
}

pub const DEFAULT_DT_S: f64 = 1e-5;
fn default_dt() -> f64 {
    DEFAULT_DT_S
}
fn default_gravity() -> f64 {
    9.81
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MachineSection {
    #[serde(default)]
    pub cylinder_law: CylinderLaw,
    pub bucket_width_m: f64,
    #[serde(default = "default_edge_radius")]
    pub edge_radius_m: f64,
    pub links: Vec<LinkSection>,
    /// The wheeled undercarriage (docs/model.md §8); without it the chassis is fixed.
    pub undercarriage: Option<UndercarriageSection>,
    pub platform: Option<PlatformSection>,
    pub bucket: Option<BucketSection>,
}

/// How the bucket is drawn (its contact is the cutting edge whatever this says).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BucketSection {
    #[serde(default)]
    pub teeth: u32,
    /// An OBJ or STL file beside the scene, in the bucket link's frame (origin at its pin, x
    /// along the link line to the edge, z along the pin), drawn in place of the shell.
    pub mesh: Option<String>,
    pub scale: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UndercarriageSection {
    pub mass_kg: f64,
    pub inertia_kg_m2: [f64; 3],
    pub com_height_m: f64,
    /// Gone: each kind of support has its own `spacing_m`. Read as anything, so that a scene
    /// that still has it is told which keys took its place rather than that it is unknown.
    pub support_spacing_m: Option<serde::de::IgnoredAny>,
    #[serde(default)]
    pub supports: SupportKind,
    pub tyres: Option<SupportLawSection>,
    pub stabilizers: Option<SupportLawSection>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupportLawSection {
    pub stiffness_n_per_m: f64,
    pub damping_n_s_per_m: f64,
    /// `[a, b]`: this kind's contour, along x and along z.
    pub spacing_m: [f64; 2],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlatformSection {
    pub swing_rad: f64,
    /// `[s_x, s_z]` in the undercarriage's frame; through O1 unless given.
    #[serde(default)]
    pub swing_axis_m: [f64; 2],
    pub mass_kg: f64,
    pub com_m: [f64; 3],
    pub inertia_kg_m2: [f64; 3],
    pub boom_pin_m: [f64; 3],
}

fn default_edge_radius() -> f64 {
    0.005
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSection {
    pub name: String,
    pub length_m: f64,
    pub mass_kg: f64,
    pub inertia_kg_m2: f64,
    pub inertia_3d_kg_m2: Option<[f64; 3]>,
    pub com_m: f64,
    #[serde(default)]
    pub com_angle_rad: f64,
    pub cylinder: Option<CylinderSection>,
    pub torsion_spring: Option<TorsionSpringSection>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TorsionSpringSection {
    pub stiffness_n_m_per_rad: Option<f64>,
    pub damping_n_m_s_per_rad: Option<f64>,
    #[serde(default)]
    pub from_cylinder: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CylinderSection {
    /// The body the first end is on: an earlier link's name, or `chassis`; default the link's parent.
    pub parent_body: Option<String>,
    /// `[x, y]` (read as `z = 0`) or `[x, y, z]`.
    pub parent_point_m: Vec<f64>,
    pub child_point_m: Vec<f64>,
    /// The Kelvin–Voigt constants: for the exact and linearized laws only.
    pub stiffness_n_per_m: Option<f64>,
    pub damping_n_s_per_m: Option<f64>,
    /// This cylinder's law; default the machine's `cylinder_law`.
    pub law: Option<CylinderLaw>,
    /// The oil column, for `law = "hydraulic"` (docs/model.md §9).
    pub hydraulic: Option<HydraulicSection>,
}

/// `[machine.links.cylinder.hydraulic]`: a double-acting cylinder's oil column (docs/model.md §9).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HydraulicSection {
    pub bore_m: f64,
    pub rod_m: f64,
    pub closed_length_m: f64,
    pub stroke_m: f64,
    /// `[cap side, rod side]`.
    pub dead_volume_m3: [f64; 2],
    #[serde(default = "default_bulk_modulus")]
    pub bulk_modulus_pa: f64,
    #[serde(default = "default_back_pressure")]
    pub back_pressure_pa: f64,
    /// `[cap, rod]`; none: no relief valves.
    pub relief_pa: Option<[f64; 2]>,
    #[serde(default = "default_relief_gain")]
    pub relief_gain_m3_per_s_per_pa: f64,
    #[serde(default = "default_makeup_gain")]
    pub makeup_gain_m3_per_s_per_pa: f64,
    #[serde(default)]
    pub leakage_m3_per_s_per_pa: f64,
    #[serde(default)]
    pub friction_n_s_per_m: f64,
}

/// Mineral oil's 1.6–1.8 GPa softened by hoses and a little entrained air: the figure Merritt
/// and most circuit designers work with.
pub const DEFAULT_BULK_MODULUS_PA: f64 = 1.4e9;
fn default_bulk_modulus() -> f64 {
    DEFAULT_BULK_MODULUS_PA
}
/// A return line's usual back pressure, 10 bar.
pub const DEFAULT_BACK_PRESSURE_PA: f64 = 1.0e6;
fn default_back_pressure() -> f64 {
    DEFAULT_BACK_PRESSURE_PA
}
/// A port relief that passes 60 l/min at 10 bar above cracking.
pub const DEFAULT_RELIEF_GAIN: f64 = 1e-9;
fn default_relief_gain() -> f64 {
    DEFAULT_RELIEF_GAIN
}
/// An anti-cavitation check valve, wide open at a fraction of a bar below tank.
pub const DEFAULT_MAKEUP_GAIN: f64 = 1e-6;
fn default_makeup_gain() -> f64 {
    DEFAULT_MAKEUP_GAIN
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSection {
    pub q_rad: Option<Vec<f64>>,
    pub impact: Option<ImpactSection>,
    pub phidot_rad_per_s: Option<Vec<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImpactSection {
    pub edge_m: [f64; 2],
    pub bucket_angle_rad: f64,
    #[serde(default)]
    pub elbow: Elbow,
    pub approach_s: f64,
}

#[derive(Debug, Default, Deserialize, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Elbow {
    /// The arm folded under the boom (`q2 < 0`).
    #[default]
    Up,
    Down,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveSection {
    pub t_s: Vec<f64>,
    pub rate_rad_per_s: Vec<f64>,
}

#[derive(Debug, Deserialize, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ShapeName {
    HalfSpace,
    Cuboid,
    Ball,
    Convex,
    Mesh,
}

#[derive(Debug, Default, Deserialize, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Placement {
    #[default]
    Absolute,
    HeadOn,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSection {
    pub name: Option<String>,
    pub shape: ShapeName,
    #[serde(default)]
    pub placement: Placement,
    pub point_m: Option<[f64; 3]>,
    pub normal: Option<[f64; 3]>,
    pub rotation_rad: Option<[f64; 3]>,
    pub offset_m: Option<[f64; 3]>,
    pub half_extents_m: Option<[f64; 3]>,
    pub radius_m: Option<f64>,
    pub points_m: Option<Vec<[f64; 3]>>,
    pub vertices_m: Option<Vec<[f64; 3]>>,
    pub triangles: Option<Vec<[u32; 3]>>,
    pub file: Option<String>,
    pub scale: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSection {
    #[serde(default = "default_restitution")]
    pub restitution: f64,
    #[serde(default)]
    pub strikes: Strikes,
    #[serde(default = "default_rest_speed")]
    pub rest_speed_m_per_s: f64,
}

impl Default for ContactSection {
    fn default() -> Self {
        Self { restitution: default_restitution(), strikes: Strikes::default(), rest_speed_m_per_s: default_rest_speed() }
    }
}

fn default_restitution() -> f64 {
    0.8
}
fn default_rest_speed() -> f64 {
    0.01
}
