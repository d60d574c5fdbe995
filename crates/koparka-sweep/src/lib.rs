//! `koparka sweep`: many runs of base scenes under `--set` overrides on every core, their results as CSV and JSON, maps of them, expectations checked on each, resumable after a stop, and sharded over a cluster's job array and merged back.

pub mod file;
mod maps;
mod progress;
pub mod results;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{Context, Result, bail};

pub use file::{Plan, Record};
pub use progress::{catch_stop_signals, clear_stop, stop, stopping};
use results::{Journal, Row, ShardFile};

use koparka_record::{self as record, RecordInfo};
use koparka_scene::summary::Summary;
use koparka_scene::summary::expect::BrokenExpectations;
use koparka_scene::{self as scene, Override, Source};
use koparka_sim::{self as sim, NoObserver};

/// A sweep stopped before its end (Ctrl-C, SIGTERM): its finished rows are in the journal.
#[derive(Debug, thiserror::Error)]
#[error(
    "stopped: {done} of {total} runs done, kept in {}; run the same command again to go on from there",
    journal.display()
)]
pub struct Stopped {
    pub done: usize,
    pub total: usize,
    pub journal: PathBuf,
}

/// Which share of the runs this process does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// `I/N` (I from 0), or `env`: from a Kubernetes Indexed Job's `JOB_COMPLETION_INDEX` with
    /// `shards` as N, or a Slurm array's `SLURM_ARRAY_TASK_ID − SLURM_ARRAY_TASK_MIN` of
    /// `SLURM_ARRAY_TASK_COUNT`.
    pub fn parse(arg: &str, shards: Option<usize>, env: &dyn Fn(&str) -> Option<String>) -> Result<Self> {
        let num = |name: &str| -> Result<Option<usize>> {
            match env(name) {
                None => Ok(None),
                Some(v) => v.trim().parse::<usize>().map(Some).map_err(|_| anyhow::anyhow!("{name}={v} is not a whole number")),
            }
        };
        let shard = if arg == "env" {
            if let Some(i) = num("JOB_COMPLETION_INDEX")? {
                let Some(n) = shards else {
                    bail!(
                        "--shard env: JOB_COMPLETION_INDEX={i} is set (a Kubernetes Indexed Job); give --shards N, the job's completions"
                    );
                };
                Self { index: i, count: n }
            } else if let (Some(id), Some(count)) = (num("SLURM_ARRAY_TASK_ID")?, num("SLURM_ARRAY_TASK_COUNT")?) {
                let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
                let index = id.checked_sub(min).with_context(|| format!("SLURM_ARRAY_TASK_ID={id} is below SLURM_ARRAY_TASK_MIN={min}"))?;
                Self { index, count: shards.unwrap_or(count) }
            } else {
                bail!(
                    "--shard env: neither JOB_COMPLETION_INDEX (a Kubernetes Indexed Job, with --shards N) nor SLURM_ARRAY_TASK_ID and \
                     SLURM_ARRAY_TASK_COUNT (a Slurm array) is set; give --shard I/N instead"
                );
            }
        } else {
            let (i, n) = arg.split_once('/').with_context(|| format!("--shard {arg}: give I/N (I from 0 to N − 1) or `env`"))?;
            let (i, n) = (i.trim().parse::<usize>(), n.trim().parse::<usize>());
            let (Ok(index), Ok(count)) = (i, n) else { bail!("--shard {arg}: give I/N, two whole numbers, I from 0 to N − 1") };
            Self { index, count }
        };
        if shard.count == 0 || shard.index >= shard.count {
            bail!("--shard: shard {} of {} does not exist: I runs from 0 to N − 1, N at least 1", shard.index, shard.count);
        }
        Ok(shard)
    }

    fn stem(&self) -> String {
        format!("results-{}-of-{}", self.index, self.count)
    }
}

/// How a sweep is run.
pub struct Options {
    pub out: PathBuf,
    pub jobs: usize,
    pub shard: Option<Shard>,
}

/// What a finished sweep wrote.
pub struct Written {
    pub files: Vec<PathBuf>,
    pub rows: usize,
    pub failed: usize,
    pub resumed: usize,
}

