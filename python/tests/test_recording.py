"""koparka.Recording: streamed in pieces equals one read whole; a state through the index; impacts; the scene."""

import numpy as np
import pytest

import koparka

from conftest import ROOT

CASE_A = ROOT / "scenes" / "krajewski2012_case_a.toml"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "a.mcap"
    run = koparka.run(CASE_A, set={"simulation.duration_s": 0.3}, record=path)
    return path, run


def test_streamed_in_pieces_equals_one_read_whole(recorded):
    path, _ = recorded
    rec = koparka.Recording(path)
    whole = rec.states()
    t = whole["t_s"]
    # Cut between recorded instants (the two states of an impact share one), in pieces of every size.
    times = np.unique(t)
    cuts = [0.5 * (times[i] + times[i + 1]) for i in (3, 500, 501, 1700, len(times) - 2)]
    edges = [None, *cuts, None]
    pieces = [rec.states(a, b) for a, b in zip(edges[:-1], edges[1:])]
    assert sum(len(p["t_s"]) for p in pieces) == len(t)
    for name, column in whole.items():
        joined = np.concatenate([p[name] for p in pieces])
        if column.dtype.kind == "f":
            assert np.array_equal(joined.view(np.int64), column.view(np.int64)), name
        else:
            assert np.array_equal(joined, column), name
    empty = rec.states(10.0, 11.0)
    assert len(empty["t_s"]) == 0 and list(empty) == list(whole)


def test_the_run_and_its_recording_say_the_same(recorded):
    path, run = recorded
    rec = koparka.Recording(path)
    assert rec.impacts == run.impacts
    assert rec.scene_text == CASE_A.read_text()
    info = rec.info()
    assert info["complete"] and info["outcome"] == "complete" and info["states"] == len(run.states["t_s"])
    assert info["overrides"] == ["simulation.duration_s=0.3"]
    for name, column in rec.states().items():
        assert np.array_equal(column, run.states[name], equal_nan=column.dtype.kind == "f"), name


def test_a_state_through_the_chunk_index(recorded):
    path, run = recorded
    rec = koparka.Recording(path)
    t = run.states["t_s"]
    i = len(t) // 2
    s = rec.state_at(t[i] + 1e-9)
    j = np.nonzero(t <= t[i] + 1e-9)[0][-1]
    assert s["t_s"] == t[j] and s["step"] == run.states["step"][j]
    assert s["phidot3_rad_per_s"] == run.states["bucket.phidot_rad_per_s"][j]


def test_a_file_that_is_no_recording_is_refused(tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not a recording at all")
    with pytest.raises(koparka.KoparkaError):
        koparka.Recording(bad)
