//! `koparka._koparka`: the Python package's extension, over the same library crates as the
//! command line. Every long call releases the GIL, so that several Python threads run at once,
//! and checks for Ctrl-C as it goes (`KeyboardInterrupt`), leaving files as the command line
//! would. The Python package (`koparka/__init__.py`) wraps it in Pythonic types.

use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use numpy::{PyArray1, PyArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};

use koparka_model::{PictureTime, View};
use koparka_record::export::{Cell, Column, Columns};
use koparka_record::{self as record, Recording};
use koparka_render::run as runs;
use koparka_scene::summary::{ImpactSummary, Summary};
use koparka_scene::{Override, SceneError as RustSceneError};
use koparka_sim::{Observer, Sample};

create_exception!(
    _koparka,
    KoparkaError,
    PyException,
    "What koparka could not do: a recording it cannot read, an output it refuses, a run that failed."
);
create_exception!(
    _koparka,
    SceneError,
    KoparkaError,
    "A scene that does not load: `.file`, `.line`, `.column`, `.key` and `.message` of its first problem, every one in `.problems`."
);

/// How often, in wall time, a long call takes the GIL back for a moment to see whether Ctrl-C was pressed.
const CHECK_EVERY: Duration = Duration::from_millis(20);

/// A Python exception raised inside a run (Ctrl-C's `KeyboardInterrupt`, or the progress
/// callback's own), carried out of the run by unwinding, which leaves files as a killed run does
/// (no temporary renamed into place).
struct Interrupted(PyErr);

/// The observer that watches a run for Python: Ctrl-C, and the progress callback.
struct Watch {
    duration_s: f64,
    every_s: f64,
    next_s: f64,
    last: Instant,
    progress: Option<Py<PyAny>>,
    progress_every_s: f64,
    next_progress_s: f64,
}

impl Watch {
    fn new(duration_s: f64, progress: Option<Py<PyAny>>) -> Self {
        Self {
            duration_s,
            // The run's simulated time in thousandths: a check costs a clock read, and the GIL
            // only every CHECK_EVERY.
            every_s: duration_s / 1000.0,
            next_s: 0.0,
            last: Instant::now(),
            progress,
            progress_every_s: duration_s / 200.0,
            next_progress_s: 0.0,
        }
    }
}

impl Observer for Watch {
    fn wants(&self, t_s: f64) -> bool {
        t_s >= self.next_s
    }

    fn sample(&mut self, s: &Sample) {
        if s.t_s < self.next_s {
            return;
        }
        self.next_s = s.t_s + self.every_s;
        let report = self.progress.is_some() && s.t_s >= self.next_progress_s;
        if !report && self.last.elapsed() < CHECK_EVERY {
            return;
        }
        self.last = Instant::now();
        if report {
            self.next_progress_s = s.t_s + self.progress_every_s;
        }
        let (t, duration) = (s.t_s, self.duration_s);
        let progress = &self.progress;
        let checked = Python::attach(|py| -> PyResult<()> {
            py.check_signals()?;
            if let (true, Some(cb)) = (report, progress) {
                cb.call1(py, (t, duration))?;
            }
            Ok(())
        });
        if let Err(e) = checked {
            // Without the panic hook: this is no bug, and prints nothing.
            std::panic::resume_unwind(Box::new(Interrupted(e)));
        }
    }
}

/// Runs `f` and turns an [`Interrupted`] unwinding out of it back into its Python exception;
/// any other panic goes on (PyO3 raises it as `PanicException`).
fn interruptible<T>(f: impl FnOnce() -> T) -> Result<T, PyErr> {
    match std::panic::catch_unwind(AssertUnwindSafe(f)) {
        Ok(v) => Ok(v),
        Err(payload) => match payload.downcast::<Interrupted>() {
            Ok(i) => Err(i.0),
            Err(other) => std::panic::resume_unwind(other),
        },
    }
}

