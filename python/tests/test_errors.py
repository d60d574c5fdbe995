"""SceneError: the file, line, column and key of each problem, and the command line's message."""

import pytest

import koparka

from conftest import ROOT

CASE_A = ROOT / "scenes" / "krajewski2012_case_a.toml"


def test_a_bad_value_names_its_place_and_says_what_the_cli_says(tmp_path, cli):
    text = CASE_A.read_text()
    lines = text.splitlines()
    # The first `restitution = …` line, made out of range.
    i = next(i for i, l in enumerate(lines) if l.strip().startswith("restitution"))
    col = lines[i].index("=") + 3
    lines[i] = lines[i][: lines[i].index("=")] + "= 1.5"
    bad = tmp_path / "bad.toml"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(koparka.SceneError) as caught:
        koparka.load_scene(bad)
    e = caught.value
    assert e.file == str(bad)
    assert (e.line, e.column) == (i + 1, col)
    assert e.key == "contact.restitution"
    assert "between 0 and 1" in e.message
    assert len(e.problems) == 1 and e.problems[0]["key"] == "contact.restitution"
    # `koparka check` prints the scene's error as it is: the same text.
    said = cli("check", bad, check=False).stderr.splitlines()
    assert str(e) in said
    with pytest.raises(koparka.SceneError):
        koparka.run(bad)


def test_an_override_that_does_not_fit_is_named():
    with pytest.raises(koparka.SceneError) as caught:
        koparka.run(CASE_A, set={"contact.restitution": 2.0})
    e = caught.value
    assert e.key == "contact.restitution" and e.line is None and e.set_by == "contact.restitution=2.0"
    with pytest.raises(koparka.SceneError) as caught:
        koparka.run(CASE_A, set=["no equals sign"])
    assert "KEY=VALUE" in str(caught.value)


def test_a_missing_file():
    with pytest.raises(koparka.SceneError) as caught:
        koparka.load_scene(ROOT / "scenes" / "no_such_scene.toml")
    assert caught.value.file.endswith("no_such_scene.toml") and caught.value.line is None
