//! Command-line interface: subcommands and their options (clap derive).

use std::path::PathBuf;

use clap::{Parser, Subcommand};

use crate::scene::Override;

#[derive(Debug, Parser)]
#[command(name = "koparka", version, about = "Simulates an excavator's boom, arm and bucket on compliant hydraulic cylinders striking a fixed obstacle")]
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
    /// Check scene files without simulating; prints every problem found.
    Check {
        #[arg(required = true)]
        scenes: Vec<PathBuf>,
    },
    /// Describe a recording: scene, duration, topics and message counts, impacts, metadata.
    Info {
        recording: PathBuf,
    },
    /// Export a recording's /state time series.
    Export {
        recording: PathBuf,
        /// Write CSV here (one row per recorded sample, named columns with units).
        #[arg(long, value_name = "FILE")]
        csv: PathBuf,
    },
}

fn parse_override(s: &str) -> Result<Override, String> {
    s.parse()
}
