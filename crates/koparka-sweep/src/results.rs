//! A sweep's results: one row per run (cells formatted once, so that every file made from them — CSV, JSON, journal, shard — says the same bytes), RFC 4180 CSV, the JSON with the sweep's metadata, and the journal that lets an interrupted sweep resume.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::file::Plan;
use koparka_scene::summary::Summary;
use koparka_scene::summary::expect::Broken;

/// A run's row: its number, its cells in column order, and the expectations it broke.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// The run's number, from 0.
    pub run: usize,
    /// Its cells, in [`columns`] order; the last is its error, empty when it ran.
    pub cells: Vec<String>,
    /// The expectations it broke (none for a run that failed).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub broken: Vec<Broken>,
}

/// The columns after the run and the axes: what each run's summary gives.
const IMPACT_COLUMNS: [&str; 5] = ["struck", "t_impact_s", "vn_before_m_per_s", "impulse_n_s", "energy_lost_j"];

/// Every column of the results, in order.
pub fn columns(plan: &Plan) -> Vec<String> {
    let mut c = vec!["run".to_string()];
    c.extend(plan.axes.iter().map(|a| a.key.clone()));
    c.extend(IMPACT_COLUMNS.iter().map(|s| s.to_string()));
    c.extend(plan.links.iter().map(|l| format!("{l}_force_max_n")));
    c.extend(plan.links.iter().map(|l| format!("{l}_phidot_max_abs_rad_per_s")));
    if plan.hydraulic {
        for (name, _) in OIL_COLUMNS {
            c.extend(plan.links.iter().map(|l| format!("{l}_{name}")));
        }
    }
    c.push("ledger_error_relative".into());
    c.push("error".into());
    c
}

/// An oil column's per-link columns (docs/model.md §9), after the link's name, and what gives them.
type OilColumn = (&'static str, fn(&koparka_scene::summary::OilSummary) -> f64);
const OIL_COLUMNS: [OilColumn; 4] = [
    ("p_cap_max_pa", |o| o.p_cap_max_pa),
    ("p_rod_max_pa", |o| o.p_rod_max_pa),
    ("relief_loss_j", |o| o.relief_loss_j),
    ("stiffness_start_n_per_m", |o| o.stiffness_start_n_per_m),
];

/// A number as a cell: the shortest text that reads back to the same double.
pub fn number(x: f64) -> String {
    format!("{x:?}")
}

/// The cells of a run: its axis values, then what `outcome` gives, or the error alone.
pub fn cells(plan: &Plan, run: usize, outcome: &Result<Summary, String>) -> Vec<String> {
    let p = plan.point(run);
    let mut c = vec![run.to_string()];
    c.extend(plan.axes.iter().zip(&p.at).map(|(a, &i)| a.values.get(i).map_or(String::new(), |v| v.text.clone())));
    let n = plan.links.len();
    match outcome {
        Ok(s) => {
            let first = s.impacts.first().map(|i| &i.event);
            c.push(first.is_some().to_string());
            let of = |f: fn(&koparka_sim::ImpactEvent) -> f64| first.map_or(String::new(), |e| number(f(e)));
            c.push(of(|e| e.t_s));
            c.push(of(|e| e.vn_before_m_per_s));
            c.push(of(|e| e.impulse_n_s));
            c.push(of(|e| e.energy_lost_j));
            let get = |v: &[f64], i: usize| v.get(i).map_or(String::new(), |x| number(*x));
            c.extend((0..n).map(|i| get(&s.cylinder_force_max_n, i)));
            c.extend((0..n).map(|i| match (s.phidot_min_rad_per_s.get(i), s.phidot_max_rad_per_s.get(i)) {
                (Some(a), Some(b)) => number(a.abs().max(b.abs())),
                _ => String::new(),
            }));
            if plan.hydraulic {
                for (_, of) in OIL_COLUMNS {
                    // A link without an oil column (or without a cylinder) has an empty cell.
                    let oil = |l: &String| s.cylinders.iter().find(|c| &c.link == l).and_then(|c| c.oil.as_ref());
                    c.extend(plan.links.iter().map(|l| oil(l).map_or(String::new(), |o| number(of(o)))));
                }
            }
            c.push(number(s.energy.max_ledger_error_relative));
            c.push(String::new());
        }
        Err(e) => {
            let oil = if plan.hydraulic { OIL_COLUMNS.len() * n } else { 0 };
            c.extend(std::iter::repeat_n(String::new(), IMPACT_COLUMNS.len() + 2 * n + oil + 1));
            c.push(e.clone());
        }
    }
    c
}

/// One CSV field, quoted when it must be (RFC 4180: a comma, a quote or a line break in it).
fn field(s: &str) -> String {
    if s.contains([',', '"', '\r', '\n']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() }
}

/// The results as RFC 4180 CSV: a header, then one row per run in run order, lines ending CRLF.
pub fn csv(columns: &[String], rows: &[Row]) -> String {
    let mut out = String::new();
    let line = |out: &mut String, cells: &[String]| {
        out.push_str(&cells.iter().map(|c| field(c)).collect::<Vec<_>>().join(","));
        out.push_str("\r\n");
    };
    line(&mut out, columns);
    for r in rows {
        line(&mut out, &r.cells);
    }
    out
}

/// The sweep's own metadata, as `results.json` and every shard file carry it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Meta {
    /// The program that ran it: `koparka <version>`.
    pub program: String,
    /// The sweep file's path as given: `sweep merge` reads it again from there.
    pub sweep: String,
    /// The sweep file's SHA-256, in hex: shards of another sweep file are not merged.
    pub sweep_sha256: String,
    /// The sweep's title.
    pub title: String,
    /// Its base scenes, in order.
    pub scenes: Vec<SceneMeta>,
    /// Its fixed overrides (`set`), as written.
    pub sets: Vec<String>,
    /// What each run left besides its row.
    pub record: super::file::Record,
    /// How the axes made the runs.
    pub combine: super::file::Combine,
    /// Its axes, in column order.
    pub axes: Vec<AxisMeta>,
    /// How many runs the whole sweep has, every shard's together.
    pub runs: usize,
}

