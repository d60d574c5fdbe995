//! A run the viewer shows: opened from a recording, or simulated live in the background (recorded to MCAP as `koparka run` records it) with its states arriving as they are written.

use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, Sender, channel};

use koparka_model::{Model, PictureTime, SceneFileData};
use koparka_record::frame::Frame;
use koparka_record::{RecordInfo, Recording, Tap};
use koparka_scene::{self as scene, Files, Override, Source};
use koparka_sim::{ImpactEvent, NoObserver, RecordedEvent, StateRecord};

/// Where a run's scene comes from: what a re-run starts from.
#[derive(Clone, Debug)]
pub struct Base {
    /// The scene's path as given (recorded in the metadata, named in the command line).
    pub scene_path: PathBuf,
    /// The scene's text, exactly as read or as the recording attached it.
    pub scene_text: String,
    /// The files the scene names, when they come from a recording rather than the scene's folder.
    pub files: Option<Vec<SceneFileData>>,
}

/// Where a run stands.
#[derive(Clone, Debug, PartialEq)]
pub enum Status {
    /// Simulating; its states arrive as they are recorded.
    Running,
    /// A large recording shown from its index (its first state) while the rest is read.
    Loading,
    /// Every state is in.
    Done,
    /// The run or the read failed, or the recording says its run did; why.
    Failed(String),
}

/// One run shown: its model, states and impacts, read from a recording or arriving from a live
/// simulation.
pub struct Run {
    /// Its name in the panels: the scene's and what its overrides change ([`label`]).
    pub label: String,
    /// Where its scene comes from, for a re-run.
    pub base: Base,
    /// The model it was made from.
    pub model: Model,
    /// The `--set` overrides the run was made with.
    pub overrides: Vec<String>,
    /// The MCAP file it was read from or is being written to.
    pub recording: PathBuf,
    /// Its recorded states, in order; they grow while it is busy.
    pub states: Vec<StateRecord>,
    /// The states' times, for the timeline.
    pub times: Vec<f64>,
    /// Its impacts, in order.
    pub impacts: Vec<ImpactEvent>,
    /// Their times, s.
    pub impacts_s: Vec<f64>,
    /// Whether it is still running or being read, done, or failed.
    pub status: Status,
    /// Drawn in the plots beside the run being viewed.
    pub overlay: bool,
    live: Option<Receiver<Live>>,
}

enum Live {
    State(Box<StateRecord>),
    Event(Box<RecordedEvent>),
    Finished(Result<(), String>),
    Loaded(Result<Box<Recording>, String>),
}

/// Recordings larger than this open from their index first and are read in the background.
pub const PREVIEW_ABOVE_BYTES: u64 = 16 << 20;

/// Hands what the recorder writes to the viewer's thread, waking it.
struct Forward {
    tx: Sender<Live>,
    wake: Box<dyn Fn() + Send>,
}

impl Tap for Forward {
    fn state(&mut self, s: &StateRecord) {
        let _ = self.tx.send(Live::State(Box::new(s.clone())));
        (self.wake)();
    }
    fn event(&mut self, e: &RecordedEvent) {
        let _ = self.tx.send(Live::Event(Box::new(e.clone())));
        (self.wake)();
    }
}

/// `scene (k = 0.6, strikes = all)`: the scene's name and what was changed.
pub fn label(model: &Model, overrides: &[String]) -> String {
    if overrides.is_empty() {
        return model.name.clone();
    }
    let short: Vec<String> = overrides.iter().map(|o| scene::override_label(o)).collect();
    format!("{} ({})", model.name, short.join(", "))
}

impl Base {
    /// The scene file at `path`; the files it names are read from its folder.
    pub fn from_file(path: &Path) -> Result<Self, String> {
        let scene_text = scene::read(path).map_err(|e| e.to_string())?;
        Ok(Self { scene_path: path.to_path_buf(), scene_text, files: None })
    }

    /// Its model under `overrides` (`KEY=VALUE`, as `--set` takes them); the error as text.
    pub fn model(&self, overrides: &[String]) -> Result<Model, String> {
        let parsed: Vec<Override> = overrides.iter().map(|o| o.parse::<Override>()).collect::<Result<_, _>>()?;
        let files = match &self.files {
            Some(f) => Files::Given(f),
            None => Files::Dir(self.scene_path.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."))),
        };
        let source = Source { text: &self.scene_text, path: &self.scene_path, files };
        scene::from_source(&source, &parsed).map_err(|e| e.to_string())
    }
}

impl Run {
    /// Reads a recording whole; a damaged one opens as far as it goes, with its warning. One
    /// larger than `preview_above` bytes opens at once from its index (scene and first state) and
    /// is read in the background, `wake` called when it is in.
    pub fn open(path: &Path, preview_above: u64, wake: impl Fn() + Send + 'static) -> Result<(Self, Option<String>), String> {
        let big = std::fs::metadata(path).map(|m| m.len() > preview_above).unwrap_or(false);
        if big && let Ok(rec) = koparka_record::preview(path) {
            let mut run = Self::from_recording(rec, Status::Loading)?;
            let (tx, rx) = channel();
            let p = path.to_path_buf();
            std::thread::Builder::new()
                .name("koparka-read".into())
                .spawn(move || {
                    let _ = tx.send(Live::Loaded(Recording::open(&p).map(Box::new).map_err(|e| e.to_string())));
                    wake();
                })
                .map_err(|e| format!("cannot start reading {}: {e}", path.display()))?;
            run.live = Some(rx);
            return Ok((run, None));
        }
        let rec = Recording::open(path).map_err(|e| e.to_string())?;
        let warning = rec.warning.clone();
        Ok((Self::from_recording(rec, Status::Done)?, warning))
    }

