"""leafwind batch and render --segments refuse bad input in one line, writing nothing."""

from __future__ import annotations

import pytest

from leafwind.cli import main

from .conftest import plan_text


@pytest.mark.parametrize(("args", "words"), [
    (["--executor", "local", "--address", "auto"],
     "--address must be only with the ray executor"),
    (["--workers", "0"], "--workers must be an integer ≥ 1, got 0"),
])
def test_batch_flags(tmp_path, capsys, args, words):
    plan = tmp_path / "p.toml"
    plan.write_text(plan_text(sweep="seed = [0]"))
    assert main(["batch", str(plan), *args]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("leafwind: error:") and words in err and "\n" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.toml"]


def test_bad_plan_is_one_line_and_writes_nothing(tmp_path, capsys):
    plan = tmp_path / "p.toml"
    plan.write_text(plan_text(sweep='"wind.speeed" = [1.0]'))
    assert main(["batch", str(plan)]) == 1
    err = capsys.readouterr().err.strip()
    assert err == (f"leafwind: error: {plan}: sweep.\"wind.speeed\": not a scene key; "
                   f"did you mean 'wind.speed'?")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.toml"]


@pytest.mark.parametrize(("args", "words"), [
    (["-o", "x.gif", "--segments", "2"], "--segments must be 1 for a GIF"),
    (["-o", "x.mp4", "--segments", "0", "--duration", "1", "--fps", "10"],
     "--segments must be an integer in [1, 10] (the frames), got 0"),
    (["-o", "x.mp4", "--workers", "2"], "--segments: give it with --executor"),
])
def test_render_segments_flags(tmp_path, capsys, monkeypatch, args, words):
    monkeypatch.chdir(tmp_path)
    assert main(["render", *args]) == 1
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err
    assert list(tmp_path.iterdir()) == []