/// The default `--out`: `recordings/<sweep's stem>`.
pub fn default_out(sweep: &Path) -> PathBuf {
    let stem = sweep.file_stem().map_or("sweep".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from("recordings").join(stem)
}

/// Runs the sweep at `path`: all of it, or one shard.
pub fn run(path: &Path, opt: &Options) -> Result<Written> {
    let plan = Plan::load(path)?;
    record::output::out_dir(&opt.out)?;
    let stem = opt.shard.map_or_else(|| "results".to_string(), |s| s.stem());
    let inputs: Vec<&Path> = std::iter::once(path).chain(plan.scenes.iter().map(|s| s.path.as_path())).collect();
    // Every output checked before a run, so that a bad one does not cost the sweep.
    for name in outputs(&stem, opt.shard.is_some()) {
        record::output::check_target(&opt.out.join(name), &inputs)?;
    }
    let shard = opt.shard.map(|s| [s.index, s.count]);
    let journal_path = opt.out.join(format!("{stem}.journal"));
    let (journal, mut rows) = Journal::open(&journal_path, &plan, shard, &inputs)?;
    let mine: Vec<usize> = match opt.shard {
        Some(s) => file::shard_runs(plan.runs, s.index, s.count).collect(),
        None => (0..plan.runs).collect(),
    };
    rows.retain(|r| mine.binary_search(&r.run).is_ok());
    let resumed = rows.len();
    if resumed > 0 {
        eprintln!("resuming from {}: {resumed} of {} runs already done", journal_path.display(), mine.len());
    }
    let mut done = vec![false; plan.runs];
    rows.iter().for_each(|r| done[r.run] = true);
    let todo: Vec<usize> = mine.iter().copied().filter(|&r| !done[r]).collect();
    let runs_dir = opt.out.join("runs");
    if plan.record != Record::None {
        record::output::out_dir(&runs_dir)?;
    }
    // Each base scene's mesh files read once, by building it with the sweep's own overrides: every
    // run takes them from there (one that names another file reads that from the folder).
    let read: Vec<Vec<koparka_model::SceneFileData>> = plan
        .scenes
        .iter()
        .map(|s| scene::from_source(&Source::file(&s.text, &s.path), &plan.sets).map_or_else(|_| Vec::new(), |m| m.scene_files))
        .collect();
    let sources: Vec<Source> = plan
        .scenes
        .iter()
        .zip(&read)
        .map(|(s, files)| {
            let dir = s.path.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."));
            Source { text: &s.text, path: &s.path, files: scene::Files::Read(dir, files) }
        })
        .collect();
    let parsed: Vec<scene::Parsed> = sources.iter().map(scene::Parsed::new).collect::<Result<_, _>>()?;
    let ctx = RunContext { plan: &plan, parsed: &parsed, runs_dir: &runs_dir, digits: plan.runs.saturating_sub(1).to_string().len() };
    let progress = progress::Progress::new(mine.len(), resumed);
    let stop_after: Option<usize> = std::env::var("KOPARKA_SWEEP_STOP_AFTER").ok().and_then(|v| v.parse().ok());
    let shared = Mutex::new((journal, Vec::new(), 0usize, None::<anyhow::Error>));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(opt.jobs).build().context("starting the sweep's threads")?;
    pool.install(|| {
        use rayon::prelude::*;
        todo.par_iter().with_max_len(1).for_each(|&run| {
            if progress::stopping() {
                return;
            }
            let row = ctx.run(run);
            let Ok(mut s) = shared.lock() else { return };
            if s.3.is_none()
                && let Err(e) = s.0.push(&row)
            {
                s.3 = Some(e);
                progress::stop();
            }
            s.1.push(row);
            s.2 += 1;
            if stop_after.is_some_and(|n| s.2 >= n) {
                progress::stop();
            }
            drop(s);
            progress.tick();
        });
    });
    progress.finish();
    let (journal, new_rows, _, failure) = shared.into_inner().map_err(|_| anyhow::anyhow!("a run's thread failed"))?;
    if let Some(e) = failure {
        return Err(e);
    }
    rows.extend(new_rows);
    rows.sort_by_key(|r| r.run);
    if rows.len() < mine.len() {
        return Err(Stopped { done: rows.len(), total: mine.len(), journal: journal_path }.into());
    }
    let failed = rows.iter().filter(|r| r.cells.last().is_some_and(|e| !e.is_empty())).count();
    let files = match opt.shard {
        Some(s) => write_shard(&plan, s, &rows, &opt.out, &inputs)?,
        None => finish(&plan, &rows, &opt.out, &inputs)?,
    };
    journal.remove();
    let written = Written { files, rows: rows.len(), failed, resumed };
    report_broken(&plan, &rows)?;
    Ok(written)
}

/// The files a sweep (or one shard) writes into its folder.
fn outputs(stem: &str, shard: bool) -> Vec<String> {
    if shard {
        vec![format!("{stem}.csv"), format!("{stem}.json")]
    } else {
        vec!["results.csv".into(), "results.json".into(), "index.md".into()]
    }
}

/// What every run needs, shared by the threads.
struct RunContext<'a> {
    plan: &'a Plan,
    parsed: &'a [scene::Parsed<'a>],
    runs_dir: &'a Path,
    digits: usize,
}