/// The message the command line prints for `e`, less its `error: `: the error, then each cause
/// not already part of it.
fn message(e: &anyhow::Error) -> String {
    let mut said = e.to_string();
    let mut text = said.clone();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !said.contains(&c) {
            text.push_str(&format!("\n  caused by: {c}"));
            said.push_str(&c);
        }
    }
    text
}

/// A problem's line, column, key, message and the override it came from.
type ProblemCells = (Option<usize>, Option<usize>, String, String, Option<String>);

/// Columns' names, their arrays, and the file's warning.
type Arrays = (Vec<String>, Vec<Py<PyAny>>, Option<String>);

/// The files a sweep wrote, its CSV's rows of cells (the header first), and its broken expectations.
type Swept = (Vec<String>, Vec<Vec<String>>, Option<String>);

/// A scene's problem as Python sees it.
fn scene_error(py: Python<'_>, text: String, e: &RustSceneError, scene: &Path) -> PyErr {
    let err = SceneError::new_err(text);
    let value = err.value(py);
    let (file, problems): (String, Vec<ProblemCells>) = match e {
        RustSceneError::Invalid { file, problems } => (
            file.clone(),
            problems
                .iter()
                .map(|p| (p.line_col.map(|l| l.0), p.line_col.map(|l| l.1), p.key.clone(), p.message.clone(), p.set_by.clone()))
                .collect(),
        ),
        RustSceneError::Read { path, source } => (path.display().to_string(), vec![(None, None, String::new(), source.to_string(), None)]),
        RustSceneError::Override { arg, message } => (
            scene.display().to_string(),
            vec![(None, None, koparka_scene::override_key(arg).to_string(), message.clone(), Some(arg.clone()))],
        ),
    };
    let set = || -> PyResult<()> {
        value.setattr("file", &file)?;
        let first = problems.first();
        value.setattr("line", first.and_then(|p| p.0))?;
        value.setattr("column", first.and_then(|p| p.1))?;
        value.setattr("key", first.map(|p| p.2.clone()).filter(|k| !k.is_empty()))?;
        value.setattr("message", first.map_or_else(String::new, |p| p.3.clone()))?;
        value.setattr("set_by", first.and_then(|p| p.4.clone()))?;
        let list = PyList::empty(py);
        for (line, column, key, message, set_by) in &problems {
            let d = PyDict::new(py);
            d.set_item("line", line)?;
            d.set_item("column", column)?;
            d.set_item("key", Some(key).filter(|k| !k.is_empty()))?;
            d.set_item("message", message)?;
            d.set_item("set_by", set_by)?;
            list.append(d)?;
        }
        value.setattr("problems", list)
    };
    match set() {
        Ok(()) => err,
        Err(e) => e,
    }
}

/// `e` as a Python exception: [`SceneError`] when a scene's problem is behind it, else [`KoparkaError`].
fn to_py(py: Python<'_>, e: anyhow::Error, scene: &Path) -> PyErr {
    let text = message(&e);
    if let Some(s) = e.chain().find_map(|c| c.downcast_ref::<RustSceneError>()) {
        return scene_error(py, text, s, scene);
    }
    KoparkaError::new_err(text)
}

/// `--set` arguments read as the command line reads them.
fn overrides(py: Python<'_>, args: &[String], scene: &Path) -> PyResult<Vec<Override>> {
    args.iter()
        .map(|a| {
            a.parse::<Override>().map_err(|message| {
                let e = RustSceneError::Override { arg: a.clone(), message: message.clone() };
                scene_error(py, format!("--set {a}: {message}"), &e, scene)
            })
        })
        .collect()
}

