"""Skills and generated carries from Python: learned, saved and loaded exactly, generated to a
new start and goal around a sphere as `bimanual generate` does."""

import numpy as np
import pytest

import bimanual
from conftest import ROOT, read_json, run_cli
from test_jobs import assert_same_files, without_wall_times

SCENE = """margin = 0.03
[[sphere]]
center = [0.40, -0.10, 1.15]
radius = 0.04
"""


def test_learn_save_load_round_trip_equals_the_cli_skill(tmp_path):
    skill = bimanual.learn()
    path = tmp_path / "skill.json"
    skill.save(path)
    again = bimanual.Skill.load(path)
    assert again.to_json() == skill.to_json()
    assert bimanual.Skill.from_json(skill.to_json()).to_json() == skill.to_json()
    run_cli("learn", "--out", tmp_path / "cli.json")
    ours, theirs = read_json(path), read_json(tmp_path / "cli.json")
    # The same skill: the DMP's weights and every figure; the provenance names the inputs.
    assert ours == theirs
    assert skill.version == 1 and ours["format"] == "bimanual-skill"
    d = skill.demonstrated
    assert d["demonstrations"] >= 1 and d["duration"] > 0
    assert skill.constraints["box_width"] == pytest.approx(0.33)


def test_a_damaged_skill_file_raises_bad_input(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text('{"format": "bimanual-skill", "version": 99}')
    with pytest.raises(bimanual.BadInput) as e:
        bimanual.Skill.load(path)
    assert "bad.json" in str(e.value)
    code, _, err = run_cli("generate", "--skill", path, "--out", tmp_path / "o", check=False)
    assert code == 2 and str(e.value) in err


def test_generate_around_a_sphere_equals_the_cli(tmp_path):
    skill_path = tmp_path / "skill.json"
    bimanual.learn().save(skill_path)
    skill = bimanual.Skill.load(skill_path)
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE)
    toml = ROOT / "robots" / "dual_panda.toml"
    start, goal = (0.46, 0.0, 0.86), (0.47, -0.22, 0.86)
    r = skill.generate(toml, start, goal, obstacles=scene)
    assert r.verdict.ok, r.verdict.misses
    r.write(tmp_path / "py", plots=False)
    code, _, _ = run_cli(
        "generate", "--skill", skill_path, "--robot", toml, "--start", "0.46,0,0.86", "--goal", "0.47,-0.22,0.86",
        "--obstacles", scene, "--out", tmp_path / "cli",
    )
    assert code == 0
    assert_same_files(tmp_path / "py", tmp_path / "cli", ["trajectory.csv", "approach.csv", "object.csv"])
    assert without_wall_times(r.report) == without_wall_times(read_json(tmp_path / "cli" / "report.json"))
    # The object's path: from the start to the goal, as asked.
    times, pose = r.object
    assert pose.shape == (len(times), 4)
    np.testing.assert_allclose(pose[0, :3], start, atol=1e-9)
    np.testing.assert_allclose(pose[-1, :3], goal, atol=1e-9)
    assert r.corrected is None
    # The feasibility check alone: both ends reachable, nothing written.
    f = skill.generate(toml, start, goal, obstacles=scene, check_only=True)
    assert f["start"]["reachable"] and f["goal"]["reachable"]
    assert f["start"]["pose"][:3] == pytest.approx(list(start))


def test_generate_refuses_bad_requests(tmp_path):
    skill = bimanual.learn()
    with pytest.raises(bimanual.BadInput, match="start"):
        skill.generate(start=(0.1, 0.2))
    # A goal 3 m away is no bad input but a request the robot cannot carry out (the CLI's
    # exit 3 with a report): its own exception, not BadInput.
    with pytest.raises(bimanual.Unreachable, match="beyond the arm's reach") as e:
        skill.generate(goal=(3.0, 0.0, 1.0))
    assert not isinstance(e.value, bimanual.BadInput)
    with pytest.raises(bimanual.Unreachable, match="beyond the arm's reach"):
        skill.generate(goal=(3.0, 0.0, 1.0), check_only=True)
    scene = tmp_path / "scene.toml"
    scene.write_text("[[sphere]]\ncenter = [0, 0, 1]\nradius = -0.1\n")
    with pytest.raises(bimanual.BadInput, match="radius"):
        skill.generate(obstacles=scene)
    with pytest.raises(bimanual.BadInput, match="object_size"):
        skill.generate(object_size=(0.0, 0.2))
