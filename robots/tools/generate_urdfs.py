#!/usr/bin/env python3
"""Writes the two project robots' URDFs from published kinematic parameters.

Not needed to build, run or test bimanual: the URDFs it writes are committed. It is kept so
that the derivation of every number in them can be read and re-run.

* dual_panda.urdf: two Franka Emika Panda arms (7 DoF each) on a fixed torso. Kinematics from
  the modified (Craig) Denavit-Hartenberg table, joint position/velocity/torque limits and
  link masses as published in Franka's robot documentation ("Robot and interface
  specifications"). Collision geometry: primitives sized to the published link envelopes
  (our own approximation, not Franka's meshes).
* dual_anthro.urdf: an anthropomorphic dual arm, 7 DoF per arm (shoulder flexion, abduction,
  rotation; elbow flexion; wrist pronation, flexion, deviation) with upper arm 0.22 m and
  forearm 0.28 m (the demonstrator of the constrained-DMP paper), human-like ranges of motion.
"""
import math
import os

PI = math.pi
HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.dirname(HERE)


def f(v):
    # Shortest text that reads back as the same double: pi/2 stays pi/2 to the last digit.
    return repr(float(v)) if abs(v) > 1e-12 else "0"


def vec(v):
    return " ".join(f(x) for x in v)


def inertial(mass, com=(0, 0, 0), r=0.05):
    # Solid sphere of radius r: I = 2/5 m r^2 (a plausible, positive-definite placeholder
    # for dynamics, which bimanual does not use).
    i = 0.4 * mass * r * r
    return (f'    <inertial><origin xyz="{vec(com)}" rpy="0 0 0"/><mass value="{f(mass)}"/>'
            f'<inertia ixx="{f(i)}" ixy="0" ixz="0" iyy="{f(i)}" iyz="0" izz="{f(i)}"/></inertial>\n')


def cyl(radius, length, xyz=(0, 0, 0), rpy=(0, 0, 0)):
    return (f'    <collision><origin xyz="{vec(xyz)}" rpy="{vec(rpy)}"/>'
            f'<geometry><cylinder radius="{f(radius)}" length="{f(length)}"/></geometry></collision>\n')


def sphere(radius, xyz=(0, 0, 0)):
    return (f'    <collision><origin xyz="{vec(xyz)}" rpy="0 0 0"/>'
            f'<geometry><sphere radius="{f(radius)}"/></geometry></collision>\n')


def box(size, xyz=(0, 0, 0), rpy=(0, 0, 0)):
    return (f'    <collision><origin xyz="{vec(xyz)}" rpy="{vec(rpy)}"/>'
            f'<geometry><box size="{vec(size)}"/></geometry></collision>\n')


def link(name, body="", mass=None, com=(0, 0, 0)):
    s = f'  <link name="{name}">\n'
    if mass is not None:
        s += inertial(mass, com)
    s += body
    s += "  </link>\n"
    return s


def joint(name, jtype, parent, child, xyz=(0, 0, 0), rpy=(0, 0, 0), axis=(0, 0, 1), lim=None):
    s = f'  <joint name="{name}" type="{jtype}">\n'
    s += f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
    s += f'    <origin xyz="{vec(xyz)}" rpy="{vec(rpy)}"/>\n'
    if jtype != "fixed":
        s += f'    <axis xyz="{vec(axis)}"/>\n'
    if lim is not None:
        lo, hi, vel, eff = lim
        s += f'    <limit lower="{f(lo)}" upper="{f(hi)}" velocity="{f(vel)}" effort="{f(eff)}"/>\n'
    s += "  </joint>\n"
    return s


