"""The whole jobs from Python equal the CLI's for the same job: the files `Result.write`
writes against the CLI's (numbers to 1e-12), the report dict against report.json, on the
bundled robot and on real robots and recordings."""

import csv

import numpy as np
import pytest

import bimanual
from conftest import ROOT, base_tips_toml, read_json, run_cli, shared

# The same library, settings and arithmetic: the numbers are equal; 1e-12 (rad, m) allows for
# nothing but the text round trip of the files (17 significant digits).
EQUAL = 1e-12


def csv_numbers(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], np.array([[float(x) if x else np.nan for x in r] for r in rows[1:]])


def assert_same_files(a, b, names):
    for name in names:
        ha, va = csv_numbers(a / name)
        hb, vb = csv_numbers(b / name)
        assert ha == hb, name
        assert va.shape == vb.shape, name
        np.testing.assert_allclose(va, vb, rtol=0, atol=EQUAL, err_msg=name)


def without_wall_times(report):
    """A report without what differs between two runs of one job: wall times."""
    if isinstance(report, dict):
        return {k: without_wall_times(v) for k, v in report.items() if k not in ("timing", "seconds", "first_pass_seconds", "total_s")}
    if isinstance(report, list):
        return [without_wall_times(v) for v in report]
    return report


def check_against_cli(result, tmp_path, cli_args):
    ours, theirs = tmp_path / "py", tmp_path / "cli"
    result.write(ours)
    code, _, _ = run_cli(*cli_args, "--out", theirs)
    assert code == (0 if result.verdict.ok else 3)
    assert_same_files(ours, theirs, ["trajectory.csv", "trajectory_velocities.csv", "trajectory_accelerations.csv", "approach.csv"])
    # The arrays are the file's columns.
    header, values = csv_numbers(ours / "trajectory.csv")
    t = result.trajectory
    assert header[1:] == t.joint_names
    np.testing.assert_allclose(values[:, 0], t.times, rtol=0, atol=EQUAL)
    np.testing.assert_allclose(values[:, 1:], t.positions, rtol=0, atol=EQUAL)
    _, vel = csv_numbers(ours / "trajectory_velocities.csv")
    np.testing.assert_allclose(vel[:, 1:], t.velocities, rtol=0, atol=EQUAL)
    # The report dict is report.json; against the CLI's, up to wall times.
    assert result.report == read_json(ours / "report.json")
    assert without_wall_times(result.report) == without_wall_times(read_json(theirs / "report.json"))
    return ours, theirs


def test_retarget_equals_the_cli_on_the_bundled_job(tmp_path):
    r = bimanual.retarget()
    assert r.verdict.ok and r.verdict.misses == []
    check_against_cli(r, tmp_path, ["retarget"])
    assert (tmp_path / "py" / "replay.html").exists()
    # The corrected human: one path per arm point, the wrists held 0.33 m ± h apart (the
    # correction's promise, measured here from the arrays).
    c = r.corrected
    d = np.linalg.norm(c.joints[:, 0, 2] - c.joints[:, 1, 2], axis=1)
    assert np.abs(d - 0.33).max() <= 0.01 + 1e-9


def test_retarget_of_a_real_recording_on_a_real_robot_equals_the_cli(tmp_path):
    demo = shared("kinect/msrc12_kinect1/P1_1_1_p19.csv")
    urdf = shared("urdf/example_robot_data/g1/g1_29dof_rev_1_0.urdf")
    toml = shared("urdf/example_robot_data/g1/g1.toml")
    r = bimanual.retarget(demo, robot=toml)
    check_against_cli(r, tmp_path, ["retarget", "--demos", demo, "--robot", toml])
    assert r.report["robot"]["name"] == "g1" and urdf.exists()


