//! The immutable description of one run: machine, drive, obstacles, contact and step settings (≈ MuJoCo's mjModel).

pub mod input;
pub mod tree;
pub mod units;

use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};
use parry3d_f64::math::Pose;
use parry3d_f64::shape::SharedShape;

use tree::{Body, JointKind, Tree, TreeError};

/// An enum a scene names by a word: the words, parsing (serde, for scene files) and printing
/// (summaries, captions, `--set` lines) declared once, beside the variants.
macro_rules! named {
    ($(#[$m:meta])* pub enum $name:ident { $($(#[$vm:meta])* $variant:ident = $word:literal),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize)]
        pub enum $name {
            $($(#[$vm])* #[serde(rename = $word)] $variant),+
        }

        impl $name {
            /// Every variant, in declaration order.
            pub const ALL: &'static [Self] = &[$(Self::$variant),+];

            /// As a scene writes it.
            pub fn name(self) -> &'static str {
                match self {
                    $(Self::$variant => $word),+
                }
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }
    };
}

/// Vertices and the triangles that index them.
pub type Triangles = (Vec<[f64; 3]>, Vec<[u32; 3]>);

/// The most links a machine may have.
pub const MAX_LINKS: usize = 4;

/// The coordinates of an undercarriage, before the links' (docs/model.md §8): heave, roll, pitch.
pub const BASE_COORDINATES: [&str; 3] = ["heave", "roll", "pitch"];
pub const BASE_DOF: usize = 3;
/// The most coordinates a machine may have (an undercarriage and the most links); the stepping
/// core is monomorphised for 1..=MAX_COORDINATES.
pub const MAX_COORDINATES: usize = BASE_DOF + MAX_LINKS;
/// The undercarriage's supports, in the order every output lists them (docs/model.md §8).
pub const SUPPORT_NAMES: [&str; 4] = ["front_left", "front_right", "rear_left", "rear_right"];
/// The tree body that is the undercarriage with its platform (after the massless heave and roll frames).
pub const CHASSIS_BODY: usize = 2;

#[derive(Clone, Debug)]
pub struct Model {
    /// Short name, used for output files (`recordings/<name>.mcap`).
    pub name: String,
    pub title: String,
    pub description: String,
    pub sim: SimSettings,
    pub machine: Machine,
    /// One working-angle profile per link, in link order.
    pub drive: Vec<DriveProfile>,
    /// Deflection rates added to `q̇(0)` (docs/model.md §8's "initial deflection rate").
    pub initial_phidot: Vec<f64>,
    pub obstacles: Vec<Obstacle>,
    pub contact: ContactSettings,
    /// The impact pose the scene asked for, when it was given that way.
    pub impact_pose: Option<ImpactPose>,
    /// How often a recording samples the state; `None` for every step.
    pub recording_interval_s: Option<f64>,
    pub recording_compression: RecordingCompression,
    /// The files the scene names (meshes), as read, so that a recording can carry them.
    pub scene_files: Vec<SceneFileData>,
    /// The pictures `run` takes (the scene's list, or the default pair).
    pub pictures: Vec<Picture>,
}

/// One picture a run takes.
#[derive(Clone, Debug, PartialEq)]
pub struct Picture {
    /// Written as `<scene-stem>-<name>.png`.
    pub name: String,
    pub at: PictureTime,
    pub camera: View,
    pub width: u32,
    pub height: u32,
    /// Obstacle meshes drawn as wireframes with their face normals.
    pub wireframe: bool,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PictureTime {
    /// Just after the first impact; the end of the run when there is none.
    Impact,
    /// At the first tipping, the instant the mass centre leaves the support polygon
    /// (docs/model.md §10); the end of the run when it does not tip.
    Tipping,
    /// The run's last state, whatever its length.
    End,
    Seconds(f64),
}

impl std::str::FromStr for PictureTime {
    type Err = String;
    /// `impact` or a time in seconds, as `--at` takes it.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "impact" => return Ok(Self::Impact),
            "tipping" => return Ok(Self::Tipping),
            "end" => return Ok(Self::End),
            _ => {}
        }
        match s.parse::<f64>() {
            Ok(t) if t.is_finite() && t >= 0.0 => Ok(Self::Seconds(t)),
            _ => Err(format!("--at {s}: give `impact`, `tipping`, `end` or a time in seconds (≥ 0)")),
        }
    }
}

/// Which camera draws a picture or the viewer's 3D view: the one description of a camera that
/// scenes, the command line, the renderer and the viewer share.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum View {
    /// Orthographic on the plane of motion, framed on the whole machine.
    Side,
    /// Orthographic on the plane of motion, close round the contact (or the edge).
    Contact,
    /// Perspective from an azimuth (from +z towards +x) and elevation, at a distance (framed
    /// on the machine when `None`).
    Orbit { azimuth_deg: f64, elevation_deg: f64, distance_m: Option<f64> },
}

impl View {
    /// The orbit a bare `orbit` means.
    pub const ORBIT: View = View::Orbit { azimuth_deg: 35.0, elevation_deg: 20.0, distance_m: None };
}

impl std::str::FromStr for View {
    type Err = String;
    /// `side`, `contact`, `orbit`, or `orbit:AZIMUTH_DEG,ELEVATION_DEG[,DISTANCE_M]`.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "side" => return Ok(View::Side),
            "contact" => return Ok(View::Contact),
            "orbit" => return Ok(View::ORBIT),
            _ => {}
        }
        let bad = || format!("`{s}`: give side, contact, orbit, or orbit:AZIMUTH_DEG,ELEVATION_DEG[,DISTANCE_M]");
        let args = s.strip_prefix("orbit:").ok_or_else(bad)?;
        let v: Vec<f64> = args.split(',').map(|x| x.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|_| bad())?;
        match v[..] {
            [a, e] if a.is_finite() && e.is_finite() => Ok(View::Orbit { azimuth_deg: a, elevation_deg: e, distance_m: None }),
            [a, e, d] if a.is_finite() && e.is_finite() && d.is_finite() && d > 0.0 => {
                Ok(View::Orbit { azimuth_deg: a, elevation_deg: e, distance_m: Some(d) })
            }
            _ => Err(bad()),
        }
    }
}