# ---------------------------------------------------------------- Franka Panda
# Modified DH (Craig): T_{i-1,i} = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i) TransZ(d_i).
# As a URDF origin (theta_i = 0): rpy = (alpha, 0, 0), xyz = (a, -d sin(alpha), d cos(alpha)).
PANDA_DH = [  # (a, d, alpha) per joint 1..7, then the flange
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -PI / 2),
    (0.0, 0.316, PI / 2),
    (0.0825, 0.0, PI / 2),
    (-0.0825, 0.384, -PI / 2),
    (0.0, 0.0, PI / 2),
    (0.088, 0.0, PI / 2),
    (0.0, 0.107, 0.0),  # flange (link8)
]
PANDA_Q_MIN = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
PANDA_Q_MAX = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
PANDA_DQ_MAX = [2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100]
PANDA_TAU_MAX = [87, 87, 87, 87, 12, 12, 12]
PANDA_MASS = [4.97, 0.646, 3.229, 3.588, 1.226, 1.667, 0.736, 0.733]  # link1..7, hand
# Collision primitives per link, in the link's own frame (approximate envelopes).
PANDA_COLLISION = {
    0: cyl(0.075, 0.12, (-0.02, 0, 0.06)),
    1: cyl(0.065, 0.14, (0, 0, -0.10)),
    2: cyl(0.065, 0.14, (0, -0.07, 0), (PI / 2, 0, 0)),
    3: cyl(0.06, 0.12, (0, 0, -0.08)),
    4: cyl(0.06, 0.12, (0, 0.07, 0), (PI / 2, 0, 0)) + sphere(0.065, (0, 0, 0)),
    5: cyl(0.055, 0.16, (0, 0, -0.17)) + sphere(0.06, (0, 0.05, -0.02)),
    6: sphere(0.065, (0.05, 0, 0)),
    7: cyl(0.045, 0.06, (0, 0, 0.06)),
}
PANDA_HAND_TCP = 0.1034  # flange to the fingertip centre (Franka hand)


def panda_arm(side, mount_xyz, mount_rpy):
    p = f"{side}_"
    s = ""
    s += joint(f"{p}mount", "fixed", "torso", f"{p}link0", mount_xyz, mount_rpy)
    s += link(f"{p}link0", PANDA_COLLISION[0], 2.8, (-0.025, 0, 0.05))
    for i, (a, d, alpha) in enumerate(PANDA_DH[:7]):
        xyz = (a, -d * math.sin(alpha), d * math.cos(alpha))
        lim = (PANDA_Q_MIN[i], PANDA_Q_MAX[i], PANDA_DQ_MAX[i], PANDA_TAU_MAX[i])
        s += joint(f"{p}joint{i + 1}", "revolute", f"{p}link{i}", f"{p}link{i + 1}", xyz, (alpha, 0, 0), (0, 0, 1), lim)
        s += link(f"{p}link{i + 1}", PANDA_COLLISION[i + 1], PANDA_MASS[i])
    a, d, alpha = PANDA_DH[7]
    s += joint(f"{p}flange", "fixed", f"{p}link7", f"{p}link8", (0, 0, d), (0, 0, 0))
    s += link(f"{p}link8")
    # The Franka hand sits on the flange turned by -45 deg about z; its TCP is 0.1034 m out.
    s += joint(f"{p}hand_mount", "fixed", f"{p}link8", f"{p}hand_body", (0, 0, 0), (0, 0, -PI / 4))
    s += link(f"{p}hand_body", box((0.06, 0.20, 0.08), (0, 0, 0.045)), PANDA_MASS[7], (0, 0, 0.04))
    s += joint(f"{p}tcp", "fixed", f"{p}hand_body", f"{p}hand", (0, 0, PANDA_HAND_TCP))
    s += link(f"{p}hand", box((0.02, 0.08, 0.04), (0, 0, -0.02)))
    return s


def dual_panda():
    s = '<?xml version="1.0"?>\n'
    s += "<!-- Two Franka Emika Panda arms on a fixed torso. Written for bimanual from the\n"
    s += "     published DH parameters and limits (robots/tools/generate_urdfs.py). -->\n"
    s += '<robot name="dual_panda">\n'
    # Torso: a column 1.0 m high with a shoulder plate on top; the arms stand upright on the
    # plate 0.5 m apart (shoulder width for a Panda pair), facing +x, so that a box is carried
    # in front of the torso (see the rest posture in dual_panda.toml).
    s += link("torso", box((0.25, 0.30, 1.0), (-0.18, 0, 0.5)) + box((0.2, 0.72, 0.05), (-0.05, 0, 0.975)), 30.0, (-0.1, 0, 0.5))
    s += panda_arm("left", (0, 0.25, 1.0), (0, 0, 0))
    s += panda_arm("right", (0, -0.25, 1.0), (0, 0, 0))
    s += "</robot>\n"
    return s


