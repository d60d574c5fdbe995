//! `koparka modes`: a scene's modes (docs/model.md §10, computed by `koparka_sim::modes`) as a table a person reads and as JSON.

use std::fmt::Write as _;

use serde::Serialize;
use serde::ser::SerializeMap;

use crate::summary::Margins;
use koparka_model::Model;
use koparka_model::units::{fixed, signed};
use koparka_sim::modes::Modes;
use koparka_sim::stability;

/// The JSON `koparka modes --json` writes.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Report {
    /// Every coordinate's name, as the run's summary gives them (the undercarriage's first).
    pub coordinates: Vec<String>,
    /// `√eig(M⁻¹K)/2π`, ascending: from the stiffness and the mass alone.
    pub undamped_frequencies_hz: Vec<f64>,
    /// The damped modes, by natural frequency.
    pub modes: Vec<ModeReport>,
    /// The margins to the tipping lines at rest (left out on a fixed chassis).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stability: Option<StabilityReport>,
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ModeReport {
    pub natural_frequency_hz: f64,
    /// The damped frequency `Im λ/2π`.
    pub frequency_hz: f64,
    pub damping_ratio: f64,
    /// The coordinate with the largest share of the mode's kinetic energy.
    pub dominant: String,
    /// Each coordinate's amplitude, the largest 1, in the coordinates' order.
    pub shape: Shape,
}

/// A mode's shape as a JSON object in the coordinates' order.
#[derive(Clone, Debug, PartialEq)]
pub struct Shape(pub Vec<(String, f64)>);

impl Serialize for Shape {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            map.serialize_entry(k, v)?;
        }
        map.end()
    }
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct StabilityReport {
    pub margins_m: Margins,
    pub smallest: Smallest,
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Smallest {
    pub line: String,
    pub margin_m: f64,
}

impl Report {
    pub fn new(modes: &Modes) -> Self {
        let names = &modes.coordinates;
        let name = |i: usize| names.get(i).cloned().unwrap_or_default();
        Self {
            coordinates: names.clone(),
            undamped_frequencies_hz: modes.undamped.iter().map(|u| u.frequency_hz).collect(),
            modes: modes
                .modes
                .iter()
                .map(|m| ModeReport {
                    natural_frequency_hz: m.natural_frequency_hz,
                    frequency_hz: m.frequency_hz,
                    damping_ratio: m.damping_ratio,
                    dominant: name(m.dominant),
                    shape: Shape(names.iter().cloned().zip(m.shape.iter().copied()).collect()),
                })
                .collect(),
            stability: modes.linear.stability.map(|s| {
                let (line, margin_m) = stability::smallest(&s.margins_m);
                StabilityReport {
                    margins_m: Margins::of(s.margins_m),
                    smallest: Smallest { line: stability::line_name(line).into(), margin_m },
                }
            }),
        }
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }
}

/// The modes as a person reads them: the balance they are taken at, the undamped frequencies,
/// a table of the damped modes, the overdamped roots apart, and the margins to tipping.
pub fn to_text(scene: &str, model: &Model, modes: &Modes) -> String {
    let mut s = String::new();
    let names = &modes.coordinates;
    let base = model.machine.base_dof();
    let _ = writeln!(s, "{scene} — {}", model.title);
    let on = match &model.machine.base {
        Some(b) => format!("on its {}", b.undercarriage.supports.name()),
        None => "on its fixed chassis".to_string(),
    };
    let balance: Vec<String> = names
        .iter()
        .zip(&modes.linear.q)
        .enumerate()
        .map(
            |(j, (n, q))| {
                if j == 0 && base > 0 { format!("{n} {} mm", signed(q * 1e3, 3)) } else { format!("{n} {} mrad", signed(q * 1e3, 3)) }
            },
        )
        .collect();
    let _ = writeln!(s, "  linearised at rest at the static balance {on}, the drive held at its start (docs/model.md §10):");
    let _ = writeln!(s, "    {}", balance.join(", "));
    let undamped: Vec<String> = modes.undamped.iter().map(|u| format!("{:.4}", u.frequency_hz)).collect();
    let _ = writeln!(s, "  undamped frequencies √eig(M⁻¹K)/2π [Hz]: {}", undamped.join(", "));
    let width = names.iter().map(|n| n.chars().count()).max().unwrap_or(0).max(8);
    let mut head = format!(
        "  {:>4}  {:>12}  {:>9}  {:>11}  {:<width$}  shape (largest 1):",
        "mode", "natural [Hz]", "damping ζ", "damped [Hz]", "dominant"
    );
    for n in names {
        let _ = write!(head, " {n:>8}");
    }
    let _ = writeln!(s, "{head}");
    for (i, m) in modes.modes.iter().enumerate() {
        let mut row = format!(
            "  {:>4}  {:>12.4}  {:>9.4}  {:>11.4}  {:<width$}  {:18}",
            i + 1,
            m.natural_frequency_hz,
            m.damping_ratio,
            m.frequency_hz,
            names.get(m.dominant).map_or("", String::as_str),
            ""
        );
        for v in &m.shape {
            let _ = write!(row, " {:>8}", signed(*v, 4));
        }
        let _ = writeln!(s, "{}", row.trim_end());
    }
    if modes.overdamped.is_empty() {
        let _ = writeln!(s, "  overdamped (real) roots: none");
    }
    for r in &modes.overdamped {
        let _ = writeln!(
            s,
            "  overdamped root: λ = {} 1/s (decays to 1/e in {} ms), dominant {}",
            signed(-r.rate_per_s, 4),
            fixed(1e3 / r.rate_per_s, 3),
            names.get(r.dominant).map_or("", String::as_str)
        );
    }
    if let Some(st) = modes.linear.stability {
        let (line, smallest) = stability::smallest(&st.margins_m);
        let m: Vec<String> = st.margins_m.iter().zip(stability::LINES).map(|(m, (n, _))| format!("{n} {}", signed(*m, 4))).collect();
        let _ = writeln!(
            s,
            "  stability margins at rest [m] (the mass centre inside each tipping line, docs/model.md §10): {}; smallest {} m ({})",
            m.join(", "),
            signed(smallest, 4),
            stability::line_name(line)
        );
    }
    s
}