/// A file a scene refers to, by the name the scene gives it.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneFileData {
    pub name: String,
    pub data: Vec<u8>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimSettings {
    pub duration_s: f64,
    pub dt_s: f64,
    pub integrator: Integrator,
    /// Magnitude of gravity along −y.
    pub gravity_m_per_s2: f64,
    pub start: Start,
    /// Which dynamics core steps the run.
    pub dynamics: Dynamics,
}

named! {
    /// The core that computes the equations of motion.
    pub enum Dynamics {
        /// The planar chain's closed forms where the machine is one (every hinge axis parallel), else the tree.
        #[default]
        Auto = "auto",
        /// Featherstone's algorithms on the kinematic tree, always (to check the fast path against).
        Tree = "tree",
    }
}

named! {
    pub enum Integrator {
        /// Classical 4th-order Runge–Kutta with cubic Hermite dense output.
        #[default]
        Rk4 = "rk4",
    }
}

named! {
    pub enum Start {
        /// `q(0)` balances gravity against the cylinders at `a(0)` (docs/model.md §2).
        #[default]
        Static = "static",
        /// `q(0) = a(0)`: no initial deflection.
        Rigid = "rigid",
    }
}

named! {
    /// How a recording's chunks are compressed. A state's bytes are mostly the mantissas of its
    /// doubles, which no fast compressor shrinks much: zstd at level 1 makes a recording about a
    /// third smaller and costs the recorder nearly three times its time. That time is spent on a
    /// core of its own and the bytes go to a disk, which here writes slower than the run makes
    /// them uncompressed (a 10 s run: 1.1 s zstd, 1.9 s none): zstd unless asked.
    pub enum RecordingCompression {
        None = "none",
        #[default]
        Zstd = "zstd",
    }
}