/// A base scene, as the metadata names it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneMeta {
    /// Its path as the sweep file gives it, from the sweep file's folder.
    pub path: String,
    /// Its text's SHA-256, in hex.
    pub sha256: String,
}

/// An axis, as the metadata names it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AxisMeta {
    /// The `--set` key, or `scene`.
    pub key: String,
    /// Its values, as the results' cells write them.
    pub values: Vec<String>,
}

/// The metadata of `plan`'s results.
pub fn meta(plan: &Plan) -> Meta {
    Meta {
        program: format!("koparka {}", env!("CARGO_PKG_VERSION")),
        sweep: plan.path.display().to_string(),
        sweep_sha256: plan.sha256.clone(),
        title: plan.title.clone(),
        scenes: plan.scenes.iter().map(|s| SceneMeta { path: s.name.clone(), sha256: s.sha256.clone() }).collect(),
        sets: plan.sets.iter().map(|o| o.arg.clone()).collect(),
        record: plan.record,
        combine: plan.combine,
        axes: plan
            .axes
            .iter()
            .map(|a| AxisMeta { key: a.key.clone(), values: a.values.iter().map(|v| v.text.clone()).collect() })
            .collect(),
        runs: plan.runs,
    }
}

/// A cell as JSON: a number where the column holds numbers, `true`/`false`, `null` where empty.
fn json_cell(plan: &Plan, columns: usize, column: usize, cell: &str) -> Value {
    let axes = plan.axes.len();
    if cell.is_empty() {
        return Value::Null;
    }
    if column == 0 {
        return cell.parse::<u64>().map_or(Value::String(cell.into()), Value::from);
    }
    if column <= axes {
        return match plan.axes[column - 1].values.iter().find(|v| v.text == cell).and_then(|v| v.number) {
            Some(x) => serde_json::Number::from_f64(x).map_or(Value::String(cell.into()), Value::Number),
            None => Value::String(cell.into()),
        };
    }
    match cell {
        "true" => Value::Bool(true),
        "false" => Value::Bool(false),
        _ => match cell.parse::<f64>() {
            // The last column is the error: text even when it reads as a number.
            Ok(x) if column + 1 < columns => serde_json::Number::from_f64(x).map_or(Value::String(cell.into()), Value::Number),
            _ => Value::String(cell.into()),
        },
    }
}

/// `results.json`: the sweep's metadata, the columns, and every row as an array in column order.
pub fn json(plan: &Plan, rows: &[Row]) -> String {
    #[derive(Serialize)]
    struct Results<'a> {
        #[serde(flatten)]
        meta: Meta,
        columns: Vec<String>,
        rows: Vec<Vec<Value>>,
        broken: Vec<(usize, &'a Broken)>,
    }
    let n = columns(plan).len();
    let rows_json = rows.iter().map(|r| r.cells.iter().enumerate().map(|(i, c)| json_cell(plan, n, i, c)).collect()).collect();
    let broken = rows.iter().flat_map(|r| r.broken.iter().map(move |b| (r.run, b))).collect();
    let r = Results { meta: meta(plan), columns: columns(plan), rows: rows_json, broken };
    serde_json::to_string_pretty(&r).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}")) + "\n"
}

/// What a shard writes beside its CSV: the sweep's metadata (its hash among it), which shard it
/// is, and its rows, from which `sweep merge` makes the same results an unsharded run writes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShardFile {
    /// The sweep's metadata.
    pub meta: Meta,
    /// `[index, count]`: shard `index`, from 0, of `count`.
    pub shard: [usize; 2],
    /// The shard's rows, in run order.
    pub rows: Vec<Row>,
}

/// The first line of a journal: which sweep and shard its rows belong to.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct JournalHead {
    sweep_sha256: String,
    shard: Option<[usize; 2]>,
}

/// Rows finished so far, one JSON line each, appended as each run ends and flushed: what a
/// rerun of an interrupted sweep skips.
pub struct Journal {
    path: PathBuf,
    file: std::fs::File,
}