    fn from_recording(rec: Recording, status: Status) -> Result<Self, String> {
        let path = rec.path.clone();
        let model = rec.model().map_err(|e| e.to_string())?;
        let (name, text) = rec.scene().ok_or_else(|| format!("{} carries no scene", path.display()))?;
        let scene_path = rec.run_metadata("scene_path").map_or_else(|| PathBuf::from(name), PathBuf::from);
        let base = Base { scene_path, scene_text: text.to_string(), files: Some(rec.scene_files()) };
        let overrides = rec.overrides();
        let mut run = Self {
            label: label(&model, &overrides),
            base,
            model,
            overrides,
            recording: path,
            states: Vec::new(),
            times: Vec::new(),
            impacts: Vec::new(),
            impacts_s: Vec::new(),
            status,
            overlay: false,
            live: None,
        };
        run.take_states(rec);
        Ok(run)
    }

    /// The recording's states and impacts, and its outcome when it is the whole file.
    fn take_states(&mut self, rec: Recording) {
        self.impacts = rec.impacts();
        self.impacts_s = self.impacts.iter().map(|e| e.t_s).collect();
        self.times = rec.states.iter().map(|s| s.t_s).collect();
        self.states = rec.states;
        if self.status != Status::Loading {
            self.status = match rec.metadata.get(koparka_record::METADATA_OUTCOME).and_then(|m| m.get("outcome")) {
                Some(o) if o != "complete" => Status::Failed(o.clone()),
                _ => Status::Done,
            };
        }
    }

    /// Starts simulating `base` with `overrides` in the background, recording to
    /// `<out>/<name>.mcap` (or `<name>-2.mcap`, … when `unique` and that exists), exactly as
    /// `koparka run` records it.
    pub fn simulate(
        base: Base,
        overrides: Vec<String>,
        out: &Path,
        unique: bool,
        wake: impl Fn() + Send + 'static,
    ) -> Result<Self, String> {
        let model = base.model(&overrides)?;
        let mut recording = out.join(format!("{}.mcap", model.name));
        let mut n = 2;
        while unique && recording.exists() {
            recording = out.join(format!("{}-{n}.mcap", model.name));
            n += 1;
        }
        let info = RecordInfo { scene_path: base.scene_path.clone(), scene_text: base.scene_text.clone(), overrides: overrides.clone() };
        let (tx, rx) = channel();
        let (m, path) = (model.clone(), recording.clone());
        std::thread::Builder::new()
            .name("koparka-sim".into())
            .spawn(move || {
                let wake: Box<dyn Fn() + Send> = Box::new(wake);
                let mut tap = Forward { tx: tx.clone(), wake };
                let result =
                    koparka_record::run_recorded(&m, &info, &path, &mut NoObserver, Some(&mut tap)).map(|_| ()).map_err(|e| e.to_string());
                let _ = tx.send(Live::Finished(result));
                (tap.wake)();
            })
            .map_err(|e| format!("cannot start the simulation: {e}"))?;
        Ok(Self {
            label: label(&model, &overrides),
            base,
            model,
            overrides,
            recording,
            states: Vec::new(),
            times: Vec::new(),
            impacts: Vec::new(),
            impacts_s: Vec::new(),
            status: Status::Running,
            overlay: false,
            live: Some(rx),
        })
    }

    /// Takes in what a live run has written since the last call; whether anything arrived.
    pub fn poll(&mut self) -> bool {
        let Some(rx) = self.live.take() else {
            return false;
        };
        let mut any = false;
        while let Ok(m) = rx.try_recv() {
            any = true;
            match m {
                Live::State(s) => {
                    self.times.push(s.t_s);
                    self.states.push(*s);
                }
                Live::Event(e) => {
                    if let RecordedEvent::Impact { event, .. } = *e {
                        self.impacts_s.push(event.t_s);
                        self.impacts.push(event);
                    }
                }
                Live::Finished(r) => {
                    self.status = match r {
                        Ok(()) => Status::Done,
                        Err(e) => Status::Failed(e),
                    };
                }
                Live::Loaded(Ok(rec)) => {
                    self.status = Status::Done;
                    self.take_states(*rec);
                }
                Live::Loaded(Err(e)) => self.status = Status::Failed(e),
            }
        }
        if self.busy() {
            self.live = Some(rx);
        }
        any
    }

    /// Still simulating or reading.
    pub fn busy(&self) -> bool {
        matches!(self.status, Status::Running | Status::Loading)
    }

    /// The frame of state `i`, with the edge's trail up to it; `None` past the last state.
    pub fn frame(&self, i: usize) -> Result<Option<Frame>, String> {
        koparka_record::frame::frame_at(&self.model, &self.states, &self.impacts, i).map_err(|e| e.to_string())
    }

    /// The state index an instant names: `impact` (just after the first impact) or seconds.
    pub fn index_at(&self, at: PictureTime) -> Option<usize> {
        koparka_record::frame::index_at(&self.states, self.impacts_s.first().copied(), at)
    }
}
