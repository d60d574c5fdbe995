//! Checks every value of a parsed scene and builds the [`Model`]: units, ranges, reachability, drive, obstacles and their placement.

use std::cmp::Ordering;
use std::collections::HashSet;
use std::path::Path;

use parry3d_f64::glamx::{DQuat, DVec3, EulerRot};
use parry3d_f64::math::Pose;
use parry3d_f64::shape::{SharedShape, TriMeshFlags};

use super::Files;
use super::file::*;
use super::geometry::inverse_kinematics;
use super::keys::KeyPath;
use super::mesh;
use koparka_model::*;
use koparka_sim as sim;
use koparka_sim::collision::{Edge, EdgePlace};

type Problems = Vec<(KeyPath, String)>;

/// Collects problems while reading values.
#[derive(Default)]
struct Check {
    problems: Problems,
}

impl Check {
    fn push(&mut self, at: &KeyPath, msg: impl Into<String>) {
        self.problems.push((at.clone(), msg.into()));
    }

    fn finite(&mut self, at: &KeyPath, v: f64) -> f64 {
        if !v.is_finite() {
            self.push(at, format!("must be a finite number, not {}", units::number(v)));
        }
        v
    }

    fn positive(&mut self, at: &KeyPath, v: f64) -> f64 {
        if !(v.is_finite() && v > 0.0) {
            self.push(at, format!("must be a finite number greater than 0, not {}", units::number(v)));
        }
        v
    }

    fn non_negative(&mut self, at: &KeyPath, v: f64) -> f64 {
        if !(v.is_finite() && v >= 0.0) {
            self.push(at, format!("must be a finite number ≥ 0, not {}", units::number(v)));
        }
        v
    }

    fn finite_all<const K: usize>(&mut self, at: &KeyPath, v: [f64; K]) -> [f64; K] {
        if v.iter().any(|x| !x.is_finite()) {
            self.push(at, format!("must hold {K} finite numbers, not {v:?}"));
        }
        v
    }

    /// A point written `[x, y]` (in the plane of the links, `z = 0`) or `[x, y, z]`.
    fn point(&mut self, at: &KeyPath, v: &[f64]) -> [f64; 3] {
        let p = match *v {
            [x, y] => [x, y, 0.0],
            [x, y, z] => [x, y, z],
            _ => {
                self.push(at, format!("must be [x, y] or [x, y, z] in metres, not {} numbers", v.len()));
                return [0.0; 3];
            }
        };
        self.finite_all(at, p)
    }

    /// Stops here if anything was wrong, since what follows relies on it.
    fn done(&mut self) -> Result<(), Problems> {
        if self.problems.is_empty() { Ok(()) } else { Err(std::mem::take(&mut self.problems)) }
    }
}

fn root(k: &str) -> KeyPath {
    KeyPath::default().key(k)
}

pub fn build(file: SceneFile, name: String, files: &Files<'_>) -> Result<Model, Problems> {
    let mut c = Check::default();
    let sim_settings = simulation(&mut c, &file.simulation);
    let machine = machine(&mut c, &file.machine);
    let contact = contact(&mut c, &file.contact);
    let drive_rates = drive(&mut c, &file, &machine, sim_settings.duration_s);
    if let Some(i) = file.recording.interval_s {
        c.positive(&root("recording").key("interval_s"), i);
    }
    let pictures = pictures(&mut c, &file.picture, sim_settings.duration_s, file.machine.undercarriage.is_some());
    c.done()?;
    let n = machine.links.len();
    let phidot = match &file.pose.phidot_rad_per_s {
        Some(v) => {
            let at = root("pose").key("phidot_rad_per_s");
            if v.len() != n {
                c.push(&at, format!("needs one rate per link ({n}), not {}", v.len()));
            }
            v.iter().for_each(|x| {
                c.finite(&at, *x);
            });
            v.clone()
        }
        None => vec![0.0; n],
    };
    c.done()?;
    let mut model = Model {
        name,
        title: String::new(),
        description: file.description.clone().unwrap_or_default(),
        sim: sim_settings,
        machine,
        drive: drive_rates.into_iter().map(|k| DriveProfile::new(0.0, k)).collect(),
        initial_phidot: phidot,
        obstacles: Vec::new(),
        contact,
        impact_pose: None,
        recording_interval_s: file.recording.interval_s,
        recording_compression: file.recording.compression,
        scene_files: Vec::new(),
        pictures: Vec::new(),
    };
    model.title = file.title.clone().unwrap_or_else(|| model.name.clone());
    model.pictures = pictures;
    pose(&mut c, &file.pose, &mut model)?;
    check_cylinder_lengths(&mut c, &model);
    c.done()?;
    let mut read = Vec::new();
    model.machine.bucket_mesh = bucket_mesh(&mut c, &file.machine, files, &mut read);
    model.obstacles = obstacles(&mut c, &file.obstacle, &model, files, &mut read);
    model.scene_files = read;
    c.done()?;
    check_start(&mut c, &model);
    c.done()?;
    Ok(model)
}

