//! The `/state` time series as CSV: one row per recorded sample, named columns with units.

use std::io::Write;

use super::Recording;
use koparka_model::SUPPORT_NAMES;
use koparka_sim::StateRecord;

/// Column names for a machine of `n` links.
pub fn header(n: usize) -> Vec<String> {
    let mut h = vec!["t_s".to_string(), "step".into(), "phase".into()];
    let per_link: [(&str, &str); 10] = [
        ("q", "rad"),
        ("qd", "rad_per_s"),
        ("a", "rad"),
        ("ad", "rad_per_s"),
        ("phi", "rad"),
        ("phidot", "rad_per_s"),
        ("cyl_length", "m"),
        ("cyl_extension", "m"),
        ("cyl_extension_rate", "m_per_s"),
        ("cyl_force", "n"),
    ];
    for (name, unit) in per_link {
        h.extend((1..=n).map(|i| format!("{name}{i}_{unit}")));
    }
    h.extend(
        [
            "edge_x_m",
            "edge_y_m",
            "edge_z_m",
            "kinetic_j",
            "gravity_j",
            "spring_j",
            "damper_loss_j",
            "impact_loss_j",
            "drive_work_j",
            "contact_work_j",
            "ledger_error_j",
            "contact_force_n",
            "holds",
        ]
        .map(String::from),
    );
    // The undercarriage (docs/model.md §8); empty on a fixed chassis.
    h.extend(["heave_m", "roll_rad", "pitch_rad", "heave_rate_m_per_s", "roll_rate_rad_per_s", "pitch_rate_rad_per_s"].map(String::from));
    h.extend(SUPPORT_NAMES.iter().map(|n| format!("{n}_force_n")));
    h.extend(["support_spring_j", "support_loss_j"].map(String::from));
    // The mass centre's margin to each tipping line (docs/model.md §10); empty on a fixed chassis
    // and for a recording made before they were recorded.
    h.extend(koparka_sim::stability::LINES.iter().map(|(n, _)| format!("margin_{n}_m")));
    // The oil columns (docs/model.md §9), per link; empty without one.
    for (name, unit) in [("cyl_p_cap", "pa"), ("cyl_p_rod", "pa"), ("cyl_stroke", "m")] {
        h.extend((1..=n).map(|i| format!("{name}{i}_{unit}")));
    }
    h.extend(OIL_LEDGER.map(String::from));
    h
}

/// The oil's ledger columns, in the order of the record's fields.
const OIL_LEDGER: [&str; 7] =
    ["oil_j", "flow_work_j", "compressibility_work_j", "relief_loss_j", "leakage_loss_j", "makeup_loss_j", "friction_loss_j"];

fn row(s: &StateRecord, n: usize) -> Vec<String> {
    // Shortest round-trip formatting: the CSV holds the recorded doubles exactly.
    let f = |x: f64| format!("{x:?}");
    let mut r = vec![f(s.t_s), s.step.to_string(), ["step", "pre_impact", "post_impact"].get(s.phase as usize).unwrap_or(&"?").to_string()];
    for v in [
        &s.q_rad,
        &s.qd_rad_per_s,
        &s.a_rad,
        &s.ad_rad_per_s,
        &s.phi_rad,
        &s.phidot_rad_per_s,
        &s.cylinder_length_m,
        &s.cylinder_extension_m,
        &s.cylinder_extension_rate_m_per_s,
        &s.cylinder_force_n,
    ] {
        r.extend((0..n).map(|i| v.get(i).map_or_else(String::new, |x| f(*x))));
    }
    // K in 3D; a recording made before the tree holds (x, y) only, and its z is left empty.
    r.extend((0..3).map(|i| s.edge_m.get(i).map_or_else(String::new, |x| f(*x))));
    r.extend(
        [
            s.kinetic_j,
            s.gravity_j,
            s.spring_j,
            s.damper_loss_j,
            s.impact_loss_j,
            s.drive_work_j,
            s.contact_work_j,
            s.ledger_error_j,
            s.contact_force_n,
        ]
        .map(f),
    );
    r.push(s.holds.to_string());
    let base = !s.base_q.is_empty();
    let cell = |v: &[f64], i: usize| v.get(i).map_or_else(String::new, |x| f(*x));
    r.extend((0..3).map(|i| cell(&s.base_q, i)));
    r.extend((0..3).map(|i| cell(&s.base_qd, i)));
    r.extend((0..SUPPORT_NAMES.len()).map(|i| cell(&s.support_force_n, i)));
    r.extend([s.support_spring_j, s.support_loss_j].map(|x| if base { f(x) } else { String::new() }));
    r.extend((0..koparka_sim::stability::LINES.len()).map(|i| cell(&s.stability_margin_m, i)));
    for v in [&s.cylinder_p_cap_pa, &s.cylinder_p_rod_pa, &s.cylinder_stroke_m] {
        r.extend((0..n).map(|i| cell(v, i)));
    }
    let oil = !s.cylinder_p_cap_pa.is_empty();
    let ledger = [s.oil_j, s.flow_work_j, s.compressibility_work_j, s.relief_loss_j, s.leakage_loss_j, s.makeup_loss_j, s.friction_loss_j];
    r.extend(ledger.map(|x| if oil { f(x) } else { String::new() }));
    r
}

/// Writes the recording's states; returns the number of rows.
pub fn csv(rec: &Recording, out: &mut dyn Write) -> std::io::Result<usize> {
    let n = rec.states.iter().map(|s| s.q_rad.len()).max().unwrap_or(0);
    let mut table = Csv::new(out, Some(n));
    for s in &rec.states {
        table.row(s)?;
    }
    let rows = table.rows;
    table.finish()?;
    Ok(rows)
}

/// A CSV of states written a row at a time (`koparka export` streams a recording through it):
/// the header before the first row, for `links` links where they are known, else for as many as
/// the first state has (every state of a recording has the same).
pub struct Csv<W: Write> {
    out: W,
    links: Option<usize>,
    header: bool,
    /// Rows written so far, the header not counted.
    pub rows: usize,
}

impl<W: Write> Csv<W> {
    /// A table into `out`, nothing written yet; `links` fixes the per-link columns (a state with
    /// fewer links leaves its extra cells empty).
    pub fn new(out: W, links: Option<usize>) -> Self {
        Self { out, links, header: false, rows: 0 }
    }

    fn header(&mut self, links: usize) -> std::io::Result<()> {
        if !self.header {
            let links = *self.links.get_or_insert(links);
            writeln!(self.out, "{}", header(links).join(","))?;
            self.header = true;
        }
        Ok(())
    }

    /// Writes `s` as the next row, the header first if none is written yet.
    pub fn row(&mut self, s: &StateRecord) -> std::io::Result<()> {
        self.header(s.q_rad.len())?;
        writeln!(self.out, "{}", row(s, self.links.unwrap_or(0)).join(","))?;
        self.rows += 1;
        Ok(())
    }

    /// The header if no row came, and the writer back.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.header(0)?;
        Ok(self.out)
    }
}
