"""koparka from Python: an excavator's boom, arm and bucket, driven by compliant hydraulic
cylinders, striking obstacles.

The same Rust code as the ``koparka`` command, with its results as Python values and numpy
arrays::

    import koparka

    scene = koparka.load_scene("scenes/krajewski2012_case_a.toml", set={"contact.restitution": 0.6})
    run = koparka.run(scene)
    run.summary["impacts"][0]["impulse_n_s"]        # the summary `koparka run --summary` writes
    run.states["bucket.phidot_rad_per_s"]           # a numpy array per `koparka export --csv` column
    koparka.render(run.scene, at="impact").save("case_a.png")

Long calls (``run``, ``render``, ``sweep``, reading a recording) release the GIL, so several
Python threads run at once, and stop on Ctrl-C with ``KeyboardInterrupt``, leaving files as the
command line would. See docs/python.md for the whole API.
"""

from __future__ import annotations

import json
import os
import tempfile
import warnings
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np


def _private_runtime_dir() -> None:
    # Mesa's software Vulkan driver warns on every device unless XDG_RUNTIME_DIR names a private
    # folder: give it one when the environment has none, as the command line does.
    if os.name != "posix" or os.environ.get("XDG_RUNTIME_DIR"):
        return
    user = os.environ.get("USER", "user")
    folder = os.path.join(tempfile.gettempdir(), f"koparka-runtime-{user}")
    try:
        os.makedirs(folder, exist_ok=True)
        os.chmod(folder, 0o700)
    except OSError:
        return
    os.environ["XDG_RUNTIME_DIR"] = folder


_private_runtime_dir()

from . import _koparka  # noqa: E402
from ._koparka import KoparkaError, SceneError  # noqa: E402

__all__ = [
    "KoparkaError",
    "SceneError",
    "ExpectationWarning",
    "Scene",
    "Run",
    "Recording",
    "Image",
    "SweepPlan",
    "SweepRun",
    "SweepResults",
    "load_scene",
    "run",
    "render",
    "sweep",
    "PHASES",
    "__version__",
]

__version__: str = _koparka.version()

PathLike = Union[str, "os.PathLike[str]"]
Overrides = Union[None, Mapping[str, Any], Iterable[str]]

#: The phases of a recorded state, as the CSV names them: an ordinary step, and the states just
#: before and just after an impact.
PHASES = ("step", "pre_impact", "post_impact", "?")

_PER_LINK = (
    "q_rad",
    "qd_rad_per_s",
    "a_rad",
    "ad_rad_per_s",
    "phi_rad",
    "phidot_rad_per_s",
    "cyl_length_m",
    "cyl_extension_m",
    "cyl_extension_rate_m_per_s",
    "cyl_force_n",
)


class ExpectationWarning(UserWarning):
    """A run or a sweep broke one of its expectations (``[[expect]]``); the command line exits
    with status 3 there."""