/// The scene's pictures, or a side view and a contact close-up at the first impact, and for a
/// machine on an undercarriage an orbit too (its roll and pitch are out of the side view's plane).
fn pictures(c: &mut Check, list: &[PictureSection], duration: f64, undercarriage: bool) -> Vec<Picture> {
    if list.is_empty() {
        let orbit = undercarriage.then_some(("orbit", View::ORBIT));
        return [("side", View::Side), ("contact", View::Contact)]
            .into_iter()
            .chain(orbit)
            .map(|(name, camera)| Picture {
                name: name.to_string(),
                at: PictureTime::Impact,
                camera,
                width: 1280,
                height: 720,
                wireframe: false,
            })
            .collect();
    }
    let mut names = HashSet::new();
    list.iter()
        .enumerate()
        .map(|(i, p)| {
            let at = root("picture").index(i);
            if p.name.is_empty() || !p.name.chars().all(|ch| ch.is_ascii_alphanumeric() || ch == '-' || ch == '_') {
                c.push(
                    &at.key("name"),
                    format!("`{}`: a picture's name becomes part of a file name: letters, digits, - and _ only", p.name),
                );
            } else if !names.insert(p.name.clone()) {
                c.push(&at.key("name"), format!("picture name `{}` is used twice", p.name));
            }
            let time = match &p.at {
                AtValue::Word(w) if w == "impact" => PictureTime::Impact,
                AtValue::Word(w) if w == "tipping" => PictureTime::Tipping,
                AtValue::Word(w) if w == "end" => PictureTime::End,
                AtValue::Word(w) => {
                    c.push(&at.key("at"), format!("`{w}`: give \"impact\", \"tipping\", \"end\" or a time in seconds"));
                    PictureTime::Impact
                }
                AtValue::Seconds(t) => {
                    if !(t.is_finite() && *t >= 0.0 && *t <= duration) {
                        c.push(
                            &at.key("at"),
                            format!("{} s is not within the run (0 to {} s)", units::number(*t), units::number(duration)),
                        );
                    }
                    PictureTime::Seconds(*t)
                }
            };
            let orbit_keys = p.azimuth_rad.is_some() || p.elevation_rad.is_some() || p.distance_m.is_some();
            let camera = match p.camera.parse::<View>() {
                Err(e) => {
                    c.push(&at.key("camera"), e);
                    View::Side
                }
                Ok(View::Side | View::Contact) if orbit_keys => {
                    c.push(&at.key("camera"), "azimuth, elevation and distance are for camera = \"orbit\"");
                    View::Side
                }
                Ok(View::Orbit { azimuth_deg, elevation_deg, distance_m }) => View::Orbit {
                    azimuth_deg: p.azimuth_rad.map_or(azimuth_deg, |a| c.finite(&at.key("azimuth_rad"), a).to_degrees()),
                    elevation_deg: p.elevation_rad.map_or(elevation_deg, |e| c.finite(&at.key("elevation_rad"), e).to_degrees()),
                    distance_m: p.distance_m.map(|d| c.positive(&at.key("distance_m"), d)).or(distance_m),
                },
                Ok(view) => view,
            };
            let [width, height] = p.size.unwrap_or([1280, 720]);
            if !(1..=8192).contains(&width) || !(1..=8192).contains(&height) {
                c.push(&at.key("size"), format!("a picture is 1 to 8192 pixels a side, not {width}×{height}"));
            }
            Picture { name: p.name.clone(), at: time, camera, width, height, wireframe: p.wireframe }
        })
        .collect()
}

fn simulation(c: &mut Check, s: &SimulationSection) -> SimSettings {
    let at = root("simulation");
    let duration_s = c.positive(&at.key("duration_s"), s.duration_s);
    let dt_s = c.positive(&at.key("dt_s"), s.dt_s);
    if dt_s > 0.0 && duration_s > 0.0 {
        if dt_s > duration_s {
            c.push(&at.key("dt_s"), format!("the step {} s is longer than the run ({} s)", units::number(dt_s), units::number(duration_s)));
        } else if duration_s / dt_s > 1e9 {
            c.push(
                &at.key("dt_s"),
                format!("{:.3e} steps is more than the 1e9 a run may take: raise dt_s or shorten duration_s", duration_s / dt_s),
            );
        }
    }
    let gravity = c.finite(&at.key("gravity_m_per_s2"), s.gravity_m_per_s2);
    SimSettings { duration_s, dt_s, integrator: s.integrator, gravity_m_per_s2: gravity, dynamics: s.dynamics, start: s.start }
}

