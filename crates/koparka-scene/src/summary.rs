//! The run summary: impacts, peak deflection rates and the energy ledger, as readable text and as JSON.

pub mod expect;

use std::fmt::Write as _;

use serde::Serialize;

use koparka_model::units::{fixed, signed};
use koparka_model::{BASE_COORDINATES, Model, SUPPORT_NAMES};
use koparka_sim::{ImpactEvent, RunOutput};

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Summary {
    pub scene: String,
    pub title: String,
    pub duration_s: f64,
    pub dt_s: f64,
    pub steps: u64,
    pub links: Vec<String>,
    pub impacts: Vec<ImpactSummary>,
    pub releases: Vec<ReleaseSummary>,
    pub phidot_min_rad_per_s: Vec<f64>,
    pub phidot_max_rad_per_s: Vec<f64>,
    pub cylinder_force_max_n: Vec<f64>,
    /// Every generalized coordinate in order: the undercarriage's (heave, roll, pitch), then the links' joint angles `q`.
    pub coordinates: Vec<CoordinateSummary>,
    /// The undercarriage's supports (empty on a fixed chassis).
    pub supports: Vec<SupportSummary>,
    pub support_events: Vec<SupportEventSummary>,
    /// On an undercarriage, the mass centre's margins to tipping over the run (docs/model.md §10).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stability: Option<StabilitySummary>,
    pub energy: EnergySummary,
    /// Where the run was recorded, if it was.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recording: Option<String>,
    /// The pictures drawn of it.
    pub pictures: Vec<String>,
    /// The graphics adapter that drew them (the pictures', not the run's: it is in no recording).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pictures_adapter: Option<String>,
    /// Why the scene's pictures were not drawn (no graphics adapter), when they were not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pictures_not_drawn: Option<String>,
}

/// An impact as the summary gives it: the event, with its obstacle's name and the jump of `φ̇`.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ImpactSummary {
    pub obstacle: String,
    #[serde(flatten)]
    pub event: ImpactEvent,
    pub phidot_jump_rad_per_s: Vec<f64>,
}

/// One coordinate over the run: `start` after the static start, the rest over the run (docs/model.md §8).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CoordinateSummary {
    pub name: String,
    /// `m` for the heave, `rad` for the others; rates are per second.
    pub unit: String,
    pub start: f64,
    pub min: f64,
    pub max: f64,
    pub rate_min: f64,
    pub rate_max: f64,
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SupportSummary {
    pub name: String,
    pub force_max_n: f64,
    pub time_lifted_s: f64,
    /// It carries nothing after the static start: the machine stands on the others.
    pub lifted_at_start: bool,
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SupportEventSummary {
    pub t_s: f64,
    pub support: String,
    /// `lift_off`, `touch_down`, `pair_lift_off` (`support` the pair) or `tipping` (`support`
    /// the tipping line crossed).
    pub event: String,
}

/// The run's stability (docs/model.md §10): the margin of the whole machine's mass centre to
/// each tipping line, m, positive inside the support polygon.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct StabilitySummary {
    pub start_margin_m: Margins,
    /// The smallest margin over every step, its line and when.
    pub min_margin_m: f64,
    pub min_line: String,
    pub min_at_s: f64,
    /// Whether the mass centre left the polygon, and when and over which line it first did.
    pub tipped: bool,
    pub tipped_at_s: Option<f64>,
    pub tipped_line: Option<String>,
}

/// A margin to each tipping line (docs/model.md §10), m, positive inside the support polygon.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Margins {
    pub front: f64,
    pub rear: f64,
    pub left: f64,
    pub right: f64,
}

