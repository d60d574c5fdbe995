//! `koparka view`: the interactive window over a scene (simulated live) or a recording, with a scripted screenshot mode for tests and docs.
//!
//! Split by concern, as re_viewer splits its app: `app` holds the state (the runs, the timeline,
//! the camera and layers; opening files, running again) and lays out each frame; `input` reads
//! the keys and the mouse on the 3D view; `panels` draws the egui panels (top bar, timeline, run
//! and edit panel, plots, hover text); `view3d` draws the 3D view through the renderer;
//! `script` steps the scripted screenshot (`--screenshot`). Beside them: `runs` (a run being
//! simulated or read), `timeline`, `edits`, `browser` and `recent` (opening files), and
//! `window` (winit and the egui painter).

#![warn(missing_docs)]

pub mod app;
mod browser;
pub mod edits;
pub mod input;
mod panels;
mod recent;
pub mod runs;
mod script;
pub mod timeline;
mod view3d;
mod window;

use std::path::PathBuf;

use anyhow::{Context, anyhow, bail};

use koparka_model::PictureTime;
use koparka_model::View;

/// What `koparka view` was asked for.
pub struct ViewArgs {
    /// The scene (.toml) or recording (.mcap) to open; `None` opens an empty window.
    pub input: Option<PathBuf>,
    /// `--set` overrides (`KEY=VALUE`) for that scene's first run.
    pub overrides: Vec<String>,
    /// Where runs made in the viewer are recorded and screenshots saved (`--out`).
    pub out: PathBuf,
    /// The 3D view's camera to start with.
    pub view: View,
    /// The window's size in pixels, width × height.
    pub size: (u32, u32),
    /// Draw this instant, save the window here, and exit.
    pub screenshot: Option<(PathBuf, PictureTime)>,
    /// Print the graphics adapter the window draws with.
    pub verbose: bool,
}

/// Opens the window and runs until it is closed (or the scripted screenshot is saved).
pub fn run(args: ViewArgs) -> anyhow::Result<()> {
    if std::env::var_os("DISPLAY").is_none_or(|d| d.is_empty()) {
        bail!(
            "no display: DISPLAY is not set, so there is no X server to open the window on (on Wayland, XWayland provides one). On a machine without a screen run `xvfb-run -a koparka view …` (Debian package `xvfb`), or draw pictures without a window with `koparka render`"
        );
    }
    if let Some(p) = &args.input
        && !p.exists()
    {
        bail!("{}: no such file (give a scene .toml or a recording .mcap)", p.display());
    }
    if args.screenshot.is_some() && args.input.is_none() {
        bail!("--screenshot needs a scene or a recording to show");
    }
    for o in &args.overrides {
        o.parse::<koparka_scene::Override>().map_err(|e| anyhow!("--set {o}: {e}"))?;
    }
    let event_loop = winit::event_loop::EventLoop::<window::Repaint>::with_user_event()
        .build()
        .map_err(|e| anyhow!("cannot open the display {:?}: {e}", std::env::var("DISPLAY").unwrap_or_default()))?;
    let script = args.screenshot.map(|(png, at)| app::Script::new(png, at));
    let app = app::App::new(
        app::Options { overrides: args.overrides, out: args.out, view: args.view, recent_file: recent::default_file() },
        script,
    );
    let mut shell =
        window::Shell::new(app, args.size, args.input, args.verbose, event_loop.create_proxy(), event_loop.owned_display_handle());
    event_loop.run_app(&mut shell).context("the window's event loop failed")?;
    match shell.error.take() {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