# ------------------------------------------------------------ anthropomorphic
UPPER_ARM = 0.22
FOREARM = 0.28
HAND = 0.07  # wrist centre to the palm centre
SHOULDER_Y = 0.18
SHOULDER_Z = 0.45


def anthro_arm(side):
    p = f"{side}_"
    sy = 1.0 if side == "left" else -1.0
    s = ""
    # Zero posture: arm hanging down (-z), palm facing the body. Positive angles mean the
    # same anatomical motion on both sides (axes mirrored where needed).
    s += joint(f"{p}shoulder_mount", "fixed", "torso", f"{p}shoulder_base", (0, sy * SHOULDER_Y, SHOULDER_Z))
    s += link(f"{p}shoulder_base")
    chain = [
        # name, axis, (lower, upper), velocity, effort, origin xyz
        ("shoulder_flexion", (0, -1, 0), (-1.0, 3.0), 3.0, 60.0, (0, 0, 0)),
        ("shoulder_abduction", (sy, 0, 0), (-0.5, 2.8), 3.0, 60.0, (0, 0, 0)),
        ("shoulder_rotation", (0, 0, sy), (-1.5, 1.5), 3.0, 40.0, (0, 0, 0)),
        ("elbow_flexion", (0, -1, 0), (0.0, 2.6), 3.5, 40.0, (0, 0, -UPPER_ARM)),
        ("wrist_pronation", (0, 0, sy), (-1.5, 1.5), 4.0, 10.0, (0, 0, 0)),
        ("wrist_flexion", (0, -1, 0), (-1.2, 1.2), 4.0, 10.0, (0, 0, -FOREARM)),
        ("wrist_deviation", (sy, 0, 0), (-0.4, 0.6), 4.0, 10.0, (0, 0, 0)),
    ]
    links = [
        ("shoulder_flexion_link", "", 0.3),
        ("shoulder_abduction_link", "", 0.3),
        ("upper_arm", cyl(0.045, UPPER_ARM - 0.06, (0, 0, -UPPER_ARM / 2)) + sphere(0.05, (0, 0, 0)), 1.9),
        ("elbow", "", 0.2),
        ("forearm", cyl(0.038, FOREARM - 0.06, (0, 0, -FOREARM / 2)) + sphere(0.042, (0, 0, 0)), 1.2),
        ("wrist", "", 0.1),
        ("wrist_link", cyl(0.03, 0.02, (0, 0, -0.01)), 0.2),
    ]
    parent = f"{p}shoulder_base"
    for (jname, axis, (lo, hi), vel, eff, xyz), (lname, body, mass) in zip(chain, links):
        s += joint(f"{p}{jname}", "revolute", parent, f"{p}{lname}", xyz, (0, 0, 0), axis, (lo, hi, vel, eff))
        s += link(f"{p}{lname}", body, mass)
        parent = f"{p}{lname}"
    s += joint(f"{p}palm", "fixed", parent, f"{p}hand", (0, 0, -HAND))
    s += link(f"{p}hand", box((0.03, 0.09, 0.10), (0, 0, 0.02)), 0.4)
    return s


def dual_anthro():
    s = '<?xml version="1.0"?>\n'
    s += "<!-- Anthropomorphic dual arm, 7 DoF per arm, upper arm 0.22 m, forearm 0.28 m.\n"
    s += "     Written for bimanual (robots/tools/generate_urdfs.py). -->\n"
    s += '<robot name="dual_anthro">\n'
    s += link("torso", box((0.20, 0.24, 0.50), (0, 0, 0.20)) + sphere(0.10, (0, 0, 0.60)), 25.0, (0, 0, 0.2))
    s += anthro_arm("left")
    s += anthro_arm("right")
    s += "</robot>\n"
    return s


if __name__ == "__main__":
    with open(os.path.join(OUT, "dual_panda.urdf"), "w") as fh:
        fh.write(dual_panda())
    with open(os.path.join(OUT, "dual_anthro.urdf"), "w") as fh:
        fh.write(dual_anthro())
