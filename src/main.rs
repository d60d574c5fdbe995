//! The `koparka` command: parse the command line, run it, print the error chain and set the exit code.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{CommandFactory, Parser};

mod cli;

use crate::cli::{Cli, Command};
use koparka_model::{PictureTime, View};
use koparka_record::{self as record, Recording};
use koparka_render::{self as render, Renderer};
use koparka_scene::summary::expect::BrokenExpectations;
use koparka_scene::{self as scene, Override};

fn main() -> ExitCode {
    quiet_on_closed_pipe();
    private_runtime_dir();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        // Broken expectations have been said one per line; the status is what CI acts on.
        Err(e) if e.downcast_ref::<BrokenExpectations>().is_some() => {
            eprintln!("error: {e}");
            ExitCode::from(3)
        }
        Err(e) if e.downcast_ref::<koparka_sweep::Stopped>().is_some() => {
            eprintln!("{e}");
            ExitCode::from(130)
        }
        Err(e) => {
            let mut said = e.to_string();
            eprintln!("error: {said}");
            // A cause already part of what was said (a message that quotes its source) is not said again.
            for cause in e.chain().skip(1) {
                let text = cause.to_string();
                if !said.contains(&text) {
                    eprintln!("  caused by: {text}");
                    said.push_str(&text);
                }
            }
            ExitCode::FAILURE
        }
    }
}

/// `koparka … | head` closes the pipe early: like every Unix tool, end quietly there rather than
/// panic in `println!` (Rust ignores SIGPIPE, so every write would fail with EPIPE). A run's
/// recording is still being written to its temporary, which is left as `.partial`, never renamed
/// into place as if complete.
#[cfg(unix)]
fn quiet_on_closed_pipe() {
    // SAFETY: called first thing in main, before any other thread exists; SIG_DFL is always valid.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
}

#[cfg(not(unix))]
fn quiet_on_closed_pipe() {}

/// Mesa's software Vulkan driver complains on every device unless `XDG_RUNTIME_DIR` names a
/// private folder; give it one when the environment has none.
#[cfg(unix)]
fn private_runtime_dir() {
    use std::os::unix::fs::PermissionsExt;
    if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
        return;
    }
    let user = std::env::var("USER").unwrap_or_else(|_| "user".into());
    let dir = std::env::temp_dir().join(format!("koparka-runtime-{user}"));
    if std::fs::create_dir_all(&dir).is_ok() && std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).is_ok() {
        // SAFETY: called first thing in main, before any other thread exists.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", &dir) };
    }
}

/// Elsewhere there is no Mesa to quiet.
#[cfg(not(unix))]
fn private_runtime_dir() {}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run { scene, out, overrides, summary } => run_scene(&scene, &out, &overrides, summary.as_deref()),
        Command::Check { scenes } => check(&scenes),
        Command::Info { recording } => info(&recording),
        Command::Export { recording, csv } => export(&recording, &csv),
        Command::Render { input, at, size, camera, output, verbose, wireframe } => {
            render(&input, at, size, camera, &output, verbose, wireframe)
        }
        Command::Plot { recordings, quantity, joint, from_impact, window, title, size, output } => {
            plot(&recordings, &quantity, &joint, from_impact, window, title, size, &output)
        }
        Command::PaperFigures { out, duration, window, size } => {
            if duration.is_some_and(|d| !(d.is_finite() && d > 0.0)) || !(window.is_finite() && window > 0.0) {
                anyhow::bail!("--duration and --window are positive numbers of seconds");
            }
            let w = koparka_plot::figures::make(&out, duration, window, size)?;
            for f in &w.figures {
                println!("{}", f.display());
            }
            println!("{} ({} recordings in {})", w.index.display(), w.recordings.len(), out.join("recordings").display());
            Ok(())
        }
        Command::Sweep { action: Some(crate::cli::SweepAction::Merge { dir }), .. } => {
            let w = koparka_sweep::merge(&dir)?;
            print_written(&w);
            Ok(())
        }
        Command::Sweep { action: None, sweep, out, jobs, shard, shards } => {
            let sweep = sweep.context("give the sweep file: koparka sweep SWEEP.toml")?;
            let shard = match shard {
                Some(arg) => Some(koparka_sweep::Shard::parse(&arg, shards, &|k| std::env::var(k).ok())?),
                None if shards.is_some() => anyhow::bail!("--shards N goes with --shard env"),
                None => None,
            };
            // clap has refused 0; a count beyond the runs or the cores is the sweep's to clamp.
            let jobs = match jobs {
                Some(n) => n as usize,
                None => std::thread::available_parallelism().map_or(1, |n| n.get()),
            };
            let out = out.unwrap_or_else(|| koparka_sweep::default_out(&sweep));
            koparka_sweep::catch_stop_signals();
            let w = koparka_sweep::run(&sweep, &koparka_sweep::Options { out, jobs, shard })?;
            print_written(&w);
            Ok(())
        }
        Command::View { input, overrides, out, screenshot, at, size, camera, verbose } => {
            let overrides = overrides.into_iter().map(|o| o.arg).collect();
            koparka_viewer::run(koparka_viewer::ViewArgs {
                input,
                overrides,
                out,
                view: camera,
                size,
                screenshot: screenshot.map(|p| (p, at)),
                verbose,
            })
        }
        Command::Completions { shell } => {
            clap_complete::generate(shell, &mut Cli::command(), "koparka", &mut std::io::stdout());
            Ok(())
        }
        Command::Man { out } => man_pages(&out),
    }
}