impl RunContext<'_> {
    /// One run, exactly `koparka run` with its overrides but for the pictures: its row, or its
    /// error in the row.
    fn run(&self, run: usize) -> Row {
        let plan = self.plan;
        let point = plan.point(run);
        let si = plan.scene_of(&point);
        let overrides = plan.overrides(&point);
        // A panic would be a bug in the program; it is reported in the row, and the sweep goes on.
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| self.simulate(si, run, &overrides)))
            .unwrap_or_else(|_| Err("the run stopped on an internal error (a bug: please report it with this row's overrides)".into()));
        let broken = match &outcome {
            Ok((summary, expect)) => expect.iter().filter_map(|x| x.broken_by(summary)).collect(),
            Err(_) => Vec::new(),
        };
        let outcome = outcome.map(|(s, _)| s);
        Row { run, cells: results::cells(plan, run, &outcome), broken }
    }

    fn simulate(
        &self,
        si: usize,
        run: usize,
        overrides: &[Override],
    ) -> Result<(Summary, Vec<koparka_scene::summary::expect::Expect>), String> {
        let plan = self.plan;
        let scene = &plan.scenes[si];
        let one_line = |e: String| e.replace('\n', "; ");
        let parsed = &self.parsed[si];
        let model = parsed.model(overrides).map_err(|e| one_line(e.to_string()))?;
        let mut expect = parsed.expectations(overrides).map_err(|e| one_line(e.to_string()))?;
        expect.extend(plan.expect.iter().cloned());
        let name = format!("run-{run:0width$}", width = self.digits);
        let out = match plan.record {
            Record::Full => {
                let info = RecordInfo {
                    scene_path: scene.path.clone(),
                    scene_text: scene.text.clone(),
                    overrides: overrides.iter().map(|o| o.arg.clone()).collect(),
                };
                record::run_recorded(&model, &info, &self.runs_dir.join(format!("{name}.mcap")), &mut NoObserver, None)
                    .map_err(|e| one_line(e.to_string()))?
            }
            Record::None | Record::Summary => sim::run(&model, &mut NoObserver).map_err(|e| one_line(e.to_string()))?,
        };
        let summary = Summary::new(&scene.path.display().to_string(), &model, &out);
        if plan.record != Record::None {
            let file = self.runs_dir.join(format!("{name}.json"));
            record::output::write_file(&file, &[&scene.path], (summary.to_json() + "\n").as_bytes())
                .map_err(|e| format!("writing its summary: {e}"))?;
        }
        Ok((summary, expect))
    }
}

/// Writes a shard's CSV and the file `sweep merge` reads.
fn write_shard(plan: &Plan, s: Shard, rows: &[Row], out: &Path, inputs: &[&Path]) -> Result<Vec<PathBuf>> {
    let csv = out.join(format!("{}.csv", s.stem()));
    let json = out.join(format!("{}.json", s.stem()));
    record::output::write_file(&csv, inputs, results::csv(&results::columns(plan), rows).as_bytes())?;
    let shard = ShardFile { meta: results::meta(plan), shard: [s.index, s.count], rows: rows.to_vec() };
    record::output::write_file(&json, inputs, (serde_json::to_string_pretty(&shard)? + "\n").as_bytes())?;
    Ok(vec![csv, json])
}

