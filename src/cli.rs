//! Command-line interface: subcommands and their options (clap derive).

use std::path::PathBuf;

use clap::{Parser, Subcommand};

use koparka_model::{PictureTime, View};
use koparka_render::MAX_SIDE;
use koparka_scene::Override;

#[derive(Debug, Parser)]
#[command(
    name = "koparka",
    version,
    about = "Simulates an excavator's boom, arm and bucket on compliant hydraulic cylinders striking a fixed obstacle"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Simulate a scene, record it to <OUT>/<scene>.mcap and print a summary of its impacts,
    /// deflection rates and energy ledger.
    Run {
        /// The scene file (TOML).
        scene: PathBuf,
        /// Where the recording goes.
        #[arg(long, value_name = "DIR", default_value = "recordings")]
        out: PathBuf,
        /// Override a scene key by its dotted path, typed and checked like the file: KEY=VALUE,
        /// VALUE read as TOML (a bare word is a string). May be repeated.
        #[arg(long = "set", value_name = "KEY=VALUE", value_parser = parse_override)]
        overrides: Vec<Override>,
        /// Also write the summary as JSON to this file.
        #[arg(long, value_name = "FILE")]
        summary: Option<PathBuf>,
    },
    /// Check scene and sweep files without simulating; prints every problem found in each.
    Check {
        /// Scene or sweep files (TOML); a sweep file is checked with its base scenes and every axis value.
        #[arg(required = true, value_name = "FILE")]
        scenes: Vec<PathBuf>,
    },
    /// Describe a recording: scene, duration, topics and message counts, impacts, metadata.
    Info {
        /// The recording (.mcap); a cut-short one (`.partial`) is read as far as it is sound.
        recording: PathBuf,
    },
    /// Draw one instant of a recording (or of a scene, simulated to that instant) to PNG.
    Render {
        /// A recording (.mcap) or a scene (.toml).
        input: PathBuf,
        /// `impact` (just after the first impact) or a time in seconds, inside the run.
        #[arg(long, default_value = "impact", value_parser = parse_at)]
        at: PictureTime,
        /// Picture size, WIDTHxHEIGHT, 1 to 8192 pixels a side.
        #[arg(long, default_value = "1280x720", value_parser = parse_size)]
        size: (u32, u32),
        /// `side`, `contact`, `orbit` or `orbit:AZIMUTH_DEG,ELEVATION_DEG[,DISTANCE_M]`.
        #[arg(long, default_value = "side", value_parser = parse_camera)]
        camera: View,
        /// The PNG to write.
        #[arg(short = 'o', long = "output", value_name = "PNG")]
        output: PathBuf,
        /// Print the graphics adapter used.
        #[arg(long)]
        verbose: bool,
        /// Obstacle meshes as wireframes with their face normals, faces wound against a neighbour in red.
        #[arg(long)]
        wireframe: bool,
    },
    /// Open a window on a scene (simulated live, recorded like `run`) or a recording: timeline,
    /// 3D view, plots, edit and run again. With --screenshot it draws one instant, saves the
    /// window as PNG and exits.
    View {
        /// A scene (.toml) or a recording (.mcap); or open one from the window.
        input: Option<PathBuf>,
        /// Override a scene key for the first run, as `run --set` does. May be repeated.
        #[arg(long = "set", value_name = "KEY=VALUE", value_parser = parse_override)]
        overrides: Vec<Override>,
        /// Where runs made in the viewer are recorded (and screenshots saved).
        #[arg(long, value_name = "DIR", default_value = "recordings")]
        out: PathBuf,
        /// Save the window with the instant given by --at drawn, to this PNG, and exit.
        #[arg(long, value_name = "PNG")]
        screenshot: Option<PathBuf>,
        /// With --screenshot: `impact` (just after the first impact) or a time in seconds.
        #[arg(long, default_value = "impact", value_parser = parse_at)]
        at: PictureTime,
        /// The window's size in pixels, WIDTHxHEIGHT, 1 to 8192 a side.
        #[arg(long, default_value = "1600x900", value_parser = parse_size)]
        size: (u32, u32),
        /// The 3D view's camera to start with: `side`, `contact`, `orbit` or `orbit:AZIMUTH_DEG,ELEVATION_DEG[,DISTANCE_M]`.
        #[arg(long, default_value = "side", value_parser = parse_camera)]
        camera: View,
        /// Print the graphics adapter used.
        #[arg(long)]
        verbose: bool,
    },
    /// Plot recordings against time as a PNG figure: one curve per recording (and per joint),
    /// legend from each run's restitution and overrides, impacts dashed.
    Plot {
        /// Recordings (.mcap), one curve each (and per joint).
        #[arg(required = true, value_name = "RECORDING")]
        recordings: Vec<PathBuf>,
        /// `phidot`, `phi`, `cylinder-force`, `cylinder-extension`, `energy`, or on an undercarriage
        /// `heave`, `roll-pitch`, `support-force`; `gap` (to each obstacle within 1 m); with oil
        /// columns `pressure` (each cylinder's cap and rod side).
        #[arg(long, default_value = "phidot")]
        quantity: String,
        /// A link's name (`boom`, `arm`, `bucket`, …) or `all`.
        #[arg(long, default_value = "all")]
        joint: String,
        /// Time from each run's first impact.
        #[arg(long)]
        from_impact: bool,
        /// Show this many seconds from (a twentieth before) the first impact.
        #[arg(long, value_name = "SECONDS")]
        window: Option<f64>,
        /// The figure's title (default: the scenes and the quantity).
        #[arg(long)]
        title: Option<String>,
        /// Figure size, WIDTHxHEIGHT, 1 to 8192 pixels a side.
        #[arg(long, default_value = "1200x750", value_parser = parse_size)]
        size: (u32, u32),
        /// The PNG to write.
        #[arg(short = 'o', long = "output", value_name = "PNG")]
        output: PathBuf,
    },
    /// Run the first paper's cases a, b, c at k = 0.6, 0.8, 1.0 and draw its Figures 4–12 (φ̇ of
    /// the bucket, arm and boom after the impact), and the second paper's kick of the wheeled
    /// machine as its Figures 4–21 (each coordinate, its rate and acceleration, damped and
    /// undamped), with an index comparing them with the papers.
    PaperFigures {
        /// Where the figures and their index go.
        #[arg(long, value_name = "DIR", default_value = "figures")]
        out: PathBuf,
        /// Shorten every run to this many seconds (the default is each scene's 0.1 s).
        #[arg(long, value_name = "SECONDS")]
        duration: Option<f64>,
        /// The time after the impact each figure shows.
        #[arg(long, value_name = "SECONDS", default_value = "0.03")]
        window: f64,
        /// Figure size, WIDTHxHEIGHT, 1 to 8192 pixels a side.
        #[arg(long, default_value = "1200x750", value_parser = parse_size)]
        size: (u32, u32),
    },
    /// Run a sweep: many runs of base scenes under `--set` overrides on every core, results as
    /// CSV and JSON, maps and an index, expectations checked on every run; resumes after a stop.
    /// `koparka sweep merge DIR` joins a sharded sweep's results.
    #[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
    Sweep {
        #[command(subcommand)]
        action: Option<SweepAction>,
        /// The sweep file (TOML).
        #[arg(required = true, value_name = "SWEEP")]
        sweep: Option<PathBuf>,
        /// Where the results go (default: recordings/<sweep's stem>).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Runs at once, 1 or more (default: every core; never more than the runs).
        #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
        jobs: Option<u32>,
        /// Run only every N-th run from I (I from 0), writing results-I-of-N.csv; `env` takes I and N
        /// from a Kubernetes Indexed Job (JOB_COMPLETION_INDEX, with --shards N) or a Slurm array.
        #[arg(long, value_name = "I/N|env")]
        shard: Option<String>,
        /// With --shard env: the number of shards (a Kubernetes Indexed Job's completions).
        #[arg(long, value_name = "N")]
        shards: Option<usize>,
    },
    /// Export a recording's /state time series.
    Export {
        /// The recording (.mcap).
        recording: PathBuf,
        /// Write CSV here (one row per recorded sample, named columns with units).
        #[arg(long, value_name = "FILE")]
        csv: PathBuf,
    },
    /// Print a completion script for a shell (bash, zsh, fish, elvish, powershell) to stdout,
    /// e.g. `koparka completions bash > ~/.local/share/bash-completion/completions/koparka`.
    Completions {
        /// The shell to complete in.
        shell: clap_complete::Shell,
    },
    /// Write koparka's manual pages (roff): koparka.1 and one per command (koparka-run.1, …)
    /// into DIR; `man -l DIR/koparka.1` reads one.
    Man {
        /// The folder to write them into (made if missing).
        #[arg(long, value_name = "DIR", default_value = "man")]
        out: PathBuf,
    },
}

