//! A scene's run as `koparka run` makes it, for every caller (the command line, the Python package): the scene read and checked, every output checked before the run, the graphics device opened for the scene's pictures, the run recorded (or not), its pictures drawn, its summary and the expectations it broke; and the one instant `koparka render` draws, from a recording or a scene.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use image::RgbaImage;

use super::Renderer;
use koparka_model::{Model, Picture, PictureTime, View};
use koparka_record::frame::{Frame, Snapshots};
use koparka_record::{self as record, RecordInfo, Recording};
use koparka_scene::summary::Summary;
use koparka_scene::summary::expect::{Broken, Expect};
use koparka_scene::{self as scene, Override};
use koparka_sim::{self as sim, Observer, StateRecord};

/// What a run is asked for.
pub struct Request<'a> {
    /// The scene file, as given: named in the summary and in messages, and the folder of the
    /// files it names.
    pub scene: &'a Path,
    /// The scene's text when it has been read already (it is then not read again), else `None`.
    pub scene_text: Option<String>,
    /// `--set` overrides, in order.
    pub overrides: &'a [Override],
    /// The recording to write, if any.
    pub record: Option<PathBuf>,
    /// Whether the scene's pictures are drawn. They are saved beside the recording as
    /// `<scene-stem>-<name>.png` when there is one, and otherwise only kept.
    pub pictures: bool,
    /// A file to write the summary to as JSON, if any: checked before the run, written by
    /// [`Done::write_summary`].
    pub summary: Option<PathBuf>,
}

/// A run whose scene is read and checked and whose outputs are checked, with the graphics
/// device open for its pictures: what is left is the run.
pub struct Prepared<'a> {
    request: Request<'a>,
    /// The scene's model, with the overrides applied.
    pub model: Model,
    expect: Vec<Expect>,
    info: RecordInfo,
    renderer: Option<Renderer>,
    /// Why the scene's pictures will not be drawn (no graphics adapter), when they will not: the
    /// run is no less complete, and the caller says so before it.
    pub not_drawn: Option<String>,
}

/// A finished run.
pub struct Done {
    /// The model it ran.
    pub model: Model,
    /// Its summary, naming the recording and the pictures saved.
    pub summary: Summary,
    /// The pictures drawn, by their name in the scene, in the scene's order.
    pub pictures: Vec<(String, RgbaImage)>,
    /// The expectations (`[[expect]]`) it broke.
    pub broken: Vec<Broken>,
    summary_file: Option<PathBuf>,
    /// The scene and the recording, which the summary's file must not land on.
    inputs: Vec<PathBuf>,
}

impl Done {
    /// Writes the summary as JSON to the file the request named, if it named one.
    pub fn write_summary(&self) -> Result<()> {
        if let Some(file) = &self.summary_file {
            let inputs: Vec<&Path> = self.inputs.iter().map(PathBuf::as_path).collect();
            record::output::write_file(file, &inputs, (self.summary.to_json() + "\n").as_bytes())
                .with_context(|| format!("writing the summary to {}", file.display()))?;
        }
        Ok(())
    }
}

/// Reads and checks the scene, checks every output (so that a bad one does not cost the run),
/// and opens the graphics device if the scene's pictures are wanted.
pub fn prepare(request: Request<'_>) -> Result<Prepared<'_>> {
    let path = request.scene;
    let scene_text = match &request.scene_text {
        Some(t) => t.clone(),
        None => scene::read(path)?,
    };
    let source = scene::Source::file(&scene_text, path);
    let parsed = scene::Parsed::new(&source)?;
    let model = parsed.model(request.overrides)?;
    let expect = parsed.expectations(request.overrides)?;
    let mut written: Vec<&Path> = vec![path];
    if let Some(recording) = &request.record {
        if let Some(dir) = recording.parent().filter(|d| !d.as_os_str().is_empty()) {
            record::output::out_dir(dir)?;
        }
        record::output::check_target(recording, &written)?;
        written.push(recording);
    }
    if let Some(file) = &request.summary {
        record::output::check_target(file, &written)?;
    }
    let info =
        RecordInfo { scene_path: path.to_path_buf(), scene_text, overrides: request.overrides.iter().map(|o| o.arg.clone()).collect() };
    // The device first: a machine that cannot draw still simulates and records; the caller says
    // so before the run, and the summary says so after it.
    let mut not_drawn = None;
    let renderer = if !request.pictures || model.pictures.is_empty() {
        None
    } else {
        match Renderer::new() {
            Ok(r) => Some(r),
            Err(e) => {
                not_drawn = Some(e.to_string());
                None
            }
        }
    };
    Ok(Prepared { request, model, expect, info, renderer, not_drawn })
}

/// A tap on the recorder that hands each state written on to a reader.
struct EachState<'e>(&'e mut (dyn FnMut(&StateRecord) + Send));

impl record::Tap for EachState<'_> {
    fn state(&mut self, s: &StateRecord) {
        (self.0)(s)
    }
    fn event(&mut self, _: &sim::RecordedEvent) {}
}