/// Writes a whole sweep's results, maps and index.
fn finish(plan: &Plan, rows: &[Row], out: &Path, inputs: &[&Path]) -> Result<Vec<PathBuf>> {
    let csv = out.join("results.csv");
    let json = out.join("results.json");
    record::output::write_file(&csv, inputs, results::csv(&results::columns(plan), rows).as_bytes())?;
    record::output::write_file(&json, inputs, results::json(plan, rows).as_bytes())?;
    let mut files = vec![csv, json];
    let maps = maps::draw(plan, rows, out, inputs)?;
    let index = out.join("index.md");
    record::output::write_file(&index, inputs, maps::index(plan, rows, &maps).as_bytes())?;
    files.extend(maps.into_iter().map(|m| m.path));
    files.push(index);
    Ok(files)
}

/// One line per broken expectation on stderr, then the error that makes the exit status 3.
fn report_broken(plan: &Plan, rows: &[Row]) -> Result<()> {
    let mut count = 0;
    let mut runs = 0;
    for r in rows.iter().filter(|r| !r.broken.is_empty()) {
        runs += 1;
        for b in &r.broken {
            count += 1;
            eprintln!("expectation broken: run {} ({}): {b}", r.run, describe_run(plan, r.run));
        }
    }
    if count > 0 {
        return Err(BrokenExpectations { count, what: format!("{runs} of {} runs of {}", rows.len(), plan.path.display()) }.into());
    }
    Ok(())
}

/// A run's axis values: `contact.restitution=0.6, scene=…`.
pub fn describe_run(plan: &Plan, run: usize) -> String {
    let p = plan.point(run);
    let parts: Vec<String> =
        plan.axes.iter().zip(&p.at).map(|(a, &i)| format!("{}={}", a.key, a.values.get(i).map_or("", |v| v.text.as_str()))).collect();
    parts.join(", ")
}

/// The `koparka run` line that remakes run `run` (with its recording and pictures).
pub fn remake_command(plan: &Plan, run: usize) -> String {
    let p = plan.point(run);
    let scene = &plan.scenes[plan.scene_of(&p)];
    let mut s = format!("koparka run {}", shell_word(&scene.path.display().to_string()));
    for o in plan.overrides(&p) {
        let _ = write!(s, " --set {}", shell_word(&o.arg));
    }
    s
}

/// A word as a POSIX shell reads it back unchanged: quoted unless it is plainly safe.
fn shell_word(w: &str) -> String {
    let safe = |c: char| c.is_ascii_alphanumeric() || "._-/=+:,@%".contains(c);
    if !w.is_empty() && w.chars().all(safe) { w.to_string() } else { format!("'{}'", w.replace('\'', "'\\''")) }
}

