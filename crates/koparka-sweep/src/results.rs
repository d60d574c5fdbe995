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
    c.push("ledger_error_relative".into());
    c.push("error".into());
    c
}

/// A number as a cell: the shortest text that reads back to the same double.
pub fn number(x: f64) -> String {
    format!("{x:?}")
}

/// The most bytes of a run's error kept in its row: a row has a bound (so that a journal of
/// many runs has one), and the first lines of a message say what went wrong.
pub const ERROR_CELL_MAX: usize = 16 << 10;

/// The cells of a run: its axis values, then what `outcome` gives, or the error alone.
pub fn cells(plan: &Plan, run: usize, outcome: &Result<Summary, String>) -> Vec<String> {
    let p = plan.point(run);
    let mut c = vec![run.to_string()];
    c.extend(plan.axes.iter().zip(&p.at).map(|(a, &i)| a.text(i)));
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
            c.push(number(s.energy.max_ledger_error_relative));
            c.push(String::new());
        }
        Err(e) => {
            c.extend(std::iter::repeat_n(String::new(), IMPACT_COLUMNS.len() + 2 * n + 1));
            c.push(cut(e, ERROR_CELL_MAX));
        }
    }
    c
}

/// `text` cut to at most `most` bytes (at a character's boundary), saying so.
fn cut(text: &str, most: usize) -> String {
    if text.len() <= most {
        return text.to_string();
    }
    let mut end = most.saturating_sub(64);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    format!("{} … (cut: {} bytes in all)", &text[..end], text.len())
}

/// The most bytes one row of `plan` takes as a line of JSON (a journal's line), every text in
/// it escaped at worst (six bytes a character): its numbers, its axis values, its error (cut to
/// [`ERROR_CELL_MAX`]) and what it broke of its expectations. A journal's and a shard's limits
/// are this times their runs, so that a sweep of any size resumes and merges.
pub fn row_bound(plan: &Plan) -> u64 {
    let columns = columns(plan).len() as u64;
    let axes: u64 = plan.axes.iter().map(|a| a.longest_text() as u64 + 3).sum();
    let link = plan.links.iter().map(|l| l.len() as u64).max().unwrap_or(0);
    let broken = plan.most_expectations as u64 * ((16 << 10) + 6 * link);
    (4 << 10) + columns * 48 + 6 * axes + 6 * ERROR_CELL_MAX as u64 + broken
}

/// The most bytes a journal of `runs` of `plan`'s runs holds: its head, each run's line, and
/// room for the lines cut short by kills.
pub fn journal_bound(plan: &Plan, runs: usize) -> u64 {
    head_bound(plan) + (runs as u64 + 64) * (row_bound(plan) + 1)
}

fn head_bound(plan: &Plan) -> u64 {
    (4 << 10) + plan.inputs().iter().map(|(p, _)| 6 * p.len() as u64 + 128).sum::<u64>()
}

/// The most bytes a shard file with `runs` of `plan`'s runs holds: the sweep's metadata, and its
/// rows pretty-printed (a line of indentation for each cell, which at most doubles a row).
pub fn shard_bound(plan: &Plan, runs: usize) -> u64 {
    let texts = plan.text.len() + plan.title.len() + plan.scenes.iter().map(|s| s.name.len()).sum::<usize>();
    let files: u64 = plan.scenes.iter().flat_map(|s| &s.files).map(|f| 6 * f.name.len() as u64 + 160).sum();
    let axes: u64 = plan.axes.iter().map(|a| a.len() as u64 * (6 * a.longest_text() as u64 + 16)).sum();
    (64 << 10) + 6 * texts as u64 + files + axes + runs as u64 * 2 * row_bound(plan)
}

/// Why `row` is not a row of `plan` as it is (its width, its run, its axis values), if it is not:
/// a row from a damaged file, or from before the sweep file changed, goes into no results.
pub fn misfit(plan: &Plan, row: &Row, width: usize) -> Option<String> {
    let run = row.run;
    if run >= plan.runs {
        return Some(format!("run {run} is past the sweep's {} runs", plan.runs));
    }
    if row.cells.len() != width {
        return Some(format!("run {run} has {} cells, not the {width} of this sweep's rows", row.cells.len()));
    }
    if row.cells[0] != run.to_string() {
        return Some(format!("run {run}'s first cell is {:?}, not its number", row.cells[0]));
    }
    let p = plan.point(run);
    for (k, (a, &i)) in plan.axes.iter().zip(&p.at).enumerate() {
        let want = a.text(i);
        if row.cells[1 + k] != want {
            return Some(format!("run {run} has `{}` = {:?}, where the sweep gives it {want:?}", a.key, row.cells[1 + k]));
        }
    }
    None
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
    /// The files (meshes) it names, as it names them, with their SHA-256.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub files: Vec<FileMeta>,
}

