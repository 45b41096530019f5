"""Robot: forward kinematics and Jacobians against finite differences of fk itself (numpy),
limits and the check, on the bundled robots and real ones."""

import json

import numpy as np
import pytest

import bimanual
from conftest import ROOT, run_cli, shared

# Central differences of step 1e-6 rad have a truncation error of ~h²·|third derivative|
# (~1e-12 for arms of a metre) and a rounding error of ~1e-16/h (~1e-10): 1e-7 holds both with
# room, and a wrong column (a wrong axis, a missing joint) is off by O(0.1).
STEP = 1e-6
TOLERANCE = 1e-7


def robots():
    yield "dual_anthro", lambda: bimanual.Robot()
    yield "dual_panda", lambda: bimanual.Robot("bundled:dual_panda")
    yield "yumi", lambda: bimanual.Robot.from_urdf(
        shared("urdf/urdf_yumi/yumi.urdf"), "yumi_body", "yumi_link_7_l", "yumi_body", "yumi_link_7_r"
    )
    yield "talos", lambda: bimanual.Robot(shared("urdf/example_robot_data/talos/talos.toml"))


def random_postures(robot, count, seed):
    lim = robot.limits
    lo = np.where(np.isnan(lim["lower"]), -np.pi, lim["lower"])
    hi = np.where(np.isnan(lim["upper"]), np.pi, lim["upper"])
    rng = np.random.default_rng(seed)
    return [lo + (hi - lo) * rng.uniform(0.05, 0.95, size=lo.shape) for _ in range(count)]


def rotation_vector_of_small(r):
    """The rotation vector of a rotation near the identity: the skew part's axial vector
    (sin θ · axis, θ up to ~1e-5 here)."""
    s = 0.5 * (r - r.T)
    return np.array([s[2, 1], s[0, 2], s[1, 0]])


@pytest.mark.parametrize("name, make", list(robots()), ids=[n for n, _ in robots()])
def test_jacobians_match_finite_differences_of_fk(name, make):
    robot = make()
    nl, nr = robot.dof
    assert len(robot.joint_names) == nl + nr
    for q in random_postures(robot, 5, seed=7):
        jl, jr = robot.jacobians(q)
        assert jl.shape == (6, nl) and jr.shape == (6, nr)
        for side, jac, offset, n in ((0, jl, 0, nl), (1, jr, nl, nr)):
            for i in range(n):
                dq = np.zeros_like(q)
                dq[offset + i] = STEP
                plus, minus = robot.fk(q + dq)[side], robot.fk(q - dq)[side]
                linear = (plus[:3, 3] - minus[:3, 3]) / (2 * STEP)
                angular = rotation_vector_of_small(plus[:3, :3] @ minus[:3, :3].T) / (2 * STEP)
                np.testing.assert_allclose(jac[:3, i], linear, atol=TOLERANCE, err_msg=f"{name} {side} v {i}")
                np.testing.assert_allclose(jac[3:, i], angular, atol=TOLERANCE, err_msg=f"{name} {side} w {i}")
        # The other arm's joints do not move this arm's tip.
        dq = np.zeros_like(q)
        dq[nl:] = 0.3
        np.testing.assert_array_equal(robot.fk(q)[0], robot.fk(q + dq)[0])


def test_fk_and_check_match_the_cli(tmp_path):
    """`bimanual fk` (the kinematic consistency interface) gives the same pose, and
    `bimanual check --robot --json` the same report."""
    toml = ROOT / "robots" / "dual_anthro.toml"
    robot = bimanual.Robot(toml)
    q = random_postures(robot, 1, seed=3)[0]
    joints = tmp_path / "q.json"
    joints.write_text(json.dumps([{n: float(v) for n, v in zip(robot.joint_names, q)}]))
    (_, tip), _ = robot.links
    _, out, _ = run_cli("fk", "--urdf", ROOT / "robots" / "dual_anthro.urdf", "--tip", tip, "--joints", joints)
    cli = json.loads(out)[0]
    pose = robot.fk(q)[0]
    # The same chain and the same arithmetic: equal to the printed digits (17 significant).
    np.testing.assert_allclose(pose[:3, 3], cli["position"], rtol=0, atol=1e-12)
    w, x, y, z = cli["quaternion"]
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    np.testing.assert_allclose(pose[:3, :3], r, rtol=0, atol=1e-12)
    report = robot.check(samples=20, seed=2)
    _, out, _ = run_cli("check", "--robot", toml, "--json", "--samples", "20", "--seed", "2")
    assert report == json.loads(out)
    assert report["ok"]