impl Margins {
    /// From the margins in [`koparka_sim::stability::LINES`] order (front, rear, left, right).
    pub fn of(m: [f64; 4]) -> Self {
        Self { front: m[0], rear: m[1], left: m[2], right: m[3] }
    }
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ReleaseSummary {
    pub t_s: f64,
    pub obstacle: String,
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct EnergySummary {
    pub initial_j: f64,
    pub final_j: f64,
    pub max_ledger_error_j: f64,
    /// The error relative to the energy in play (kinetic + spring + dissipated + drive work).
    pub max_ledger_error_relative: f64,
    pub kinetic_final_j: f64,
    pub spring_final_j: f64,
    pub gravity_final_j: f64,
    pub damper_loss_j: f64,
    pub impact_loss_j: f64,
    pub drive_work_j: f64,
    pub contact_work_j: f64,
    /// The supports' spring energy at the end, and their losses over the run (0 on a fixed chassis).
    pub support_spring_final_j: f64,
    pub support_loss_j: f64,
}

impl Summary {
    pub fn new(scene: &str, model: &Model, out: &RunOutput) -> Self {
        let obstacle = |i: usize| model.obstacles.get(i).map_or_else(|| format!("#{i}"), |o| o.name.clone());
        let last = &out.last.ledger;
        Self {
            scene: scene.to_string(),
            title: model.title.clone(),
            duration_s: model.sim.duration_s,
            dt_s: model.sim.dt_s,
            steps: out.steps,
            links: model.machine.links.iter().map(|l| l.name.clone()).collect(),
            impacts: out
                .impacts
                .iter()
                .map(|e| ImpactSummary { obstacle: obstacle(e.obstacle), event: e.clone(), phidot_jump_rad_per_s: e.phidot_jump() })
                .collect(),
            releases: out.releases.iter().map(|r| ReleaseSummary { t_s: r.t_s, obstacle: obstacle(r.obstacle) }).collect(),
            phidot_min_rad_per_s: out.phidot_min.clone(),
            phidot_max_rad_per_s: out.phidot_max.clone(),
            cylinder_force_max_n: out.force_max_n.clone(),
            coordinates: model
                .machine
                .coordinate_names()
                .into_iter()
                .zip(&out.coordinates)
                .enumerate()
                .map(|(j, (name, c))| CoordinateSummary {
                    name,
                    unit: if j == 0 && model.machine.base.is_some() { "m" } else { "rad" }.to_string(),
                    start: c.start,
                    min: c.min,
                    max: c.max,
                    rate_min: c.rate_min,
                    rate_max: c.rate_max,
                })
                .collect(),
            supports: SUPPORT_NAMES
                .iter()
                .zip(&out.supports)
                .enumerate()
                .map(|(k, (n, s))| SupportSummary {
                    name: n.to_string(),
                    force_max_n: s.force_max_n,
                    time_lifted_s: s.time_lifted_s,
                    lifted_at_start: out.initial.base.is_some_and(|b| !b.pressing[k]),
                })
                .collect(),
            support_events: out
                .support_events
                .iter()
                .map(|e| SupportEventSummary { t_s: e.t_s, support: e.support.to_string(), event: e.kind.name().to_string() })
                .collect(),
            stability: out.stability.as_ref().map(|st| StabilitySummary {
                start_margin_m: Margins::of(st.start_margins_m),
                min_margin_m: st.min_margin_m,
                min_line: st.min_line.to_string(),
                min_at_s: st.min_at_s,
                tipped: st.tipped.is_some(),
                tipped_at_s: st.tipped.map(|t| t.0),
                tipped_line: st.tipped.map(|t| t.1.to_string()),
            }),
            energy: EnergySummary {
                initial_j: out.initial.ledger.total_j(),
                final_j: last.total_j(),
                max_ledger_error_j: out.max_ledger_error_j,
                max_ledger_error_relative: out.relative_ledger_error(),
                kinetic_final_j: last.kinetic_j,
                spring_final_j: last.spring_j,
                gravity_final_j: last.gravity_j,
                damper_loss_j: last.damper_loss_j,
                impact_loss_j: last.impact_loss_j,
                drive_work_j: last.drive_work_j,
                contact_work_j: last.contact_work_j,
                support_spring_final_j: last.support_spring_j,
                support_loss_j: last.support_loss_j,
            },
            recording: None,
            pictures: Vec::new(),
            pictures_adapter: None,
            pictures_not_drawn: None,
        }
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }

    /// The summary as a person reads it.
    pub fn to_text(&self, model: &Model) -> String {
        let mut s = String::new();
        let (law, strikes) = (model.machine.cylinder_law.name(), model.contact.strikes.name());
        let _ = writeln!(s, "{} — {}", self.scene, self.title);
        // A machine that tips says so before anything else.
        if let Some(st) = &self.stability
            && let (Some(t), Some(line)) = (st.tipped_at_s, &st.tipped_line)
        {
            let _ = writeln!(
                s,
                "  TIPPED: the mass centre left the support polygon over its {line} tipping line at t = {t:.6} s (docs/model.md §10); its smallest margin over the run {} m ({}) at t = {:.6} s",
                signed(st.min_margin_m, 3),
                st.min_line,
                st.min_at_s
            );
        }
        let _ = writeln!(
            s,
            "  {} links ({}), {law} cylinders; RK4, dt = {:e} s, {} steps over {} s; restitution k = {}, strikes = {strikes}",
            self.links.len(),
            self.links.join(", "),
            self.dt_s,
            self.steps,
            self.duration_s,
            model.contact.restitution
        );
        if self.impacts.is_empty() {
            let _ = writeln!(s, "  no impact");
        }
        for (i, e) in self.impacts.iter().enumerate() {
            let _ = writeln!(s, "  impact {} {}", i + 1, e.event.describe(&e.obstacle));
            let [px, py, pz] = e.event.point_m.map(|v| fixed(v, 4));
            let [nx, ny, nz] = e.event.normal.map(|v| fixed(v, 4));
            let _ =
                writeln!(s, "    at ({px}, {py}, {pz}) m, normal ({nx}, {ny}, {nz}); effective mass {:.2} kg", e.event.effective_mass_kg);
            let jumps: Vec<String> =
                self.links.iter().zip(&e.phidot_jump_rad_per_s).map(|(n, j)| format!("{n} {}", signed(*j, 5))).collect();
            let _ = writeln!(s, "    jump of deflection rate φ̇ [rad/s]: {}", jumps.join(", "));
        }
        for r in &self.releases {
            let _ = writeln!(s, "  released from `{}` at t = {:.6} s", r.obstacle, r.t_s);
        }
        if let Some(b) = &model.machine.base {
            let (u, p) = (&b.undercarriage, &b.platform);
            let _ = writeln!(
                s,
                "  on {} ({} kg undercarriage, {} kg platform at swing {}° about the axis at x = {} m, z = {} m): over the run, from the static start",
                u.supports.name(),
                koparka_model::units::number(u.mass_kg),
                koparka_model::units::number(p.mass_kg),
                koparka_model::units::number(p.swing_rad.to_degrees()),
                koparka_model::units::number(p.swing_axis_m[0]),
                koparka_model::units::number(p.swing_axis_m[1])
            );
            for c in self.coordinates.iter().take(BASE_COORDINATES.len()) {
                // Millimetres and milliradians: the undercarriage moves little.
                let (scale, unit) = if c.unit == "m" { (1e3, "mm") } else { (1e3, "mrad") };
                let [start, min, max, rate_min, rate_max] = [c.start, c.min, c.max, c.rate_min, c.rate_max].map(|v| signed(v * scale, 4));
                let _ = writeln!(s, "    {:<10} start {start} {unit}, min {min}, max {max}; rate {rate_min} … {rate_max} {unit}/s", c.name);
            }
            let off: Vec<&str> = self.supports.iter().filter(|s| s.lifted_at_start).map(|s| s.name.as_str()).collect();
            if !off.is_empty() {
                let _ = writeln!(s, "    LIFTED at the start (the machine stands on the others): {}", off.join(", "));
            }
            for sup in &self.supports {
                let lifted = if sup.time_lifted_s > 0.0 { format!(", lifted {:.6} s", sup.time_lifted_s) } else { String::new() };
                let _ = writeln!(s, "    {:<11} force ≤ {:.4e} N{lifted}", sup.name, sup.force_max_n);
            }
            for e in &self.support_events {
                if e.event == "tipping" {
                    let _ = writeln!(s, "    TIPPING over the {} line at t = {:.9} s", e.support, e.t_s);
                } else {
                    let _ = writeln!(s, "    {} of {} at t = {:.9} s", e.event.replace('_', "-"), e.support, e.t_s);
                }
            }
            if let Some(st) = &self.stability {
                let m = &st.start_margin_m;
                let [f, r, l, rt] = [m.front, m.rear, m.left, m.right].map(|v| signed(v, 4));
                let _ = writeln!(
                    s,
                    "    stability margins [m] (the mass centre inside each tipping line, docs/model.md §10): at the start front {f}, rear {r}, left {l}, right {rt}; smallest over the run {} ({}) at t = {:.6} s{}",
                    signed(st.min_margin_m, 4),
                    st.min_line,
                    st.min_at_s,
                    if st.tipped { "" } else { ": it stands" }
                );
            }
        }
        let _ = writeln!(s, "  deflection rate φ̇ over the run [rad/s], and peak cylinder force:");
        for (i, n) in self.links.iter().enumerate() {
            let (min, max) = (signed(self.phidot_min_rad_per_s[i], 5), signed(self.phidot_max_rad_per_s[i], 5));
            let _ = writeln!(s, "    {n:<10} min {min}  max {max}   |F| ≤ {:.4e} N", self.cylinder_force_max_n[i]);
        }
        let e = &self.energy;
        let _ = writeln!(
            s,
            "  energy [J]: kinetic {:.4}, spring {:.4}; dissipated {:.4} in dampers, {:.4} in impacts; drive work {}",
            e.kinetic_final_j,
            e.spring_final_j,
            e.damper_loss_j,
            e.impact_loss_j,
            signed(e.drive_work_j, 4)
        );
        if model.machine.base.is_some() {
            let _ = writeln!(s, "  supports [J]: spring {:.4}; lost {:.4}", e.support_spring_final_j, e.support_loss_j);
        }
        let _ = writeln!(
            s,
            "  ledger: total {:.6} → {:.6} J, largest error {:.3e} J ({:.2e} of the energy in play)",
            e.initial_j, e.final_j, e.max_ledger_error_j, e.max_ledger_error_relative
        );
        if let Some(r) = &self.recording {
            let _ = writeln!(s, "  recorded to {r}");
        }
        for p in &self.pictures {
            let _ = writeln!(s, "  picture {p}");
        }
        if let Some(why) = &self.pictures_not_drawn {
            let _ = writeln!(s, "  pictures NOT drawn: {why}");
        }
        s
    }
}