fn machine(c: &mut Check, m: &MachineSection) -> Machine {
    let at = root("machine");
    let width = c.positive(&at.key("bucket_width_m"), m.bucket_width_m);
    let radius = c.positive(&at.key("edge_radius_m"), m.edge_radius_m);
    if radius > 0.0 && width > 0.0 && radius >= 0.5 * width {
        c.push(
            &at.key("edge_radius_m"),
            format!("the edge's radius {} m must be less than half the bucket's width ({} m)", units::number(radius), units::number(width)),
        );
    }
    let links_at = at.key("links");
    if m.links.is_empty() || m.links.len() > MAX_LINKS {
        c.push(&links_at, format!("a machine has 1 to {MAX_LINKS} links ([[machine.links]] tables), not {}", m.links.len()));
    }
    let mut names = HashSet::new();
    let links = m
        .links
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let at = links_at.index(i);
            if l.name.trim().is_empty() {
                c.push(&at.key("name"), "a link needs a name (it is how drive.<name> refers to it)");
            } else if !names.insert(l.name.clone()) {
                c.push(&at.key("name"), format!("link name `{}` is used twice", l.name));
            }
            let cylinder = l.cylinder.as_ref().map(|cy| {
                let at = at.key("cylinder");
                let parent_body = match cy.parent_body.as_deref() {
                    None => i.checked_sub(1),
                    Some("chassis") => None,
                    Some(name) => match m.links[..i].iter().position(|p| p.name == name) {
                        Some(p) => Some(p),
                        None => {
                            let earlier: Vec<&str> = m.links[..i].iter().map(|p| p.name.as_str()).collect();
                            c.push(
                                &at.key("parent_body"),
                                format!(
                                    "`{name}`: a cylinder's first end is on a body nearer the chassis: `chassis` or one of [{}]",
                                    earlier.join(", ")
                                ),
                            );
                            i.checked_sub(1)
                        }
                    },
                };
                if parent_body != i.checked_sub(1) && m.cylinder_law == CylinderLaw::Linearized {
                    c.push(
                        &at.key("parent_body"),
                        "a cylinder across several joints follows the exact law only: set machine.cylinder_law = \"exact\"",
                    );
                }
                Cylinder {
                    parent_body,
                    parent_point_m: c.point(&at.key("parent_point_m"), &cy.parent_point_m),
                    child_point_m: c.point(&at.key("child_point_m"), &cy.child_point_m),
                    stiffness_n_per_m: c.positive(&at.key("stiffness_n_per_m"), cy.stiffness_n_per_m),
                    damping_n_s_per_m: c.non_negative(&at.key("damping_n_s_per_m"), cy.damping_n_s_per_m),
                }
            });
            let spans = cylinder.is_some_and(|cy| cy.parent_body != i.checked_sub(1));
            let torsion_spring = l.torsion_spring.as_ref().and_then(|t| {
                let at = at.key("torsion_spring");
                if t.from_cylinder && spans {
                    c.push(
                        &at.key("from_cylinder"),
                        "a cylinder across several joints has no one equivalent torsion spring: attach it to the link's parent",
                    );
                }
                if t.from_cylinder {
                    if l.cylinder.is_none() {
                        c.push(
                            &at.key("from_cylinder"),
                            "from_cylinder replaces the link's cylinder by its equivalent spring: add [machine.links.cylinder]",
                        );
                    }
                    if t.stiffness_n_m_per_rad.is_some() || t.damping_n_m_s_per_rad.is_some() {
                        c.push(&at, "give from_cylinder = true or stiffness and damping, not both");
                    }
                    return Some(TorsionSpring::FromCylinder);
                }
                if l.cylinder.is_some() {
                    c.push(
                        &at,
                        "a joint is held by its cylinder or by a torsion spring, not both: remove one, or write from_cylinder = true",
                    );
                }
                let Some(k) = t.stiffness_n_m_per_rad else {
                    c.push(&at, "a torsion spring needs stiffness_n_m_per_rad (or from_cylinder = true)");
                    return None;
                };
                Some(TorsionSpring::Constant {
                    stiffness_n_m_per_rad: c.positive(&at.key("stiffness_n_m_per_rad"), k),
                    damping_n_m_s_per_rad: c.non_negative(&at.key("damping_n_m_s_per_rad"), t.damping_n_m_s_per_rad.unwrap_or(0.0)),
                })
            });
            Link {
                name: l.name.clone(),
                length_m: c.positive(&at.key("length_m"), l.length_m),
                mass_kg: c.positive(&at.key("mass_kg"), l.mass_kg),
                inertia_kg_m2: c.positive(&at.key("inertia_kg_m2"), l.inertia_kg_m2),
                inertia_3d_kg_m2: l.inertia_3d_kg_m2.map(|v| principal_inertia(c, &at.key("inertia_3d_kg_m2"), v)),
                com_m: c.non_negative(&at.key("com_m"), l.com_m),
                com_angle_rad: c.finite(&at.key("com_angle_rad"), l.com_angle_rad),
                cylinder,
                torsion_spring,
            }
        })
        .collect();
    let law = m.cylinder_law;
    let base = base(c, m);
    // A machine whose tree was not made (its values refused): the build stops before using it.
    let unbuilt = |links, base| Machine {
        links,
        cylinder_law: law,
        edge_width_m: width,
        edge_radius_m: radius,
        base,
        tree: Default::default(),
        bucket_teeth: 0,
        bucket_mesh: None,
    };
    if !c.problems.is_empty() {
        // The links stay for the checks that follow (the drive names them); the build stops
        // before anything uses the tree, which values already refused cannot make.
        return unbuilt(links, base);
    }
    let teeth = m.bucket.as_ref().map_or(0, |b| b.teeth);
    if teeth > 40 {
        c.push(&at.key("bucket").key("teeth"), format!("{teeth} teeth: a bucket has at most 40"));
    }
    let mut machine = Machine::new(links, law, width, radius, base.clone()).unwrap_or_else(|e| {
        c.push(&links_at, e.to_string());
        unbuilt(Vec::new(), base)
    });
    machine.bucket_teeth = teeth;
    machine
}