/// A TOML value as Python's.
fn toml_value(py: Python<'_>, v: &toml::Value) -> PyResult<Py<PyAny>> {
    Ok(match v {
        toml::Value::String(s) => s.into_pyobject(py)?.into_any().unbind(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any().unbind(),
        toml::Value::Float(f) => f.into_pyobject(py)?.into_any().unbind(),
        toml::Value::Boolean(b) => b.into_pyobject(py)?.to_owned().into_any().unbind(),
        toml::Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any().unbind(),
        toml::Value::Array(a) => {
            let list = PyList::empty(py);
            for x in a {
                list.append(toml_value(py, x)?)?;
            }
            list.into_any().unbind()
        }
        toml::Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, toml_value(py, x)?)?;
            }
            d.into_any().unbind()
        }
    })
}

/// Columns as numpy arrays, without copying their values: the names, and per name its array
/// (`float64`, `int64` for counts, `uint8` for the phase's number).
fn arrays(py: Python<'_>, (names, values): (Vec<String>, Vec<Column>)) -> PyResult<(Vec<String>, Vec<Py<PyAny>>)> {
    let mut out = Vec::with_capacity(values.len());
    for v in values {
        out.push(match v {
            Column::Number(v) => PyArray1::from_vec(py, v).into_any().unbind(),
            Column::Whole(v) => PyArray1::from_vec(py, v.into_iter().map(|k| k as i64).collect::<Vec<i64>>()).into_any().unbind(),
            Column::Phase(v) => PyArray1::from_vec(py, v).into_any().unbind(),
        });
    }
    Ok((names, out))
}

/// What `load_scene` gives: title, name, links, duration, step, interval, the resolved values.
#[pyfunction]
#[pyo3(signature = (path, overrides))]
fn scene_info<'py>(py: Python<'py>, path: PathBuf, overrides: Vec<String>) -> PyResult<Bound<'py, PyDict>> {
    let set = self::overrides(py, &overrides, &path)?;
    let loaded = py.detach(|| -> anyhow::Result<_> {
        let text = koparka_scene::read(&path)?;
        let source = koparka_scene::Source::file(&text, &path);
        let parsed = koparka_scene::Parsed::new(&source)?;
        let model = parsed.model(&set)?;
        let values = parsed.resolved(&set)?;
        Ok((text.clone(), model, values))
    });
    let (text, model, values) = loaded.map_err(|e| to_py(py, e, &path))?;
    let d = PyDict::new(py);
    d.set_item("text", text)?;
    d.set_item("name", &model.name)?;
    d.set_item("title", &model.title)?;
    d.set_item("links", model.machine.links.iter().map(|l| l.name.clone()).collect::<Vec<_>>())?;
    d.set_item("coordinates", model.machine.coordinate_names())?;
    d.set_item("obstacles", model.obstacles.iter().map(|o| o.name.clone()).collect::<Vec<_>>())?;
    d.set_item("duration_s", model.sim.duration_s)?;
    d.set_item("dt_s", model.sim.dt_s)?;
    d.set_item("interval_s", model.output_interval_s())?;
    d.set_item("pictures", model.pictures.iter().map(|p| p.name.clone()).collect::<Vec<_>>())?;
    let v = PyDict::new(py);
    for (k, x) in &values {
        v.set_item(k, toml_value(py, x)?)?;
    }
    d.set_item("values", v)?;
    Ok(d)
}

/// A picture: RGBA as drawn, handed to numpy as RGB.
#[pyclass(frozen, module = "koparka._koparka")]
struct Image {
    img: image::RgbaImage,
}

#[pymethods]
impl Image {
    /// Width in pixels.
    #[getter]
    fn width(&self) -> u32 {
        self.img.width()
    }

    /// Height in pixels.
    #[getter]
    fn height(&self) -> u32 {
        self.img.height()
    }