named! {
    /// How a cylinder's extension follows the joint (docs/model.md §4).
    pub enum CylinderLaw {
        #[default]
        Exact = "exact",
        /// The paper's first Taylor term.
        Linearized = "linearized",
    }
}

#[derive(Clone, Debug)]
pub struct Machine {
    pub links: Vec<Link>,
    pub cylinder_law: CylinderLaw,
    /// Width of the cutting edge along the bucket's pin axis (the bucket's width).
    pub edge_width_m: f64,
    /// Radius of the capsule parry uses for the edge; the gap is measured from its axis.
    pub edge_radius_m: f64,
    /// The wheeled undercarriage and turned platform the linkage stands on (docs/model.md §8); `None`:
    /// the paper's fixed chassis.
    pub base: Option<Base>,
    /// Teeth drawn on the bucket's edge (`[machine.bucket] teeth`); drawn only.
    pub bucket_teeth: u32,
    /// A mesh drawn as the bucket (`[machine.bucket] mesh`), vertices in its link's frame; drawn only.
    pub bucket_mesh: Option<Triangles>,
    /// The kinematic tree the links make: every pose in the program comes from its forward kinematics.
    pub tree: Tree,
}

/// The undercarriage on its four supports and the platform fixed on it (docs/model.md §8).
#[derive(Clone, Debug, PartialEq)]
pub struct Base {
    pub undercarriage: Undercarriage,
    pub platform: Platform,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Undercarriage {
    pub mass_kg: f64,
    /// Principal inertia about O1: roll (x), yaw (y), pitch (z).
    pub inertia_kg_m2: [f64; 3],
    /// `h1`: O1's height with the supports unloaded.
    pub com_height_m: f64,
    /// The kind it stands on; each kind has its own law and contour.
    pub supports: SupportKind,
    pub tyres: SupportLaw,
    pub stabilizers: SupportLaw,
}

/// One kind of support (docs/model.md §8): each support's unilateral spring and damper,
/// `f = max(0, −c y − d ẏ)` below the ground, and where the four stand: stabilizers and a dozer
/// blade spread wider than the wheels, so each kind has its own contour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SupportLaw {
    pub stiffness_n_per_m: f64,
    pub damping_n_s_per_m: f64,
    /// `[a, b]`: the supports' spacing along the undercarriage's x and along its z.
    pub spacing_m: [f64; 2],
}