/// Principal moments of inertia `[x, y, z]`: each positive, and each no more than the other two
/// together (what a rigid body's are).
fn principal_inertia(c: &mut Check, at: &KeyPath, v: [f64; 3]) -> [f64; 3] {
    v.iter().for_each(|&x| {
        c.positive(at, x);
    });
    if v.iter().all(|x| x.is_finite() && *x > 0.0) && (0..3).any(|i| v[i] > (v[(i + 1) % 3] + v[(i + 2) % 3]) * (1.0 + 1e-12)) {
        c.push(at, format!("{v:?}: no rigid body has one principal moment larger than the other two together"));
    }
    v
}

/// The undercarriage and platform (docs/model.md §8): both tables, or neither.
fn base(c: &mut Check, m: &MachineSection) -> Option<Base> {
    let at = root("machine");
    let (u, p) = match (&m.undercarriage, &m.platform) {
        (None, None) => return None,
        (Some(u), Some(p)) => (u, p),
        (Some(_), None) => {
            c.push(&at.key("platform"), "a machine on an undercarriage needs [machine.platform] (swing, mass, boom pin) too");
            return None;
        }
        (None, Some(_)) => {
            c.push(&at.key("undercarriage"), "[machine.platform] stands on an undercarriage: add [machine.undercarriage]");
            return None;
        }
    };
    let ua = at.key("undercarriage");
    let law = |c: &mut Check, key: &str, given: &Option<SupportLawSection>, chosen: bool| -> SupportLaw {
        let at = ua.key(key);
        match given {
            Some(l) => SupportLaw {
                stiffness_n_per_m: c.positive(&at.key("stiffness_n_per_m"), l.stiffness_n_per_m),
                damping_n_s_per_m: c.non_negative(&at.key("damping_n_s_per_m"), l.damping_n_s_per_m),
                spacing_m: l.spacing_m.map(|x| c.positive(&at.key("spacing_m"), x)),
            },
            None => {
                if chosen {
                    c.push(
                        &at,
                        format!(
                            "supports = \"{key}\" needs {key} = {{ stiffness_n_per_m = …, damping_n_s_per_m = …, spacing_m = [a, b] }}"
                        ),
                    );
                }
                SupportLaw { stiffness_n_per_m: 0.0, damping_n_s_per_m: 0.0, spacing_m: [0.0; 2] }
            }
        }
    };
    if u.support_spacing_m.is_some() {
        c.push(
            &ua.key("support_spacing_m"),
            "support_spacing_m is gone: each kind of support has its own contour (docs/model.md §8); give \
             tyres.spacing_m = [a, b] and stabilizers.spacing_m = [a, b] (a along x, b along z) in its place",
        );
    }
    let undercarriage = Undercarriage {
        mass_kg: c.positive(&ua.key("mass_kg"), u.mass_kg),
        inertia_kg_m2: principal_inertia(c, &ua.key("inertia_kg_m2"), u.inertia_kg_m2),
        com_height_m: c.positive(&ua.key("com_height_m"), u.com_height_m),
        supports: u.supports,
        tyres: law(c, "tyres", &u.tyres, u.supports == SupportKind::Tyres),
        stabilizers: law(c, "stabilizers", &u.stabilizers, u.supports == SupportKind::Stabilizers),
    };
    let pa = at.key("platform");
    let platform = Platform {
        swing_rad: c.finite(&pa.key("swing_rad"), p.swing_rad),
        swing_axis_m: c.finite_all(&pa.key("swing_axis_m"), p.swing_axis_m),
        mass_kg: c.positive(&pa.key("mass_kg"), p.mass_kg),
        com_m: c.finite_all(&pa.key("com_m"), p.com_m),
        inertia_kg_m2: principal_inertia(c, &pa.key("inertia_kg_m2"), p.inertia_kg_m2),
        boom_pin_m: c.finite_all(&pa.key("boom_pin_m"), p.boom_pin_m),
    };
    Some(Base { undercarriage, platform })
}