    /// The pixels as a numpy array of `uint8`, height × width × 3 (RGB).
    fn rgb<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (w, h) = (self.img.width() as usize, self.img.height() as usize);
        let rgb: Vec<u8> = self.img.pixels().flat_map(|p| [p.0[0], p.0[1], p.0[2]]).collect();
        Ok(PyArray1::from_vec(py, rgb).reshape([h, w, 3])?.into_any())
    }

    /// The picture as PNG, as `koparka render` writes it.
    fn png<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let bytes = record::output::encode_png(&self.img).map_err(|e| KoparkaError::new_err(e.to_string()))?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// Writes the picture to `path` as PNG, whole and renamed into place as every output is.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| record::output::save_png(&self.img, &path, &[])).map_err(|e| KoparkaError::new_err(e.to_string()))
    }
}

/// A finished run: its summary (the one `koparka run --summary` writes), its states as arrays,
/// its pictures.
#[pyclass(frozen, module = "koparka._koparka")]
struct RunCore {
    summary: Summary,
    #[pyo3(get)]
    summary_json: String,
    #[pyo3(get)]
    names: Vec<String>,
    #[pyo3(get)]
    arrays: Vec<Py<PyAny>>,
    #[pyo3(get)]
    pictures: Vec<(String, Py<Image>)>,
    #[pyo3(get)]
    broken: Vec<String>,
    #[pyo3(get)]
    links: Vec<String>,
    #[pyo3(get)]
    not_drawn: Option<String>,
}

/// Runs a scene as `koparka run` does (recording it only when `record` names a file, drawing its
/// pictures only when asked), its states kept as the recording's `/state` series.
#[pyfunction]
#[pyo3(signature = (scene, overrides, text=None, record=None, pictures=false, summary=None, states=true, progress=None))]
#[allow(clippy::too_many_arguments)]
fn run(
    py: Python<'_>,
    scene: PathBuf,
    overrides: Vec<String>,
    text: Option<String>,
    record: Option<PathBuf>,
    pictures: bool,
    summary: Option<PathBuf>,
    states: bool,
    progress: Option<Py<PyAny>>,
) -> PyResult<RunCore> {
    let set = self::overrides(py, &overrides, &scene)?;
    let outcome = py.detach(|| {
        interruptible(|| -> anyhow::Result<_> {
            let request = runs::Request { scene: &scene, scene_text: text, overrides: &set, record, pictures, summary };
            let prepared = runs::prepare(request)?;
            let not_drawn = prepared.not_drawn.clone();
            let mut watch = Watch::new(prepared.model.sim.duration_s, progress);
            let model = &prepared.model;
            // The states at the interval, the last, and a few events' (each impact adds two).
            let rows = (model.sim.duration_s / model.output_interval_s()).ceil() as usize + 8;
            let mut columns = Columns::with_rows(Some(model.machine.links.len()), rows);
            let mut each = |s: &koparka_sim::StateRecord| columns.push(s);
            let done = prepared.run(&mut watch, if states { Some(&mut each) } else { None })?;
            done.write_summary()?;
            Ok((done, columns.into_columns(), not_drawn))
        })
    })?;
    let (done, columns, not_drawn) = outcome.map_err(|e| to_py(py, e, &scene))?;
    let (names, arrays) = arrays(py, columns)?;
    let pictures = done.pictures.into_iter().map(|(n, img)| Ok((n, Py::new(py, Image { img })?))).collect::<PyResult<Vec<_>>>()?;
    Ok(RunCore {
        summary_json: done.summary.to_json(),
        links: done.summary.links.clone(),
        summary: done.summary,
        names,
        arrays,
        pictures,
        broken: done.broken.iter().map(|b| format!("{}: {b}", scene.display())).collect(),
        not_drawn,
    })
}

/// An impact as the summary's JSON gives it.
fn impact_json(obstacle: &str, e: &koparka_sim::ImpactEvent) -> String {
    let s = ImpactSummary { obstacle: obstacle.to_string(), event: e.clone(), phidot_jump_rad_per_s: e.phidot_jump() };
    serde_json::to_string(&s).unwrap_or_else(|_| "{}".into())
}

