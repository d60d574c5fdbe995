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
    h
}

/// One cell of a state's row, before it is written.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Cell {
    /// A recorded double.
    Number(f64),
    /// A count: the step, the holds.
    Whole(u64),
    /// The phase: `step`, `pre_impact` or `post_impact`.
    Text(&'static str),
    /// A number this state does not have (the undercarriage's on a fixed chassis, a link past the
    /// state's own, K's z in a recording made before the kinematic tree).
    Empty,
}

/// The phase's name in a row; `?` for a phase this program does not know.
pub fn phase_name(phase: u32) -> &'static str {
    PHASES.get(phase as usize).copied().unwrap_or("?")
}

/// The phases' names, by their number.
pub const PHASES: [&str; 3] = ["step", "pre_impact", "post_impact"];

/// The cells of `s`'s row for a machine of `n` links, in [`header`]'s order: the one place a
/// state becomes a row, for the CSV and for [`Columns`] alike.
#[inline]
pub fn cells(s: &StateRecord, n: usize, mut put: impl FnMut(Cell)) {
    let num = |v: &[f64], i: usize| v.get(i).map_or(Cell::Empty, |x| Cell::Number(*x));
    put(Cell::Number(s.t_s));
    put(Cell::Whole(s.step));
    put(Cell::Text(phase_name(s.phase)));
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
        (0..n).for_each(|i| put(num(v, i)));
    }
    // K in 3D; a recording made before the tree holds (x, y) only, and its z is left empty.
    (0..3).for_each(|i| put(num(&s.edge_m, i)));
    for x in [
        s.kinetic_j,
        s.gravity_j,
        s.spring_j,
        s.damper_loss_j,
        s.impact_loss_j,
        s.drive_work_j,
        s.contact_work_j,
        s.ledger_error_j,
        s.contact_force_n,
    ] {
        put(Cell::Number(x));
    }
    put(Cell::Whole(u64::from(s.holds)));
    let base = !s.base_q.is_empty();
    (0..3).for_each(|i| put(num(&s.base_q, i)));
    (0..3).for_each(|i| put(num(&s.base_qd, i)));
    (0..SUPPORT_NAMES.len()).for_each(|i| put(num(&s.support_force_n, i)));
    for x in [s.support_spring_j, s.support_loss_j] {
        put(if base { Cell::Number(x) } else { Cell::Empty });
    }
}

fn row(s: &StateRecord, n: usize) -> Vec<String> {
    let mut r = Vec::with_capacity(header(n).len());
    cells(s, n, |c| {
        r.push(match c {
            // Shortest round-trip formatting: the CSV holds the recorded doubles exactly.
            Cell::Number(x) => format!("{x:?}"),
            Cell::Whole(k) => k.to_string(),
            Cell::Text(t) => t.to_string(),
            Cell::Empty => String::new(),
        })
    });
    r
}

/// One column of [`Columns`].
#[derive(Clone, Debug, PartialEq)]
pub enum Column {
    /// Doubles, NaN where the CSV's cell is empty.
    Number(Vec<f64>),
    /// Counts: the step, the holds.
    Whole(Vec<u64>),
    /// The phase, by its number in [`PHASES`] (3 for a phase this program does not know).
    Phase(Vec<u8>),
}

impl Column {
    /// Rows held.
    pub fn len(&self) -> usize {
        match self {
            Column::Number(v) => v.len(),
            Column::Whole(v) => v.len(),
            Column::Phase(v) => v.len(),
        }
    }

    /// Whether it holds no row.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// What a column of [`Columns`] holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Number,
    Whole,
    Phase,
}

/// The rows [`Csv`] writes, kept as values instead of text, for arrays (Python's numpy) without
/// a CSV between: the CSV's header, and per name its column of every row's cell (numbers as the
/// doubles the text reads back to). Filled a state at a time, each cell pushed onto its column
/// as a double (counts and the phase's number are exact in one, an empty cell is NaN), and
/// given out typed at the end ([`Columns::into_columns`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Columns {
    links: Option<usize>,
    /// Rows to make room for when the first comes.
    rows_hint: usize,
    names: Vec<String>,
    kinds: Vec<Kind>,
    values: Vec<Vec<f64>>,
}

impl Columns {
    /// Columns for `links` links where they are known, else for as many as the first state has.
    pub fn new(links: Option<usize>) -> Self {
        Self { links, ..Self::default() }
    }

    /// [`Columns::new`] with room for `rows` rows made when the first comes: no column is then
    /// copied as it grows, up to that many (room no row takes costs address space, not memory).
    pub fn with_rows(links: Option<usize>, rows: usize) -> Self {
        Self { rows_hint: rows, ..Self::new(links) }
    }

    /// The number of links the per-link columns are for, once known.
    pub fn links(&self) -> Option<usize> {
        self.links
    }

    /// Rows held.
    pub fn rows(&self) -> usize {
        self.values.first().map_or(0, Vec::len)
    }