fn contact(c: &mut Check, s: &ContactSection) -> ContactSettings {
    let at = root("contact");
    let k = s.restitution;
    if !(0.0..=1.0).contains(&k) {
        c.push(&at.key("restitution"), format!("Newton's coefficient of restitution is between 0 and 1, not {k}"));
    }
    ContactSettings {
        restitution: k,
        strikes: s.strikes,
        rest_speed_m_per_s: c.non_negative(&at.key("rest_speed_m_per_s"), s.rest_speed_m_per_s),
    }
}

/// Keyframes per link, in link order.
fn drive(c: &mut Check, file: &SceneFile, machine: &Machine, duration: f64) -> Vec<Vec<(f64, f64)>> {
    let names: Vec<&str> = machine.links.iter().map(|l| l.name.as_str()).collect();
    let mut out = vec![Vec::new(); names.len()];
    for (joint, d) in &file.drive {
        let at = root("drive").key(joint);
        let Some(i) = names.iter().position(|n| n == joint) else {
            c.push(&at, format!("there is no link `{joint}`; the links are {}", names.join(", ")));
            continue;
        };
        if machine.links[i].cylinder.is_none() && machine.links[i].torsion_spring.is_none() {
            c.push(
                &at,
                format!(
                    "link `{joint}` has no cylinder or torsion spring, so a drive on it would do nothing: add [machine.links.cylinder] or remove the drive"
                ),
            );
        }
        if d.t_s.is_empty() || d.t_s.len() != d.rate_rad_per_s.len() {
            c.push(
                &at.key("rate_rad_per_s"),
                format!(
                    "t_s and rate_rad_per_s need the same number (≥ 1) of entries; they have {} and {}",
                    d.t_s.len(),
                    d.rate_rad_per_s.len()
                ),
            );
            continue;
        }
        for (k, (&t, &r)) in d.t_s.iter().zip(&d.rate_rad_per_s).enumerate() {
            c.non_negative(&at.key("t_s").index(k), t);
            c.finite(&at.key("rate_rad_per_s").index(k), r);
            // Written so that a NaN, which is not greater than anything, fails it too.
            if k > 0 && t.partial_cmp(&d.t_s[k - 1]) != Some(Ordering::Greater) {
                c.push(
                    &at.key("t_s").index(k),
                    format!("keyframe times must increase: {} s after {} s", units::number(t), units::number(d.t_s[k - 1])),
                );
            }
        }
        if d.t_s[0] > duration {
            c.push(
                &at.key("t_s"),
                format!("the first keyframe ({} s) is after the run ends ({} s)", units::number(d.t_s[0]), units::number(duration)),
            );
        }
        out[i] = d.t_s.iter().copied().zip(d.rate_rad_per_s.iter().copied()).collect();
    }
    out
}

fn pose(c: &mut Check, p: &PoseSection, model: &mut Model) -> Result<(), Problems> {
    let at = root("pose");
    let n = model.n_links();
    match (&p.q_rad, &p.impact) {
        (Some(_), Some(_)) => c.push(&at, "give either pose.q_deg (working angles at the start) or [pose.impact], not both"),
        (None, None) => {
            c.push(&at, "give pose.q_deg (working angles at the start) or a [pose.impact] table (edge and bucket angle at impact)")
        }
        (Some(q), None) => {
            let at = at.key("q_rad");
            if q.len() != n {
                c.push(&at, format!("needs one angle per link ({n}), not {}", q.len()));
            } else {
                for (i, &x) in q.iter().enumerate() {
                    model.drive[i].a0_rad = c.finite(&at.index(i), x);
                }
            }
        }
        (None, Some(imp)) => impact_pose(c, imp, model)?,
    }
    c.done()
}

