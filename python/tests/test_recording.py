"""Recordings: read from real files (checked against an independent parse), built from arrays,
and refused with the CLI's messages."""

import numpy as np
import pytest

import bimanual
from conftest import run_cli, shared

# Kinect v1 joint indices (MSRC-12's 20 joints): shoulder, elbow, wrist of the left arm, then
# of the right arm (the SDK's NUI_SKELETON_POSITION_* order).
KINECT1_ARMS = [[4, 5, 6], [8, 9, 10]]


def test_msrc12_matches_an_independent_parse():
    path = shared("kinect/msrc12_kinect1/P1_1_1_p19.csv")
    rec = bimanual.read_recording(path)
    # The file: a time stamp (µs) and 20 joints × (x, y, z, w) per line; the reader drops the
    # leading frames where nothing is tracked (all zeros) and starts the clock there.
    raw = np.loadtxt(path)
    seen = np.flatnonzero(np.abs(raw[:, 1:]).sum(axis=1) > 0)
    raw = raw[seen[0]:]
    assert rec.format == "msrc12"
    assert len(rec) == raw.shape[0]
    assert rec.joints.shape == (raw.shape[0], 2, 3, 3)
    # Times: µs in the file, s here; exact up to the division's rounding.
    np.testing.assert_allclose(rec.times, (raw[:, 0] - raw[0, 0]) * 1e-6, rtol=0, atol=1e-12)
    joints = raw[:, 1:].reshape(-1, 20, 4)
    for side in range(2):
        for point in range(3):
            expected = joints[:, KINECT1_ARMS[side][point], :3]
            seen_here = np.abs(expected).sum(axis=1) > 0
            got = rec.joints[:, side, point]
            # The reader keeps the file's numbers as they are (metres, camera frame).
            np.testing.assert_array_equal(got[seen_here], expected[seen_here])
            assert np.isnan(got[~seen_here]).all()
    assert rec.tracked.dtype == np.bool_
    assert rec.tracked.shape == (len(rec), 2, 3)


def test_a_recording_built_from_arrays_keeps_them():
    n = 40
    t = np.arange(n) / 30.0
    joints = np.random.default_rng(1).normal(size=(n, 2, 3, 3))
    joints[5, 1, 2] = np.nan
    tracked = np.ones((n, 2, 3), bool)
    tracked[7, 0, 1] = False
    rec = bimanual.Recording(t, joints, tracked)
    np.testing.assert_array_equal(rec.times, t)
    np.testing.assert_array_equal(rec.joints, joints)  # NaN where given NaN
    expected = tracked.copy()
    expected[5, 1, 2] = False  # not seen is not tracked
    np.testing.assert_array_equal(rec.tracked, expected)
    assert rec.format == "csv" and rec.source == "python"


@pytest.mark.parametrize(
    "times, joints, message",
    [
        (np.arange(5.0), np.zeros((4, 2, 3, 3)), r"joints \(n, 2, 3, 3\)"),
        (np.array([0.0, 1.0, 1.0]), np.zeros((3, 2, 3, 3)), "strictly increasing"),
        (np.arange(3.0), np.full((3, 2, 3, 3), 1e5), "at most 100"),
        (np.arange(3.0), "not numbers", "not an array of numbers"),
    ],
)
def test_bad_arrays_raise_bad_input(times, joints, message):
    with pytest.raises(bimanual.BadInput, match=message):
        bimanual.Recording(times, joints)


def test_a_missing_file_raises_the_cli_message(tmp_path):
    missing = tmp_path / "nothing.csv"
    with pytest.raises(bimanual.BadInput) as e:
        bimanual.read_recording(missing)
    code, _, err = run_cli("correct", "--demos", missing, "--out", tmp_path / "o", check=False)
    assert code == 2
    assert err.strip() == f"error: {e.value}"


def test_a_malformed_recording_names_its_line(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("time,shoulder_left_x\n0.0,abc\n")
    with pytest.raises(bimanual.BadInput) as e:
        bimanual.read_recording(bad)
    assert "bad.csv" in str(e.value)
    code, _, err = run_cli("correct", "--demos", bad, "--out", tmp_path / "o", check=False)
    assert code == 2
    assert err.strip().endswith(str(e.value))
    assert isinstance(e.value, bimanual.Error)  # BadInput is an Error


def test_an_unknown_format_is_refused():
    with pytest.raises(bimanual.BadInput, match="one of ntu, msrc12"):
        bimanual.read_recording("x.csv", format="kinect9")