    fn start(&mut self, s: &StateRecord) {
        let n = *self.links.get_or_insert(s.q_rad.len());
        self.names = header(n);
        let kinds = &mut self.kinds;
        kinds.clear();
        cells(s, n, |c| {
            kinds.push(match c {
                Cell::Whole(_) => Kind::Whole,
                Cell::Text(_) => Kind::Phase,
                Cell::Number(_) | Cell::Empty => Kind::Number,
            })
        });
        let rows = self.rows_hint;
        self.values = self.kinds.iter().map(|_| Vec::with_capacity(rows)).collect();
    }

    /// `s` as the next row.
    pub fn push(&mut self, s: &StateRecord) {
        if self.kinds.is_empty() {
            self.start(s);
        }
        let n = self.links.unwrap_or(0);
        let phase = f64::from(s.phase.min(PHASES.len() as u32));
        let mut columns = self.values.iter_mut();
        cells(s, n, |c| {
            if let Some(column) = columns.next() {
                column.push(match c {
                    Cell::Number(x) => x,
                    Cell::Whole(k) => k as f64,
                    Cell::Text(_) => phase,
                    Cell::Empty => f64::NAN,
                });
            }
        });
    }

    /// The header's names, and per name its column: doubles (NaN where the CSV's cell is empty),
    /// counts, or the phase's number. With no row, the header of [`Columns::links`] links (none
    /// if unknown) and empty columns.
    pub fn into_columns(self) -> (Vec<String>, Vec<Column>) {
        let Columns { links, names, kinds, values, .. } = self;
        if kinds.is_empty() {
            let names = header(links.unwrap_or(0));
            let columns = names
                .iter()
                .map(|n| match n.as_str() {
                    "step" | "holds" => Column::Whole(Vec::new()),
                    "phase" => Column::Phase(Vec::new()),
                    _ => Column::Number(Vec::new()),
                })
                .collect();
            return (names, columns);
        }
        let columns = kinds
            .iter()
            .zip(values)
            .map(|(k, mut v)| match k {
                Kind::Number => {
                    v.shrink_to_fit();
                    Column::Number(v)
                }
                Kind::Whole => Column::Whole(v.into_iter().map(|x| x as u64).collect()),
                Kind::Phase => Column::Phase(v.into_iter().map(|x| x as u8).collect()),
            })
            .collect();
        (names, columns)
    }
}

/// The names of the links a recording's columns are for: those of the scene attached to it, read
/// through its summary's indexes (`None` for a recording cut short, whose columns then follow
/// its first state, as [`Csv`] and [`Columns`] do without them).
pub fn links(path: &std::path::Path) -> Option<Vec<String>> {
    let model = crate::preview(path).ok()?.model().ok()?;
    Some(model.machine.links.iter().map(|l| l.name.clone()).collect())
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

#[cfg(test)]
mod tests {
    use super::*;

    fn state(t_s: f64, phase: u32, base: bool) -> StateRecord {
        let v = |k: f64| vec![t_s * k, -t_s / k, 0.1 + k];
        let mut s = StateRecord {
            t_s,
            step: (t_s * 1e5) as u64,
            phase,
            q_rad: v(1.0),
            qd_rad_per_s: v(2.0),
            phidot_rad_per_s: v(3.0),
            cylinder_force_n: v(1e5),
            edge_m: vec![1.2, -4.0, 1e-17],
            kinetic_j: 1.0 / 3.0,
            ledger_error_j: -2.5e-12,
            holds: phase,
            ..Default::default()
        };
        if base {
            s.base_q = vec![0.01, -0.002, 0.003];
            s.base_qd = vec![0.1, 0.2, 0.3];
            s.support_force_n = vec![1e4, 2e4, 3e4, 4e4];
            s.support_spring_j = 7.0;
        }
        s
    }

    /// Every column's values are the CSV's cells read back: numbers to the last bit, NaN where a
    /// cell is empty, counts and the phase as written.
    #[test]
    fn columns_hold_the_csvs_rows() {
        for base in [false, true] {
            let states: Vec<StateRecord> = (0..5).map(|i| state(f64::from(i) * 1e-4 + 0.1 / 3.0, i as u32 % 3, base)).collect();
            let mut csv = Csv::new(Vec::new(), Some(3));
            let mut columns = Columns::with_rows(Some(3), 2);
            for s in &states {
                csv.row(s).unwrap();
                columns.push(s);
            }
            assert_eq!(columns.rows(), states.len());
            let text = String::from_utf8(csv.finish().unwrap()).unwrap();
            let mut lines = text.lines();
            let head: Vec<&str> = lines.next().unwrap().split(',').collect();
            let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
            let (names, values) = columns.into_columns();
            assert_eq!(names, head);
            for (j, column) in values.iter().enumerate() {
                for (i, row) in rows.iter().enumerate() {
                    let cell = row[j];
                    match column {
                        Column::Number(v) if cell.is_empty() => assert!(v[i].is_nan(), "{} row {i}", names[j]),
                        Column::Number(v) => assert_eq!(v[i].to_bits(), cell.parse::<f64>().unwrap().to_bits(), "{}", names[j]),
                        Column::Whole(v) => assert_eq!(v[i].to_string(), cell),
                        Column::Phase(v) => assert_eq!(PHASES[v[i] as usize], cell),
                    }
                }
            }
        }
        let (names, values) = Columns::new(Some(2)).into_columns();
        assert_eq!(names, header(2));
        assert!(values.iter().all(Column::is_empty));
    }
}