/// Working angles at the start from the pose at impact: inverse kinematics, then back along the drive.
fn impact_pose(c: &mut Check, imp: &ImpactSection, model: &mut Model) -> Result<(), Problems> {
    let at = root("pose").key("impact");
    let n = model.n_links();
    if n != 3 {
        c.push(&at, format!("an impact pose (edge and bucket angle) fixes a three-link machine; this one has {n} links: use pose.q_deg"));
        return c.done();
    }
    let edge = c.finite_all(&at.key("edge_m"), imp.edge_m);
    let angle = c.finite(&at.key("bucket_angle_rad"), imp.bucket_angle_rad);
    let approach = c.non_negative(&at.key("approach_s"), imp.approach_s);
    if approach >= model.sim.duration_s {
        c.push(&at.key("approach_s"), format!("the impact at {approach} s must come before the run ends ({} s)", model.sim.duration_s));
    }
    c.done()?;
    let l = &model.machine.links;
    let a_imp = inverse_kinematics([l[0].length_m, l[1].length_m, l[2].length_m], edge, angle, imp.elbow)
        .map_err(|m| vec![(at.key("edge_m"), m)])?;
    for (i, d) in model.drive.iter_mut().enumerate() {
        d.a0_rad = a_imp[i] - d.integral(0.0, approach);
    }
    // The obstacle's face goes through the edge of the statically deflected pose at impact.
    let q_s = match model.sim.start {
        Start::Static => sim::static_pose(model, &a_imp).map_err(|e| vec![(at.clone(), e.to_string())])?,
        Start::Rigid => sim::with_base(model, &a_imp),
    };
    let (edge_s, jac) = sim::edge_at(model, &q_s).map_err(|e| vec![(at.clone(), e.to_string())])?;
    // ȧ has zeros for the undercarriage's coordinates (docs/model.md §8).
    let rates = sim::with_base(model, &model.drive.iter().map(|d| d.rate(approach)).collect::<Vec<_>>());
    let v = jac.iter().zip(&rates).fold([0.0; 3], |v, (j, r)| [v[0] + j[0] * r, v[1] + j[1] * r, v[2] + j[2] * r]);
    let speed = v[0].hypot(v[1]).hypot(v[2]);
    model.impact_pose = Some(ImpactPose {
        t_s: approach,
        a_rad: a_imp.to_vec(),
        edge_m: edge_s,
        head_on_normal: if speed > 0.0 { v.map(|x| -x / speed) } else { [0.0; 3] },
    });
    Ok(())
}

/// Cylinders must keep a length over the motion the drive asks for, and at the start.
fn check_cylinder_lengths(c: &mut Check, model: &Model) {
    let samples = 400;
    let mut times: Vec<f64> = (0..=samples).map(|k| model.sim.duration_s * k as f64 / samples as f64).collect();
    times.extend(model.drive.iter().flat_map(|d| d.keyframes.iter().map(|k| k.0)).filter(|&t| t <= model.sim.duration_s));
    for t in times {
        let Ok(lengths) = sim::cylinder_lengths(model, &model.working_angles(t)) else {
            return;
        };
        for (i, l) in lengths.iter().enumerate() {
            if let Some(l) = l
                && l.partial_cmp(&1e-3) != Some(Ordering::Greater)
            {
                let at = root("machine").key("links").index(i).key("cylinder");
                c.push(&at, format!("the cylinder of link `{}` shrinks to {l:.4} m at t = {t:.4} s: move its attachment points apart or change the drive", model.machine.links[i].name));
                return;
            }
        }
    }
}

fn obstacles(c: &mut Check, list: &[ObstacleSection], model: &Model, files: &Files<'_>, read: &mut Vec<SceneFileData>) -> Vec<Obstacle> {
    let mut names = HashSet::new();
    let mut out = Vec::new();
    for (i, o) in list.iter().enumerate() {
        let at = root("obstacle").index(i);
        let name = o.name.clone().unwrap_or_else(|| format!("obstacle {}", i + 1));
        if !names.insert(name.clone()) {
            c.push(&at.key("name"), format!("obstacle name `{name}` is used twice"));
        }
        let before = c.problems.len();
        let shape = shape(c, o, &at, files, read);
        let pose = placement(c, o, &at, model);
        if let (Some(shape), Some(pose)) = (shape, pose)
            && c.problems.len() == before
        {
            let obstacle = Obstacle { name, shape, pose };
            if Edge::new(&model.machine).gap(&EdgePlace::default(), &obstacle).is_err() {
                c.push(&at.key("shape"), "the collision layer cannot test the edge against this shape");
            }
            out.push(obstacle);
        }
    }
    out
}

/// Keys each shape uses; any other shape key given is an error, so a typo'd shape is caught.
fn shape_keys(s: ShapeName) -> &'static [&'static str] {
    match s {
        ShapeName::HalfSpace => &["normal"],
        ShapeName::Cuboid => &["half_extents_m", "rotation_rad"],
        ShapeName::Ball => &["radius_m"],
        ShapeName::Convex => &["points_m", "file", "scale", "rotation_rad"],
        ShapeName::Mesh => &["vertices_m", "triangles", "file", "scale", "rotation_rad"],
    }
}