/// A recording read back: its scene, metadata and events, its states streamed.
#[pyclass(frozen, module = "koparka._koparka")]
struct RecordingCore {
    path: PathBuf,
    /// The links' names the columns are for, as `koparka export` finds them.
    #[pyo3(get)]
    links: Option<Vec<String>>,
    /// Every record read and checked, no state kept: made on first use.
    survey: OnceLock<Recording>,
}

impl RecordingCore {
    fn survey(&self, py: Python<'_>) -> PyResult<&Recording> {
        if let Some(r) = self.survey.get() {
            return Ok(r);
        }
        let r = py.detach(|| Recording::survey(&self.path)).map_err(|e| KoparkaError::new_err(e.to_string()))?;
        Ok(self.survey.get_or_init(|| r))
    }
}

#[pymethods]
impl RecordingCore {
    #[new]
    fn new(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let links = py.detach(|| record::export::links(&path));
        let core = Self { path, links, survey: OnceLock::new() };
        if core.links.is_none() {
            // Cut short or not a recording: reading it says which.
            core.survey(py)?;
        }
        Ok(core)
    }

    /// `koparka info`'s facts, as a dict.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let rec = self.survey(py)?;
        let d = PyDict::new(py);
        d.set_item("path", rec.path.display().to_string())?;
        d.set_item("complete", rec.complete)?;
        d.set_item("warning", rec.warning.clone())?;
        d.set_item("damaged", rec.damaged.clone())?;
        d.set_item("title", rec.run_metadata("title"))?;
        d.set_item("outcome", rec.metadata.get(record::METADATA_OUTCOME).and_then(|m| m.get("outcome")))?;
        d.set_item("time_range_s", rec.time_range_ns.map(|(a, b)| (a as f64 * 1e-9, b as f64 * 1e-9)))?;
        d.set_item("scene", rec.scene().map(|(n, _)| n.to_string()))?;
        d.set_item("states", rec.state_count)?;
        let topics = PyDict::new(py);
        for c in rec.channels.values() {
            topics.set_item(&c.topic, (c.schema.clone(), c.messages))?;
        }
        d.set_item("topics", topics)?;
        d.set_item("impacts", rec.events.iter().filter(|e| e.impact().is_some()).count())?;
        d.set_item("metadata", rec.metadata.get(record::METADATA_RUN).cloned().unwrap_or_default())?;
        d.set_item("overrides", rec.overrides())?;
        d.set_item("text", record::describe(rec))?;
        Ok(d)
    }

    /// The `/state` series from `t0` to `t1` (each included, `None` for the run's ends), streamed
    /// chunk by chunk as `koparka export` reads it; and the file's warning, if it is cut short.
    #[pyo3(signature = (t0=None, t1=None))]
    fn states(&self, py: Python<'_>, t0: Option<f64>, t1: Option<f64>) -> PyResult<Arrays> {
        let links = self.links.as_ref().map(Vec::len);
        let path = &self.path;
        let read = py.detach(|| {
            interruptible(|| {
                // Room for every state the file can hold (a state takes 300 bytes or more of it),
                // so that nothing is copied as the rows come; untouched room costs no memory.
                let most = std::fs::metadata(path).map_or(0, |m| m.len() / 300) as usize;
                let mut columns = Columns::with_rows(links, most);
                let (lo, hi) = (t0.unwrap_or(f64::NEG_INFINITY), t1.unwrap_or(f64::INFINITY));
                let mut last = Instant::now();
                let mut seen = 0u32;
                let mut stopped_early = false;
                let rec = Recording::stream_states(path, &mut |s| {
                    // The clock read every 256 states, the GIL taken every CHECK_EVERY.
                    seen = seen.wrapping_add(1);
                    if seen.is_multiple_of(256) && last.elapsed() >= CHECK_EVERY {
                        last = Instant::now();
                        if let Err(e) = Python::attach(|py| py.check_signals()) {
                            std::panic::resume_unwind(Box::new(Interrupted(e)));
                        }
                    }
                    if s.t_s > hi {
                        stopped_early = true;
                        return false;
                    }
                    if s.t_s >= lo {
                        columns.push(s);
                    }
                    true
                });
                rec.map(|r| (columns.into_columns(), if stopped_early { None } else { r.warning }))
            })
        })?;
        let (columns, warning) = read.map_err(|e| KoparkaError::new_err(e.to_string()))?;
        let (names, arrays) = arrays(py, columns)?;
        Ok((names, arrays, warning))
    }

    /// The last state at or before `t`, found through the chunk index: its cells by column.
    fn state_at<'py>(&self, py: Python<'py>, t: f64) -> PyResult<Bound<'py, PyDict>> {
        let s = py.detach(|| record::seek_state(&self.path, t)).map_err(|e| KoparkaError::new_err(e.to_string()))?;
        let n = self.links.as_ref().map_or(s.q_rad.len(), Vec::len);
        let names = record::export::header(n);
        let d = PyDict::new(py);
        let mut i = 0;
        let mut failed = None;
        record::export::cells(&s, n, |c| {
            let r = match c {
                Cell::Number(x) => d.set_item(&names[i], x),
                Cell::Whole(k) => d.set_item(&names[i], k),
                Cell::Text(t) => d.set_item(&names[i], t),
                Cell::Empty => d.set_item(&names[i], f64::NAN),
            };
            if let Err(e) = r {
                failed.get_or_insert(e);
            }
            i += 1;
        });
        match failed {
            Some(e) => Err(e),
            None => Ok(d),
        }
    }

    /// Every recorded impact as the summary's JSON gives it, one JSON object each.
    fn impacts(&self, py: Python<'_>) -> PyResult<Vec<String>> {
        let rec = self.survey(py)?;
        Ok(rec
            .events
            .iter()
            .filter_map(|e| match e {
                koparka_sim::RecordedEvent::Impact { obstacle, event } => Some(impact_json(obstacle, event)),
                _ => None,
            })
            .collect())
    }

    /// The scene file attached, exactly as read when the run was made, and its name.
    fn scene(&self, py: Python<'_>) -> PyResult<Option<(String, String)>> {
        let preview = py.detach(|| record::preview(&self.path).ok());
        let found = |r: &Recording| r.scene().map(|(n, t)| (n.to_string(), t.to_string()));
        match preview.as_ref().and_then(found) {
            Some(s) => Ok(Some(s)),
            None => Ok(found(self.survey(py)?)),
        }
    }
}

