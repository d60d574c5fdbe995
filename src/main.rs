//! The `koparka` command: parse the command line, run it, print the error chain and set the exit code.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Parser;

use koparka::cli::{Cli, Command};
use koparka::scene::{self, Override};
use koparka::sim::{self, NoObserver};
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
        Command::Run { scene, overrides, summary } => run_scene(&scene, &overrides, summary.as_deref()),
        Command::Check { scenes } => check(&scenes),
    }
}

fn run_scene(path: &Path, overrides: &[Override], summary_path: Option<&Path>) -> Result<()> {
    let model = scene::load(path, overrides)?;
    let out = sim::run(&model, &mut NoObserver).with_context(|| format!("simulating {}", path.display()))?;
    let summary = Summary::new(&path.display().to_string(), &model, &out);
    print!("{}", summary.to_text(&model));
    if let Some(file) = summary_path {
        std::fs::write(file, summary.to_json() + "\n").with_context(|| format!("writing the summary to {}", file.display()))?;
    }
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