def test_recordings_given_as_objects_give_the_same_job_as_their_files():
    demo = shared("kinect/msrc12_kinect1/P1_1_1_p06.csv")
    by_path = bimanual.retarget(demo, box_width=None, rate=50)
    rec = bimanual.read_recording(demo)
    by_object = bimanual.retarget([rec], box_width=None, rate=50)
    np.testing.assert_array_equal(by_path.trajectory.positions, by_object.trajectory.positions)
    # A recording built from the arrays of the one read: the same motion again.
    rebuilt = bimanual.Recording(rec.times, rec.joints, rec.tracked, source=rec.source)
    again = bimanual.retarget(rebuilt, box_width=None, rate=50)
    np.testing.assert_array_equal(again.trajectory.positions, by_path.trajectory.positions)


def test_a_miss_is_returned_with_its_verdict_not_raised(tmp_path):
    # The bundled robot with the motion placed 25 cm forward and 15 cm up: out of reach.
    text = (ROOT / "robots" / "dual_anthro.toml").read_text().replace(
        'urdf = "dual_anthro.urdf"', f'urdf = "{ROOT / "robots" / "dual_anthro.urdf"}"'
    )
    toml = tmp_path / "far.toml"
    toml.write_text(text + "\n[retarget]\noffset = [0.25, 0.0, 0.15]\n")
    r = bimanual.retarget(robot=toml)
    assert not r.verdict.ok and not r.verdict
    worst = r.verdict.misses[0]
    assert set(worst) == {"kind", "count", "worst", "message", "hint"}
    assert r.report["robot"]["verdict"]["misses"] == r.verdict.misses
    code, _, err = run_cli("retarget", "--robot", toml, "--out", tmp_path / "cli")
    assert code == 3
    assert worst["message"] in err


def test_correct_equals_the_cli(tmp_path):
    h = bimanual.correct()
    h.write(tmp_path / "py")
    run_cli("correct", "--out", tmp_path / "cli")
    assert_same_files(tmp_path / "py", tmp_path / "cli", ["skeleton_corrected.csv"])
    assert without_wall_times(h.report) == without_wall_times(read_json(tmp_path / "cli" / "report.json"))
    assert h.report == read_json(tmp_path / "py" / "report.json")
    # The corrected recording is the CSV's numbers.
    header, values = csv_numbers(tmp_path / "py" / "skeleton_corrected.csv")
    c = h.corrected
    assert len(c) == values.shape[0]
    np.testing.assert_allclose(values[:, 0], c.times, rtol=0, atol=EQUAL)


def test_bad_input_raises_with_the_cli_message(tmp_path):
    toml = base_tips_toml(
        tmp_path, "yumi", shared("urdf/urdf_yumi/yumi.urdf"), "yumi_body", "no_such_tip", "yumi_link_7_r"
    )
    with pytest.raises(bimanual.BadInput) as e:
        bimanual.retarget(robot=toml)
    code, _, err = run_cli("retarget", "--robot", toml, "--out", tmp_path / "o", check=False)
    assert code == 2
    assert err.strip() == f"error: {e.value}"
    assert "no_such_tip" in str(e.value)
    with pytest.raises(bimanual.BadInput, match="margin"):
        bimanual.retarget(margin=-1.0)
    with pytest.raises(bimanual.BadInput, match="orientation"):
        bimanual.retarget(orientation="sideways")
    with pytest.raises(bimanual.BadInput, match="demos"):
        bimanual.retarget(demos=[3.5])
    assert not (tmp_path / "o").exists()


def test_check_trajectory_equals_the_cli(tmp_path):
    r = bimanual.retarget(robot="bundled:dual_panda")
    r.write(tmp_path, plots=False)
    from_result = bimanual.check_trajectory(r, robot="bundled:dual_panda")
    from_file = bimanual.check_trajectory(tmp_path / "trajectory.json", robot="bundled:dual_panda")
    _, out, _ = run_cli(
        "check", "--trajectory", tmp_path / "trajectory.json", "--robot", ROOT / "robots" / "dual_panda.toml", "--json"
    )
    import json

    cli = json.loads(out)
    assert from_file == cli
    assert from_result["ok"] and from_result["samples"] == cli["samples"]
    with pytest.raises(bimanual.BadInput, match="right_joint1|left_joint1|joint"):
        bimanual.check_trajectory(r)  # the Panda's joints are not the anthropomorphic pair's