/// Draws one instant of a recording, or of a scene simulated up to it, as `koparka render` does.
#[pyfunction]
#[pyo3(signature = (input, overrides, at=None, camera="side".to_string(), width=1280, height=720, wireframe=false))]
#[allow(clippy::too_many_arguments)]
fn render(
    py: Python<'_>,
    input: PathBuf,
    overrides: Vec<String>,
    at: Option<f64>,
    camera: String,
    width: u32,
    height: u32,
    wireframe: bool,
) -> PyResult<Image> {
    let view: View = camera.parse().map_err(|e: String| KoparkaError::new_err(format!("camera {camera:?}: {e}")))?;
    if !(1..=koparka_render::MAX_SIDE).contains(&width) || !(1..=koparka_render::MAX_SIDE).contains(&height) {
        return Err(KoparkaError::new_err(format!("size {width}×{height}: a side is 1 to {} pixels", koparka_render::MAX_SIDE)));
    }
    let instant = match at {
        None => PictureTime::Impact,
        Some(t) if t.is_finite() && t >= 0.0 => PictureTime::Seconds(t),
        Some(t) => return Err(KoparkaError::new_err(format!("at={t}: give \"impact\" or a time in seconds (≥ 0)"))),
    };
    let set = self::overrides(py, &overrides, &input)?;
    let mut warnings = Vec::new();
    let drawn = py.detach(|| {
        interruptible(|| -> anyhow::Result<image::RgbaImage> {
            let is_scene = input.extension().is_some_and(|e| e == "toml");
            let (model, frame, first) = if is_scene {
                let duration = koparka_scene::load(&input, &set).map(|m| m.sim.duration_s).unwrap_or(1.0);
                runs::simulate_to(&input, &set, &instant, &mut Watch::new(duration, None))?
            } else {
                runs::recorded_at(&input, &instant, &mut |w| warnings.push(w.to_string()))?
            };
            let mut renderer = koparka_render::Renderer::new()?;
            let layers = koparka_render::meshes::Layers { wireframe, ..Default::default() };
            Ok(renderer.picture_with(&model, &frame, view, first, (width, height), &layers)?)
        })
    })?;
    for w in warnings {
        let warn = py.import("warnings")?;
        warn.call_method1("warn", (w,))?;
    }
    let img = drawn.map_err(|e| to_py(py, e, &input))?;
    Ok(Image { img })
}

