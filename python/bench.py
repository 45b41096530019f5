"""Speed of the Python bindings (a manual benchmark, not a test; build the module in release:
`pip install ./python`).

Prints the per-call time of `Robot.fk` and `Robot.jacobians` against the Rust call they wrap
(`bimanual bench --json`'s `fk_jacobian_us`: both arms' forward kinematics with Jacobians, the
work of one `jacobians` call), so the difference is the bindings' overhead (goal: at most 5 µs);
and, when movement_primitives is installed, `Dmp.learn` / `Dmp.rollout` against its DMP on the
same data (ratio = its time / ours).

    python python/bench.py [--cli target/release/bimanual]
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import bimanual

ROOT = Path(__file__).resolve().parents[1]


def median_us(fn, repeats=2000, rounds=7):
    """The median over `rounds` of the mean time of `repeats` calls (µs)."""
    fn()
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(repeats):
            fn()
        times.append((time.perf_counter() - t0) / repeats * 1e6)
    return float(np.median(times))


def rust_fk_jacobian_us(cli):
    out = subprocess.run([str(cli), "bench", "--json"], capture_output=True, text=True, check=True).stdout
    return json.loads(out)["fk_jacobian_us"]


def demo(n=1000, dims=6):
    t = np.linspace(0.0, 1.0, n)
    y = np.stack([np.sin((k + 1) * np.pi * t) * (k + 1) * 0.1 + t for k in range(dims)], axis=1)
    return t, y


def dmp_comparison():
    try:
        from movement_primitives.dmp import DMP
    except ImportError:
        print("movement_primitives is not installed (pip install movement_primitives): no DMP comparison")
        return
    t, y = demo()
    dt = t[1] - t[0]
    ours_learn = median_us(lambda: bimanual.Dmp.learn([y], dt), repeats=20)
    ours = bimanual.Dmp.learn([y], dt)
    ours_roll = median_us(lambda: ours.rollout(), repeats=20)

    def theirs_learn():
        d = DMP(n_dims=y.shape[1], execution_time=t[-1], dt=dt, n_weights_per_dim=50)
        d.imitate(t, y)
        return d

    theirs = theirs_learn()
    their_learn = median_us(theirs_learn, repeats=5, rounds=3)
    their_roll = median_us(lambda: theirs.open_loop(), repeats=3, rounds=3)
    print(f"Dmp.learn   ({len(t)} samples × {y.shape[1]} dims, 50 basis): ours {ours_learn:9.1f} µs, movement_primitives {their_learn:11.1f} µs, ratio ×{their_learn / ours_learn:.1f}")
    print(f"Dmp.rollout ({len(t)} steps): ours {ours_roll:9.1f} µs, movement_primitives {their_roll:11.1f} µs, ratio ×{their_roll / ours_roll:.1f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cli", default=os.environ.get("BIMANUAL_CLI", ROOT / "target" / "release" / "bimanual"))
    a = ap.parse_args()
    robot = bimanual.Robot()
    q = robot.rest
    fk = median_us(lambda: robot.fk(q))
    jac = median_us(lambda: robot.jacobians(q))
    print(f"Robot.fk        {fk:7.2f} µs per call (both tips, 4×4 each)")
    print(f"Robot.jacobians {jac:7.2f} µs per call (both tips, 6×7 each)")
    if Path(a.cli).exists():
        rust = rust_fk_jacobian_us(a.cli)
        verdict = "within" if jac - rust <= 5.0 else "ABOVE"
        print(f"Rust fk_jacobian_us {rust:.2f} µs: overhead of the bindings {jac - rust:.2f} µs per call ({verdict} the 5 µs goal)")
    else:
        print(f"no CLI at {a.cli}: build it (cargo build --release) to compare with the Rust call", file=sys.stderr)
    dmp_comparison()


if __name__ == "__main__":
    main()
