//! Time series of a run's recorded states, by quantity and body, with names and units: what the viewer's plots (and figures) draw.

use crate::model::Model;
use crate::sim::StateRecord;

/// What a plot shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    /// Deflection rates φ̇ per joint (MODEL.md §2), rad/s.
    PhiDot,
    /// Deflection angles φ per joint, mrad.
    Phi,
    /// Cylinder forces, kN (+ pulls).
    CylinderForce,
    /// Cylinder extensions beyond the static length, mm.
    CylinderExtension,
    /// The energy ledger's terms (MODEL.md §5), each as its change since the first state, J.
    Energy,
}

impl Quantity {
    pub const ALL: [Quantity; 5] =
        [Quantity::PhiDot, Quantity::Phi, Quantity::CylinderForce, Quantity::CylinderExtension, Quantity::Energy];

    /// The axis label, with its unit.
    pub fn label(self) -> &'static str {
        match self {
            Quantity::PhiDot => "deflection rate dφ/dt [rad/s]",
            Quantity::Phi => "deflection φ [mrad]",
            Quantity::CylinderForce => "cylinder force [kN]",
            Quantity::CylinderExtension => "cylinder extension [mm]",
            Quantity::Energy => "energy change since the start [J]",
        }
    }
}

/// One curve: its name and (t [s], value) points.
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
        Quantity::Energy => {
            type Term = (&'static str, fn(&StateRecord) -> f64);
            let terms: [Term; 8] = [
                ("kinetic", |s| s.kinetic_j),
                ("gravity", |s| s.gravity_j),
                ("springs", |s| s.spring_j),
                ("damper losses", |s| s.damper_loss_j),
                ("impact losses", |s| s.impact_loss_j),
                ("drive work", |s| s.drive_work_j),
                ("contact work", |s| s.contact_work_j),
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