/// Runs a sweep as `koparka sweep` does into `out`: its files written, Ctrl-C a clean stop
/// (the runs under way finish, the journal keeps the finished rows). Gives the files written, the
/// CSV's rows of cells (the header first), and the broken expectations' message, if any.
#[pyfunction]
#[pyo3(signature = (path, out, jobs=None, shard=None, shards=None))]
fn sweep(
    py: Python<'_>,
    path: PathBuf,
    out: PathBuf,
    jobs: Option<usize>,
    shard: Option<String>,
    shards: Option<usize>,
) -> PyResult<Swept> {
    let shard = match shard {
        Some(arg) => {
            Some(koparka_sweep::Shard::parse(&arg, shards, &|k| std::env::var(k).ok()).map_err(|e| KoparkaError::new_err(message(&e)))?)
        }
        None => None,
    };
    let jobs = jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
    let csv = out.join(shard.map_or_else(|| "results.csv".to_string(), |s| format!("results-{}-of-{}.csv", s.index, s.count)));
    let options = koparka_sweep::Options { out, jobs, shard };
    let mut interrupt = None;
    let result = py.detach(|| {
        koparka_sweep::clear_stop();
        std::thread::scope(|scope| {
            let handle = scope.spawn(|| koparka_sweep::run(&path, &options));
            while !handle.is_finished() {
                std::thread::sleep(Duration::from_millis(20));
                if interrupt.is_none()
                    && let Err(e) = Python::attach(|py| py.check_signals())
                {
                    interrupt = Some(e);
                    koparka_sweep::stop();
                }
            }
            handle.join().unwrap_or_else(|p| std::panic::resume_unwind(p))
        })
    });
    koparka_sweep::clear_stop();
    if let Some(e) = interrupt {
        return Err(e);
    }
    let broken = match result {
        Ok(_) => None,
        Err(e) if e.downcast_ref::<koparka_scene::summary::expect::BrokenExpectations>().is_some() => Some(message(&e)),
        Err(e) => return Err(to_py(py, e, &path)),
    };
    let text = std::fs::read_to_string(&csv).map_err(|e| KoparkaError::new_err(format!("reading {}: {e}", csv.display())))?;
    Ok((vec![csv.display().to_string()], koparka_sweep::results::read_csv(&text), broken))
}

/// A sweep's plan: its runs, and its results' own formatting, for other engines to run its runs
/// and write the same bytes as `koparka sweep`.
#[pyclass(frozen, module = "koparka._koparka")]
struct SweepPlan {
    plan: koparka_sweep::Plan,
}

#[pymethods]
impl SweepPlan {
    #[new]
    fn new(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let plan = py.detach(|| koparka_sweep::Plan::load(&path)).map_err(|e| to_py(py, e.into(), &path))?;
        Ok(Self { plan })
    }

    /// The sweep file's path, as given.
    #[getter]
    fn path(&self) -> String {
        self.plan.path.display().to_string()
    }