/// koparka.1 and a page per command (koparka-run.1, koparka-sweep-merge.1, …), each written
/// through `record::output` like every other file.
fn man_pages(out: &Path) -> Result<()> {
    record::output::out_dir(out)?;
    fn write(out: &Path, name: &str, cmd: clap::Command) -> Result<()> {
        let mut page = Vec::new();
        clap_mangen::Man::new(cmd.clone()).title(name.to_uppercase()).render(&mut page)?;
        let path = out.join(format!("{name}.1"));
        record::output::write_file(&path, &[], &page)?;
        println!("{}", path.display());
        for sub in cmd.get_subcommands().filter(|s| s.get_name() != "help") {
            write(out, &format!("{name}-{}", sub.get_name()), sub.clone().name(format!("{name}-{}", sub.get_name())))?;
        }
        Ok(())
    }
    let mut cli = Cli::command();
    cli.build();
    write(out, "koparka", cli)
}

fn print_written(w: &koparka_sweep::Written) {
    for f in &w.files {
        println!("{}", f.display());
    }
    let resumed = if w.resumed > 0 { format!(" ({} from the journal)", w.resumed) } else { String::new() };
    println!("{} runs{resumed}, {} could not be set up or failed", w.rows, w.failed);
}

fn run_scene(path: &Path, out: &Path, overrides: &[Override], summary_path: Option<&Path>) -> Result<()> {
    // Recorded as `<scene-stem>.mcap` (the model's name); every output is checked before the run,
    // so that a bad one does not cost the run.
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("scene");
    let request = render::run::Request {
        scene: path,
        scene_text: None,
        overrides,
        record: Some(out.join(format!("{stem}.mcap"))),
        pictures: true,
        summary: summary_path.map(Path::to_path_buf),
    };
    let prepared = render::run::prepare(request)?;
    if let Some(e) = &prepared.not_drawn {
        eprintln!("warning: the scene's pictures will not be drawn: {e}");
    }
    let mut progress = RunProgress::new(&prepared.model);
    let done = prepared.run(&mut progress, None);
    progress.bar.finish_and_clear();
    let done = done?;
    print!("{}", done.summary.to_text(&done.model));
    done.write_summary()?;
    for b in &done.broken {
        eprintln!("expectation broken: {}: {b}", path.display());
    }
    if !done.broken.is_empty() {
        return Err(BrokenExpectations { count: done.broken.len(), what: path.display().to_string() }.into());
    }
    Ok(())
}

/// A run's progress on a terminal: a bar over simulated time, shown once the run has taken a
/// second (a short run prints nothing extra), never when stderr is piped or a file.
struct RunProgress {
    bar: indicatif::ProgressBar,
    started: std::time::Instant,
    shown: bool,
    /// The bar moves in two-hundredths of the run: a sample costs most of a kilobyte, so the
    /// observer asks for one that often, not every step.
    every_s: f64,
    next_s: f64,
}

