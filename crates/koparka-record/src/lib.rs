//! Recordings: every run written to MCAP (Foxglove's schemas and our own, protobuf throughout), read back, replayed as frames, exported.

#![warn(missing_docs)]

mod container;
mod convert;
pub mod export;
mod foxglove;
pub mod frame;
pub mod messages;
pub mod output;
mod reader;
pub mod style;
mod writer;

use std::path::{Path, PathBuf};

pub use reader::{AttachmentInfo, ChannelInfo, Recording, preview, seek_state};
use writer::BATCHES_IN_FLIGHT;
pub use writer::{Batches, Feed, Hand, Note, RecordInfo, Recorder, States, Tap};

use crate::frame::Frame;
use koparka_model::{Model, SceneFileData};
use koparka_scene::{self as scene, Files, Override, Source};
use koparka_sim::{self as sim, ImpactEvent, Observer, RecordedEvent, RunOutput};

/// The metadata record written at the start: program, scene hash, step, interval, overrides.
pub const METADATA_RUN: &str = "koparka.run";
/// The media type of the attached scene file; other attachments are the files it names.
pub const SCENE_MEDIA_TYPE: &str = "application/toml";

/// The metadata record written at the end: how the run ended.
pub const METADATA_OUTCOME: &str = "koparka.outcome";

/// Why a recording could not be written, read back or replayed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The recording could not be opened or read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        /// The recording's path.
        path: PathBuf,
        /// The system's error.
        source: std::io::Error,
    },
    /// The recording could not be written (its recorder's thread not started, or a write failed).
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The recording's path.
        path: PathBuf,
        /// The system's error.
        source: std::io::Error,
    },
    /// The bytes are not a recording, or are damaged where they were needed: nothing could be
    /// read from them, or the summary, an index or the chunk it points to is unsound.
    #[error("{}: at byte {offset}: {what}", path.display())]
    Damaged {
        /// The recording's path.
        path: PathBuf,
        /// Where in the file the damage is, bytes from its start.
        offset: u64,
        /// What is wrong there.
        what: String,
    },
    /// A write failed inside the recorder, which does not know the file's name;
    /// [`run_recorded`] names it, as [`RecordError::Write`].
    #[error("writing the recording: {0}")]
    Writing(std::io::Error),
    /// A message (an event, or one of Foxglove's) could not be encoded; the recorder writes no
    /// message after it.
    #[error("a message could not be encoded")]
    Encode,
    /// The recording has no scene attached, so no model to replay it with.
    #[error("{}: the recording holds no scene to replay it with", path.display())]
    NoScene {
        /// The recording's path.
        path: PathBuf,
    },
    /// The attached scene, with the recorded overrides, no longer makes a model (the program
    /// reading it is newer, or the file was altered).
    #[error("{}: its scene no longer loads: {source}", path.display())]
    Scene {
        /// The recording's path.
        path: PathBuf,
        /// Why the scene was refused.
        source: Box<scene::SceneError>,
    },
    /// The run failed, or a recorded state does not fit its model (a replay).
    #[error(transparent)]
    Sim(#[from] sim::SimError),
    /// The output file was refused or could not be committed.
    #[error(transparent)]
    Output(#[from] output::OutputError),
}

/// Runs `model` and records it to `path`, `extra` seeing every step and `tap` (if any) every
/// state and event written; the file is finished (footer and indexes) even when the run fails,
/// with the failure in its outcome metadata.
pub fn run_recorded(
    model: &Model,
    info: &RecordInfo,
    path: &Path,
    extra: &mut dyn Observer,
    tap: Option<&mut dyn Tap>,
) -> Result<RunOutput, RecordError> {
    let write_err = |source| RecordError::Write { path: path.to_path_buf(), source };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        output::out_dir(dir)?;
    }
    // Written beside the target under a name of its own, renamed into place when finished: two
    // runs into one folder each write a whole file (the last to finish wins), and a killed run
    // leaves its prefix in the hidden `.<name>.<pid>-….partial`, readable by `info` and `export`.
    let mut out = output::Output::create(path, &[info.scene_path.as_path()])?;
    let file = out.take_file().ok_or_else(|| write_err(std::io::Error::other("the output's file was already taken")))?;
    // The recorder's write errors, named by the file they were for.
    let named = |e| match e {
        RecordError::Writing(source) => RecordError::Write { path: path.to_path_buf(), source },
        e => e,
    };
    let mut rec = Recorder::new(model, info, output::Syncing::new(file)).map_err(named)?;
    if let Some(t) = tap {
        rec = rec.tap(t);
    }
    // The run steps on this thread; the recorder encodes, compresses and writes on its own, fed
    // in batches through a bounded channel: the two go on side by side, in the same order as one.
    let (result, rec) = std::thread::scope(|scope| -> Result<_, RecordError> {
        let (to_writer, batches) = std::sync::mpsc::sync_channel(BATCHES_IN_FLIGHT);
        let (back, spare) = std::sync::mpsc::channel();
        let writer = std::thread::Builder::new()
            .name("koparka-record".into())
            .spawn_scoped(scope, move || {
                rec.drain(batches, back);
                rec
            })
            .map_err(write_err)?;
        let mut feed = Feed::new(model, Batches::new(to_writer, spare));
        let result = sim::run(model, &mut sim::Both(&mut feed, extra));
        feed.flush();
        drop(feed);
        let rec = writer.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        Ok((result, rec))
    })?;
    let outcome = match &result {
        Ok(_) => "complete".to_string(),
        Err(e) => format!("failed: {e}"),
    };
    out.commit_file(rec.finish(&outcome).map_err(named)?.into_file())?;
    Ok(result?)
}