/// A file a scene names (a mesh), part of the sweep's identity: a resume or a merge refuses a
/// sweep whose files have changed since.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FileMeta {
    /// The name as the scene gives it.
    pub name: String,
    /// The SHA-256 of its bytes, hex.
    pub sha256: String,
}

impl Meta {
    /// The sweep file, each base scene and each file a scene names, with their SHA-256, as
    /// [`Plan::inputs`] gives them (paths as the sweep and its scenes name them).
    pub fn inputs(&self) -> Vec<(String, String)> {
        let mut v = vec![(self.sweep.clone(), self.sweep_sha256.clone())];
        for s in &self.scenes {
            v.push((s.path.clone(), s.sha256.clone()));
            let scene_dir = Path::new(&s.path).parent().unwrap_or(Path::new("")).to_path_buf();
            for f in &s.files {
                v.push((scene_dir.join(&f.name).display().to_string(), f.sha256.clone()));
            }
        }
        v
    }
}

/// The first input that differs between `then` and `now` (paths and hashes), in words:
/// `scenes/a.toml has changed (SHA-256 … then, … now)`.
pub fn changed(then: &[(String, String)], now: &[(String, String)]) -> Option<String> {
    for (path, hash) in now {
        match then.iter().find(|(p, _)| p == path) {
            None => return Some(format!("{path} is read now and was not then")),
            Some((_, h)) if h != hash => return Some(format!("{path} has changed (SHA-256 {h} then, {hash} now)")),
            Some(_) => {}
        }
    }
    then.iter().find(|(p, _)| !now.iter().any(|(q, _)| q == p)).map(|(p, _)| format!("{p} was read then and is not now"))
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
        scenes: plan
            .scenes
            .iter()
            .map(|s| SceneMeta {
                path: s.name.clone(),
                sha256: s.sha256.clone(),
                files: s.files.iter().zip(&s.file_sha256).map(|(f, h)| FileMeta { name: f.name.clone(), sha256: h.clone() }).collect(),
            })
            .collect(),
        sets: plan.sets.iter().map(|o| o.arg.clone()).collect(),
        record: plan.record,
        combine: plan.combine,
        axes: plan.axes.iter().map(|a| AxisMeta { key: a.key.clone(), values: (0..a.len()).map(|i| a.text(i)).collect() }).collect(),
        runs: plan.runs,
    }
}

