"""Constrained DMPs for two-arm Kinect demonstrations, retargeted to dual-arm URDF robots.

The Rust library ``bimanual`` from Python. Units: metres, radians, seconds. Joint vectors
hold the left arm's joints then the right arm's. Bad input raises ``BadInput`` (the CLI's
message); a result that misses its tolerances is returned with ``verdict.ok == False``.
"""

from os import PathLike
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

_Path = Union[str, "PathLike[str]"]
_Demos = Union[None, _Path, "Recording", Sequence[Union[_Path, "Recording"]]]
_RobotArg = Union[None, _Path, "Robot"]
_Array = npt.NDArray[np.float64]

class Error(Exception):
    """A failure that is not the input's fault (the CLI exits 1 on it)."""

class BadInput(Error):
    """Bad input: a missing or malformed file, an unknown joint or link, a setting out of
    range (the CLI exits 2 on it). The message is the CLI's."""

class Unreachable(Error):
    """A request the robot cannot carry out: a generated carry puts a hand beyond its arm's
    reach, refused before tracking (the CLI exits 3 on it, writing only report.json). The
    message is the CLI's."""

class Recording:
    """Both arms' shoulder, elbow and wrist over time, in the camera's frame (m)."""

    def __init__(
        self,
        times: npt.ArrayLike,
        joints: npt.ArrayLike,
        tracked: Optional[npt.ArrayLike] = None,
        source: str = "python",
    ) -> None:
        """``times`` (n,) s, strictly increasing; ``joints`` (n, 2, 3, 3): side (left, right) ×
        point (shoulder, elbow, wrist) × xyz, NaN where not seen; ``tracked`` (n, 2, 3) bool,
        False where inferred (default all tracked)."""
    @property
    def times(self) -> _Array:
        """Time stamps (s) from 0, shape (n,)."""
    @property
    def joints(self) -> _Array:
        """Positions (m), shape (n, 2, 3, 3); NaN where the joint was not seen."""
    @property
    def tracked(self) -> npt.NDArray[np.bool_]:
        """Whether each joint was measured, shape (n, 2, 3)."""
    @property
    def format(self) -> str:
        """``ntu``, ``msrc12``, ``msr-daily``, ``pku``, ``azure`` or ``csv``."""
    @property
    def source(self) -> str:
        """The file it was read from (or the ``source`` given)."""
    def __len__(self) -> int: ...

def read_recording(path: _Path, format: Optional[str] = None, body: Optional[int] = None) -> Recording:
    """Reads a recording; the format is detected unless given. Raises BadInput."""

class Robot:
    """A dual-arm robot: a TOML configuration beside its URDF, a bundled one, or a URDF with
    the arms' base and tip links."""

    def __init__(self, config: Optional[_Path] = None) -> None:
        """A TOML path, ``"bundled:dual_anthro"`` / ``"bundled:dual_panda"``, or None (the
        bundled anthropomorphic pair)."""
    @staticmethod
    def from_urdf(
        urdf: _Path,
        left_base: str,
        left_tip: str,
        right_base: str,
        right_tip: str,
        name: Optional[str] = None,
    ) -> "Robot":
        """For kinematics and checks; a job needs a TOML file (``toml_text`` is one)."""
    @property
    def name(self) -> str: ...
    @property
    def toml_text(self) -> str: ...
    @property
    def joint_names(self) -> List[str]:
        """The arms' joints, left then right."""
    @property
    def dof(self) -> Tuple[int, int]:
        """Joints per arm, (left, right)."""
    @property
    def links(self) -> Tuple[Tuple[str, str], Tuple[str, str]]:
        """((left_base, left_tip), (right_base, right_tip))."""
    @property
    def limits(self) -> Dict[str, _Array]:
        """``lower``, ``upper`` (NaN where unlimited), ``velocity``, ``acceleration``, ``jerk``,
        each (dof,)."""
    @property
    def rest(self) -> _Array:
        """The rest posture, (dof,)."""
    def fk(self, q: npt.ArrayLike) -> Tuple[_Array, _Array]:
        """The tips' 4×4 poses in the root frame at ``q`` (dof,); (m, 4, 4) each for a batch
        ``q`` of shape (m, dof)."""
    def jacobians(self, q: npt.ArrayLike) -> Tuple[_Array, _Array]:
        """The tips' geometric Jacobians, 6 × (that arm's joints), rows [v; ω] in the root
        frame's axes; (m, 6, n) each for a batch ``q`` of shape (m, dof)."""
    def check(self, samples: int = 200, seed: int = 1) -> Dict[str, Any]:
        """``bimanual check --robot --json`` as a dict."""

class Trajectory:
    """A joint trajectory."""

    @property
    def times(self) -> _Array:
        """(m,) s from 0."""
    @property
    def positions(self) -> _Array:
        """(m, dof) rad (m for prismatic joints)."""
    @property
    def velocities(self) -> _Array:
        """(m, dof) per s."""
    @property
    def accelerations(self) -> _Array:
        """(m, dof) per s²."""
    @property
    def joint_names(self) -> List[str]: ...
    @property
    def duration(self) -> float: ...
    def __len__(self) -> int: ...

class Verdict:
    """Whether a result holds its tolerances."""

    ok: bool
    misses: List[Dict[str, Any]]
    """Most serious first: ``kind``, ``count``, ``worst``, ``message``, ``hint``."""
    def __bool__(self) -> bool: ...

