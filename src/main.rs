//! The `koparka` command: parse the command line, run it, print the error chain and set the exit code.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Parser;

mod cli;

use crate::cli::{Cli, Command};
use koparka_model::{Picture, PictureTime, View};
use koparka_record::frame::{Frame, Snapshots};
use koparka_record::{self as record, RecordInfo, Recording};
use koparka_render::{self as render, Renderer};
use koparka_scene::summary::Summary;
use koparka_scene::summary::expect::BrokenExpectations;
use koparka_scene::{self as scene, Override};

fn main() -> ExitCode {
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

/// Mesa's software Vulkan driver complains on every device unless `XDG_RUNTIME_DIR` names a
/// private folder; give it one when the environment has none.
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

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run { scene, out, overrides, summary } => run_scene(&scene, &out, &overrides, summary.as_deref()),
        Command::Modes { scene, overrides, json } => modes(&scene, &overrides, json.as_deref()),
        Command::Check { scenes } => check(&scenes),
        Command::Info { recording } => info(&recording),
        Command::Export { recording, csv } => export(&recording, &csv),
        Command::Render { input, at, size, camera, output, verbose, wireframe } => {
            render(&input, &at, size, &camera, &output, verbose, wireframe)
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
            let jobs = match jobs {
                Some(0) => anyhow::bail!("--jobs 0: give the number of runs at once, 1 or more"),
                Some(n) => n,
                None => std::thread::available_parallelism().map_or(1, |n| n.get()),
            };
            let out = out.unwrap_or_else(|| koparka_sweep::default_out(&sweep));
            koparka_sweep::catch_stop_signals();
            let w = koparka_sweep::run(&sweep, &koparka_sweep::Options { out, jobs, shard })?;
            print_written(&w);
            Ok(())
        }
        Command::View { input, overrides, out, screenshot, at, size, camera, verbose } => {
            let at: PictureTime = at.parse().map_err(anyhow::Error::msg)?;
            if size.0 == 0 || size.1 == 0 || size.0 > render::MAX_SIDE || size.1 > render::MAX_SIDE {
                anyhow::bail!("--size {}x{}: a window is 1 to {} pixels a side", size.0, size.1, render::MAX_SIDE);
            }
            let overrides = overrides.into_iter().map(|o| o.arg).collect();
            koparka_viewer::run(koparka_viewer::ViewArgs {
                input,
                overrides,
                out,
                view: camera_arg(&camera)?,
                size,
                screenshot: screenshot.map(|p| (p, at)),
                verbose,
            })
        }
    }
}

fn print_written(w: &koparka_sweep::Written) {
    for f in &w.files {
        println!("{}", f.display());
    }
    let resumed = if w.resumed > 0 { format!(" ({} from the journal)", w.resumed) } else { String::new() };
    println!("{} runs{resumed}, {} could not be set up or failed", w.rows, w.failed);
}

fn run_scene(path: &Path, out: &Path, overrides: &[Override], summary_path: Option<&Path>) -> Result<()> {
    let scene_text = scene::read(path)?;
    let source = scene::Source::file(&scene_text, path);
    let parsed = scene::Parsed::new(&source)?;
    let model = parsed.model(overrides)?;
    let expect = parsed.expectations(overrides)?;
    // Every output checked before the run, so that a bad one does not cost the run.
    record::output::out_dir(out)?;
    let recording = out.join(format!("{}.mcap", model.name));
    record::output::check_target(&recording, &[path])?;
    if let Some(file) = summary_path {
        record::output::check_target(file, &[path, &recording])?;
    }
    let info = RecordInfo { scene_path: path.to_path_buf(), scene_text, overrides: overrides.iter().map(|o| o.arg.clone()).collect() };
    // The device first: a machine that cannot draw still simulates and records; it says so
    // before the run and in the summary, and the run is no less complete.
    let mut not_drawn = None;
    let renderer = if model.pictures.is_empty() {
        None
    } else {
        match Renderer::new() {
            Ok(r) => Some(r),
            Err(e) => {
                eprintln!("warning: the scene's pictures will not be drawn: {e}");
                not_drawn = Some(e.to_string());
                None
            }
        }
    };
    let adapter = renderer.as_ref().map(|r| r.adapter.clone());
    let mut shots = Snapshots::new(&model, model.pictures.clone());
    let run = record::run_recorded(&model, &info, &recording, &mut shots, None)
        .with_context(|| format!("simulating {} (what was simulated is in {})", path.display(), recording.display()))?;
    let pictures = renderer
        .map_or(Ok(Vec::new()), |mut r| render::pictures::render_all(&mut r, &model, shots, out))
        .with_context(|| format!("drawing the pictures of {} (the run is recorded in {})", path.display(), recording.display()))?;
    let mut summary = Summary::new(&path.display().to_string(), &model, &run);
    summary.recording = Some(recording.display().to_string());
    summary.pictures = pictures.iter().map(|p| p.display().to_string()).collect();
    summary.pictures_not_drawn = not_drawn;
    summary.pictures_adapter = adapter.filter(|_| !summary.pictures.is_empty());
    print!("{}", summary.to_text(&model));
    if let Some(file) = summary_path {
        record::output::write_file(file, &[path, &recording], (summary.to_json() + "\n").as_bytes())
            .with_context(|| format!("writing the summary to {}", file.display()))?;
    }
    let broken: Vec<_> = expect.iter().filter_map(|x| x.broken_by(&summary)).collect();
    for b in &broken {
        eprintln!("expectation broken: {}: {b}", path.display());
    }
    if !broken.is_empty() {
        return Err(BrokenExpectations { count: broken.len(), what: path.display().to_string() }.into());
    }
    Ok(())
}

