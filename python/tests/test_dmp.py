"""The plain DMP API: learning reproduces a demonstration, and the rollout has the properties
the DMP's equations give it (checked here in numpy, not by the crate's own figures)."""

import numpy as np
import pytest

import bimanual

DT = 0.01


def demo(n=200):
    t = np.arange(n) * DT
    u = t / t[-1]
    # A minimum-jerk reach in x with a bump in y: a shape the forcing term has to learn.
    x = 0.3 * (10 * u**3 - 15 * u**4 + 6 * u**5)
    y = 0.1 * np.sin(np.pi * u) ** 2
    return np.stack([x, y], axis=1)


def test_learning_reproduces_the_demonstration():
    d = demo()
    dmp = bimanual.Dmp.learn([d], dt=DT)
    assert dmp.dim == 2 and dmp.weights.shape == (50, 2)
    assert dmp.tau == pytest.approx((len(d) - 1) * DT)
    np.testing.assert_allclose(dmp.start, d[0])
    np.testing.assert_allclose(dmp.goal, d[-1])
    t, y, yd, ydd = dmp.rollout()
    assert y.shape == d.shape and t.shape == (len(d),)
    np.testing.assert_allclose(t, np.arange(len(d)) * DT, atol=1e-9)
    # 50 Gaussians fit this shape to well under a millimetre over 0.3 m (0.3 % of the range);
    # a wrong sign or scale of the forcing term is off by centimetres.
    assert np.abs(y - d).max() < 1e-3


def test_the_rollout_is_consistent_with_its_own_derivatives():
    dmp = bimanual.Dmp.learn(demo(), DT)
    t, y, yd, ydd = dmp.rollout(dt=0.001)
    # Central differences at 1 ms: error ~dt²/6·|y'''| (< 1e-5 here).
    np.testing.assert_allclose(np.gradient(y, t, axis=0)[1:-1], yd[1:-1], atol=1e-4)
    np.testing.assert_allclose(np.gradient(yd, t, axis=0)[1:-1], ydd[1:-1], atol=2e-3)


def test_temporal_scaling_and_linearity_in_start_and_goal():
    dmp = bimanual.Dmp.learn(demo(), DT)
    _, y1, yd1, _ = dmp.rollout(tau=2.0, dt=0.01)
    t2, y2, yd2, _ = dmp.rollout(tau=4.0, dt=0.02)
    # τ and dt scaled together: the same positions (the phase and the discretisation depend on
    # dt/τ only), velocities halved.
    np.testing.assert_allclose(y2, y1, rtol=0, atol=1e-12)
    np.testing.assert_allclose(yd2, yd1 / 2, rtol=0, atol=1e-12)
    assert t2[-1] == pytest.approx(4.0)
    # Without the forcing term's scaling the system is affine in (start, goal): y(a) + y(b) =
    # y(a + b) + y(0, 0).
    a = (np.array([0.1, -0.2]), np.array([0.5, 0.3]))
    b = (np.array([-0.3, 0.05]), np.array([0.2, 0.4]))
    ya = dmp.rollout(*a)[1]
    yb = dmp.rollout(*b)[1]
    yab = dmp.rollout(a[0] + b[0], a[1] + b[1])[1]
    y0 = dmp.rollout(np.zeros(2), np.zeros(2))[1]
    np.testing.assert_allclose(ya + yb, yab + y0, rtol=0, atol=1e-12)
    assert np.allclose(ya[0], a[0])


def test_several_demonstrations_with_their_own_times():
    d1, d2 = demo(150), demo(250) * 1.1
    t1, t2 = np.arange(150) * 0.01, np.arange(250) * 0.012
    dmp = bimanual.Dmp.learn([d1, d2], times=[t1, t2])
    assert dmp.tau == pytest.approx((t1[-1] + t2[-1]) / 2)
    np.testing.assert_allclose(dmp.goal, (d1[-1] + d2[-1]) / 2)


@pytest.mark.parametrize(
    "demos, kwargs, message",
    [
        ([np.zeros((10, 2)), np.zeros((10, 3))], {"dt": 0.01}, "dimensions"),
        ([np.zeros((10, 2))], {}, "dt"),
        ([np.zeros((10, 2))], {"dt": -1.0}, "positive"),
        ([np.full((10, 2), np.nan)], {"dt": 0.01}, "finite|NaN|not"),
        ([np.zeros((10, 2))], {"dt": 0.01, "n_basis": 1}, "basis"),
    ],
)
def test_bad_demonstrations_raise_bad_input(demos, kwargs, message):
    with pytest.raises(bimanual.BadInput, match=message):
        bimanual.Dmp.learn(demos, **kwargs)