def test_limits_and_rest():
    robot = bimanual.Robot("bundled:dual_panda")
    lim = robot.limits
    n = sum(robot.dof)
    assert all(v.shape == (n,) for v in lim.values())
    assert (lim["lower"] < lim["upper"]).all()
    rest = robot.rest
    assert ((rest >= lim["lower"]) & (rest <= lim["upper"])).all()
    # The TOML's [limits.joints] (Franka's published values), read here with tomllib.
    tomllib = pytest.importorskip("tomllib")  # Python 3.11 on; the package itself needs 3.9

    table = tomllib.loads((ROOT / "robots" / "dual_panda.toml").read_text())["limits"]["joints"]
    for i, name in enumerate(robot.joint_names):
        assert lim["acceleration"][i] == table[name]["acceleration"]
        assert lim["jerk"][i] == table[name]["jerk"]


def test_a_batch_of_postures_gives_what_each_posture_gives():
    robot = bimanual.Robot("bundled:dual_panda")
    qs = np.array(random_postures(robot, 7, seed=11))
    nl, nr = robot.dof
    left, right = robot.fk(qs)
    jl, jr = robot.jacobians(qs)
    assert left.shape == (7, 4, 4) and jl.shape == (7, 6, nl) and jr.shape == (7, 6, nr)
    for k, q in enumerate(qs):
        one = robot.fk(q)
        np.testing.assert_array_equal(left[k], one[0])
        np.testing.assert_array_equal(right[k], one[1])
        np.testing.assert_array_equal(jl[k], robot.jacobians(q)[0])
    # The rows of a written trajectory at once: the tips 0.33 m apart (the box) at every sample.
    r = bimanual.retarget(robot=robot)
    l, rr = robot.fk(r.trajectory.positions)
    d = np.linalg.norm(l[:, :3, 3] - rr[:, :3, 3], axis=1)
    assert np.abs(d - 0.33).max() <= 0.01


def test_bad_postures_and_links_raise_bad_input():
    robot = bimanual.Robot()
    with pytest.raises(bimanual.BadInput, match=r"q must be \(14,\)"):
        robot.fk(np.zeros(3))
    q = robot.rest
    q[2] = np.nan
    with pytest.raises(bimanual.BadInput, match="not finite"):
        robot.fk(q)
    urdf = shared("urdf/urdf_yumi/yumi.urdf")
    with pytest.raises(bimanual.BadInput, match="no_such_link"):
        bimanual.Robot.from_urdf(urdf, "yumi_body", "no_such_link", "yumi_body", "yumi_link_7_r")
    with pytest.raises(bimanual.BadInput, match="bundled"):
        bimanual.Robot("bundled:nobody")


def test_a_robot_from_a_urdf_asks_for_a_toml_in_a_job(tmp_path):
    urdf = shared("urdf/urdf_yumi/yumi.urdf")
    robot = bimanual.Robot.from_urdf(urdf, "yumi_body", "yumi_link_7_l", "yumi_body", "yumi_link_7_r")
    with pytest.raises(bimanual.BadInput, match="toml_text"):
        bimanual.retarget(robot=robot)
    # Its TOML text gives the same robot.
    path = tmp_path / "yumi.toml"
    path.write_text(robot.toml_text)
    again = bimanual.Robot(path)
    assert again.joint_names == robot.joint_names
    q = random_postures(robot, 1, seed=5)[0]
    np.testing.assert_array_equal(again.fk(q)[1], robot.fk(q)[1])
