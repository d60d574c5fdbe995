"""koparka.run against `koparka run` and `koparka export`: the same summary, the same states to the last bit."""

import csv
import json
import math
import struct

import numpy as np
import pytest

import koparka

from conftest import ROOT, SCENES

CASE_A = ROOT / "scenes" / "krajewski2012_case_a.toml"
# What only the command line's run has: where its files went and what drew its pictures.
NOT_COMPARED = {"scene", "recording", "pictures", "pictures_adapter", "pictures_not_drawn"}


def bits(x: float) -> int:
    return struct.unpack("<q", struct.pack("<d", x))[0]


@pytest.mark.parametrize("scene", SCENES, ids=[s.stem for s in SCENES])
def test_summary_equals_the_command_lines(scene, cli, tmp_path):
    cli("run", scene, "--out", tmp_path, "--summary", tmp_path / "summary.json")
    theirs = json.loads((tmp_path / "summary.json").read_text())
    ours = koparka.run(scene).summary
    for k in NOT_COMPARED:
        theirs.pop(k, None)
        ours.pop(k, None)
    assert ours == theirs


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def assert_equal_to_csv(states, header, rows):
    for j, name in enumerate(header):
        column = states[name]
        assert len(column) == len(rows), name
        cells = [r[j] for r in rows]
        if name == "phase":
            assert list(column) == cells
        elif name in ("step", "holds"):
            assert column.dtype == np.int64 and [str(int(v)) for v in column] == cells, name
        else:
            assert column.dtype == np.float64, name
            for v, c in zip(column, cells):
                if c == "":
                    assert math.isnan(v), name
                else:
                    assert bits(float(v)) == bits(float(c)), (name, v, c)


@pytest.mark.parametrize("stem", ["krajewski2012_case_a", "wheeled_case_a_boulder"])
def test_states_equal_the_csv_export_to_the_last_bit(stem, cli, tmp_path):
    scene = ROOT / "scenes" / f"{stem}.toml"
    rec = tmp_path / f"{stem}.mcap"
    recorded = koparka.run(scene, record=rec)
    cli("export", rec, "--csv", tmp_path / "states.csv")
    header, rows = read_csv(tmp_path / "states.csv")
    # The recorded run, the same run not recorded, and the recording read back: all the CSV's rows.
    assert_equal_to_csv(recorded.states, header, rows)
    assert_equal_to_csv(koparka.run(scene).states, header, rows)
    assert_equal_to_csv(koparka.Recording(rec).states(), header, rows)
    assert "pre_impact" in recorded.states["phase"] and "post_impact" in recorded.states["phase"]
    links = recorded.summary["links"]
    assert recorded.states[f"{links[-1]}.phidot_rad_per_s"] is recorded.states[f"phidot{len(links)}_rad_per_s"]
    frame = recorded.to_pandas()
    assert list(frame.columns) == header and len(frame) == len(rows)


def test_the_recording_is_the_command_lines_byte_for_byte(cli, tmp_path):
    koparka.run(CASE_A, record=tmp_path / "py" / "krajewski2012_case_a.mcap")
    cli("run", CASE_A, "--out", tmp_path / "cli")
    ours = (tmp_path / "py" / "krajewski2012_case_a.mcap").read_bytes()
    theirs = (tmp_path / "cli" / "krajewski2012_case_a.mcap").read_bytes()
    assert ours == theirs


def test_overrides_as_a_mapping_or_as_set_arguments():
    a = koparka.run(CASE_A, set={"contact.restitution": 0.6, "simulation.duration_s": 0.02})
    b = koparka.run(CASE_A, set=["contact.restitution=0.6", "simulation.duration_s=0.02"])
    assert a.summary == b.summary
    assert a.impacts[0]["restitution"] == 0.6
    scene = koparka.load_scene(CASE_A, set={"contact.restitution": 0.6})
    assert scene.values["contact.restitution"] == 0.6
    assert scene.links == ["boom", "arm", "bucket"] and scene.title.startswith("Krajewski 2012")


def test_progress_is_reported():
    seen = []
    koparka.run(CASE_A, set={"simulation.duration_s": 0.02}, progress=lambda t, d: seen.append((t, d)))
    assert len(seen) >= 100 and all(d == 0.02 for _, d in seen)
    assert [t for t, _ in seen] == sorted(t for t, _ in seen)


def test_pictures_are_drawn_and_saved_beside_the_recording(tmp_path):
    r = koparka.run(CASE_A, record=tmp_path / "a.mcap", pictures=True)
    if r.summary["pictures"] == []:
        pytest.skip(f"no graphics adapter: {r.summary.get('pictures_not_drawn')}")
    assert sorted(r.pictures) == ["contact", "side"]
    assert (tmp_path / "krajewski2012_case_a-side.png").read_bytes() == r.pictures["side"].png()
    assert np.asarray(r.pictures["side"]).shape == (720, 1280, 3)
