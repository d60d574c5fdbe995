"""Type stubs of koparka's extension module (the Rust side); use the package ``koparka`` itself."""

from typing import Any, Callable, Dict, List, Optional, Tuple, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "KoparkaError",
    "SceneError",
    "Image",
    "RunCore",
    "RecordingCore",
    "SweepPlan",
    "scene_info",
    "run",
    "render",
    "sweep",
    "version",
]

class KoparkaError(Exception):
    """What koparka could not do: a recording it cannot read, an output it refuses, a run that failed."""

class SceneError(KoparkaError):
    """A scene that does not load; the message is the command line's."""

    file: str
    """The scene file named in the message."""
    line: Optional[int]
    """One-based line of the first problem in the file (None when it came from ``set=``)."""
    column: Optional[int]
    """One-based column of the first problem."""
    key: Optional[str]
    """The first problem's dotted key (``contact.restitution``), None for the file as a whole."""
    message: str
    """What is wrong with it and what would be valid."""
    set_by: Optional[str]
    """The ``KEY=VALUE`` override the key came from, if any."""
    problems: List[Dict[str, Any]]
    """Every problem: ``line``, ``column``, ``key``, ``message``, ``set_by``."""

@final
class Image:
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    def rgb(self) -> npt.NDArray[np.uint8]:
        """The pixels, uint8 height × width × 3."""
    def png(self) -> bytes:
        """The picture as PNG."""
    def save(self, path: str) -> None:
        """Writes it to ``path`` as PNG."""

@final
class RunCore:
    summary_json: str
    names: List[str]
    arrays: List[npt.NDArray[Any]]
    pictures: List[Tuple[str, Image]]
    broken: List[str]
    links: List[str]
    not_drawn: Optional[str]

@final
class RecordingCore:
    links: Optional[List[str]]
    def __new__(cls, path: str) -> "RecordingCore": ...
    def info(self) -> Dict[str, Any]: ...
    def states(
        self, t0: Optional[float] = None, t1: Optional[float] = None
    ) -> Tuple[List[str], List[npt.NDArray[Any]], Optional[str]]: ...
    def state_at(self, t: float) -> Dict[str, Any]: ...
    def impacts(self) -> List[str]: ...
    def scene(self) -> Optional[Tuple[str, str]]: ...

@final
class SweepPlan:
    path: str
    title: str
    record: str
    runs: List[Tuple[int, str, List[str]]]
    columns: List[str]
    def __new__(cls, path: str) -> "SweepPlan": ...
    def row(self, i: int, run: Optional[RunCore] = None, error: Optional[str] = None) -> List[str]: ...
    def csv(self, rows: List[List[str]]) -> str: ...
    def write_csv(self, path: str, rows: List[List[str]]) -> None: ...
    def __len__(self) -> int: ...

def version() -> str: ...
def scene_info(path: str, overrides: List[str]) -> Dict[str, Any]: ...
def run(
    scene: str,
    overrides: List[str],
    text: Optional[str] = None,
    record: Optional[str] = None,
    pictures: bool = False,
    summary: Optional[str] = None,
    states: bool = True,
    progress: Optional[Callable[[float, float], Any]] = None,
) -> RunCore: ...
def render(
    input: str,
    overrides: List[str],
    at: Optional[float] = None,
    camera: str = ...,
    width: int = 1280,
    height: int = 720,
    wireframe: bool = False,
) -> Image: ...
def sweep(
    path: str, out: str, jobs: Optional[int] = None, shard: Optional[str] = None, shards: Optional[int] = None
) -> Tuple[List[str], List[List[str]], Optional[str]]: ...