/// A cell as JSON: a number where the column holds numbers, `true`/`false`, `null` where empty.
/// `at` is the run's value index on each axis: an axis cell is that value's number, when it is one.
fn json_cell(plan: &Plan, columns: usize, column: usize, cell: &str, at: &[usize]) -> Value {
    let axes = plan.axes.len();
    if cell.is_empty() {
        return Value::Null;
    }
    if column == 0 {
        return cell.parse::<u64>().map_or(Value::String(cell.into()), Value::from);
    }
    if column <= axes {
        let a = &plan.axes[column - 1];
        let number = at.get(column - 1).and_then(|&i| a.number(i).filter(|_| a.text(i) == cell));
        return match number {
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
    let rows_json = rows
        .iter()
        .map(|r| {
            let at = plan.point(r.run).at;
            r.cells.iter().enumerate().map(|(i, c)| json_cell(plan, n, i, c, &at)).collect()
        })
        .collect();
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

/// The first line of a journal: which sweep and shard its rows belong to, and every input its
/// runs read, with its SHA-256 (absent from a journal of an older koparka).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct JournalHead {
    sweep_sha256: String,
    shard: Option<[usize; 2]>,
    #[serde(default)]
    inputs: Vec<(String, String)>,
}

/// Rows finished so far, one JSON line each, appended as each run ends and flushed: what a
/// rerun of an interrupted sweep skips.
pub struct Journal {
    path: PathBuf,
    file: std::fs::File,
}

/// One line of a journal: whole (its newline dropped), or longer than any row (skipped to its end).
enum Line {
    Whole,
    TooLong,
}

/// The next line of `r` into `buf`, never holding more than `most` bytes of it; `None` at the end.
fn next_line(r: &mut impl std::io::BufRead, most: u64, buf: &mut Vec<u8>) -> std::io::Result<Option<Line>> {
    use std::io::{BufRead, Read};
    buf.clear();
    let n = r.by_ref().take(most + 1).read_until(b'\n', buf)?;
    if n == 0 {
        return Ok(None);
    }
    if buf.last() == Some(&b'\n') {
        buf.pop();
        return Ok(Some(Line::Whole));
    }
    if (n as u64) <= most {
        // The last line, without its newline: cut short by a kill.
        return Ok(Some(Line::Whole));
    }
    buf.clear();
    loop {
        let (end, used) = {
            let b = r.fill_buf()?;
            match b.iter().position(|&c| c == b'\n') {
                _ if b.is_empty() => (true, 0),
                Some(i) => (true, i + 1),
                None => (false, b.len()),
            }
        };
        r.consume(used);
        if end {
            return Ok(Some(Line::TooLong));
        }
    }
}

impl Journal {
    /// Opens (or starts) the journal at `path` for `plan`'s shard, of which `runs` are this
    /// process's, and returns the rows already in it that fit the sweep as it is now. A journal
    /// of another sweep file, or begun before one of its inputs changed, is refused, not
    /// overwritten: its rows are someone's work. It is read a line at a time, each line bounded by
    /// the most a row takes and the whole by that times the runs.
    pub fn open(path: &Path, plan: &Plan, shard: Option<[usize; 2]>, runs: usize, inputs: &[&Path]) -> anyhow::Result<(Self, Vec<Row>)> {
        use anyhow::Context;
        // Refused before it is read: a FIFO or a device in its place would never end.
        koparka_record::output::check_target(path, inputs)?;
        let head = JournalHead { sweep_sha256: plan.sha256.clone(), shard, inputs: plan.inputs() };
        let mut rows: Vec<Row> = Vec::new();
        let mut fresh = true;
        if std::fs::symlink_metadata(path).is_ok() {
            let reading = || format!("reading the journal {}", path.display());
            let opened = koparka_model::input::open_regular(path, "a sweep's journal").with_context(reading)?;
            let (limit, row_limit) = (journal_bound(plan, runs), row_bound(plan));
            let size = opened.size.unwrap_or(0);
            if size > limit {
                anyhow::bail!(
                    "{}: the journal holds {size} bytes, more than the {} limit that this sweep's {runs} runs set ({row_limit} bytes a \
                     row at most): it is not this sweep's journal as it stands. It is kept as it is; move it away, or give another \
                     --out",
                    path.display(),
                    koparka_model::input::limit_words(limit)
                );
            }
            let mut reader = std::io::BufReader::with_capacity(1 << 16, std::io::Read::take(opened.file, limit));
            let mut buf = Vec::new();
            let first = next_line(&mut reader, head_bound(plan), &mut buf).with_context(reading)?;
            let parsed = match first {
                Some(Line::Whole) => Some(serde_json::from_slice::<JournalHead>(&buf)),
                _ => None,
            };
            match parsed {
                Some(Ok(h)) if h.sweep_sha256 != head.sweep_sha256 => anyhow::bail!(
                    "{}: this journal is of another sweep file (SHA-256 {}, not {}'s {}); it is kept so that its runs are not lost: \
                     delete it to start afresh, or give another --out",
                    path.display(),
                    h.sweep_sha256,
                    plan.path.display(),
                    head.sweep_sha256
                ),
                Some(Ok(h)) if h.shard != head.shard => anyhow::bail!(
                    "{}: this journal is of another shard of the sweep; give the --shard it was made with, or delete it",
                    path.display()
                ),
                Some(Ok(h)) => {
                    let what = if h.inputs.is_empty() {
                        Some(
                            "it was begun by an older koparka, which kept only the sweep file's SHA-256, so whether the base scenes \
                             and their meshes are as they were cannot be told"
                                .to_string(),
                        )
                    } else {
                        changed(&h.inputs, &head.inputs)
                    };
                    if let Some(what) = what {
                        anyhow::bail!(
                            "{}: {what}: the runs still to do would use another version than the runs done. Put back the file the \
                             runs read to go on; or give another --out to start afresh (this journal is kept: its runs are someone's work)",
                            path.display()
                        );
                    }
                    fresh = false;
                }
                None if size == 0 => {}
                _ => anyhow::bail!(
                    "{} is not a sweep's journal (its first line is not the sweep it belongs to): move it away or give another --out",
                    path.display()
                ),
            }
            let width = columns(plan).len();
            let mut line_no = 1;
            while let Some(line) = next_line(&mut reader, row_limit, &mut buf).with_context(reading)? {
                line_no += 1;
                let Line::Whole = line else {
                    eprintln!("{}:{line_no}: longer than any row of this sweep: not a row; its run is done again", path.display());
                    continue;
                };
                // A line cut short by a kill is the run that was being written: it runs again.
                let Ok(row) = serde_json::from_slice::<Row>(&buf) else { continue };
                let mine = shard.is_none_or(|[i, n]| row.run % n.max(1) == i);
                match misfit(plan, &row, width) {
                    Some(why) => eprintln!("{}:{line_no}: {why}: not a row of this sweep as it is; that run is done again", path.display()),
                    None if mine => rows.push(row),
                    None => eprintln!("{}:{line_no}: run {} is not this shard's; it is left to its own", path.display(), row.run),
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