def _toml(value: Any) -> str:
    """A Python value as ``--set KEY=VALUE`` takes VALUE (TOML; a bare word is a string)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float, np.integer, np.floating)):
        x = float(value) if isinstance(value, (float, np.floating)) else int(value)
        if isinstance(x, float):
            if x != x:
                return "nan"
            if x in (float("inf"), float("-inf")):
                return "inf" if x > 0 else "-inf"
        return repr(x)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    raise TypeError(f"cannot give {value!r} to --set: use a number, a bool, a string or a list of them")


def _overrides(set: Overrides) -> List[str]:
    """``set=`` as ``--set`` arguments: a mapping of dotted keys to values, or ``KEY=VALUE`` strings."""
    if set is None:
        return []
    if isinstance(set, str):
        return [set]
    if isinstance(set, Mapping):
        return [f"{k}={_toml(v)}" for k, v in set.items()]
    return [str(s) for s in set]


def _path(p: PathLike) -> str:
    return os.fspath(p)


def _states(names: Sequence[str], arrays: Sequence[np.ndarray], links: Sequence[str]) -> Dict[str, np.ndarray]:
    """The CSV's columns as arrays, and the per-link ones again by link name
    (``bucket.phidot_rad_per_s`` beside ``phidot3_rad_per_s``)."""
    out: Dict[str, np.ndarray] = {}
    for name, a in zip(names, arrays):
        if name == "phase":
            a = np.asarray(PHASES)[a]
        out[name] = a
    for quantity in _PER_LINK:
        head, unit = _split(quantity)
        for i, link in enumerate(links, start=1):
            column = f"{head}{i}_{unit}"
            if column in out:
                out[f"{link}.{quantity}"] = out[column]
    return out


def _split(quantity: str) -> Tuple[str, str]:
    for unit in ("rad_per_s", "m_per_s", "rad", "m", "n"):
        if quantity.endswith("_" + unit):
            return quantity[: -len(unit) - 1], unit
    raise ValueError(quantity)


def _frame(states: Mapping[str, np.ndarray]) -> Any:
    import pandas as pd  # optional: `pip install koparka[pandas]`

    return pd.DataFrame({k: v for k, v in states.items() if "." not in k})


class Scene:
    """A scene file loaded and checked, with its overrides: what a run of it would run.

    Attributes: ``path``, ``overrides`` (the ``--set`` arguments), ``name`` (the file's stem),
    ``title``, ``links``, ``coordinates``, ``obstacles``, ``duration_s``, ``dt_s``,
    ``interval_s`` (the recording's interval, as the run records), ``pictures`` (their names),
    ``values`` (every value the file sets, overrides applied, by dotted key) and ``text``.
    """

    def __init__(self, path: PathLike, set: Overrides = None):
        self.path: str = _path(path)
        self.overrides: List[str] = _overrides(set)
        info = _koparka.scene_info(self.path, self.overrides)
        self.text: str = info["text"]
        self.name: str = info["name"]
        self.title: str = info["title"]
        self.links: List[str] = info["links"]
        self.coordinates: List[str] = info["coordinates"]
        self.obstacles: List[str] = info["obstacles"]
        self.duration_s: float = info["duration_s"]
        self.dt_s: float = info["dt_s"]
        self.interval_s: float = info["interval_s"]
        self.pictures: List[str] = info["pictures"]
        self.values: Dict[str, Any] = info["values"]

    def __repr__(self) -> str:
        return f"Scene({self.path!r}, set={self.overrides!r})  # {self.title}"


def load_scene(path: PathLike, set: Overrides = None) -> Scene:
    """Reads and checks the scene at ``path`` with the ``--set`` overrides ``set`` (a mapping
    ``{"contact.restitution": 0.6}`` or ``["contact.restitution=0.6"]``), as ``koparka check``
    does. A problem raises :class:`SceneError`."""
    return Scene(path, set)


class Image:
    """A picture as drawn: ``np.asarray(image)`` is ``uint8`` height × width × 3 (RGB);
    ``save(path)`` writes it as PNG; in Jupyter it shows inline."""

    def __init__(self, core: Any):
        self._core = core

    @property
    def width(self) -> int:
        return self._core.width

    @property
    def height(self) -> int:
        return self._core.height

    @property
    def size(self) -> Tuple[int, int]:
        """(width, height) in pixels."""
        return (self._core.width, self._core.height)

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        a = self._core.rgb()
        return a if dtype is None else a.astype(dtype)

    def to_numpy(self) -> np.ndarray:
        """The pixels, ``uint8`` height × width × 3."""
        return self._core.rgb()

    def png(self) -> bytes:
        """The picture as PNG bytes."""
        return self._core.png()

    def _repr_png_(self) -> bytes:
        return self._core.png()

    def save(self, path: PathLike) -> None:
        """Writes the picture to ``path`` as PNG (whole, renamed into place)."""
        self._core.save(_path(path))

    def __repr__(self) -> str:
        return f"<koparka.Image {self.width}×{self.height}>"


class Run:
    """A finished run.

    - ``summary``: the summary ``koparka run --summary`` writes, as a dict;
    - ``impacts``: the summary's impacts;
    - ``states``: a numpy array per column of ``koparka export --csv`` (the states the
      recording holds, at the scene's ``recording.interval_s``, the states just before and just
      after each impact included, whether or not the run was recorded), plus the per-link ones by
      link name (``states["bucket.phidot_rad_per_s"]``). Numbers are ``float64`` (NaN where the
      CSV's cell is empty), ``step`` and ``holds`` ``int64``, ``phase`` strings;
    - ``pictures``: the scene's pictures by name, when asked for (``pictures=True``);
    - ``recording``: the recording's path, when recorded;
    - ``broken``: the expectations it broke (one line each);
    - ``to_pandas()``: the states as a DataFrame.
    """

    def __init__(self, core: Any, scene: Union[Scene, Tuple[str, List[str]]], recording: Optional[str]):
        self._core = core
        self._scene = scene
        self.summary: Dict[str, Any] = json.loads(core.summary_json)
        self.impacts: List[Dict[str, Any]] = self.summary["impacts"]
        self.links: List[str] = list(core.links)
        self.states: Dict[str, np.ndarray] = _states(core.names, core.arrays, self.links)
        self.pictures: Dict[str, Image] = {name: Image(img) for name, img in core.pictures}
        self.recording: Optional[str] = recording
        self.broken: List[str] = list(core.broken)

    @property
    def scene(self) -> Scene:
        """The scene run, with its overrides."""
        if not isinstance(self._scene, Scene):
            path, overrides = self._scene
            self._scene = Scene(path, overrides)
        return self._scene

    def to_pandas(self) -> Any:
        """The states as a pandas DataFrame, one column per CSV column (needs pandas)."""
        return _frame(self.states)

    def __repr__(self) -> str:
        n = len(self.impacts)
        return f"<koparka.Run of {self.summary['scene']}: {n} impact{'s' if n != 1 else ''}, {len(self.states.get('t_s', []))} states>"


def run(
    scene: Union[Scene, PathLike],
    set: Overrides = None,
    record: Optional[PathLike] = None,
    pictures: bool = False,
    summary: Optional[PathLike] = None,
    progress: Optional[Callable[[float, float], Any]] = None,
) -> Run:
    """Runs a scene, exactly as ``koparka run`` does.

    ``scene`` is a :class:`Scene` or a scene file's path; ``set`` more overrides (after the
    Scene's own). ``record`` names the recording to write (none by default); ``pictures=True``
    draws the scene's pictures (saved beside the recording when there is one, as
    ``<scene-stem>-<name>.png``, and kept in ``Run.pictures``); ``summary`` names a file for the
    summary as JSON. ``progress(t_s, duration_s)`` is called every two-hundredth of the run.

    The GIL is released while it runs; Ctrl-C raises ``KeyboardInterrupt``, and a recording cut
    short is never renamed into place. A scene's problem raises :class:`SceneError`.
    """
    if isinstance(scene, Scene):
        if set is not None:
            scene = Scene(scene.path, scene.overrides + _overrides(set))
        path, overrides, text = scene.path, scene.overrides, scene.text
    else:
        # Read and checked once, by the run itself; its Scene is made when asked for.
        path, overrides, text = _path(scene), _overrides(set), None
    rec = None if record is None else _path(record)
    core = _koparka.run(
        path,
        overrides,
        text=text,
        record=rec,
        pictures=pictures,
        summary=None if summary is None else _path(summary),
        states=True,
        progress=progress,
    )
    if core.not_drawn:
        warnings.warn(f"the scene's pictures were not drawn: {core.not_drawn}", RuntimeWarning, stacklevel=2)
    for b in core.broken:
        warnings.warn(f"expectation broken: {b}", ExpectationWarning, stacklevel=2)
    return Run(core, scene if isinstance(scene, Scene) else (path, overrides), rec)


class Recording:
    """A recording (an ``.mcap`` file a run wrote) read back.

    - ``info()``: what ``koparka info`` says, as a dict (``text`` is its text);
    - ``states(t0=None, t1=None)``: the ``/state`` series from ``t0`` to ``t1`` as arrays, the
      columns of ``koparka export --csv`` (and by link name), streamed chunk by chunk without
      holding the whole file;
    - ``state_at(t)``: the last state at or before ``t``, through the chunk index;
    - ``impacts``: the recorded impacts, as the summary gives them;
    - ``scene_text``: the scene file attached, as it was read for the run.
    """

    def __init__(self, path: PathLike):
        self.path: str = _path(path)
        self._core = _koparka.RecordingCore(self.path)
        self._links: Optional[List[str]] = self._core.links

    def _link_names(self) -> List[str]:
        if self._links is None:
            self._links = [n for n in (self.info()["metadata"].get("links") or "").split(",") if n]
        return self._links

    def info(self) -> Dict[str, Any]:
        """Complete or not, damaged chunks, the outcome, the time range, topics, metadata."""
        return self._core.info()

    def states(self, t0: Optional[float] = None, t1: Optional[float] = None) -> Dict[str, np.ndarray]:
        """The states recorded from ``t0`` to ``t1`` (both included; ``None``: the run's ends)."""
        names, arrays, warning = self._core.states(t0, t1)
        if warning:
            warnings.warn(warning, RuntimeWarning, stacklevel=2)
        return _states(names, arrays, self._link_names())

    def to_pandas(self, t0: Optional[float] = None, t1: Optional[float] = None) -> Any:
        """:meth:`states` as a pandas DataFrame (needs pandas)."""
        return _frame(self.states(t0, t1))

    def state_at(self, t: float) -> Dict[str, Any]:
        """The last state at or before ``t`` s, by CSV column."""
        return self._core.state_at(float(t))

    @property
    def impacts(self) -> List[Dict[str, Any]]:
        return [json.loads(s) for s in self._core.impacts()]

    @property
    def scene_text(self) -> Optional[str]:
        s = self._core.scene()
        return None if s is None else s[1]

    @property
    def scene_name(self) -> Optional[str]:
        s = self._core.scene()
        return None if s is None else s[0]

    def __repr__(self) -> str:
        return f"Recording({self.path!r})"


def render(
    source: Union[Recording, Scene, Run, PathLike],
    at: Union[str, float] = "impact",
    camera: str = "side",
    size: Tuple[int, int] = (1280, 720),
    wireframe: bool = False,
    set: Overrides = None,
) -> Image:
    """Draws one instant, as ``koparka render`` does: of a recording (nothing simulated again),
    or of a scene simulated up to it (nothing recorded). ``at`` is ``"impact"`` (the state just
    after the first impact) or a time in seconds; ``camera`` is ``side``, ``contact``, ``orbit``
    or ``orbit:AZIMUTH_DEG,ELEVATION_DEG[,DISTANCE_M]``; ``size`` is (width, height)."""
    overrides: List[str] = []
    if isinstance(source, Run):
        source = source.recording if source.recording is not None else source.scene
    if isinstance(source, Recording):
        path = source.path
    elif isinstance(source, Scene):
        path, overrides = source.path, list(source.overrides)
    else:
        path = _path(source)
    overrides += _overrides(set)
    when = None if at == "impact" else float(at)
    w, h = size
    return Image(_koparka.render(path, overrides, at=when, camera=camera, width=int(w), height=int(h), wireframe=wireframe))


def _cell(column: str, cell: str) -> Any:
    if cell == "":
        return None
    if column == "run":
        return int(cell)
    if column == "error":
        return cell
    if cell in ("true", "false"):
        return cell == "true"
    try:
        return float(cell)
    except ValueError:
        return cell


class SweepResults(list):
    """A sweep's rows, one dict per run in run order (numbers as floats, empty cells as None);
    ``columns`` the results' columns, ``files`` the files written, ``to_pandas()``."""

    columns: List[str]
    files: List[str]

    def to_pandas(self) -> Any:
        import pandas as pd

        return pd.DataFrame(list(self), columns=self.columns)


def _rows(columns: Sequence[str], cells: Iterable[Sequence[str]]) -> List[Dict[str, Any]]:
    return [{c: _cell(c, v) for c, v in zip(columns, row)} for row in cells]


def sweep(
    path: PathLike,
    jobs: Optional[int] = None,
    shard: Optional[str] = None,
    out: Optional[PathLike] = None,
    shards: Optional[int] = None,
) -> SweepResults:
    """Runs the sweep file at ``path`` as ``koparka sweep`` does, on ``jobs`` threads (default:
    every core), all of it or one ``shard`` (``"I/N"`` or ``"env"``, with ``shards``). With
    ``out`` the same files are written there (results, maps, index, journal); without, they go
    to a temporary folder that is removed. Ctrl-C stops it cleanly (``KeyboardInterrupt``; the
    finished runs stay in ``out``'s journal, and the same call goes on from there)."""
    def go(folder: str) -> SweepResults:
        files, cells, broken = _koparka.sweep(_path(path), folder, jobs=jobs, shard=shard, shards=shards)
        header, body = cells[0], cells[1:]
        rows = SweepResults(_rows(header, body))
        rows.columns = list(header)
        rows.files = files if out is not None else []
        if broken:
            warnings.warn(broken, ExpectationWarning, stacklevel=3)
        return rows

    if out is not None:
        return go(_path(out))
    with tempfile.TemporaryDirectory(prefix="koparka-sweep-") as folder:
        return go(folder)


class SweepRun:
    """One run of a sweep: its number, its base scene's path and its overrides (the sweep's
    ``set``, then one per axis), as ``koparka sweep`` runs it: ``koparka.run(r.scene, set=r.overrides)``."""

    __slots__ = ("index", "scene", "overrides")

    def __init__(self, index: int, scene: str, overrides: List[str]):
        self.index = index
        self.scene = scene
        self.overrides = overrides

    def __iter__(self):
        return iter((self.index, self.scene, self.overrides))

    def __repr__(self) -> str:
        return f"SweepRun({self.index}, {self.scene!r}, {self.overrides!r})"


class SweepPlan:
    """A sweep file's plan and its results' own formatting, so that another engine (Dask, a
    job queue) runs its runs and writes the same bytes as ``koparka sweep``::

        plan = koparka.SweepPlan("sweeps/restitution.toml")
        rows = []
        for r in plan.runs:
            try:
                rows.append(plan.row(r.index, koparka.run(r.scene, set=r.overrides)))
            except koparka.KoparkaError as e:
                rows.append(plan.row(r.index, error=e))
        plan.write_csv("results.csv", rows)
    """

    def __init__(self, path: PathLike):
        self.path: str = _path(path)
        self._core = _koparka.SweepPlan(self.path)
        self.title: str = self._core.title
        self.record: str = self._core.record
        self.columns: List[str] = self._core.columns
        self.runs: List[SweepRun] = [SweepRun(i, s, o) for i, s, o in self._core.runs]

    def __len__(self) -> int:
        return len(self.runs)

    def __reduce__(self):
        # Pickled as its path (a Dask task, a process pool): read again where it lands.
        return (SweepPlan, (self.path,))

    def row(self, i: int, run: Optional[Run] = None, error: Union[None, str, BaseException] = None) -> List[str]:
        """Run ``i``'s cells as ``koparka sweep`` writes them: from its :class:`Run`, or from
        the error that stopped it (a :class:`SceneError` when it could not be set up)."""
        return self._core.row(i, run=None if run is None else run._core, error=None if error is None else str(error))

    def rows(self, cells: Iterable[Sequence[str]]) -> SweepResults:
        """Rows of cells as :func:`sweep` gives them: dicts in run order."""
        ordered = sorted(cells, key=lambda c: int(c[0]))
        r = SweepResults(_rows(self.columns, ordered))
        r.columns = list(self.columns)
        r.files = []
        return r

    def csv(self, rows: Iterable[Sequence[str]]) -> str:
        """``results.csv``'s text of these rows (put in run order)."""
        return self._core.csv([list(r) for r in rows])

    def write_csv(self, path: PathLike, rows: Iterable[Sequence[str]]) -> None:
        """Writes ``results.csv`` of these rows to ``path``: the bytes ``koparka sweep`` writes."""
        self._core.write_csv(_path(path), [list(r) for r in rows])

    def __repr__(self) -> str:
        return f"SweepPlan({self.path!r})  # {self.title}, {len(self.runs)} runs"