    /// Its title.
    #[getter]
    fn title(&self) -> String {
        self.plan.title.clone()
    }

    /// What each run records (`none`, `summary` or `full`).
    #[getter]
    fn record(&self) -> String {
        match self.plan.record {
            koparka_sweep::Record::None => "none",
            koparka_sweep::Record::Summary => "summary",
            koparka_sweep::Record::Full => "full",
        }
        .to_string()
    }

    /// Every run: its number, its base scene's path and its `--set` overrides in order (the
    /// sweep's `set`, then one per axis).
    #[getter]
    fn runs(&self) -> Vec<(usize, String, Vec<String>)> {
        (0..self.plan.runs)
            .map(|i| {
                let p = self.plan.point(i);
                let scene = &self.plan.scenes[self.plan.scene_of(&p)];
                (i, scene.path.display().to_string(), self.plan.overrides(&p).into_iter().map(|o| o.arg).collect())
            })
            .collect()
    }

    /// The results' columns.
    #[getter]
    fn columns(&self) -> Vec<String> {
        koparka_sweep::results::columns(&self.plan)
    }

    /// Run `i`'s cells, formatted as `koparka sweep` formats them: from its run, or from the
    /// message of the error that stopped it.
    #[pyo3(signature = (i, run=None, error=None))]
    fn row(&self, i: usize, run: Option<PyRef<'_, RunCore>>, error: Option<String>) -> PyResult<Vec<String>> {
        if i >= self.plan.runs {
            return Err(KoparkaError::new_err(format!("run {i}: the sweep has runs 0 to {}", self.plan.runs.saturating_sub(1))));
        }
        let outcome = match (run, error) {
            (Some(r), None) => Ok(r.summary.clone()),
            (None, Some(e)) => Err(e.replace('\n', "; ")),
            _ => return Err(KoparkaError::new_err("give the run, or the message of the error that stopped it")),
        };
        Ok(koparka_sweep::results::cells(&self.plan, i, &outcome))
    }

    /// `results.csv`'s text (RFC 4180, CRLF) of these rows of cells, put in run order.
    fn csv(&self, rows: Vec<Vec<String>>) -> PyResult<String> {
        let mut rows = rows
            .into_iter()
            .map(|cells| {
                let run = cells
                    .first()
                    .and_then(|c| c.parse().ok())
                    .ok_or_else(|| KoparkaError::new_err("a row starts with its run's number"))?;
                Ok(koparka_sweep::results::Row { run, cells, broken: Vec::new() })
            })
            .collect::<PyResult<Vec<_>>>()?;
        rows.sort_by_key(|r| r.run);
        Ok(koparka_sweep::results::csv(&koparka_sweep::results::columns(&self.plan), &rows))
    }

    /// Writes [`SweepPlan::csv`] to `path`, whole and renamed into place, never over the sweep's inputs.
    fn write_csv(&self, py: Python<'_>, path: PathBuf, rows: Vec<Vec<String>>) -> PyResult<()> {
        let text = self.csv(rows)?;
        let inputs: Vec<&Path> =
            std::iter::once(self.plan.path.as_path()).chain(self.plan.scenes.iter().map(|s| s.path.as_path())).collect();
        py.detach(|| record::output::write_file(&path, &inputs, text.as_bytes()))
            .map(drop)
            .map_err(|e| KoparkaError::new_err(e.to_string()))
    }

    fn __len__(&self) -> usize {
        self.plan.runs
    }
}

/// The version of the library crates this extension was built from.
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

#[pymodule]
fn _koparka(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("KoparkaError", m.py().get_type::<KoparkaError>())?;
    m.add("SceneError", m.py().get_type::<SceneError>())?;
    m.add_class::<Image>()?;
    m.add_class::<RunCore>()?;
    m.add_class::<RecordingCore>()?;
    m.add_class::<SweepPlan>()?;
    m.add_function(wrap_pyfunction!(scene_info, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(render, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    Ok(())
}