named! {
    /// What the undercarriage stands on.
    pub enum SupportKind {
        /// Four pneumatic tyres.
        #[default]
        Tyres = "tyres",
        /// Four stabilizer pads let down.
        Stabilizers = "stabilizers",
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Platform {
    /// `ψ`, right-handed about the undercarriage's y, about the swing axis.
    pub swing_rad: f64,
    /// `[s_x, s_z]`: where the swing axis (the slew ring's) passes, in the undercarriage's frame;
    /// `[0, 0]` through O1 (docs/model.md §8).
    pub swing_axis_m: [f64; 2],
    pub mass_kg: f64,
    /// In the platform frame (x along the manipulator, y up, origin on the swing axis at O1's height).
    pub com_m: [f64; 3],
    /// Principal inertia about its centre of mass, in the platform frame.
    pub inertia_kg_m2: [f64; 3],
    /// The boom's foot pin O, in the platform frame.
    pub boom_pin_m: [f64; 3],
}

impl Base {
    /// The supports' law in use.
    pub fn law(&self) -> SupportLaw {
        match self.undercarriage.supports {
            SupportKind::Tyres => self.undercarriage.tyres,
            SupportKind::Stabilizers => self.undercarriage.stabilizers,
        }
    }

    /// Each support's point in the undercarriage's frame (origin O1), in [`SUPPORT_NAMES`] order:
    /// at the contour of the kind in use.
    pub fn support_points(&self) -> [[f64; 3]; 4] {
        let u = &self.undercarriage;
        let spacing = self.law().spacing_m;
        let (a, b, h) = (0.5 * spacing[0], 0.5 * spacing[1], u.com_height_m);
        [[a, -h, -b], [a, -h, b], [-a, -h, -b], [-a, -h, b]]
    }

    /// The platform's frame in the undercarriage's: its origin on the swing axis at O1's height,
    /// turned by the swing about that axis (docs/model.md §8).
    pub fn platform_frame(&self) -> Isometry3<f64> {
        let [sx, sz] = self.platform.swing_axis_m;
        Isometry3::from_parts(Translation3::new(sx, 0.0, sz), UnitQuaternion::from_axis_angle(&Vector3::y_axis(), self.platform.swing_rad))
    }

    /// The linkage's frame in the undercarriage's: the platform's axes, origin at the boom pin O.
    pub fn linkage_frame(&self) -> Isometry3<f64> {
        self.platform_frame()
            * Isometry3::translation(self.platform.boom_pin_m[0], self.platform.boom_pin_m[1], self.platform.boom_pin_m[2])
    }

    /// The tree's first three bodies: massless heave and roll frames, then the undercarriage with
    /// the platform's mass merged in (the platform is fixed on it), pitching about the rolled z.
    fn bodies(&self) -> [Body; 3] {
        let u = &self.undercarriage;
        let p = &self.platform;
        let frame = |name: &str, parent, placement, kind, axis: Vector3<f64>| Body {
            name: name.to_string(),
            parent,
            placement,
            kind,
            axis: Unit::new_unchecked(axis),
            mass_kg: 0.0,
            com_m: Vector3::zeros(),
            inertia_kg_m2: Matrix3::zeros(),
        };
        let heave = frame("heave", None, Isometry3::translation(0.0, u.com_height_m, 0.0), JointKind::Prismatic, Vector3::y());
        let roll = frame("roll", Some(0), Isometry3::identity(), JointKind::Revolute, Vector3::x());
        // The composite of the undercarriage (its centre at O1) and the platform, about their common centre.
        let placed = self.platform_frame();
        let r = placed.rotation.to_rotation_matrix();
        let cp = (placed * nalgebra::Point3::from(p.com_m)).coords;
        let m = u.mass_kg + p.mass_kg;
        let com = cp * (p.mass_kg / m);
        let shift = |mass: f64, d: Vector3<f64>| (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * mass;
        let inertia = Matrix3::from_diagonal(&Vector3::from(u.inertia_kg_m2))
            + shift(u.mass_kg, -com)
            + r.matrix() * Matrix3::from_diagonal(&Vector3::from(p.inertia_kg_m2)) * r.matrix().transpose()
            + shift(p.mass_kg, cp - com);
        let chassis = Body {
            mass_kg: m,
            com_m: com,
            inertia_kg_m2: inertia,
            ..frame("undercarriage", Some(1), Isometry3::identity(), JointKind::Revolute, Vector3::z())
        };
        [heave, roll, chassis]
    }
}

impl Machine {
    /// The machine of `links` in order (each hinged to the last at its distal end, the first at
    /// the world's origin O), with the tree they make (docs/model.md §1, §3).
    /// On an undercarriage (`base`), the links stand on it at the platform's boom pin, in the
    /// platform's plane, after the base's three coordinates (docs/model.md §8).
    pub fn new(
        links: Vec<Link>,
        cylinder_law: CylinderLaw,
        edge_width_m: f64,
        edge_radius_m: f64,
        base: Option<Base>,
    ) -> Result<Self, TreeError> {
        let offset = if base.is_some() { BASE_DOF } else { 0 };
        let mut bodies: Vec<Body> = base.as_ref().map_or_else(Vec::new, |b| b.bodies().to_vec());
        for (i, l) in links.iter().enumerate() {
            let mut body = l.body(i.checked_sub(1).map(|p| links[p].length_m));
            body.parent = match (i, &base) {
                (0, Some(b)) => {
                    body.placement = b.linkage_frame();
                    Some(CHASSIS_BODY)
                }
                (0, None) => None,
                _ => Some(offset + i - 1),
            };
            bodies.push(body);
        }
        let tree = Tree::new(bodies)?;
        Ok(Self { links, cylinder_law, edge_width_m, edge_radius_m, base, tree, bucket_teeth: 0, bucket_mesh: None })
    }

    /// Coordinates before the links' (the undercarriage's heave, roll and pitch; none on a fixed chassis).
    pub fn base_dof(&self) -> usize {
        if self.base.is_some() { BASE_DOF } else { 0 }
    }

    /// Every coordinate's name, in order: the base's, then the links'.
    pub fn coordinate_names(&self) -> Vec<String> {
        let base = if self.base.is_some() { &BASE_COORDINATES[..] } else { &[] };
        base.iter().map(|s| s.to_string()).chain(self.links.iter().map(|l| l.name.clone())).collect()
    }

    /// The tree body (and coordinate) of link `i`.
    pub fn link_body(&self, i: usize) -> usize {
        self.base_dof() + i
    }

    /// Where the chassis is: the body the first link's joint and `chassis` cylinder ends sit on
    /// (`None`: the world), and the linkage's frame in it (origin O, the plane of the links).
    pub fn chassis(&self) -> (Option<usize>, Isometry3<f64>) {
        match &self.base {
            Some(b) => (Some(CHASSIS_BODY), b.linkage_frame()),
            None => (None, Isometry3::identity()),
        }
    }

    /// Link `i`'s cylinder's first end: its body in the tree (`None`: the world) and the point in
    /// that body's frame.
    pub fn cylinder_anchor(&self, i: usize) -> Option<(Option<usize>, [f64; 3])> {
        let c = self.links.get(i)?.cylinder?;
        Some(match c.parent_body {
            Some(p) => (Some(self.link_body(p)), c.parent_point_m),
            None => {
                let (body, frame) = self.chassis();
                let w = frame * nalgebra::Point3::from(c.parent_point_m);
                (body, [w.x, w.y, w.z])
            }
        })
    }

    /// The body that carries the cutting edge (the last link).
    pub fn edge_body(&self) -> usize {
        self.link_body(self.links.len().saturating_sub(1))
    }

    /// The cutting edge's frame in its body's frame: origin at K, the link's tip; `z` along the edge.
    pub fn edge_in_body(&self) -> Isometry3<f64> {
        Isometry3::translation(self.links.last().map_or(0.0, |l| l.length_m), 0.0, 0.0)
    }

    /// Each link's cylinder's ends in the world (on its parent body, on the link) for body poses
    /// `poses` (from [`Tree::poses`]); `None` for a link without one.
    pub fn cylinder_ends(&self, poses: &[Isometry3<f64>]) -> Vec<Option<([f64; 3], [f64; 3])>> {
        let world = |pose: &Isometry3<f64>, p: [f64; 3]| {
            let w = pose * nalgebra::Point3::from(p);
            [w.x, w.y, w.z]
        };
        self.links
            .iter()
            .enumerate()
            .map(|(i, l)| {
                let (pose, c) = (poses.get(self.link_body(i))?, l.cylinder?);
                let (body, point) = self.cylinder_anchor(i)?;
                let parent = match body {
                    Some(p) => *poses.get(p)?,
                    None => Isometry3::identity(),
                };
                Some((world(&parent, point), world(pose, c.child_point_m)))
            })
            .collect()
    }

    /// Whether link `i`'s cylinder spans more than its own joint.
    pub fn cylinder_spans(&self, i: usize) -> bool {
        self.links.get(i).and_then(|l| l.cylinder).is_some_and(|c| c.parent_body != i.checked_sub(1))
    }

    /// The cutting edge's frame in the world for body poses `poses` (from [`Tree::poses`]).
    pub fn edge_pose(&self, poses: &[Isometry3<f64>]) -> Isometry3<f64> {
        poses.get(self.edge_body()).map_or_else(Isometry3::identity, |p| p * self.edge_in_body())
    }
}

#[derive(Clone, Debug)]
pub struct Link {
    pub name: String,
    pub length_m: f64,
    pub mass_kg: f64,
    /// Moment of inertia about the centre of mass, about z.
    pub inertia_kg_m2: f64,
    /// Principal inertia about the centre of mass in the link's frame (x along the link line, z
    /// the pin); `None`: `diag(0.1·B, B, B)` from [`Link::inertia_kg_m2`] (docs/model.md §8).
    pub inertia_3d_kg_m2: Option<[f64; 3]>,
    /// Distance of the centre of mass from the proximal joint.
    pub com_m: f64,
    /// Angle of the centre of mass from the link line, counter-clockwise.
    pub com_angle_rad: f64,
    /// `None`: a free hinge (nothing drives or holds it), unless a torsion spring does.
    pub cylinder: Option<Cylinder>,
    /// The joint's second kind of actuator (docs/model.md §8, the second paper's).
    pub torsion_spring: Option<TorsionSpring>,
}

/// A torsion spring and damper on a joint, holding its deflection `φ = q − a(t)`:
/// torque `−k φ − c φ̇`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TorsionSpring {
    /// Constant `k` (N·m/rad) and `c` (N·m·s/rad), in place of a cylinder.
    Constant { stiffness_n_m_per_rad: f64, damping_n_m_s_per_rad: f64 },
    /// The link's cylinder replaced by its equivalent spring at the working angle,
    /// `k = K L'(a)²`, `c = C L'(a)²` (docs/model.md §8): the cylinder's first Taylor term, so its
    /// linearized law; the cylinder's geometry stays, for `L'(a)` and the pictures.
    FromCylinder,
}

impl Link {
    /// This link as a body of the tree (its parent set by [`Machine::new`]): a hinge about `z`
    /// at the distal end of the link before it (`parent_length_m`), or at O for the first; `x`
    /// along the link line; the centre of mass in the `x–y` plane; inertia `diag(0.1·B, B, B)`
    /// about it unless given (docs/model.md §8), of which the planar motion sees `B` alone.
    fn body(&self, parent_length_m: Option<f64>) -> Body {
        let (s, c) = self.com_angle_rad.sin_cos();
        let b = self.inertia_kg_m2;
        let inertia = self.inertia_3d_kg_m2.unwrap_or([0.1 * b, b, b]);
        Body {
            name: self.name.clone(),
            parent: None,
            placement: Isometry3::translation(parent_length_m.unwrap_or(0.0), 0.0, 0.0),
            kind: JointKind::Revolute,
            axis: Unit::new_unchecked(Vector3::z()),
            mass_kg: self.mass_kg,
            com_m: Vector3::new(self.com_m * c, self.com_m * s, 0.0),
            inertia_kg_m2: Matrix3::from_diagonal(&Vector3::from(inertia)),
        }
    }
}

/// A Kelvin–Voigt cylinder between a body and this link (docs/model.md §4): its link's parent, or
/// any body nearer the root, so that it spans several joints.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cylinder {
    /// The body its first end is on: a link's index, `None` for the world (the chassis).
    pub parent_body: Option<usize>,
    /// Attachment on that body, in its frame.
    pub parent_point_m: [f64; 3],
    /// Attachment on this link, in this link's frame (origin at its proximal joint, x along the link).
    pub child_point_m: [f64; 3],
    pub stiffness_n_per_m: f64,
    pub damping_n_s_per_m: f64,
}

/// A joint's working angle: `a(0)` plus the integral of a piecewise-linear rate.
#[derive(Clone, Debug, PartialEq)]
pub struct DriveProfile {
    pub a0_rad: f64,
    /// `(t_s, rate_rad_per_s)`, sorted by time; empty means no motion. The rate is held
    /// constant before the first and after the last keyframe. Build a profile with
    /// [`DriveProfile::new`]: the integrals below are computed from these keyframes.
    pub keyframes: Vec<(f64, f64)>,
    /// `∫ rate dt` from the first keyframe to each keyframe, computed once, so that an angle
    /// is a lookup and one segment's integral rather than a walk over every earlier keyframe.
    integral_to: Vec<f64>,
}

impl DriveProfile {
    /// A profile from `a(0)` and keyframes sorted by time.
    pub fn new(a0_rad: f64, keyframes: Vec<(f64, f64)>) -> Self {
        let mut integral_to = Vec::with_capacity(keyframes.len());
        let mut total = 0.0;
        for (k, &(t, r)) in keyframes.iter().enumerate() {
            if let Some(&(t0, r0)) = k.checked_sub(1).map(|p| &keyframes[p]) {
                // The rate is linear between keyframes, so the trapezoid rule is exact there.
                total += 0.5 * (r0 + r) * (t - t0);
            }
            integral_to.push(total);
        }
        Self { a0_rad, keyframes, integral_to }
    }

    pub fn still(a0_rad: f64) -> Self {
        Self::new(a0_rad, Vec::new())
    }

    /// The angle never moves: no keyframe, or every keyframe's rate zero.
    pub fn is_still(&self) -> bool {
        self.keyframes.iter().all(|&(_, r)| r == 0.0)
    }

    /// Rate at time `t`.
    #[inline]
    pub fn rate(&self, t: f64) -> f64 {
        let k = &self.keyframes;
        match k.len() {
            0 => 0.0,
            1 => k[0].1,
            _ if t <= k[0].0 => k[0].1,
            _ => {
                let i = k.partition_point(|&(tk, _)| tk <= t);
                if i == k.len() {
                    k[i - 1].1
                } else {
                    let (t0, r0) = k[i - 1];
                    let (t1, r1) = k[i];
                    r0 + (r1 - r0) * (t - t0) / (t1 - t0)
                }
            }
        }
    }

    /// Rate of change of the rate at time `t` (piecewise constant).
    pub fn accel(&self, t: f64) -> f64 {
        let k = &self.keyframes;
        if k.len() < 2 || t < k[0].0 {
            return 0.0;
        }
        let i = k.partition_point(|&(tk, _)| tk <= t);
        if i == k.len() { 0.0 } else { (k[i].1 - k[i - 1].1) / (k[i].0 - k[i - 1].0) }
    }

    /// Working angle at time `t`: the exact integral of the piecewise-linear rate from 0.
    #[inline]
    pub fn angle(&self, t: f64) -> f64 {
        match self.keyframes[..] {
            // The common case, a constant rate, without the general integral's bookkeeping.
            [] => self.a0_rad,
            [(_, r)] => self.a0_rad + r * t,
            _ => self.a0_rad + self.integral(0.0, t),
        }
    }

    /// ∫ rate dt from `t0` to `t1` (`t0 ≤ t1`), exact for the piecewise-linear rate, in
    /// O(log N) for N keyframes.
    pub fn integral(&self, t0: f64, t1: f64) -> f64 {
        let k = &self.keyframes;
        if k.is_empty() || t1 <= t0 {
            return 0.0;
        }
        if self.integral_to.len() != k.len() {
            // Keyframes changed after `new` (the field is public): integrate them afresh.
            return Self::new(self.a0_rad, k.clone()).integral(t0, t1);
        }
        // Keyframes strictly inside (t0, t1) are k[i..j]; the pieces before the first and after
        // the last are linear in the rate, so the trapezoid rule is exact on each, and between
        // them the sums computed in `new` hold the whole.
        let i = k.partition_point(|&(tk, _)| tk <= t0);
        let j = k.partition_point(|&(tk, _)| tk < t1);
        if i >= j {
            return 0.5 * (self.rate(t0) + self.rate(t1)) * (t1 - t0);
        }
        let (first, last) = (k[i].0, k[j - 1].0);
        0.5 * (self.rate(t0) + k[i].1) * (first - t0)
            + (self.integral_to[j - 1] - self.integral_to[i])
            + 0.5 * (k[j - 1].1 + self.rate(t1)) * (t1 - last)
    }
}

#[derive(Clone, Debug)]
pub struct Obstacle {
    pub name: String,
    pub shape: SharedShape,
    /// Placement of the shape in the world.
    pub pose: Pose,
}

named! {
    pub enum Strikes {
        /// One strike per obstacle, then it takes no further part (the paper's assumption).
        #[default]
        First = "first",
        /// Every contact is an impact; below the rest speed the contact holds.
        All = "all",
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactSettings {
    /// Newton's coefficient of restitution `k`.
    pub restitution: f64,
    pub strikes: Strikes,
    /// With `all`, approach speeds below this give a plastic impact and a holding contact.
    pub rest_speed_m_per_s: f64,
}

/// The pose at impact the scene was written for (docs/model.md §7).
#[derive(Clone, Debug, PartialEq)]
pub struct ImpactPose {
    /// Time after the start at which the working angles reach the impact pose.
    pub t_s: f64,
    /// Working angles at impact, relative joint angles.
    pub a_rad: Vec<f64>,
    /// The edge's middle K of the statically deflected machine at those angles (world).
    pub edge_m: [f64; 3],
    /// Unit vector opposite to the edge's velocity under the rigid drive there (3D, z = 0).
    pub head_on_normal: [f64; 3],
}

impl Model {
    pub fn n_links(&self) -> usize {
        self.machine.links.len()
    }

    /// Working angles at time `t`.
    pub fn working_angles(&self, t: f64) -> Vec<f64> {
        self.drive.iter().map(|d| d.angle(t)).collect()
    }

    /// Number of steps the run takes (the last one may be shorter to land on `duration_s`).
    pub fn steps(&self) -> u64 {
        (self.sim.duration_s / self.sim.dt_s - 1e-9).ceil().max(0.0) as u64
    }

    /// The interval at which a run's states are recorded and its pictures' trail taken: the
    /// scene's, or [`DEFAULT_INTERVAL_S`], made coarser (a whole number of steps) if that would
    /// exceed [`MAX_SAMPLES`].
    pub fn output_interval_s(&self) -> f64 {
        let dt = self.sim.dt_s;
        let wanted = self.recording_interval_s.unwrap_or(DEFAULT_INTERVAL_S).max(dt);
        let floor = self.sim.duration_s / MAX_SAMPLES;
        let interval = wanted.max(floor);
        (interval / dt).round().max(1.0) * dt
    }
}

/// States are recorded this often unless the scene says otherwise: 10 kHz draws the paper's
/// 30 ms transients with 300 points and replays smoothly, at a tenth of the bytes and time of
/// every step at the default 1e-5 s; the states just before and after every impact are always
/// recorded, and the summary's extremes and ledger are taken on every step whatever this is.
pub const DEFAULT_INTERVAL_S: f64 = 1e-4;

/// At most this many samples are recorded; a finer step is recorded at a coarser interval.
pub const MAX_SAMPLES: f64 = 200_000.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drive_angle_integrates_piecewise_linear_rates_exactly() {
        let d = DriveProfile::new(1.0, vec![(0.1, 2.0), (0.3, -2.0), (0.4, -2.0)]);
        // Before the first keyframe the rate is held at 2.
        assert!((d.angle(0.1) - 1.2).abs() < 1e-15);
        // Ramp 2 → −2 over 0.2 s integrates to zero.
        assert!((d.angle(0.3) - 1.2).abs() < 1e-14);
        // Half the ramp: 0.1 s with average rate 1.
        assert!((d.angle(0.2) - 1.3).abs() < 1e-14);
        // Held at −2 after the last keyframe.
        assert!((d.angle(0.6) - (1.2 - 0.6)).abs() < 1e-14);
        assert!(d.rate(0.2).abs() < 1e-14);
        assert!((d.accel(0.2) + 20.0).abs() < 1e-12);
        assert_eq!(d.accel(0.35), 0.0);
        assert_eq!(d.accel(0.5), 0.0);
    }

    #[test]
    fn still_drive_never_moves() {
        let d = DriveProfile::still(0.5);
        assert_eq!(d.angle(10.0), 0.5);
        assert_eq!(d.rate(1.0), 0.0);
    }
}
