//! The `koparka` command: parse the command line, run it, print the error chain and set the exit code.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Parser;

use std::io::Write;

use koparka::cli::{Cli, Command};
use koparka::record::{self, RecordInfo, Recording};
use koparka::scene::{self, Override};
use koparka::sim::NoObserver;
use koparka::summary::Summary;

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run { scene, out, overrides, summary } => run_scene(&scene, &out, &overrides, summary.as_deref()),
        Command::Check { scenes } => check(&scenes),
        Command::Info { recording } => info(&recording),
        Command::Export { recording, csv } => export(&recording, &csv),
    }
}

fn run_scene(path: &Path, out: &Path, overrides: &[Override], summary_path: Option<&Path>) -> Result<()> {
    let scene_text = scene::read(path)?;
    let model = scene::from_source(&scene::Source::file(&scene_text, path), overrides)?;
    let recording = out.join(format!("{}.mcap", model.name));
    let info = RecordInfo { scene_path: path.to_path_buf(), scene_text, overrides: overrides.iter().map(|o| o.arg.clone()).collect() };
    let run = record::run_recorded(&model, &info, &recording, &mut NoObserver).with_context(|| {
        format!("simulating {} (what was simulated is in {})", path.display(), recording.display())
    })?;
    let mut summary = Summary::new(&path.display().to_string(), &model, &run);
    summary.recording = Some(recording.display().to_string());
    print!("{}", summary.to_text(&model));
    if let Some(file) = summary_path {
        std::fs::write(file, summary.to_json() + "\n").with_context(|| format!("writing the summary to {}", file.display()))?;
    }
    Ok(())
}

fn info(path: &Path) -> Result<()> {
    let rec = Recording::open(path)?;
    print!("{}", record::describe(&rec));
    if let Some(w) = &rec.warning {
        eprintln!("warning: {w}");
    }
    Ok(())
}

fn export(path: &Path, csv: &Path) -> Result<()> {
    let rec = Recording::open(path)?;
    if let Some(w) = &rec.warning {
        eprintln!("warning: {w}");
    }
    let file = std::fs::File::create(csv).with_context(|| format!("creating {}", csv.display()))?;
    let mut w = std::io::BufWriter::new(file);
    let rows = record::export::csv(&rec, &mut w).and_then(|n| w.flush().map(|()| n)).with_context(|| format!("writing {}", csv.display()))?;
    println!("{}: {rows} rows from {}", csv.display(), path.display());
    Ok(())
}

fn check(paths: &[std::path::PathBuf]) -> Result<()> {
    let mut failed = 0;
    for path in paths {
        match scene::load(path, &[]) {
            Ok(model) => println!("{}: ok — {} ({} links, {} obstacles)", path.display(), model.title, model.n_links(), model.obstacles.len()),
            Err(e) => {
                eprintln!("{e}");
                failed += 1;
            }
        }
    }
    if failed > 0 {
        anyhow::bail!("{failed} of {} scene files have problems", paths.len());
    }
    Ok(())
}