impl Recording {
    /// The model the run was made from: the attached scene with the recorded overrides and the
    /// attached files it names (meshes), so a recording replays wherever it is moved.
    pub fn model(&self) -> Result<Model, RecordError> {
        let (name, text) = self.scene().ok_or_else(|| RecordError::NoScene { path: self.path.clone() })?;
        let overrides: Vec<Override> = self.overrides().iter().filter_map(|l| l.parse().ok()).collect();
        let files = self.scene_files();
        let source = Source { text, path: Path::new(name), files: Files::Given(&files) };
        scene::from_source(&source, &overrides).map_err(|e| RecordError::Scene { path: self.path.clone(), source: Box::new(e) })
    }

    /// The `--set` overrides the run was made with, in order, exactly as given: stored as a
    /// JSON array of strings, so that any value `--set` took (a newline in it too) replays;
    /// recordings made before held one per line.
    pub fn overrides(&self) -> Vec<String> {
        let stored = self.run_metadata("overrides").unwrap_or("");
        if stored.starts_with('[') {
            // A key never starts with `[`, so a line-per-override value never does either.
            if let Ok(list) = serde_json::from_str::<Vec<String>>(stored) {
                return list;
            }
        }
        stored.lines().filter(|l| !l.is_empty()).map(str::to_string).collect()
    }

    /// The attached files the scene names (meshes), by name.
    pub fn scene_files(&self) -> Vec<SceneFileData> {
        self.attachments
            .iter()
            .filter(|a| a.media_type != SCENE_MEDIA_TYPE)
            .map(|a| SceneFileData { name: a.name.clone(), data: a.data.clone() })
            .collect()
    }

    /// The recorded impacts, as the simulation reported them.
    pub fn impacts(&self) -> Vec<ImpactEvent> {
        self.events.iter().filter_map(RecordedEvent::impact).cloned().collect()
    }

    /// Every recorded state as a frame, in order, each with the edge's trail so far.
    pub fn frames<'a>(&'a self, model: &'a Model) -> impl Iterator<Item = Result<Frame, RecordError>> + 'a {
        let impacts = self.impacts();
        let mut trail = Vec::new();
        self.states.iter().map(move |s| {
            let mut f = Frame::from_state(model, s, crate::frame::impact_of(s, &impacts))?;
            trail.push(f.edge.middle_m);
            f.trail_m = crate::frame::thin_trail(&trail);
            Ok(f)
        })
    }
}

/// A recording described for a person: scene, time range, topics, impacts, metadata.
pub fn describe(rec: &Recording) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let title = rec.run_metadata("title").unwrap_or("(no title)");
    let _ = writeln!(s, "{} — {title}", rec.path.display());
    let _ = writeln!(s, "  {}", if rec.complete { "complete" } else { "INCOMPLETE: the run did not finish writing it" });
    for d in &rec.damaged {
        let _ = writeln!(s, "  DAMAGED: {d}");
    }
    if let Some(o) = rec.metadata.get(METADATA_OUTCOME).and_then(|m| m.get("outcome")) {
        let _ = writeln!(s, "  run: {o}");
    }
    if let Some((a, b)) = rec.time_range_ns {
        let _ = writeln!(s, "  time {:.6} s to {:.6} s", a as f64 * 1e-9, b as f64 * 1e-9);
    }
    if let Some((name, text)) = rec.scene() {
        let _ = writeln!(s, "  scene {name} attached ({} bytes)", text.len());
    }
    let _ = writeln!(s, "  topics:");
    for c in rec.channels.values() {
        let _ = writeln!(s, "    {:<10} {:<26} {:>8} messages", c.topic, c.schema, c.messages);
    }
    let impacts: Vec<_> = rec.events.iter().filter(|e| e.impact().is_some()).collect();
    let _ = writeln!(s, "  impacts: {}", impacts.len());
    for (i, e) in impacts.iter().enumerate() {
        if let Some(impact) = e.impact() {
            let _ = writeln!(s, "    {} {}", i + 1, impact.describe(e.obstacle()));
        }
    }
    for e in &rec.events {
        if let RecordedEvent::Support(e) = e {
            let _ = writeln!(s, "  {} of {} at t = {:.9} s", e.kind.name().replace('_', "-"), e.support, e.t_s);
        }
    }
    if let Some(m) = rec.metadata.get(METADATA_RUN) {
        let _ = writeln!(s, "  metadata:");
        for (k, v) in m {
            let v = if v.is_empty() { "(none)".to_string() } else { v.replace('\n', "; ") };
            let _ = writeln!(s, "    {k}: {v}");
        }
    }
    s
}