impl RunProgress {
    fn new(model: &koparka_model::Model) -> Self {
        let duration = model.sim.duration_s;
        let bar = indicatif::ProgressBar::with_draw_target(Some(1_000_000), indicatif::ProgressDrawTarget::hidden());
        bar.set_style(
            indicatif::ProgressStyle::with_template("{msg} [{bar:30}] {percent:>3}% {elapsed} elapsed, {eta} left")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        bar.set_message(format!("simulating {} s of {}", duration, model.name));
        Self { bar, started: std::time::Instant::now(), shown: false, every_s: duration / 200.0, next_s: 0.0 }
    }
}

impl koparka_sim::Observer for RunProgress {
    fn wants(&self, t_s: f64) -> bool {
        t_s >= self.next_s
    }
    fn sample(&mut self, s: &koparka_sim::Sample) {
        if s.t_s < self.next_s {
            return;
        }
        self.next_s = s.t_s + self.every_s;
        if !self.shown && self.started.elapsed() >= std::time::Duration::from_secs(1) {
            use std::io::IsTerminal;
            self.shown = true;
            if std::io::stderr().is_terminal() {
                self.bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
            }
        }
        let duration = self.every_s * 200.0;
        self.bar.set_position((s.t_s / duration * 1e6).clamp(0.0, 1e6) as u64);
    }
}

fn info(path: &Path) -> Result<()> {
    // Every record checked, no state kept: a recording of any length in a chunk's memory.
    let rec = Recording::survey(path)?;
    print!("{}", record::describe(&rec));
    if let Some(w) = &rec.warning {
        eprintln!("warning: {w}");
    }
    Ok(())
}

fn render(input: &Path, instant: PictureTime, size: (u32, u32), view: View, output: &Path, verbose: bool, wireframe: bool) -> Result<()> {
    let (width, height) = size;
    // Refused before the work: writing the picture over what it is drawn from would destroy it.
    record::output::check_target(output, &[input])?;
    let is_scene = input.extension().is_some_and(|e| e == "toml");
    let (model, frame, first_impact) = if is_scene {
        render::run::simulate_to(input, &[], &instant, &mut koparka_sim::NoObserver)?
    } else {
        render::run::recorded_at(input, &instant, &mut |w| eprintln!("warning: {w}"))?
    };
    let mut renderer = Renderer::new()?;
    if verbose {
        eprintln!("adapter: {}", renderer.adapter);
    }
    let layers = koparka_render::meshes::Layers { wireframe, ..Default::default() };
    let picture = renderer.picture_with(&model, &frame, view, first_impact, size, &layers)?;
    record::output::save_png(&picture, output, &[input])?;
    println!("{}: {}×{} at t = {:.6} s from {}", output.display(), width, height, frame.t_s, input.display());
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn plot(
    paths: &[std::path::PathBuf],
    quantity: &str,
    joint: &str,
    from_impact: bool,
    window: Option<f64>,
    title: Option<String>,
    (w, h): (u32, u32),
    output: &Path,
) -> Result<()> {
    use koparka_plot::series::Quantity;
    let Some(&quantity) = Quantity::ALL.iter().find(|q| q.name() == quantity) else {
        let names: Vec<&str> = Quantity::ALL.iter().map(|q| q.name()).collect();
        anyhow::bail!("--quantity {quantity}: give one of {}", names.join(", "));
    };
    if window.is_some_and(|w| !(w.is_finite() && w > 0.0)) {
        anyhow::bail!("--window is a positive number of seconds");
    }
    let inputs: Vec<&Path> = paths.iter().map(|p| p.as_path()).collect();
    let mut runs = Vec::new();
    for p in paths {
        let rec = Recording::open(p)?;
        if let Some(w) = &rec.warning {
            eprintln!("warning: {w}");
        }
        runs.push(koparka_plot::PlotRun::from_recording(&rec).with_context(|| format!("reading {}", p.display()))?);
    }
    let choice =
        koparka_plot::Choice { quantity, joint: (joint != "all").then(|| joint.to_string()), from_impact, window_s: window, title };
    let figure = koparka_plot::figure(&runs, &choice)?;
    let drawn = koparka_plot::draw(&figure, w, h)?;
    koparka_plot::save(&drawn, output, &inputs)?;
    println!("{}: {} curves, {}×{}", output.display(), figure.series.len(), w, h);
    Ok(())
}

fn export(path: &Path, csv: &Path) -> Result<()> {
    // The columns follow the machine's links, which the scene attached to the recording names;
    // a recording without a summary (cut short) takes them from its first state.
    let links = record::export::links(path).map(|l| l.len());
    let mut out = record::output::Output::create(csv, &[path])?;
    let file = out.take_file().context("the CSV's temporary file")?;
    let mut table = record::export::Csv::new(std::io::BufWriter::with_capacity(1 << 16, file), links);
    let mut failed: Option<std::io::Error> = None;
    // Streamed: each chunk's states are written as it is read, so a recording of any length
    // takes a chunk's memory.
    let rec = Recording::stream_states(path, &mut |s| table.row(s).map_err(|e| failed = Some(e)).is_ok())?;
    let writing = || format!("writing {}", csv.display());
    if let Some(e) = failed {
        return Err(anyhow::Error::new(e).context(writing()));
    }
    if let Some(w) = &rec.warning {
        eprintln!("warning: {w}");
    }
    if !rec.channels.values().any(|c| c.topic == "/state" && c.schema == record::messages::STATE_SCHEMA) {
        anyhow::bail!("{}: not a koparka recording (it has no /state channel of koparka.State): nothing to export", path.display());
    }
    let rows = table.rows;
    let file = table.finish().with_context(writing)?.into_inner().map_err(|e| e.into_error()).with_context(writing)?;
    out.commit_file(file)?;
    println!("{}: {rows} rows from {}", csv.display(), path.display());
    Ok(())
}

fn check(paths: &[std::path::PathBuf]) -> Result<()> {
    let mut failed = 0;
    for path in paths {
        // A sweep file is checked as a sweep: its scenes, every axis value against them, its expectations.
        if koparka_sweep::file::is_sweep(path) {
            match koparka_sweep::Plan::load(path) {
                Ok(plan) => println!("{}: ok — sweep `{}` of {} runs over {} axes", path.display(), plan.title, plan.runs, plan.axes.len()),
                Err(e) => {
                    eprintln!("{e}");
                    failed += 1;
                }
            }
            continue;
        }
        match scene::load(path, &[]) {
            Ok(model) => {
                println!("{}: ok — {} ({} links, {} obstacles)", path.display(), model.title, model.n_links(), model.obstacles.len())
            }
            Err(e) => {
                eprintln!("{e}");
                failed += 1;
            }
        }
    }
    if failed > 0 {
        anyhow::bail!("{failed} of {} files have problems", paths.len());
    }
    Ok(())
}
