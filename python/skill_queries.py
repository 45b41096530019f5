"""The skill queries of issue 24, run through the CLI and checked from the written files.

For each robot (the two bundled ones, and YuMi and TIAGo++ of ../shared/data with TOMLs naming only
their URDF, base and tips): `bimanual generate` with the skill of the bundled demonstrations for the
demonstrated carry, a new start, a new goal turned by 0.3 rad, 0.7x and 1.5x the duration, a 4 cm
sphere at the top of the demonstrated lift, the same sphere moving across it at 0.1 m/s, and a goal
3 m away. Every figure of the table is computed here from `trajectory.csv` with Pinocchio's FK (held
joints as bimanual holds them: 0, or mid-range where 0 is outside the limits): the object's centre
(the tips' midpoint) and heading at the first and last rows against the request, the hands' distance
range, and the smallest distance of the carried box and of every primitive collision shape of the
URDF to the sphere where it is at each row's time. Needs `pip install pin numpy`.

    python python/skill_queries.py [--cli target/release/bimanual] [--out skill_queries]
"""

import argparse
import csv
import json
import os
import re
import subprocess
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parent.parent


def robots(shared, out):
    """name -> TOML path: the bundled ones, and base + tips TOMLs written for the shared two."""
    found = {"anthro": ROOT / "robots/dual_anthro.toml", "panda": ROOT / "robots/dual_panda.toml"}
    for name, urdf, base, tips in [
        ("yumi", "urdf/urdf_yumi/yumi.urdf", "yumi_body", ("yumi_link_7_l", "yumi_link_7_r")),
        ("tiago", "urdf/example_robot_data/tiago_dual/tiago_dual.urdf", "torso_lift_link",
         ("hand_left_grasping_frame", "hand_right_grasping_frame")),
    ]:
        path = shared / urdf
        if not path.exists():
            print(f"SKIP {name}: {path} is absent")
            continue
        toml = out / f"{name}.toml"
        toml.write_text(f'name = "{name}"\nurdf = "{path}"\n[left]\nbase = "{base}"\ntip = "{tips[0]}"\n'
                        f'[right]\nbase = "{base}"\ntip = "{tips[1]}"\n')
        found[name] = toml
    return found


def urdf_and_tips(toml):
    text = Path(toml).read_text()
    urdf = re.search(r'^urdf\s*=\s*"([^"]+)"', text, re.M).group(1)
    return (Path(toml).parent / urdf).resolve(), re.findall(r'^tip\s*=\s*"([^"]+)"', text, re.M)


def held_posture(model):
    """Pinocchio's neutral posture with every 1-DOF joint as bimanual holds the joints outside the
    chains: 0, or mid-range where 0 is outside its limits."""
    q0 = pin.neutral(model)
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.nq == 1:
            lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
            if np.isfinite(lo) and np.isfinite(hi) and hi > lo and (lo >= 0 or hi <= 0):
                q0[joint.idx_q] = 0.5 * (lo + hi)
    return q0


def spheres(scene):
    out = []
    for block in Path(scene).read_text().split("[[sphere]]")[1:]:
        c = [float(x) for x in re.search(r"center\s*=\s*\[([^\]]+)\]", block).group(1).split(",")]
        r = float(re.search(r"radius\s*=\s*([0-9.eE+-]+)", block).group(1))
        v = re.search(r"velocity\s*=\s*\[([^\]]+)\]", block)
        out.append((np.array(c), r, np.array([float(x) for x in v.group(1).split(",")] if v else [0.0] * 3)))
    return out


def primitive_distance(p, pose, geom):
    """Signed distance from point p to a URDF primitive at pose (by hand)."""
    kind, a = geom
    q = pose.actInv(p)
    if kind == "sphere":
        return np.linalg.norm(q) - a[0]
    if kind == "box":
        e = np.abs(q) - np.array(a) / 2
        return np.linalg.norm(np.maximum(e, 0)) + min(max(e), 0)
    r, length = a
    if kind == "cylinder":
        dr, dz = np.hypot(q[0], q[1]) - r, abs(q[2]) - length / 2
        return max(dr, dz) if dr <= 0 and dz <= 0 else np.hypot(max(dr, 0), max(dz, 0))
    z = np.clip(q[2], -length / 2, length / 2)
    return np.linalg.norm(q - np.array([0, 0, z])) - r


