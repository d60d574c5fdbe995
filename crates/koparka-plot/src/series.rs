//! Time series of a run's recorded states, by quantity and body, with names and units: what the viewer's plots (and figures) draw.

use koparka_model::Model;
use koparka_sim::StateRecord;

/// What a plot shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    /// Deflection rates φ̇ per joint (docs/model.md §2), rad/s.
    PhiDot,
    /// Deflection angles φ per joint, mrad.
    Phi,
    /// Cylinder forces, kN (+ pulls).
    CylinderForce,
    /// Cylinder extensions beyond the static length, mm.
    CylinderExtension,
    /// The energy ledger's terms (docs/model.md §5), each as its change since the first state, J.
    Energy,
    /// The undercarriage's heave (docs/model.md §8), mm.
    Heave,
    /// The undercarriage's roll and pitch, mrad.
    RollPitch,
    /// Each support's force, kN.
    SupportForce,
    /// The gap from the edge to each obstacle within 1 m, mm: zero at a contact.
    Gap,
}

impl Quantity {
    pub const ALL: [Quantity; 9] = [
        Quantity::PhiDot,
        Quantity::Phi,
        Quantity::CylinderForce,
        Quantity::CylinderExtension,
        Quantity::Energy,
        Quantity::Heave,
        Quantity::RollPitch,
        Quantity::SupportForce,
        Quantity::Gap,
    ];

    /// As `koparka plot --quantity` names it.
    pub fn name(self) -> &'static str {
        match self {
            Quantity::PhiDot => "phidot",
            Quantity::Phi => "phi",
            Quantity::CylinderForce => "cylinder-force",
            Quantity::CylinderExtension => "cylinder-extension",
            Quantity::Energy => "energy",
            Quantity::Heave => "heave",
            Quantity::RollPitch => "roll-pitch",
            Quantity::SupportForce => "support-force",
            Quantity::Gap => "gap",
        }
    }

    /// Whether a machine without an undercarriage has it.
    pub fn applies_without_base(self) -> bool {
        !matches!(self, Quantity::Heave | Quantity::RollPitch | Quantity::SupportForce)
    }

    /// The axis label, with its unit.
    pub fn label(self) -> &'static str {
        match self {
            Quantity::PhiDot => "deflection rate dφ/dt [rad/s]",
            Quantity::Phi => "deflection φ [mrad]",
            Quantity::CylinderForce => "cylinder force [kN]",
            Quantity::CylinderExtension => "cylinder extension [mm]",
            Quantity::Energy => "energy change since the start [J]",
            Quantity::Heave => "undercarriage heave [mm]",
            Quantity::RollPitch => "undercarriage roll and pitch [mrad]",
            Quantity::SupportForce => "support force [kN]",
            Quantity::Gap => "gap to each obstacle within 1 m [mm]",
        }
    }
}

/// One curve: its name and (t in s, value) points.
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    pub name: String,
    pub points: Vec<[f64; 2]>,
}

/// The curves of `quantity` over `states`: one per link (joints and cylinders) or one per
/// ledger term, each at most `max_points` long (evenly thinned, the last kept).
pub fn curves(model: &Model, states: &[StateRecord], quantity: Quantity, max_points: usize) -> Vec<Curve> {
    let per_link = |f: fn(&StateRecord) -> &Vec<f64>, scale: f64| -> Vec<Curve> {
        model
            .machine
            .links
            .iter()
            .enumerate()
            .filter(|(_, l)| quantity == Quantity::PhiDot || quantity == Quantity::Phi || l.cylinder.is_some())
            .map(|(i, l)| Curve { name: l.name.clone(), points: thin(states, max_points, |s| f(s).get(i).map(|v| v * scale)) })
            .collect()
    };
    match quantity {
        Quantity::PhiDot => per_link(|s| &s.phidot_rad_per_s, 1.0),
        Quantity::Phi => per_link(|s| &s.phi_rad, 1e3),
        Quantity::CylinderForce => per_link(|s| &s.cylinder_force_n, 1e-3),
        Quantity::CylinderExtension => per_link(|s| &s.cylinder_extension_m, 1e3),
        Quantity::Gap => model
            .obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| Curve {
                name: o.name.clone(),
                // Farther than the metre the recorder measures to: no point.
                points: thin(states, max_points, |s| s.obstacle_gap_m.get(i).filter(|g| g.is_finite()).map(|g| g * 1e3)),
            })
            .filter(|c| !c.points.is_empty())
            .collect(),
        Quantity::Heave | Quantity::RollPitch | Quantity::SupportForce => {
            type Field = fn(&StateRecord) -> &Vec<f64>;
            let (names, field, scale): (&[&str], Field, f64) = match quantity {
                Quantity::Heave => (&["heave"], |s| &s.base_q, 1e3),
                Quantity::RollPitch => (&["", "roll", "pitch"], |s| &s.base_q, 1e3),
                _ => (&koparka_model::SUPPORT_NAMES, |s| &s.support_force_n, 1e-3),
            };
            names
                .iter()
                .enumerate()
                .filter(|(_, n)| !n.is_empty())
                .map(|(i, n)| Curve { name: n.to_string(), points: thin(states, max_points, |s| field(s).get(i).map(|v| v * scale)) })
                .filter(|c| !c.points.is_empty())
                .collect()
        }
        Quantity::Energy => {
            type Term = (&'static str, fn(&StateRecord) -> f64);
            let terms: [Term; 10] = [
                ("kinetic", |s| s.kinetic_j),
                ("gravity", |s| s.gravity_j),
                ("springs", |s| s.spring_j),
                ("damper losses", |s| s.damper_loss_j),
                ("impact losses", |s| s.impact_loss_j),
                ("drive work", |s| s.drive_work_j),
                ("contact work", |s| s.contact_work_j),
                ("support springs", |s| s.support_spring_j),
                ("support losses", |s| s.support_loss_j),
                ("ledger error", |s| s.ledger_error_j),
            ];
            let Some(first) = states.first() else {
                return Vec::new();
            };
            terms
                .iter()
                .map(|(name, f)| Curve { name: name.to_string(), points: thin(states, max_points, |s| Some(f(s) - f(first))) })
                .collect()
        }
    }
}

fn thin(states: &[StateRecord], max_points: usize, value: impl Fn(&StateRecord) -> Option<f64>) -> Vec<[f64; 2]> {
    let step = states.len().div_ceil(max_points.max(2)).max(1);
    let mut out: Vec<[f64; 2]> = states.iter().step_by(step).filter_map(|s| Some([s.t_s, value(s)?])).collect();
    if let Some(last) = states.last().filter(|_| !(states.len() - 1).is_multiple_of(step))
        && let Some(v) = value(last)
    {
        out.push([last.t_s, v]);
    }
    out
}
