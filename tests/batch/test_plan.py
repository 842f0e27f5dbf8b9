"""Plans are checked whole before any job runs: each mistake is one error naming its key."""

from __future__ import annotations

import json

import pytest

from leafwind.batch import load_plan
from leafwind.batch._plan import job_ids
from leafwind.errors import ConfigError

from .conftest import plan_text


def test_sweep_is_the_cartesian_product_with_readable_ids(tmp_path):
    plan = load_plan(text=plan_text(sweep='seed = [0, 1, 2]\n"wind.preset" = ["breeze", "gale"]'))
    assert len(plan) == 6
    assert [j.params for j in plan.jobs][:2] == [{"seed": 0, "wind.preset": "breeze"},
                                                {"seed": 0, "wind.preset": "gale"}]
    assert plan.jobs[3].id == "seed=1,wind.preset=gale"
    assert len({j.id for j in plan.jobs}) == 6 and len({j.spec for j in plan.jobs}) == 6
    job = plan.jobs[3]
    assert job.scene["seed"] == 1 and job.scene["wind"]["preset"] == "gale"
    # the plan's settings reach every job's scene
    assert job.scene["output"]["width"] == 64 and job.scene["duration"] == 0.2


def test_ids_do_not_move_when_a_value_is_added():
    a = job_ids([{"seed": s} for s in (0, 1)])
    b = job_ids([{"seed": s} for s in (5, 0, 1)])
    assert a == b[1:]
    long = job_ids([{"leaf.texture": "x" * 300}])[0]
    assert len(long) <= 96 and "~" in long
    # two values alike once unsafe characters are replaced still get two ids
    assert len(set(job_ids([{"k": "a b"}, {"k": "a/b"}]))) == 2


@pytest.mark.parametrize(("sweep", "extra", "words"), [
    ('"wind.presett" = ["gale"]', "", 'sweep."wind.presett": not a scene key; did you mean '
                                      "'wind.preset'?"),
    ('"wind.preset" = ["galee"]', "", 'sweep."wind.preset" must be one of'),
    ('"motion.x.beta" = [2.0, 3.5]', "", 'sweep."motion.x.beta" must be < 3, got 3.5'),
    ('"motion.x" = [1]', "", 'sweep."motion.x": is a table'),
    ("seed = []", "", "sweep.seed must be a non-empty list"),
    ("seed = [1, 1]", "", "sweep.seed must be each value once"),
    ("", 'fsp = 3', "fsp: unknown key; did you mean 'fps'?"),
    ("", "[resources]\nretries = -1", "resources.retries must be an integer in [0, 100]"),
])
def test_bad_plans_name_the_key(sweep, extra, words):
    text = plan_text(sweep=sweep).replace("[sweep]", extra + "\n[sweep]")
    with pytest.raises(ConfigError) as e:
        load_plan(text=text)
    assert words in str(e.value)


@pytest.mark.parametrize(("outputs", "words"), [
    ('["clip.avi"]', "outputs[0] must be a list of file names"),
    ('["a/clip.mp4"]', "outputs[0] must be a plain file name"),
    ('["clip.mp4", "CLIP.mp4"]', "outputs[1] must be each name once"),
    ('["scene.toml"]', "outputs[0] must be a plain file name"),
])
def test_bad_outputs(outputs, words):
    with pytest.raises(ConfigError) as e:
        load_plan(text=plan_text(outputs=outputs))
    assert words in str(e.value)


def test_odd_size_for_mp4_names_size():
    with pytest.raises(ConfigError) as e:
        load_plan(text=plan_text().replace('"64x36"', '"63x36"'))
    assert str(e.value).startswith("size must be an even width and height")


def test_a_scene_error_of_the_base_names_its_file(tmp_path):
    base = tmp_path / "base.toml"
    base.write_text("[wind]\nspeed = -1\n")
    (tmp_path / "plan.toml").write_text('scene = "base.toml"\noutputs = ["p.npz"]\n')
    with pytest.raises(ConfigError) as e:
        load_plan(tmp_path / "plan.toml")
    assert "base.toml: wind.speed must be ≥ 0" in str(e.value)


@pytest.mark.parametrize("sweep", ['"motion.x.beta" = [1.5]',
                                   '"layout.kind" = ["canopy"]\n"layout.count" = [30]'])
def test_job_scene_reproduces_alone(sweep):
    """A job's scene.toml is its whole scene: read back, it is the job's, keys left unset
    included (a canopy without a camera is still framed on its bounds)."""
    from leafwind.batch import job_scene, job_scene_text
    from leafwind.scene.config import load_scene_config

    job = load_plan(text=plan_text(sweep=sweep)).jobs[0]
    cfg = job_scene(job).config
    back = load_scene_config(text=job_scene_text(job))
    assert back == cfg and back.model_fields_set == cfg.model_fields_set
    assert ("camera" in back.model_fields_set) == (cfg.layout.kind == "single")
    assert cfg.motion.x.beta == (1.5 if "beta" in sweep else None)
    json.dumps(job.to_dict())  # plain data, for any worker


def test_the_example_plan_loads():
    from pathlib import Path

    plan = load_plan(Path(__file__).resolve().parents[2] / "examples" / "batch" / "sweep.toml")
    assert len(plan) == 9
    assert plan.jobs[0].id == "seed=0,wind.preset=gentle-breeze"
    assert {o for o in plan.jobs[0].outputs} == {"clip.mp4", "poster.png", "poses.npz",
                                                 "scene.glb"}