impl Prepared<'_> {
    /// Runs it: `extra` sees every step (a progress bar, a check for an interrupt), and
    /// `states`, if given, each state the recording holds, or would hold when there is none
    /// (exactly the rows `koparka export --csv` gives of it), in order.
    pub fn run(self, extra: &mut dyn Observer, states: Option<&mut (dyn FnMut(&StateRecord) + Send)>) -> Result<Done> {
        let Prepared { request, model, expect, info, renderer, not_drawn } = self;
        let path = request.scene;
        let adapter = renderer.as_ref().map(|r| r.adapter.clone());
        let wanted = if renderer.is_some() { model.pictures.clone() } else { Vec::new() };
        let mut shots = Snapshots::new(&model, wanted);
        let run = match &request.record {
            Some(recording) => {
                let mut tap = states.map(EachState);
                record::run_recorded(
                    &model,
                    &info,
                    recording,
                    &mut sim::Both(&mut shots, extra),
                    tap.as_mut().map(|t| t as &mut dyn record::Tap),
                )
                .with_context(|| format!("simulating {} (what was simulated is in {})", path.display(), recording.display()))?
            }
            None => match states {
                Some(each) => {
                    let mut feed = record::Feed::new(&model, record::States::new(&model, |s: &StateRecord| each(s)));
                    sim::run(&model, &mut sim::Both(&mut shots, &mut sim::Both(extra, &mut feed)))?
                }
                None => sim::run(&model, &mut sim::Both(&mut shots, extra))?,
            },
        };
        let dir = request.record.as_deref().map(|r| r.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("")));
        let pictures = match renderer {
            Some(mut r) => super::pictures::draw_all(&mut r, &model, shots).with_context(|| match &request.record {
                Some(rec) => format!("drawing the pictures of {} (the run is recorded in {})", path.display(), rec.display()),
                None => format!("drawing the pictures of {}", path.display()),
            })?,
            None => Vec::new(),
        };
        let mut saved = Vec::new();
        if let (Some(dir), Some(rec)) = (dir, &request.record) {
            for (name, img) in &pictures {
                let file = dir.join(format!("{}-{name}.png", model.name));
                record::output::save_png(img, &file, &[])
                    .with_context(|| format!("drawing the pictures of {} (the run is recorded in {})", path.display(), rec.display()))?;
                saved.push(file);
            }
        }
        let mut summary = Summary::new(&path.display().to_string(), &model, &run);
        summary.recording = request.record.as_ref().map(|r| r.display().to_string());
        summary.pictures = saved.iter().map(|p| p.display().to_string()).collect();
        summary.pictures_not_drawn = not_drawn;
        summary.pictures_adapter = adapter.filter(|_| !pictures.is_empty());
        let broken = expect.iter().filter_map(|x| x.broken_by(&summary)).collect();
        let inputs = std::iter::once(path.to_path_buf()).chain(request.record.clone()).collect();
        Ok(Done { model, summary, pictures, broken, summary_file: request.summary, inputs })
    }
}

/// The model, the frame to draw, and when the first impact was.
pub type Moment = (Model, Frame, Option<f64>);

/// The instant `at` of the recording at `path`: the state just after its first impact, or the
/// last state recorded at or before a time. `warn` hears a cut or damaged file's warning.
pub fn recorded_at(path: &Path, instant: &PictureTime, warn: &mut dyn FnMut(&str)) -> Result<Moment> {
    let rec = Recording::open(path)?;
    if let Some(w) = &rec.warning {
        warn(w);
    }
    let model = rec.model()?;
    let impacts = rec.impacts();
    let first = impacts.first().map(|e| e.t_s);
    if matches!(instant, PictureTime::Impact) && first.is_none() {
        anyhow::bail!("{} has no impact; give --at a time in seconds", path.display());
    }
    if let (PictureTime::Seconds(t), Some(start), Some(end)) = (instant, rec.states.first(), rec.states.last())
        && (*t > end.t_s + 1e-12 || *t < start.t_s - 1e-12)
    {
        anyhow::bail!(
            "--at {t} s is outside {}, which holds {} to {} s: give a time in that range, or `impact`",
            path.display(),
            start.t_s,
            end.t_s
        );
    }
    let index = koparka_record::frame::index_at(&rec.states, first, *instant)
        .with_context(|| format!("{} holds no state for that instant", path.display()))?;
    let frame = koparka_record::frame::frame_at(&model, &rec.states, &impacts, index)?
        .with_context(|| format!("{} holds no state", path.display()))?;
    Ok((model, frame, impacts.first().map(|e| e.t_s)))
}

/// The instant `at` of a run of the scene at `path` with `overrides`, simulated up to the end
/// (nothing recorded), `extra` seeing every step.
pub fn simulate_to(path: &Path, overrides: &[Override], instant: &PictureTime, extra: &mut dyn Observer) -> Result<Moment> {
    let model = scene::load(path, overrides)?;
    if let PictureTime::Seconds(t) = instant
        && *t > model.sim.duration_s
    {
        anyhow::bail!(
            "--at {t} s is past the end of {}, which runs 0 to {} s: give a time in that range, or `impact`",
            path.display(),
            model.sim.duration_s
        );
    }
    let one = Picture { name: String::new(), at: *instant, camera: View::Side, width: 1, height: 1, wireframe: false };
    let mut shots = Snapshots::new(&model, vec![one]);
    sim::run(&model, &mut sim::Both(&mut shots, extra))?;
    let first = shots.first_impact_s;
    let m = shots.into_moments().pop().with_context(|| format!("{} recorded no state", path.display()))?;
    if matches!(instant, PictureTime::Impact) && m.impact.is_none() {
        anyhow::bail!("{} has no impact; give --at a time in seconds", path.display());
    }
    let frame = m.frame(&model)?;
    Ok((model, frame, first))
}