class Result:
    """A finished retargeting or generated carry."""

    @property
    def trajectory(self) -> Trajectory: ...
    @property
    def approach(self) -> Trajectory:
        """From the rest posture to the trajectory's first sample."""
    @property
    def report(self) -> Dict[str, Any]:
        """Equal to ``report.json``."""
    @property
    def verdict(self) -> Verdict: ...
    @property
    def corrected(self) -> Optional[Recording]:
        """The corrected human (a retargeting); None for a generated carry."""
    @property
    def object(self) -> Optional[Tuple[_Array, _Array]]:
        """A generated carry's object path: times (m,), pose (m, 4) = centre xyz, yaw."""
    def write(self, dir: _Path, plots: bool = True) -> None:
        """The CLI's files, all or nothing."""

class HumanOutput:
    """The human side alone (``correct``)."""

    @property
    def corrected(self) -> Recording: ...
    @property
    def plain(self) -> Recording: ...
    @property
    def report(self) -> Dict[str, Any]: ...
    def write(self, dir: _Path, plots: bool = True) -> None: ...

def retarget(
    demos: _Demos = None,
    *,
    robot: _RobotArg = None,
    box_width: Optional[float] = 0.33,
    margin: float = 0.01,
    links: Union[None, str, Tuple[float, float]] = None,
    orientation: Optional[str] = None,
    rate: Optional[float] = None,
    placement: str = "auto",
    mapping: str = "body-relative",
    timing: Optional[str] = None,
    max_slowdown: Optional[float] = None,
    orientation_weight: Optional[float] = None,
    posture_weight: Optional[float] = None,
    elbow_weight: Optional[float] = None,
    smoothness_weight: Optional[float] = None,
    motion_weight: Optional[float] = None,
    safety_distance: Optional[float] = None,
    max_pairs: Optional[int] = None,
    iterations: Optional[int] = None,
    format: Optional[str] = None,
    body: Optional[int] = None,
) -> Result:
    """``bimanual retarget``: demonstrations in, a robot joint trajectory and report out."""

def correct(
    demos: _Demos = None,
    *,
    box_width: Optional[float] = 0.33,
    margin: float = 0.01,
    links: Union[None, str, Tuple[float, float]] = None,
    format: Optional[str] = None,
    body: Optional[int] = None,
) -> HumanOutput:
    """``bimanual correct``: readers, alignment and the two-loop correction."""

def learn(
    demos: _Demos = None,
    *,
    box_width: Optional[float] = 0.33,
    margin: float = 0.01,
    links: Union[None, str, Tuple[float, float]] = None,
    format: Optional[str] = None,
    body: Optional[int] = None,
) -> "Skill":
    """``bimanual learn``: a carrying skill from demonstrations."""

class Skill:
    """A carrying skill, learned once, generated to new poses, durations and obstacles."""

    @staticmethod
    def load(path: _Path) -> "Skill": ...
    @staticmethod
    def from_json(text: str) -> "Skill": ...
    def to_json(self) -> str: ...
    def save(self, path: _Path) -> None: ...
    @property
    def demonstrated(self) -> Dict[str, Any]: ...
    @property
    def constraints(self) -> Dict[str, Any]: ...
    @property
    def version(self) -> int: ...
    def generate(
        self,
        robot: _RobotArg = None,
        start: Optional[Sequence[float]] = None,
        goal: Optional[Sequence[float]] = None,
        duration: Optional[float] = None,
        *,
        obstacles: Optional[_Path] = None,
        object_size: Optional[Tuple[float, float]] = None,
        check_only: bool = False,
        rate: Optional[float] = None,
        orientation: Optional[str] = None,
        timing: Optional[str] = None,
        max_slowdown: Optional[float] = None,
        iterations: Optional[int] = None,
    ) -> Any:
        """A Result, or with ``check_only`` the feasibility dict."""

def check_trajectory(
    trajectory: Union[_Path, Result, Trajectory],
    robot: _RobotArg = None,
    rate: Optional[float] = None,
) -> Dict[str, Any]:
    """``bimanual check --trajectory --json`` as a dict."""

class Dmp:
    """A Dynamic Movement Primitive of any dimension."""

    @staticmethod
    def learn(
        demos: Union[npt.ArrayLike, Sequence[npt.ArrayLike]],
        dt: Optional[float] = None,
        *,
        times: Optional[Sequence[npt.ArrayLike]] = None,
        weights: Optional[Sequence[npt.ArrayLike]] = None,
        n_basis: int = 50,
        alpha_z: float = 25.0,
        beta_z: Optional[float] = None,
        gamma: float = 0.7,
        scale_forcing: bool = False,
    ) -> "Dmp": ...
    def rollout(
        self,
        start: Optional[npt.ArrayLike] = None,
        goal: Optional[npt.ArrayLike] = None,
        tau: Optional[float] = None,
        dt: Optional[float] = None,
        duration: Optional[float] = None,
    ) -> Tuple[_Array, _Array, _Array, _Array]:
        """(times (m,), y (m, d), yd (m, d), ydd (m, d))."""
    @property
    def dim(self) -> int: ...
    @property
    def tau(self) -> float: ...
    @property
    def dt(self) -> float: ...
    @property
    def start(self) -> _Array: ...
    @property
    def goal(self) -> _Array: ...
    @property
    def weights(self) -> _Array:
        """(n_basis, d)."""