def collision_primitives(urdf):
    out = []
    for link in ET.parse(urdf).getroot().findall("link"):
        for c in link.findall("collision"):
            o = c.find("origin")
            xyz = [float(x) for x in (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()]
            rpy = [float(x) for x in (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split()]
            g = c.find("geometry")[0]
            if g.tag == "sphere":
                geom = ("sphere", [float(g.get("radius"))])
            elif g.tag == "box":
                geom = ("box", [float(x) for x in g.get("size").split()])
            elif g.tag in ("cylinder", "capsule") and g.get("length"):
                geom = (g.tag, [float(g.get("radius")), float(g.get("length"))])
            else:
                continue
            out.append((link.get("name"), pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz)), geom))
    return out


def box_distance(p, left, right, depth, height):
    """Signed distance from p to the carried box between the tips (by hand)."""
    y = (left - right) / np.linalg.norm(left - right)
    z = np.array([0.0, 0.0, 1.0]) - y * y[2]
    z /= np.linalg.norm(z)
    x = np.cross(y, z)
    v = p - (left + right) / 2
    e = np.array([abs(v @ x) - depth / 2, abs(v @ y) - np.linalg.norm(left - right) / 2, abs(v @ z) - height / 2])
    return np.linalg.norm(np.maximum(e, 0)) + min(max(e), 0)


