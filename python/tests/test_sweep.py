"""Sweeps from Python: koparka.sweep, SweepPlan, and the Dask example, each against `koparka sweep`'s bytes."""

import subprocess
import sys

import pytest

import koparka

from conftest import ROOT

RESTITUTION = "sweeps/restitution.toml"


@pytest.fixture(scope="module")
def cli_results(tmp_path_factory, koparka_bin):
    out = tmp_path_factory.mktemp("cli")
    subprocess.run([str(koparka_bin), "sweep", RESTITUTION, "--out", str(out), "--jobs", "2"], cwd=ROOT, check=True, capture_output=True)
    return out


def test_sweep_writes_the_same_files_and_gives_its_rows(cli_results, tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)
    rows = koparka.sweep(RESTITUTION, jobs=2, out=tmp_path)
    assert (tmp_path / "results.csv").read_bytes() == (cli_results / "results.csv").read_bytes()
    assert (tmp_path / "results.json").read_bytes() == (cli_results / "results.json").read_bytes()
    assert len(rows) == 33 and rows[0]["run"] == 0 and rows[0]["struck"] is True
    assert rows.columns[:2] == ["run", "scene"] or rows.columns[0] == "run"
    frame = rows.to_pandas()
    assert list(frame.columns) == rows.columns and len(frame) == 33
    # Without `out`, nothing is left behind.
    again = koparka.sweep(RESTITUTION, jobs=1)
    assert list(again) == list(rows)


def test_a_plan_run_by_hand_writes_the_sweeps_bytes(cli_results, tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)
    plan = koparka.SweepPlan(RESTITUTION)
    assert len(plan) == 33
    rows = []
    for r in reversed(plan.runs):
        try:
            rows.append(plan.row(r.index, koparka.run(r.scene, set=r.overrides)))
        except koparka.KoparkaError as e:
            rows.append(plan.row(r.index, error=e))
    plan.write_csv(tmp_path / "results.csv", rows)
    assert (tmp_path / "results.csv").read_bytes() == (cli_results / "results.csv").read_bytes()


def test_a_run_that_cannot_be_set_up_is_the_sweeps_row(tmp_path, koparka_bin, monkeypatch):
    monkeypatch.chdir(ROOT)
    # The workspace sweep's first runs include poses out of reach: their rows carry the error.
    plan = koparka.SweepPlan("sweeps/case_a_workspace.toml")
    out = tmp_path / "cli"
    subprocess.run(
        [str(koparka_bin), "sweep", "sweeps/case_a_workspace.toml", "--out", str(out), "--shard", "0/64"], cwd=ROOT, check=True, capture_output=True
    )
    rows = []
    for r in plan.runs[::64]:
        try:
            rows.append(plan.row(r.index, koparka.run(r.scene, set=r.overrides)))
        except koparka.KoparkaError as e:
            rows.append(plan.row(r.index, error=e))
    assert any(r[-1] for r in rows), "some run of the shard fails to set up"
    assert plan.csv(rows).encode() == (out / "results-0-of-64.csv").read_bytes()


def test_the_dask_example_writes_the_sweeps_bytes(cli_results, tmp_path):
    pytest.importorskip("dask.distributed")
    done = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "dask_sweep.py"), RESTITUTION, "--out", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "results.csv").read_bytes() == (cli_results / "results.csv").read_bytes()


def test_the_impact_study_saves_its_figure(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "study.png"
    done = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "impact_study.py"), "--out", str(out)], cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr
    assert out.read_bytes().startswith(b"\x89PNG")
    lines = done.stdout.splitlines()
    assert len(lines) == 1 + 9 + 1 and lines[1].split()[:2] == ["a", "0.6"]
