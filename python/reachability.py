"""Whether a run's missed targets are within the robot's reach, checked independently of bimanual
(a manual tool, not a test: Pinocchio's forward kinematics and scipy's bounded least squares).

    pip install pin scipy
    python python/reachability.py ROBOT.toml RUN_DIR [--starts 10] [--branches 16]

`RUN_DIR` is what `bimanual retarget --out RUN_DIR` wrote (`trajectory.csv`, `tracking.csv`,
`report.json`); `ROBOT.toml` the robot TOML it ran with (its `urdf` and the two `tip`s are read).
Prints two JSON lines:

- `reach`: for 16 of the steps `tracking.csv` marks unreachable (the 6 worst and 10 spread), per
  arm whose tip ended more than 10 mm off, the smallest tip-to-target distance any posture within
  the joint limits reaches (position only, `--starts` random starts); `beyond` counts the targets
  no posture puts the tip within 2 mm of: those are out of the arm's workspace whatever the
  tracker does.
- `follow`: the two arms' targets followed step to step (both tips on target, the hands' relative
  rotation held at the written first sample's, each step warm-started from the last) from the
  written first posture and `--branches - 1` random ones (those that reach the first target within
  5 mm): per start, the worst tip error, the
  steps beyond 10 mm, and the largest joint speed as a multiple of its URDF velocity limit at the
  demonstration's clock (a factor the clock would have to slow by; a large one in a single step
  is a change of branch that no clock mends).
"""

import argparse
import csv
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.optimize import least_squares

from skill_queries import held_posture, urdf_and_tips


def load(toml, run):
    urdf, tips = urdf_and_tips(toml)
    model = pin.buildModelFromUrdf(str(urdf))
    q0 = held_posture(model)
    written = list(csv.reader(open(Path(run) / "trajectory.csv")))
    names = written[0][1:]
    steps = list(csv.DictReader(open(Path(run) / "tracking.csv")))
    return model, q0, names, [float(x) for x in written[1][1:]], tips, steps


class Arms:
    def __init__(self, model, q0, names, tips):
        self.model, self.data, self.q0 = model, model.createData(), q0
        self.names = names
        self.columns = [model.joints[model.getJointId(n)].idx_q for n in names]
        self.frames = [model.getFrameId(t) for t in tips]
        # Each arm's columns: the chain joints between its tip and the root.
        self.chains = []
        for f in self.frames:
            j, ids = model.frames[f].parentJoint, []
            while j > 0:
                if model.names[j] in names:
                    ids.append(model.joints[j].idx_q)
                j = model.parents[j]
            self.chains.append(ids[::-1])
        self.lower = np.maximum(model.lowerPositionLimit, -np.pi)
        self.upper = np.minimum(model.upperPositionLimit, np.pi)

    def poses(self, columns, x):
        q = self.q0.copy()
        q[columns] = x
        pin.framesForwardKinematics(self.model, self.data, q)
        return [self.data.oMf[f].copy() for f in self.frames]


def targets(step):
    return [np.array([float(step[f"target_{side}_{c}"]) for c in "xyz"]) for side in ("left", "right")]


def reach(arms, steps, starts, rng):
    missed = [s for s in steps if s["unreachable"] == "1"]
    missed.sort(key=lambda s: -max(float(s["tip_error_left"]), float(s["tip_error_right"])))
    picked = missed[:6] + missed[6 :: max(1, len(missed) // 10)][:10]
    checked, beyond, worst = 0, 0, 0.0
    for step in picked:
        for arm, target in enumerate(targets(step)):
            if float(step[("tip_error_left", "tip_error_right")[arm]]) <= 0.010:
                continue
            columns = arms.chains[arm]
            lo, hi = arms.lower[columns], arms.upper[columns]
            residual = lambda x: arms.poses(columns, x)[arm].translation - target
            best = min(
                np.linalg.norm(residual(least_squares(residual, lo + (hi - lo) * rng.random(len(columns)),
                                                      bounds=(lo, hi), max_nfev=400).x))
                for _ in range(starts)
            )
            checked += 1
            beyond += best > 0.002
            worst = max(worst, best)
    return {"missed_steps": len(missed), "steps": len(steps), "checked": checked, "beyond": int(beyond),
            "worst_mm": round(float(worst) * 1e3, 2)}


def follow(arms, steps, first, branches, rng):
    columns = arms.columns
    lo, hi = arms.lower[columns], arms.upper[columns]
    a, b = arms.poses(columns, np.array(first))
    grip = a.rotation.T @ b.rotation
    goal = [targets(s) for s in steps]
    times = [float(s["time"]) for s in steps]
    speed_limit = arms.model.velocityLimit[columns]

    def solve(t, x0, near=None):
        def residual(x):
            l, r = arms.poses(columns, x)
            parts = [100 * (l.translation - t[0]), 100 * (r.translation - t[1]), (l.rotation.T @ r.rotation - grip).ravel()]
            if near is not None:
                parts.append(1e-3 * (x - near))
            return np.concatenate(parts)

        x = least_squares(residual, np.clip(x0, lo, hi), bounds=(lo, hi), max_nfev=200).x
        l, r = arms.poses(columns, x)
        return x, max(np.linalg.norm(l.translation - t[0]), np.linalg.norm(r.translation - t[1]))

    out = []
    starts = [np.array(first)] + [lo + (hi - lo) * rng.random(len(columns)) for _ in range(branches - 1)]
    for n, x0 in enumerate(starts):
        x, error = solve(goal[0], x0)
        # A start that does not reach the first target (within 5 mm: half the run's tolerance)
        # is not a way to follow the path.
        if error > 0.005:
            out.append({"start": n, "first_target_mm": round(float(error) * 1e3, 2)})
            continue
        worst, beyond, ratio, over = error, 0, 0.0, 0
        for k in range(1, len(goal)):
            y, error = solve(goal[k], x, near=x)
            r = np.max(np.abs(y - x) / (times[k] - times[k - 1]) / speed_limit)
            ratio, over = max(ratio, r), over + (r > 1.0)
            worst, beyond, x = max(worst, error), beyond + (error > 0.010), y
        out.append({"start": n, "worst_mm": round(float(worst) * 1e3, 2), "beyond_10mm": int(beyond),
                    "speed_over_limit_steps": int(over), "max_speed_ratio": round(float(ratio), 2)})
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("toml")
    parser.add_argument("run")
    parser.add_argument("--starts", type=int, default=10)
    parser.add_argument("--branches", type=int, default=16)
    args = parser.parse_args()
    model, q0, names, first, tips, steps = load(args.toml, args.run)
    arms = Arms(model, q0, names, tips)
    # Each check with its own seeded generator: the starts of one do not depend on the other.
    print(json.dumps({"reach": reach(arms, steps, args.starts, np.random.default_rng(1))}), flush=True)
    print(json.dumps({"follow": follow(arms, steps, first, args.branches, np.random.default_rng(1))}), flush=True)


if __name__ == "__main__":
    main()