def check(folder, toml, scene=None, size=(0.2, 0.2)):
    urdf, tips = urdf_and_tips(toml)
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    lines = list(csv.reader(open(folder / "trajectory.csv")))
    names, rows = lines[0][1:], [[float(x) for x in r] for r in lines[1:]]
    q0 = held_posture(model)
    columns = [model.joints[model.getJointId(n)].idx_q for n in names]
    frames = [model.getFrameId(t) for t in tips]
    shapes = collision_primitives(urdf)
    link_frame = {name: model.getFrameId(name) for name, _, _ in shapes}
    obstacles = spheres(scene) if scene else []
    report = json.load(open(folder / "report.json"))
    start, goal = report["request"]["start"], report["request"]["goal"]
    mids, heads, dists = [], [], []
    links = [np.inf] * len(obstacles)
    boxes = [np.inf] * len(obstacles)
    for row in rows:
        q = q0.copy()
        for c, v in zip(columns, row[1:]):
            q[c] = v
        pin.framesForwardKinematics(model, data, q)
        left, right = (data.oMf[f].translation.copy() for f in frames)
        mids.append((left + right) / 2)
        heads.append(np.arctan2(-(left - right)[0], (left - right)[1]))
        dists.append(np.linalg.norm(left - right))
        for o, (centre, radius, velocity) in enumerate(obstacles):
            p = centre + velocity * row[0]
            boxes[o] = min(boxes[o], box_distance(p, left, right, *size) - radius)
            for name, origin, geom in shapes:
                links[o] = min(links[o], primitive_distance(p, data.oMf[link_frame[name]] * origin, geom) - radius)
    wrap = lambda a: abs((a + np.pi) % (2 * np.pi) - np.pi)
    return {
        "start": (np.linalg.norm(mids[0] - start["centre"]) * 1e3, wrap(heads[0] - start["yaw"])),
        "goal": (np.linalg.norm(mids[-1] - goal["centre"]) * 1e3, wrap(heads[-1] - goal["yaw"])),
        "hands": (min(dists), max(dists)),
        "links": [d * 1e3 for d in links] if shapes else None,
        "object": [d * 1e3 for d in boxes],
        "duration": rows[-1][0] - rows[0][0],
        "asked": report["request"]["duration"],
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cli", default=os.environ.get("BIMANUAL_CLI", ROOT / "target/release/bimanual"))
    ap.add_argument("--out", default="skill_queries")
    ap.add_argument("--shared", default=ROOT.parent / "shared/data")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    skill = out / "skill.json"
    subprocess.run([str(a.cli), "learn", "--out", str(skill)], check=True, capture_output=True)

    def generate(folder, args):
        t = time.time()
        p = subprocess.run([str(a.cli), "generate", "--skill", str(skill), "--out", str(folder)] + args,
                           capture_output=True, text=True)
        return p.returncode, time.time() - t

    fmt = lambda v: ",".join(f"{x:.4f}" for x in v)
    print("| robot | query | exit | start err (mm, rad) | goal err (mm, rad) | hands' distance (m) "
          "| links (mm) | object (mm) | duration / asked (s) | job (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, toml in robots(Path(a.shared), out).items():
        demo = out / f"{name}_demonstrated"
        generate(demo, ["--robot", str(toml)])
        r = json.load(open(demo / "report.json"))["request"]
        s, g = r["start"], r["goal"]
        obj = list(csv.DictReader(open(demo / "object.csv")))
        top = max(obj, key=lambda row: float(row["centre_z"]))
        p = [float(top[k]) for k in ("centre_x", "centre_y", "centre_z")]
        still, moving = out / f"{name}_sphere.toml", out / f"{name}_moving.toml"
        still.write_text(f"margin = 0.03\n[[sphere]]\ncenter = [{fmt(p)}]\nradius = 0.04\n")
        at0 = [p[0], p[1] + 0.1 * float(top["time"]), p[2]]
        moving.write_text(f"margin = 0.03\n[[sphere]]\ncenter = [{fmt(at0)}]\nradius = 0.04\nvelocity = [0, -0.1, 0]\n")
        ends = ["--start", fmt(s["centre"] + [s["yaw"]]), "--goal", fmt(g["centre"] + [g["yaw"]])]
        sc, gc, tau = s["centre"], g["centre"], r["duration"]
        queries = [
            ("demonstrated", [], None),
            ("new start", ["--start", fmt([sc[0] + 0.05, sc[1] + 0.05, sc[2] - 0.05, s["yaw"]])], None),
            ("new goal turned 0.3 rad", ["--goal", fmt([gc[0] + 0.05, gc[1] - 0.05, gc[2] + 0.05, g["yaw"] + 0.3])], None),
            ("0.7x duration", ["--duration", f"{0.7 * tau:.3f}"], None),
            ("1.5x duration", ["--duration", f"{1.5 * tau:.3f}"], None),
            ("sphere at the lift's top", ["--obstacles", str(still)] + ends, still),
            ("moving sphere", ["--obstacles", str(moving)] + ends, moving),
            ("goal 3 m away", ["--goal", fmt([gc[0] + 3.0, gc[1], gc[2]])], None),
        ]
        for query, args, scene in queries:
            folder = out / f"{name}_{re.sub(r'[^a-z0-9.]+', '_', query)}"
            code, secs = generate(folder, ["--robot", str(toml)] + args)
            report = json.load(open(folder / "report.json"))
            if report.get("refused"):
                rb = report["robot"]
                print(f"| {name} | {query} | {code} | refused before tracking: the {rb['arm']} hand "
                      f"{rb['distance']:.2f} m from its shoulder, reach {rb['reach']:.2f} m | | | | | | {secs:.2f} |")
                continue
            c = check(folder, toml, scene)
            links = "-" if not scene else ("no shapes" if c["links"] is None else f"{c['links'][0]:.1f}")
            box = f"{c['object'][0]:.1f}" if scene else "-"
            print(f"| {name} | {query} | {code} | {c['start'][0]:.1f}, {c['start'][1]:.4f} | "
                  f"{c['goal'][0]:.1f}, {c['goal'][1]:.4f} | {c['hands'][0]:.4f}–{c['hands'][1]:.4f} | {links} | "
                  f"{box} | {c['duration']:.2f} / {c['asked']:.2f} | {secs:.2f} |")


if __name__ == "__main__":
    main()
