"""Shared fixtures: the repository's folders and the `koparka` binary the answers are checked against."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCENES = sorted((ROOT / "scenes").glob("*.toml"))


def _binary() -> Path:
    given = os.environ.get("KOPARKA_BIN")
    if given:
        return Path(given)
    for profile in ("debug", "release"):
        p = ROOT / "target" / profile / "koparka"
        if p.exists():
            return p
    found = shutil.which("koparka")
    if found:
        return Path(found)
    pytest.exit("no koparka binary: build it with `cargo build` or give KOPARKA_BIN", returncode=1)


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def koparka_bin() -> Path:
    return _binary()


@pytest.fixture(scope="session")
def cli(koparka_bin):
    """Runs the command line in the repository's folder; gives the finished process."""

    def go(*args, check=True):
        return subprocess.run([str(koparka_bin), *map(str, args)], cwd=ROOT, capture_output=True, text=True, check=check)

    return go