fn shape(c: &mut Check, o: &ObstacleSection, at: &KeyPath, files: &Files<'_>, read: &mut Vec<SceneFileData>) -> Option<SharedShape> {
    let given: [(&str, bool); 9] = [
        ("normal", o.normal.is_some()),
        ("half_extents_m", o.half_extents_m.is_some()),
        ("radius_m", o.radius_m.is_some()),
        ("points_m", o.points_m.is_some()),
        ("vertices_m", o.vertices_m.is_some()),
        ("triangles", o.triangles.is_some()),
        ("file", o.file.is_some()),
        ("scale", o.scale.is_some()),
        ("rotation_rad", o.rotation_rad.is_some()),
    ];
    let allowed = shape_keys(o.shape);
    for (key, present) in given {
        if present && !allowed.contains(&key) {
            c.push(&at.key(key), format!("shape `{}` takes no `{key}`; it takes {}", shape_name(o.shape), allowed.join(", ")));
        }
    }
    let need = |c: &mut Check, key: &str| c.push(&at.key(key), format!("shape `{}` needs `{key}`", shape_name(o.shape)));
    match o.shape {
        ShapeName::HalfSpace => {
            let n = match (o.normal, o.placement) {
                (Some(n), Placement::Absolute) => c.finite_all(&at.key("normal"), n),
                (None, Placement::Absolute) => {
                    need(c, "normal");
                    return None;
                }
                (Some(_), Placement::HeadOn) => {
                    c.push(&at.key("normal"), "a head-on half-space faces the edge's motion: leave out `normal`");
                    return None;
                }
                // The pose turns local +x onto the head-on normal.
                (None, Placement::HeadOn) => [1.0, 0.0, 0.0],
            };
            let v = DVec3::from_array(n);
            if v.length().partial_cmp(&1e-12) != Some(Ordering::Greater) {
                c.push(&at.key("normal"), "the normal must not be zero");
                return None;
            }
            Some(SharedShape::halfspace(v.normalize()))
        }
        ShapeName::Cuboid => {
            let Some(h) = o.half_extents_m else {
                need(c, "half_extents_m");
                return None;
            };
            let k = at.key("half_extents_m");
            h.iter().for_each(|&x| {
                c.positive(&k, x);
            });
            Some(SharedShape::cuboid(h[0], h[1], h[2]))
        }
        ShapeName::Ball => {
            let Some(r) = o.radius_m else {
                need(c, "radius_m");
                return None;
            };
            Some(SharedShape::ball(c.positive(&at.key("radius_m"), r)))
        }
        ShapeName::Convex => {
            let points = match (&o.points_m, &o.file) {
                (Some(p), None) => p.clone(),
                (None, Some(f)) => mesh_file(c, &at.key("file"), files, f, read)?.vertices,
                _ => {
                    c.push(at, "a convex shape needs `points_m` (a list of [x, y, z]) or `file` (OBJ or STL), one of them");
                    return None;
                }
            };
            let scale = scale(c, o, at);
            let pts: Vec<DVec3> = points.iter().map(|p| DVec3::from_array(*p) * scale).collect();
            if pts.iter().any(|p| !p.is_finite()) {
                c.push(&at.key("points_m"), "every point must be finite");
                return None;
            }
            let hull = SharedShape::convex_hull(&pts);
            if hull.is_none() {
                c.push(&at.key("points_m"), "these points have no convex hull with volume: give at least 4 points not all in one plane");
            }
            hull
        }
        ShapeName::Mesh => {
            let m = match (&o.vertices_m, &o.triangles, &o.file) {
                (Some(v), Some(t), None) => mesh::Mesh { vertices: v.clone(), triangles: t.clone() },
                (None, None, Some(f)) => mesh_file(c, &at.key("file"), files, f, read)?,
                _ => {
                    c.push(at, "a mesh needs `vertices_m` and `triangles` together, or `file` (OBJ or STL), one of them");
                    return None;
                }
            };
            let scale = scale(c, o, at);
            let n = m.vertices.len();
            if let Some(k) = m.triangles.iter().position(|t| t.iter().any(|&i| i as usize >= n)) {
                c.push(&at.key("triangles").index(k), format!("triangle {k} names a vertex past the last ({n} vertices, counted from 0)"));
                return None;
            }
            if m.vertices.iter().flatten().any(|x| !x.is_finite()) {
                c.push(&at.key("vertices_m"), "every vertex must be finite");
                return None;
            }
            let vertices = m.vertices.iter().map(|v| DVec3::from_array(*v) * scale).collect();
            // Oriented, so that the collision layer can tell which side of the surface the edge is on.
            let flags = TriMeshFlags::ORIENTED | TriMeshFlags::MERGE_DUPLICATE_VERTICES;
            match SharedShape::trimesh_with_flags(vertices, m.triangles, flags) {
                Ok(s) => Some(s),
                Err(e) => {
                    c.push(at, format!("not a usable triangle mesh: {e}"));
                    None
                }
            }
        }
    }
}

fn shape_name(s: ShapeName) -> &'static str {
    match s {
        ShapeName::HalfSpace => "half_space",
        ShapeName::Cuboid => "cuboid",
        ShapeName::Ball => "ball",
        ShapeName::Convex => "convex",
        ShapeName::Mesh => "mesh",
    }
}

fn scale(c: &mut Check, o: &ObstacleSection, at: &KeyPath) -> f64 {
    o.scale.map_or(1.0, |s| c.positive(&at.key("scale"), s))
}