impl Journal {
    /// Opens (or starts) the journal at `path` for `plan`'s shard, and returns the rows already in
    /// it. A journal of another sweep file is refused, not overwritten: its rows are someone's work.
    pub fn open(path: &Path, plan: &Plan, shard: Option<[usize; 2]>, inputs: &[&Path]) -> anyhow::Result<(Self, Vec<Row>)> {
        use anyhow::Context;
        // Refused before it is read: a FIFO or a device in its place would never end.
        koparka_record::output::check_target(path, inputs)?;
        let head = JournalHead { sweep_sha256: plan.sha256.clone(), shard };
        let mut rows = Vec::new();
        let mut fresh = true;
        if std::fs::symlink_metadata(path).is_ok() {
            let limit = koparka_model::input::Limit {
                what: "a sweep's journal",
                bytes: 1 << 30,
                fix: "it is written by `koparka sweep`; delete it to start the sweep again",
            };
            let bytes = koparka_model::input::read(path, &limit).with_context(|| format!("reading the journal {}", path.display()))?;
            let mut lines = bytes.split(|&b| b == b'\n');
            match lines.next().map(serde_json::from_slice::<JournalHead>) {
                Some(Ok(h)) if h == head => fresh = false,
                Some(Ok(h)) if h.sweep_sha256 != head.sweep_sha256 => anyhow::bail!(
                    "{}: this journal is of another sweep file (SHA-256 {}, not {}'s {}); it is kept so that its runs are not lost: \
                     delete it to start afresh, or give another --out",
                    path.display(),
                    h.sweep_sha256,
                    plan.path.display(),
                    head.sweep_sha256
                ),
                Some(Ok(_)) => anyhow::bail!(
                    "{}: this journal is of another shard of the sweep; give the --shard it was made with, or delete it",
                    path.display()
                ),
                None => {}
                Some(Err(_)) if bytes.is_empty() => {}
                Some(Err(_)) => anyhow::bail!(
                    "{} is not a sweep's journal (its first line is not the sweep it belongs to): move it away or give another --out",
                    path.display()
                ),
            }
            if !fresh {
                // A line cut short by a kill is the run that was being written: it runs again.
                for line in lines.filter(|l| !l.is_empty()) {
                    if let Ok(row) = serde_json::from_slice::<Row>(line)
                        && row.run < plan.runs
                    {
                        rows.push(row);
                    }
                }
            }
        }
        if fresh {
            koparka_record::output::write_file(path, inputs, format!("{}\n", serde_json::to_string(&head)?).as_bytes())?;
        }
        rows.sort_by_key(|r| r.run);
        rows.dedup_by_key(|r| r.run);
        let file = koparka_record::output::append_file(path, inputs)?;
        let mut j = Self { path: path.to_path_buf(), file };
        if !fresh {
            // Whatever a kill left of a last line is ended, so the next row starts on a line of its own.
            j.file.write_all(b"\n").with_context(|| format!("writing {}", path.display()))?;
        }
        Ok((j, rows))
    }

    fn line(&mut self, text: &str) -> std::io::Result<()> {
        self.file.write_all(format!("{text}\n").as_bytes())?;
        self.file.flush()
    }

    /// Appends `row` as a line and flushes it: a sweep stopped after this keeps it.
    pub fn push(&mut self, row: &Row) -> anyhow::Result<()> {
        let text = serde_json::to_string(row)?;
        self.line(&text).map_err(|e| anyhow::anyhow!("writing the journal {}: {e}", self.path.display()))
    }

    /// Done with: the results hold every row now.
    pub fn remove(self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Reads a results CSV back into its rows of cells (RFC 4180), for tests and tools.
pub fn read_csv(text: &str) -> Vec<Vec<String>> {
    let mut rows = Vec::new();
    let mut row = Vec::new();
    let mut cell = String::new();
    let mut quoted = false;
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                chars.next();
                cell.push('"');
            }
            (true, '"') => quoted = false,
            (true, c) => cell.push(c),
            (false, '"') => quoted = true,
            (false, ',') => row.push(std::mem::take(&mut cell)),
            (false, '\r') => {}
            (false, '\n') => {
                row.push(std::mem::take(&mut cell));
                rows.push(std::mem::take(&mut row));
            }
            (false, c) => cell.push(c),
        }
    }
    if !cell.is_empty() || !row.is_empty() {
        row.push(cell);
        rows.push(row);
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_with_commas_quotes_and_line_breaks_are_quoted_and_read_back() {
        let cols = vec!["run".to_string(), "error".to_string()];
        let rows = vec![Row { run: 0, cells: vec!["0".into(), "a, \"b\"\nc".into()], broken: vec![] }];
        let text = csv(&cols, &rows);
        assert_eq!(text, "run,error\r\n0,\"a, \"\"b\"\"\nc\"\r\n");
        assert_eq!(read_csv(&text), vec![cols, rows[0].cells.clone()]);
        assert_eq!(number(0.1), "0.1");
        assert_eq!(number(1e-14).parse::<f64>().unwrap(), 1e-14);
    }
}