#[derive(Debug, Subcommand)]
pub enum SweepAction {
    /// Check that the shards' results in DIR are of one sweep, join them into the results.csv an
    /// unsharded run writes (with its JSON, maps and index), and name any runs still missing.
    Merge {
        /// The sweep's results folder, where the shards wrote their `results-I-of-N.csv`.
        dir: PathBuf,
    },
}

fn parse_override(s: &str) -> Result<Override, String> {
    s.parse()
}

/// WIDTHxHEIGHT, each 1 to [`MAX_SIDE`]: a bad one is refused by clap as a usage error (exit status 2).
fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("`{s}` is not WIDTHxHEIGHT (for example 1280x720)"))?;
    let n = |v: &str| match v.trim().parse::<u32>() {
        Ok(n) if (1..=MAX_SIDE).contains(&n) => Ok(n),
        Ok(n) => Err(format!("{n} in `{s}`: a side is 1 to {MAX_SIDE} pixels")),
        Err(_) => Err(format!("`{v}` in `{s}` is not a whole number of pixels")),
    };
    Ok((n(w)?, n(h)?))
}

fn parse_at(s: &str) -> Result<PictureTime, String> {
    s.parse()
}

fn parse_camera(s: &str) -> Result<View, String> {
    s.parse()
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    use super::Cli;

    /// clap's own consistency checks, and a help line for every argument of every command,
    /// positionals included: `--help` and the man pages say what each one is.
    #[test]
    fn every_argument_of_every_command_says_what_it_is() {
        let cli = Cli::command();
        cli.clone().debug_assert();
        fn walk(cmd: &clap::Command, path: &str, missing: &mut Vec<String>) {
            for arg in cmd.get_arguments().filter(|a| !matches!(a.get_id().as_str(), "help" | "version")) {
                if arg.get_help().is_none() {
                    missing.push(format!("{path} {}", arg.get_id()));
                }
            }
            for sub in cmd.get_subcommands() {
                if sub.get_about().is_none() {
                    missing.push(format!("{path} {} (the command)", sub.get_name()));
                }
                walk(sub, &format!("{path} {}", sub.get_name()), missing);
            }
        }
        let mut missing = Vec::new();
        walk(&cli, "koparka", &mut missing);
        assert!(missing.is_empty(), "without help: {missing:?}");
        assert!(cli.get_subcommands().count() >= 11, "every command walked");
    }
}