fn modes(path: &Path, overrides: &[Override], json: Option<&Path>) -> Result<()> {
    let model = scene::load(path, overrides)?;
    if let Some(file) = json {
        record::output::check_target(file, &[path])?;
    }
    let modes = koparka_sim::modes(&model).with_context(|| format!("the modes of {}", path.display()))?;
    print!("{}", koparka_scene::modes::to_text(&path.display().to_string(), &model, &modes));
    if let Some(file) = json {
        let report = koparka_scene::modes::Report::new(&modes);
        record::output::write_file(file, &[path], (report.to_json() + "\n").as_bytes())
            .with_context(|| format!("writing the modes to {}", file.display()))?;
    }
    Ok(())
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

/// `--camera`, as `render` and `view` take it.
fn camera_arg(s: &str) -> Result<View> {
    s.parse().map_err(|e| anyhow::anyhow!("--camera {e}"))
}

fn render(input: &Path, at: &str, size: (u32, u32), camera: &str, output: &Path, verbose: bool, wireframe: bool) -> Result<()> {
    let (width, height) = size;
    let instant: PictureTime = at.parse().map_err(anyhow::Error::msg)?;
    let view = camera_arg(camera)?;
    // Refused before the work: writing the picture over what it is drawn from would destroy it.
    record::output::check_target(output, &[input])?;
    let is_scene = input.extension().is_some_and(|e| e == "toml");
    let (model, frame, first_impact) = if is_scene { simulate_to(input, &instant)? } else { recorded_at(input, &instant)? };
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

/// The model, the frame to draw, and when the first impact was.
type Moment = (koparka_model::Model, Frame, Option<f64>);

fn recorded_at(path: &Path, instant: &PictureTime) -> Result<Moment> {
    let rec = Recording::open(path)?;
    if let Some(w) = &rec.warning {
        eprintln!("warning: {w}");
    }
    let model = rec.model()?;
    let impacts = rec.impacts();
    let first = impacts.first().map(|e| e.t_s);
    if matches!(instant, PictureTime::Impact) && first.is_none() {
        anyhow::bail!("{} has no impact; give --at a time in seconds", path.display());
    }
    let tipping = koparka_record::frame::tipped_by(&rec.events, f64::INFINITY).map(|t| t.0);
    if matches!(instant, PictureTime::Tipping) && tipping.is_none() {
        anyhow::bail!("{} does not tip; give --at a time in seconds", path.display());
    }
    let index = koparka_record::frame::index_at_tipping(&rec.states, first, tipping, *instant)
        .with_context(|| format!("{} holds no state for that instant", path.display()))?;
    let mut frame = koparka_record::frame::frame_at(&model, &rec.states, &impacts, index)?
        .with_context(|| format!("{} holds no state", path.display()))?;
    frame.tipped = koparka_record::frame::tipped_by(&rec.events, frame.t_s);
    Ok((model, frame, impacts.first().map(|e| e.t_s)))
}

fn simulate_to(path: &Path, instant: &PictureTime) -> Result<Moment> {
    let model = scene::load(path, &[])?;
    let at = match instant {
        PictureTime::Seconds(t) => PictureTime::Seconds(t.min(model.sim.duration_s)),
        other => *other,
    };
    let one = Picture { name: String::new(), at, camera: View::Side, width: 1, height: 1, wireframe: false };
    let mut shots = Snapshots::new(&model, vec![one]);
    koparka_sim::run(&model, &mut shots)?;
    let first = shots.first_impact_s;
    let m = shots.into_moments().pop().with_context(|| format!("{} recorded no state", path.display()))?;
    if matches!(instant, PictureTime::Impact) && m.impact.is_none() {
        anyhow::bail!("{} has no impact; give --at a time in seconds", path.display());
    }
    if matches!(instant, PictureTime::Tipping) && m.tipped.is_none() {
        anyhow::bail!("{} does not tip; give --at a time in seconds", path.display());
    }
    let frame = m.frame(&model)?;
    Ok((model, frame, first))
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
    let links = record::preview(path).ok().and_then(|r| r.model().ok()).map(|m| m.machine.links.len());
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
