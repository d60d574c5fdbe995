"""koparka.render: the picture `koparka render` draws, as numpy and PNG."""

import numpy as np
import pytest

import koparka

from conftest import ROOT

CASE_A = ROOT / "scenes" / "krajewski2012_case_a.toml"


def test_a_recordings_impact_is_the_command_lines_picture(cli, tmp_path):
    rec = ROOT / "recordings" / "example_case_a.mcap"
    try:
        img = koparka.render(koparka.Recording(rec), at="impact", size=(320, 180))
    except koparka.KoparkaError as e:
        if "no graphics adapter" in str(e):
            pytest.skip(str(e))
        raise
    a = np.asarray(img)
    assert a.shape == (180, 320, 3) and a.dtype == np.uint8 and a.std() > 10
    cli("render", rec, "--size", "320x180", "-o", tmp_path / "cli.png")
    img.save(tmp_path / "py.png")
    assert (tmp_path / "py.png").read_bytes() == (tmp_path / "cli.png").read_bytes()
    assert img._repr_png_().startswith(b"\x89PNG")


def test_a_scene_is_simulated_up_to_the_instant():
    try:
        img = koparka.render(CASE_A, at=0.005, camera="orbit", size=(160, 90))
    except koparka.KoparkaError as e:
        if "no graphics adapter" in str(e):
            pytest.skip(str(e))
        raise
    assert np.asarray(img).shape == (90, 160, 3)
    with pytest.raises(koparka.KoparkaError):
        koparka.render(CASE_A, at=5.0)