/// `koparka sweep merge DIR`: joins the shards' results into the results an unsharded run writes.
pub fn merge(dir: &Path) -> Result<Written> {
    let mut shards = Vec::new();
    let entries = std::fs::read_dir(dir).with_context(|| format!("cannot read the folder {}", dir.display()))?;
    let limit = koparka_model::input::Limit {
        what: "a shard's results",
        bytes: 1 << 30,
        fix: "it is written by `koparka sweep --shard`; remake it with fewer runs per shard",
    };
    let mut names: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    names.sort();
    for p in names {
        let name = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let Some(mid) = name.strip_prefix("results-").and_then(|n| n.strip_suffix(".json")) else { continue };
        if !mid.contains("-of-") {
            continue;
        }
        let bytes = koparka_model::input::read(&p, &limit).with_context(|| format!("cannot read {}", p.display()))?;
        let shard: ShardFile = serde_json::from_slice(&bytes)
            .with_context(|| format!("{} is not a shard's results (as `koparka sweep --shard` writes them): move it away", p.display()))?;
        shards.push((p, shard));
    }
    let Some((first_path, first)) = shards.first() else {
        bail!("{} holds no shard results (results-I-of-N.json, as `koparka sweep --shard I/N --out {0}` writes them)", dir.display());
    };
    let (meta, count) = (first.meta.clone(), first.shard[1]);
    for (p, s) in &shards {
        if s.meta.sweep_sha256 != meta.sweep_sha256 {
            bail!(
                "{} is of another sweep file (SHA-256 {}) than {} ({}): merge the shards of one sweep only",
                p.display(),
                s.meta.sweep_sha256,
                first_path.display(),
                meta.sweep_sha256
            );
        }
        if s.shard[1] != count {
            bail!(
                "{} is shard {} of {}, {} of {}: merge shards of one split only",
                p.display(),
                s.shard[0],
                s.shard[1],
                first_path.display(),
                count
            );
        }
    }
    let sweep = PathBuf::from(&meta.sweep);
    let plan = Plan::load(&sweep).with_context(|| {
        format!(
            "the shards were made from the sweep file {}; run the merge from the folder they were run in, with that file there",
            sweep.display()
        )
    })?;
    if plan.sha256 != meta.sweep_sha256 {
        bail!(
            "{} has changed since the shards ran (SHA-256 {} now, {} then): run the shards again, or put back the sweep file they ran",
            sweep.display(),
            plan.sha256,
            meta.sweep_sha256
        );
    }
    let mut rows: Vec<Row> = shards.into_iter().flat_map(|(_, s)| s.rows).filter(|r| r.run < plan.runs).collect();
    rows.sort_by_key(|r| r.run);
    rows.dedup_by_key(|r| r.run);
    if rows.len() < plan.runs {
        let missing: Vec<usize> = (0..plan.runs).filter(|r| rows.binary_search_by_key(r, |x| x.run).is_err()).collect();
        let shards_missing: Vec<String> =
            (0..count).filter(|i| missing.iter().any(|r| r % count == *i)).map(|i| format!("results-{i}-of-{count}")).collect();
        bail!(
            "{} of {} runs are missing: {} (from {}); run those shards, then merge again",
            missing.len(),
            plan.runs,
            ranges(&missing),
            shards_missing.join(", ")
        );
    }
    let inputs: Vec<&Path> = std::iter::once(sweep.as_path()).chain(plan.scenes.iter().map(|s| s.path.as_path())).collect();
    let failed = rows.iter().filter(|r| r.cells.last().is_some_and(|e| !e.is_empty())).count();
    let files = finish(&plan, &rows, dir, &inputs)?;
    let written = Written { files, rows: rows.len(), failed, resumed: 0 };
    report_broken(&plan, &rows)?;
    Ok(written)
}

/// `0–3, 7, 9–12`.
fn ranges(list: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < list.len() {
        let mut j = i;
        while j + 1 < list.len() && list[j + 1] == list[j] + 1 {
            j += 1;
        }
        parts.push(if j > i { format!("{}–{}", list[i], list[j]) } else { list[i].to_string() });
        i = j + 1;
    }
    parts.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_come_from_the_argument_or_the_scheduler() {
        let none = |_: &str| None;
        assert_eq!(Shard::parse("1/4", None, &none).unwrap(), Shard { index: 1, count: 4 });
        assert!(Shard::parse("4/4", None, &none).is_err());
        assert!(Shard::parse("env", None, &none).unwrap_err().to_string().contains("JOB_COMPLETION_INDEX"));
        let k8s = |k: &str| (k == "JOB_COMPLETION_INDEX").then(|| "2".to_string());
        assert_eq!(Shard::parse("env", Some(3), &k8s).unwrap(), Shard { index: 2, count: 3 });
        assert!(Shard::parse("env", None, &k8s).unwrap_err().to_string().contains("--shards"));
        let slurm = |k: &str| match k {
            "SLURM_ARRAY_TASK_ID" => Some("7".to_string()),
            "SLURM_ARRAY_TASK_MIN" => Some("5".to_string()),
            "SLURM_ARRAY_TASK_COUNT" => Some("4".to_string()),
            _ => None,
        };
        assert_eq!(Shard::parse("env", None, &slurm).unwrap(), Shard { index: 2, count: 4 });
    }

    #[test]
    fn words_are_quoted_for_the_shell_only_when_they_must_be() {
        assert_eq!(shell_word("contact.restitution=0.8"), "contact.restitution=0.8");
        assert_eq!(shell_word("pose.impact.edge_m[0]=1.2"), "'pose.impact.edge_m[0]=1.2'");
        assert_eq!(shell_word("it's"), "'it'\\''s'");
        assert_eq!(ranges(&[0, 1, 2, 5, 7, 8]), "0–2, 5, 7–8");
    }
}
