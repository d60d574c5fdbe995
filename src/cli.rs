//! Command-line interface: subcommands and their options (clap derive).

use std::path::PathBuf;

use clap::{Parser, Subcommand};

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
    /// Simulate a scene, record it to `<OUT>/<scene>.mcap` and print a summary of its impacts,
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
    /// The machine's modes at its static balance (docs/model.md §10): undamped frequencies, each
    /// damped mode's natural frequency, damping ratio, damped frequency, dominant coordinate and
    /// shape, the overdamped roots apart, and on an undercarriage the margins to tipping.
    Modes {
        /// The scene file (TOML).
        scene: PathBuf,
        /// Override a scene key, as `run --set` does. May be repeated.
        #[arg(long = "set", value_name = "KEY=VALUE", value_parser = parse_override)]
        overrides: Vec<Override>,
        /// Also write the modes as JSON to this file.
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
    },
    /// Check scene files without simulating; prints every problem found.
    Check {
        #[arg(required = true)]
        scenes: Vec<PathBuf>,
    },
    /// Describe a recording: scene, duration, topics and message counts, impacts, metadata.
    Info { recording: PathBuf },
    /// Draw one instant of a recording (or of a scene, simulated to that instant) to PNG.
    Render {
        /// A recording (.mcap) or a scene (.toml).
        input: PathBuf,
        /// `impact` (just after the first impact), `tipping` (the first tipping), `end` (the
        /// run's last state) or a time in seconds.
        #[arg(long, default_value = "impact")]
        at: String,
        /// Picture size, WIDTHxHEIGHT.
        #[arg(long, default_value = "1280x720", value_parser = parse_size)]
        size: (u32, u32),
        /// `side`, `contact`, `orbit` or `orbit:AZIMUTH_DEG,ELEVATION_DEG[,DISTANCE_M]`.
        #[arg(long, default_value = "side")]
        camera: String,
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
        #[arg(long, default_value = "impact")]
        at: String,
        /// The window's size in pixels, WIDTHxHEIGHT.
        #[arg(long, default_value = "1600x900", value_parser = parse_size)]
        size: (u32, u32),
        /// The 3D view's camera to start with: `side`, `contact`, `orbit` or `orbit:AZIMUTH_DEG,ELEVATION_DEG`.
        #[arg(long, default_value = "side")]
        camera: String,
        /// Print the graphics adapter used.
        #[arg(long)]
        verbose: bool,
    },
    /// Plot recordings against time as a PNG figure: one curve per recording (and per joint),
    /// legend from each run's restitution and overrides, impacts dashed.
    Plot {
        #[arg(required = true)]
        recordings: Vec<PathBuf>,
        /// `phidot`, `phi`, `cylinder-force`, `cylinder-extension`, `energy`, or on an undercarriage
        /// `heave`, `roll-pitch`, `support-force`; `gap` (to each obstacle within 1 m).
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
        /// Figure size, WIDTHxHEIGHT.
        #[arg(long, default_value = "1200x750", value_parser = parse_size)]
        size: (u32, u32),
        /// The PNG to write.
        #[arg(short = 'o', long = "output", value_name = "PNG")]
        output: PathBuf,
    },
    /// Run the first paper's cases a, b, c at k = 0.6, 0.8, 1.0 and draw its Figures 4–12 (φ̇ of
    /// the bucket, arm and boom after the impact), and the second paper's kick of the wheeled
    /// machine on its stabilizers as its Figures 4–21 (each coordinate's deviation from the static
    /// balance, its rate and acceleration, damped and undamped) and on tyres, with an index
    /// comparing them with the papers and saying whether each kick decays, rings or tips.
    PaperFigures {
        #[arg(long, value_name = "DIR", default_value = "figures")]
        out: PathBuf,
        /// Shorten every run to this many seconds (the default is each scene's 0.1 s).
        #[arg(long, value_name = "SECONDS")]
        duration: Option<f64>,
        /// The time after the impact each figure shows.
        #[arg(long, value_name = "SECONDS", default_value = "0.03")]
        window: f64,
        /// Figure size, WIDTHxHEIGHT.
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
        /// Runs at once (default: every core).
        #[arg(long, value_name = "N")]
        jobs: Option<usize>,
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
        recording: PathBuf,
        /// Write CSV here (one row per recorded sample, named columns with units).
        #[arg(long, value_name = "FILE")]
        csv: PathBuf,
    },
}

#[derive(Debug, Subcommand)]
pub enum SweepAction {
    /// Check that the shards' results in DIR are of one sweep, join them into the results.csv an
    /// unsharded run writes (with its JSON, maps and index), and name any runs still missing.
    Merge { dir: PathBuf },
}

fn parse_override(s: &str) -> Result<Override, String> {
    s.parse()
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("`{s}` is not WIDTHxHEIGHT (for example 1280x720)"))?;
    let n = |v: &str| v.trim().parse::<u32>().map_err(|_| format!("`{v}` in `{s}` is not a whole number of pixels"));
    Ok((n(w)?, n(h)?))
}