/// The bucket's drawn mesh, read like an obstacle's (bounded, beside the scene) and carried
/// with the recording; checked to index its own vertices and be finite.
fn bucket_mesh(c: &mut Check, m: &MachineSection, files: &Files<'_>, read: &mut Vec<SceneFileData>) -> Option<Triangles> {
    let b = m.bucket.as_ref()?;
    let at = root("machine").key("bucket");
    let scale = b.scale.map_or(1.0, |s| c.positive(&at.key("scale"), s));
    if b.scale.is_some() && b.mesh.is_none() {
        c.push(&at.key("scale"), "scale is for the bucket's mesh: give mesh = \"FILE\" too");
    }
    let name = b.mesh.as_ref()?;
    let mesh = mesh_file(c, &at.key("mesh"), files, name, read)?;
    let n = mesh.vertices.len();
    if mesh.triangles.iter().flatten().any(|&i| i as usize >= n) || mesh.vertices.iter().flatten().any(|x| !x.is_finite()) {
        c.push(&at.key("mesh"), format!("{name}: a triangle names a vertex past the last, or a vertex is not finite"));
        return None;
    }
    Some((mesh.vertices.iter().map(|v| v.map(|x| x * scale)).collect(), mesh.triangles))
}

fn mesh_file(c: &mut Check, at: &KeyPath, files: &Files<'_>, name: &str, read: &mut Vec<SceneFileData>) -> Option<mesh::Mesh> {
    // The extension first, so that a file of the wrong kind is not read at all.
    mesh::format(Path::new(name)).map_err(|e| c.push(at, format!("{name}: {e}"))).ok()?;
    let bytes = files.read(name).map_err(|e| c.push(at, e)).ok()?;
    let parsed = mesh::parse(Path::new(name), &bytes).map_err(|e| c.push(at, e)).ok();
    if !read.iter().any(|f| f.name == name) {
        read.push(SceneFileData { name: name.to_string(), data: bytes });
    }
    parsed
}

/// Where the shape sits: given outright, or against the edge at the impact pose.
fn placement(c: &mut Check, o: &ObstacleSection, at: &KeyPath, model: &Model) -> Option<Pose> {
    let offset = DVec3::from_array(o.offset_m.map_or([0.0; 3], |v| c.finite_all(&at.key("offset_m"), v)));
    match o.placement {
        Placement::Absolute => {
            let Some(p) = o.point_m else {
                c.push(
                    &at.key("point_m"),
                    "an obstacle placed absolutely needs `point_m` ([x, y, z] in m), or use placement = \"head_on\" with [pose.impact]",
                );
                return None;
            };
            let p = DVec3::from_array(c.finite_all(&at.key("point_m"), p));
            let r = o.rotation_rad.map_or([0.0; 3], |v| c.finite_all(&at.key("rotation_rad"), v));
            Some(Pose::from_parts(p + offset, DQuat::from_euler(EulerRot::XYZ, r[0], r[1], r[2])))
        }
        Placement::HeadOn => {
            if o.point_m.is_some() {
                c.push(
                    &at.key("point_m"),
                    "a head-on obstacle is placed at the impact pose: leave out `point_m` (use `offset_m` to shift it)",
                );
                return None;
            }
            let Some(imp) = &model.impact_pose else {
                c.push(&at.key("placement"), "placement = \"head_on\" needs the pose given at impact ([pose.impact])");
                return None;
            };
            let n = DVec3::from_array(imp.head_on_normal);
            if n.length() < 0.5 {
                c.push(
                    &at.key("placement"),
                    "the edge does not move at the impact pose, so there is no head-on direction: give the drive a rate at impact",
                );
                return None;
            }
            let contact = DVec3::from_array(imp.edge_m);
            // Local +x is the face's outward normal; the shape extends behind it.
            let depth = match o.shape {
                ShapeName::Cuboid => o.half_extents_m.map_or(0.0, |h| h[0]),
                ShapeName::Ball => o.radius_m.unwrap_or(0.0),
                ShapeName::HalfSpace => 0.0,
                ShapeName::Convex | ShapeName::Mesh => {
                    c.push(
                        &at.key("placement"),
                        "head-on placement is for half_space, cuboid and ball; place convex shapes and meshes with `point_m`",
                    );
                    return None;
                }
            };
            let rotation = DQuat::from_rotation_arc(DVec3::X, n);
            Some(Pose::from_parts(contact - n * depth + offset, rotation))
        }
    }
}

/// The start state must be computable and must not have the edge inside an obstacle.
fn check_start(c: &mut Check, model: &Model) {
    match sim::check_start(model) {
        Ok(()) => {}
        Err(e @ sim::SimError::StartsInside { index, .. }) => c.push(&root("obstacle").index(index), e.to_string()),
        Err(e) => c.push(&root("simulation").key("start"), e.to_string()),
    }
}
