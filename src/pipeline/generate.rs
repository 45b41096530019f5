//! `bimanual generate`: a learned skill ([`crate::skill`]) carried by the robot to a new
//! start, goal and duration — the paper's generalisation (Section IV), on the robot's joints.
//!
//! The skill's DMP is rolled out to the object's new start and goal (centre and heading, in
//! the robot's root frame) and duration; the hands are placed on the object at exactly the
//! skill's box width, palms facing along the hand-to-hand axis, the elbows towards where the
//! demonstrations held them. Those targets go through the same tracking, timing, grip
//! projection and checks as a retargeting ([`super::track_and_time`]), and the same files are
//! written, with `object.csv` (the generated object path) instead of the human's files.
//!
//! **Defaults.** Without `start` or `goal`, the demonstrated one is placed at the robot's
//! body: the robot's shoulders' midpoint plus the demonstrated offset (the demonstrations'
//! body frame: x forward, y left, z up) times the robot's arm length over the human's, as the
//! body-relative mapping places a human motion.
//!
//! **Palm axes.** Where the robot TOML gives no `tool_axis`, each candidate pair of the tip
//! frames' axes (their mirror images, those that face at rest: as the placement search's) is
//! tracked along the generated targets, stopping once it misses more than the best so far;
//! the pair that misses least is kept, and its tracking is the run's first pass.

use std::fmt;
use std::ops::ControlFlow;
use std::str::FromStr;
use std::time::Instant;

use serde::Serialize;

use crate::arms::{PerArm, Side};
use crate::ik::{seeds, track_while, Align, ArmTarget, Start, TrackError, TrackSettings, Tracked};
use crate::retarget::{robot_body, RetargetSettings, RobotArmGeometry};
use crate::robot::{CollisionModel, DualArm};
use crate::scene::{CarriedObject, Scene};
use crate::skill::{Skill, SkillError, SkillPath, POSE_DIMS};
use crate::trajectory::JointTrajectory;
use crate::{Real, Vector3};

// A tip within `REACHED` of its target counts as reached while the palm axes are chosen: the
// placement search's threshold.
use super::around::{around, Detour};
use super::placement::REACHED;
use super::report::{Miss, MissKind, RobotFigures, StageTimes};
use super::{
    lap_seconds, track_and_time, Cancel, HumanSettings, IkSettings, Job, PipelineError, Placement, Progress,
    RobotDone, RobotHalf, RobotReport, RobotSource, TimingReport, TimingSettings,
};

/// The longest carry generated (s): a skill's longest duration.
const MAX_DURATION: Real = crate::skill::MAX_SKILL_DURATION;

/// The object's pose: its centre (m) and heading about the vertical (rad; 0: the
/// right-to-left hand axis along +y).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ObjectPose {
    /// Centre (m).
    pub centre: [Real; 3],
    /// Heading (rad).
    pub yaw: Real,
}

impl ObjectPose {
    fn as_array(&self) -> [Real; POSE_DIMS] {
        [self.centre[0], self.centre[1], self.centre[2], self.yaw]
    }
}

/// Why an object pose cannot be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0:?} is not X,Y,Z[,YAW] (metres, radians; numbers within ±1000)")]
pub struct ObjectPoseError(pub String);

impl FromStr for ObjectPose {
    type Err = ObjectPoseError;

    /// `X,Y,Z` or `X,Y,Z,YAW`.
    ///
    /// ```
    /// use bimanual::pipeline::ObjectPose;
    ///
    /// let p: ObjectPose = "0.5, 0, 1.0, 0.3".parse().unwrap();
    /// assert_eq!((p.centre, p.yaw), ([0.5, 0.0, 1.0], 0.3));
    /// assert_eq!("0.5,0,1".parse::<ObjectPose>().unwrap().yaw, 0.0);
    /// assert!("0.5,0".parse::<ObjectPose>().is_err());
    /// assert!("1e308,0,0".parse::<ObjectPose>().is_err());
    /// ```
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || ObjectPoseError(s.to_string());
        let v: Vec<Real> = s
            .split(',')
            .map(|x| x.trim().parse::<Real>().map_err(|_| bad()))
            .collect::<Result<_, _>>()?;
        // Within ±1000 (m, rad): a pose beyond that is a typo, and would overflow the DMP.
        if !(3..=4).contains(&v.len()) || v.iter().any(|x| x.is_nan() || x.abs() > 1e3) {
            return Err(bad());
        }
        Ok(Self {
            centre: [v[0], v[1], v[2]],
            yaw: v.get(3).copied().unwrap_or(0.0),
        })
    }
}

impl fmt::Display for ObjectPose {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let [x, y, z] = self.centre;
        write!(f, "{x},{y},{z},{}", self.yaw)
    }
}

/// A generated carry: the skill, the robot, and where the object goes.
#[derive(Debug, Clone)]
pub struct GenerateJob {
    /// The skill.
    pub skill: Skill,
    /// Where the skill was read from (the report names it).
    pub skill_file: String,
    /// The robot.
    pub robot: RobotSource,
    /// The object's start in the robot's root frame (`None`: the demonstrated one at the
    /// robot's body, module docs).
    pub start: Option<ObjectPose>,
    /// Its goal (`None`: as for `start`).
    pub goal: Option<ObjectPose>,
    /// The carry's duration (s; `None`: the demonstrations').
    pub duration: Option<Real>,
    /// The IK.
    pub ik: IkSettings,
    /// The timing of the written trajectory.
    pub timing: TimingSettings,
    /// Obstacles to carry around (`None`: none).
    pub scene: Option<Scene>,
    /// The carried object's size across the hands' axis: depth and height (m).
    pub object_size: [Real; 2],
}

impl GenerateJob {
    /// A carry of `skill` (read from `skill_file`) on `robot` with everything else at its
    /// default: the demonstrated start, goal and duration, the default IK and timing, no
    /// obstacles, the default object size. Set the other fields with struct update syntax.
    pub fn new(skill: Skill, skill_file: impl Into<String>, robot: RobotSource) -> Self {
        Self {
            skill,
            skill_file: skill_file.into(),
            robot,
            start: None,
            goal: None,
            duration: None,
            ik: IkSettings::default(),
            timing: TimingSettings::default(),
            scene: None,
            object_size: crate::scene::DEFAULT_OBJECT_SIZE,
        }
    }
}

/// The `skill` section of a generated carry's report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SkillSummary {
    /// The skill file.
    pub file: String,
    /// Its format and version.
    pub format: String,
    /// See [`Skill::version`].
    pub version: u32,
    /// The crate version that learned it.
    pub learned_by: String,
    /// The demonstrations it was learned from.
    pub demonstrations: usize,
    /// Their hash ([`crate::skill::Provenance::demonstrations_hash`]).
    pub demonstrations_hash: String,
    /// The box width it holds (m; `None`: no object).
    pub box_width: Option<Real>,
    /// The margin `h` (m).
    pub margin: Real,
}

/// The `request` section: what was asked, defaults filled in.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Request {
    /// The object's start in the robot's root frame.
    pub start: ObjectPose,
    /// Its goal.
    pub goal: ObjectPose,
    /// Whether start and goal were the demonstrated ones placed at the robot's body.
    pub start_default: bool,
    /// See `start_default`.
    pub goal_default: bool,
    /// The carry's duration (s).
    pub duration: Real,
    /// The written trajectory's rate (Hz).
    pub rate: Real,
}

/// How closely the written trajectory carries the object along the generated path: the
/// tips' midpoint against the path's centre and the tips' axis against its heading, at each
/// written sample's place on the path (FK of the written joints).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObjectFigures {
    /// Written samples compared.
    pub samples: usize,
    /// Largest distance of the tips' midpoint from the path's centre (m).
    pub centre_error_max: Real,
    /// Its mean (m).
    pub centre_error_mean: Real,
    /// Largest heading difference (rad).
    pub heading_error_max: Real,
    /// The tips' midpoint at the first written sample from the start (m).
    pub start_error: Real,
    /// At the last written sample from the goal (m).
    pub goal_error: Real,
}

/// The `obstacles` section: the scene, the object path's detours around it, and the smallest
/// clearances of the written trajectory (parry distances at every written sample, each
/// obstacle where it is at that sample's time).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObstacleReport {
    /// The scene file.
    pub scene: String,
    /// The clearance kept from every obstacle (m).
    pub margin: Real,
    /// The carried object's box: depth and height (m; its length spans the hands).
    pub object_size: [Real; 2],
    /// The clearance the object's referring path aims at: the margin, twice the skill's margin
    /// and a slack (m).
    pub referring_needed: Real,
    /// The referring path's displacements.
    pub detours: Vec<Detour>,
    /// Obstacles no detour of the object's path clears: met within the needed clearance at
    /// the start or the goal (which are not moved), or leaving no way through within a metre.
    pub no_detour: Vec<String>,
    /// Per obstacle.
    pub clearances: Vec<ObstacleClearance>,
    /// Whether every link and the object kept the margin from every obstacle at every written
    /// sample.
    pub held: bool,
}

/// The clearances of one obstacle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObstacleClearance {
    /// The obstacle.
    pub name: String,
    /// `sphere`, `box` or `capsule`.
    pub kind: String,
    /// Its velocity (m/s).
    pub velocity: [Real; 3],
    /// The object's referring path's smallest clearance (m).
    pub referring: Real,
    /// The smallest clearance of any robot link over the written samples (m; `None`: no
    /// collision shapes).
    pub links: Option<Real>,
    /// That link.
    pub link: Option<String>,
    /// When (s since the carry's start).
    pub links_time: Option<Real>,
    /// The carried object's smallest clearance (m; `None`: no object).
    pub object: Option<Real>,
    /// When (s).
    pub object_time: Option<Real>,
    /// The links' smallest clearance along the approach (`approach.csv`, before the carry;
    /// the obstacle where it is at t = 0). The approach goes through a via posture where its
    /// straight line would come within the margin (`pipeline::approach`): this says what it
    /// keeps.
    pub approach_links: Option<Real>,
    /// The links' clearance at the rest posture, where the approach starts (m; the obstacle
    /// where it is at t = 0). Below the margin, no approach keeps it.
    pub rest_links: Option<Real>,
}

/// `report.json` of a generated carry.
#[derive(Debug, Clone, Serialize)]
pub struct GenerateReport {
    /// The skill.
    pub skill: SkillSummary,
    /// What was asked.
    pub request: Request,
    /// The object's path as carried.
    pub object: ObjectFigures,
    /// The obstacles and the clearances kept from them (`None`: no scene).
    pub obstacles: Option<ObstacleReport>,
    /// Whether the ends are reachable with the grip held, and the shortest duration.
    pub feasibility: Feasibility,
    /// The robot side, with its verdict (as a retargeting's; no fidelity: there is no human).
    pub robot: RobotReport,
    /// Wall times.
    pub timing: TimingReport,
}

/// Everything a generated carry computes.
#[derive(Debug, Clone)]
pub struct Generated {
    /// The robot.
    pub robot: DualArm,
    /// The generated object path (the skill's rollout), at the job's rate.
    pub path: SkillPath,
    /// Both arms' targets per sample.
    pub targets: Vec<Option<PerArm<ArmTarget>>>,
    /// The tracked steps.
    pub tracked: Tracked,
    /// The joint trajectory, timed along its path, rest to rest.
    pub trajectory: JointTrajectory,
    /// Where along the path's clock each written sample is (s).
    pub path_times: Vec<Real>,
    /// The move from the rest posture to the first posture.
    pub approach: JointTrajectory,
    /// The report, with its verdict.
    pub report: GenerateReport,
    /// The obstacles carried around (the job's).
    pub scene: Option<Scene>,
}

/// The robot-side settings of a generated carry, as a [`Job`] (the same tracker and timing
/// settings as a retargeting's).
fn job_of(g: &GenerateJob) -> Job {
    Job {
        robot: g.robot.clone(),
        human: HumanSettings {
            box_width: g.skill.constraints.box_width,
            margin: g.skill.constraints.margin,
            ..HumanSettings::default()
        },
        ik: g.ik,
        timing: g.timing,
        placement: Placement::Off,
        ..Job::default()
    }
}

/// The demonstrated pose `p` (body frame) placed at the robot's body (module docs).
fn at_body(p: [Real; POSE_DIMS], mid: Vector3, ratio: Real) -> ObjectPose {
    let c = mid + Vector3::new(p[0], p[1], p[2]) * ratio;
    ObjectPose {
        centre: [c.x, c.y, c.z],
        yaw: p[3],
    }
}

/// The targets of the generated path with the given palm axes.
fn targets_of(
    path: &SkillPath,
    geometry: &PerArm<RobotArmGeometry>,
    box_width: Option<Real>,
    facing: bool,
) -> Vec<Option<PerArm<ArmTarget>>> {
    (0..path.trajectory.len())
        .map(|k| {
            let arms = path.arms(k, box_width);
            Some(PerArm::from_fn(|side| {
                let (hand, elbow) = arms[side];
                let other = arms[side.other()].0;
                let g = &geometry[side];
                // The elbow towards where the demonstrations held it, at the robot's
                // upper-arm length from its shoulder (a low-weight task).
                let upper = (elbow - g.shoulder)
                    .try_normalize(1e-9)
                    .unwrap_or_else(|| -Vector3::z());
                ArmTarget {
                    position: hand,
                    orientation: None,
                    align: facing.then(|| Align {
                        tool: g.tool_axis,
                        direction: (other - hand).try_normalize(1e-9).unwrap_or_else(Vector3::y),
                    }),
                    elbow: g.shoulder + upper * g.upper_length,
                }
            }))
        })
        .collect()
}

/// The heading of the right-to-left axis `left − right` about +z (0 along +y).
fn heading(left: Vector3, right: Vector3) -> Real {
    let a = left - right;
    (-a.x).atan2(a.y)
}

/// The difference of two angles, wrapped into [0, π].
fn angle_between(a: Real, b: Real) -> Real {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    d.min(std::f64::consts::TAU - d)
}

/// [`ObjectFigures`] of the written `trajectory` against `path`.
fn object_figures(
    robot: &DualArm,
    path: &SkillPath,
    trajectory: &JointTrajectory,
    path_times: &[Real],
) -> ObjectFigures {
    let nl = robot.left.chain.dof();
    let n = robot.joints().count();
    let (mut sl, mut sr) = (robot.left.chain.state(), robot.right.chain.state());
    let times = &path.trajectory.times;
    let (mut max, mut sum, mut heading_max) = (0.0 as Real, 0.0 as Real, 0.0 as Real);
    let (mut first, mut last) = (Real::NAN, Real::NAN);
    let mut samples = 0;
    let m = trajectory.len();
    for k in 0..m {
        let q = &trajectory.positions[k * n..(k + 1) * n];
        if robot.left.chain.forward(&q[..nl], &mut sl).is_err()
            || robot.right.chain.forward(&q[nl..], &mut sr).is_err()
        {
            continue;
        }
        let (pl, pr) = (sl.tip_position(), sr.tip_position());
        // The path's pose at this sample's place on it (linear between its samples).
        let t = path_times.get(k).copied().unwrap_or(times[0]);
        let i = times
            .partition_point(|&s| s <= t)
            .clamp(1, times.len().max(2) - 1)
            - 1;
        let j = (i + 1).min(times.len() - 1);
        let w = if j > i {
            ((t - times[i]) / (times[j] - times[i])).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let ((ci, hi), (cj, hj)) = (path.object(i), path.object(j));
        let centre = ci * (1.0 - w) + cj * w;
        let e = ((pl + pr) * 0.5 - centre).norm();
        max = max.max(e);
        sum += e;
        heading_max = heading_max.max(angle_between(heading(pl, pr), hi * (1.0 - w) + hj * w));
        if k == 0 {
            first = e;
        }
        if k + 1 == m {
            last = e;
        }
        samples += 1;
    }
    ObjectFigures {
        samples,
        centre_error_max: max,
        centre_error_mean: sum / samples.max(1) as Real,
        heading_error_max: heading_max,
        start_error: first,
        goal_error: last,
    }
}

/// A tracking of the generated targets with one pair of palm axes.
struct Tried {
    axes: PerArm<Vector3>,
    tracked: Tracked,
    /// The damped pass of `tracked` (at the job's motion weight, from its first posture), where
    /// it was tracked alongside.
    damped: Option<Tracked>,
    /// Summed tip excess over `REACHED` (m).
    miss: Real,
    /// Steps with a tip beyond the run's unreachable distance.
    beyond: usize,
}

/// Of the candidate palm axes (the geometry's own where `axes_given`, else the mirrored
/// pairs of the placement search), the pair whose tracking of `path`'s targets misses least
/// (module docs); each stops once it misses more than the best so far, and the search stops at
/// a pair that reaches.
///
/// # Errors
/// The tracker's (the first pair is always tracked in full, so there is always a best).
#[allow(clippy::too_many_arguments)]
fn best_tracking(
    robot: &DualArm,
    shapes: Option<&CollisionModel>,
    geometry: &PerArm<RobotArmGeometry>,
    path: &SkillPath,
    job: &Job,
    settings: &TrackSettings,
    facing: bool,
    axes_given: bool,
    cancel: &Cancel,
) -> Result<Tried, TrackError> {
    let settings = *settings;
    let start_seeds = seeds(robot, settings.random_seeds);
    let times = &path.trajectory.times;
    // The damped pass alongside the first pair's, where a core is spare and the pass would
    // be tracked.
    let damped_settings = super::damped_beside(job, shapes, &settings);
    let pairs = if axes_given || !facing {
        vec![(geometry.left.tool_axis, geometry.right.tool_axis)]
    } else {
        super::placement::mirrored_axes(geometry)
    };
    let mut best: Option<Tried> = None;
    for (l, r) in pairs {
        let mut g = *geometry;
        (g.left.tool_axis, g.right.tool_axis) = (l, r);
        let targets = targets_of(path, &g, job.human.box_width, facing);
        let start = Start {
            seeds: &start_seeds,
            box_width: crate::ik::approach_width(&settings, &targets),
            stop: Some(cancel.flag()),
        };
        let bound = best.as_ref().map_or(Real::INFINITY, |b| b.miss);
        let (mut miss, mut beyond) = (0.0, 0);
        let far = settings.unreachable_distance;
        // The posture after the first step goes to the damped pass where it runs alongside.
        let track = |mut first_posture: Option<std::sync::mpsc::Sender<Vec<Real>>>| {
            track_while(robot, shapes, &targets, times, &settings, &start, |_, rec, q| {
                if let Some(to) = first_posture.take() {
                    // The damped pass waits for it (a send fails only where it is gone).
                    to.send(q.to_vec()).ok();
                }
                let excess =
                    (rec.tip_error.left - REACHED).max(0.0) + (rec.tip_error.right - REACHED).max(0.0);
                miss += if excess.is_finite() { excess } else { 1.0 };
                let farthest = rec.tip_error.left.max(rec.tip_error.right);
                if farthest.is_nan() || farthest > far {
                    beyond += 1;
                }
                if miss > bound || cancel.is_cancelled() {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            })
        };
        // The first pair is the one chosen where it reaches: its damped pass (the one
        // `track_and_time` makes, at the demonstration's clock from the first step's posture)
        // on the spare core meanwhile.
        let damped_here = damped_settings.as_ref().filter(|_| best.is_none());
        let (tracked, damped) =
            super::with_damped_beside(damped_here, robot, shapes, &targets, times, cancel, track);
        let tracked = tracked?;
        if cancel.is_cancelled() {
            break;
        }
        if tracked.steps.len() == targets.len() && miss <= bound {
            let reached = miss <= REACHED;
            best = Some(Tried {
                axes: PerArm::new(l, r),
                tracked,
                damped,
                miss,
                beyond,
            });
            if reached {
                break;
            }
        }
    }
    // The first pair has no bound to stop at: it is complete, and the best.
    best.ok_or(TrackError::Lengths {
        targets: path.trajectory.len(),
        times: 0,
    })
}

/// One end of a carry: where the IK from several starting postures gets the hands.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EndCheck {
    /// Both tips within the run's unreachable distance of their targets, the hands' distance
    /// within the margin of the box width, and (with obstacles) the robot and the object at
    /// least the scene's margin from every obstacle.
    pub reachable: bool,
    /// Each tip's distance from its target (m).
    pub tip_error: PerArm<Real>,
    /// The hands' distance from the box width (m; `None`: no box).
    pub box_width_error: Option<Real>,
    /// The smallest clearance of the links and the object to any obstacle there (m; `None`:
    /// no obstacles).
    pub obstacle_clearance: Option<Real>,
}

impl EndCheck {
    /// The summed tip and width errors (m), for ranking palm axes.
    fn miss(&self) -> Real {
        let m = self.tip_error.left + self.tip_error.right + self.box_width_error.unwrap_or(0.0);
        if m.is_finite() {
            m
        } else {
            Real::INFINITY
        }
    }
}

/// The `feasibility` section: the carry's ends, and how fast its path could go.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Feasibility {
    /// The start.
    pub start: EndCheck,
    /// The goal.
    pub goal: EndCheck,
    /// The shortest duration the robot's limits allow along the tracked path, timed at the
    /// limits with no cap on the path's speed (s; `None` for a check-only run, which tracks
    /// nothing).
    pub shortest_duration: Option<Real>,
    /// Wall time of the check (s; for a full run, of the whole job so far).
    pub seconds: Real,
}

type EndChecks = (EndCheck, EndCheck);

#[allow(clippy::too_many_arguments)]
/// The IK at the first and last targets of `path` (each from the tracker's starting postures,
/// as the approach to a first target; `warm`: the tracked postures there, tried first), with
/// the palm axes of `geometry`.
fn end_checks(
    robot: &DualArm,
    shapes: Option<&CollisionModel>,
    settings: &TrackSettings,
    path: &SkillPath,
    geometry: &PerArm<RobotArmGeometry>,
    box_band: Option<(Real, Real)>,
    facing: bool,
    warm: Option<[&[Real]; 2]>,
) -> Result<EndChecks, PipelineError> {
    let targets = targets_of(path, geometry, box_band.map(|b| b.0), facing);
    let start_seeds = seeds(robot, settings.random_seeds);
    let times = &path.trajectory.times;
    let margin = shapes.and_then(CollisionModel::scene).map(|s| s.margin);
    let check = |k: usize, first: Option<&[Real]>| -> Result<EndCheck, PipelineError> {
        let t = targets[k].as_ref().ok_or(TrackError::Lengths {
            targets: targets.len(),
            times: times.len(),
        })?;
        let clock = crate::ik::StepClock::new(0, 1, times[k], None);
        let far = settings.unreachable_distance;
        let width = box_band.map(|b| b.0);
        let mut tracker = crate::ik::Tracker::new(robot, shapes, settings)?;
        // The tracked posture there first, where there is one: the IK ends at once where the
        // carry got there; else (or where it did not) from every starting posture.
        let mut rec = None;
        if let Some(q) = first {
            let r = tracker.approach(&clock, Some(t), std::slice::from_ref(&q.to_vec()), width, None)?;
            if r.tip_error.left.max(r.tip_error.right) <= far {
                rec = Some(r);
            }
        }
        let rec = match rec {
            Some(r) => r,
            None => tracker.approach(&clock, Some(t), &start_seeds, width, None)?,
        };
        let nl = robot.left.chain.dof();
        let (mut sl, mut sr) = (robot.left.chain.state(), robot.right.chain.state());
        robot.left.chain.forward(&tracker.q()[..nl], &mut sl)?;
        robot.right.chain.forward(&tracker.q()[nl..], &mut sr)?;
        let obstacle_clearance = shapes.filter(|s| s.scene().is_some()).map(|s| {
            s.clearances(&sl, &sr, times[k] - times[0])
                .iter()
                .flat_map(|c| c.link.map(|l| l.0).into_iter().chain(c.object))
                .fold(Real::INFINITY, Real::min)
        });
        let box_width_error = box_band.map(|(w, _)| (rec.tip_distance - w).abs());
        let reachable = rec.tip_error.left.max(rec.tip_error.right) <= far
            && box_width_error.is_none_or(|e| e <= box_band.map_or(0.0, |b| b.1))
            && obstacle_clearance.is_none_or(|d| d >= margin.unwrap_or(0.0));
        Ok(EndCheck {
            reachable,
            tip_error: rec.tip_error,
            box_width_error,
            obstacle_clearance,
        })
    };
    Ok((
        check(0, warm.map(|w| w[0]))?,
        check(targets.len() - 1, warm.map(|w| w[1]))?,
    ))
}

/// The tracked path timed at the robot's limits with no cap on its speed (s): the shortest
/// duration they allow for it (`None` where it cannot be timed).
fn shortest_duration(robot: &DualArm, tracked: &Tracked, times: &[Real], rate: Real) -> Option<Real> {
    let names: Vec<String> = robot.joints().map(|j| j.name.clone()).collect();
    let limits = robot.timing_limits();
    let path =
        crate::trajectory::param::JointPath::within_limits(times, &tracked.positions, names.len(), limits)
            .ok()?;
    crate::trajectory::param::parameterize(
        &path,
        names,
        limits,
        &crate::trajectory::param::TimingOptions {
            rate,
            speed_cap: None,
            max_duration: None,
        },
    )
    .ok()
    .map(|t| t.duration)
}

/// Tracking passes with moving obstacles met at the written times, after the first.
const MOVING_PASSES: usize = 3;

/// Each path time of `times` at its written time: where the timing put that place of the path
/// (linear between the written samples; `path_times` is the path clock of each).
fn written_step_times(times: &[Real], timed: &super::Timed) -> Vec<Real> {
    let (s, w) = (&timed.path_times, &timed.trajectory.times);
    let w0 = w.first().copied().unwrap_or(0.0);
    times
        .iter()
        .map(|&t| {
            // The last written sample at or before t on the path's clock.
            let j = s.partition_point(|&x| x <= t);
            match j {
                0 => w0,
                j if j >= s.len() => w[s.len() - 1] - w0,
                j => {
                    let (a, b) = (s[j - 1], s[j]);
                    let f = if b > a { (t - a) / (b - a) } else { 0.0 };
                    w[j - 1] + f * (w[j] - w[j - 1]) - w0
                }
            }
        })
        .collect()
}

/// At most this many body–obstacle rows per QP (the closest).
const OBSTACLE_ROWS: usize = 16;
/// The IK keeps this much more than the scene's margin from obstacles (m): the timing's
/// spline between tracked postures cuts corners by about a millimetre.
const OBSTACLE_SLACK: Real = 0.005;

/// One start and goal tried: the object path, its tracking, and its detours around obstacles.
struct Attempt {
    start: ObjectPose,
    goal: ObjectPose,
    path: SkillPath,
    tried: Tried,
    detoured: Option<super::around::Around>,
}

/// The `obstacles` section from the written `trajectory` (FK per sample, parry distances to
/// each obstacle at the sample's time since the carry's start).
fn obstacle_report(
    robot: &DualArm,
    shapes: &CollisionModel,
    scene: &Scene,
    object_size: [Real; 2],
    detoured: Option<&super::around::Around>,
    trajectory: &JointTrajectory,
    approach: &JointTrajectory,
) -> ObstacleReport {
    let nl = robot.left.chain.dof();
    let n = robot.joints().count();
    let (mut sl, mut sr) = (robot.left.chain.state(), robot.right.chain.state());
    let m = scene.obstacles.len();
    let mut links: Vec<Option<(Real, usize, Real)>> = vec![None; m];
    let mut objects: Vec<Option<(Real, Real)>> = vec![None; m];
    let t0 = trajectory.times.first().copied().unwrap_or(0.0);
    for k in 0..trajectory.len() {
        let q = &trajectory.positions[k * n..(k + 1) * n];
        if robot.left.chain.forward(&q[..nl], &mut sl).is_err()
            || robot.right.chain.forward(&q[nl..], &mut sr).is_err()
        {
            continue;
        }
        let t = trajectory.times[k] - t0;
        for (o, c) in shapes.clearances(&sl, &sr, t).into_iter().enumerate() {
            if let Some((d, link)) = c.link {
                if links[o].is_none_or(|x| d < x.0) {
                    links[o] = Some((d, link, t));
                }
            }
            if let Some(d) = c.object {
                if objects[o].is_none_or(|x| d < x.0) {
                    objects[o] = Some((d, t));
                }
            }
        }
    }
    let approach_links = super::approach::link_clearances(robot, shapes, &approach.positions);
    let rest_links = super::approach::link_clearances(
        robot,
        shapes,
        &approach.positions[..n.min(approach.positions.len())],
    );
    let clearances: Vec<ObstacleClearance> = scene
        .obstacles
        .iter()
        .enumerate()
        .map(|(o, ob)| ObstacleClearance {
            name: ob.name.clone(),
            kind: ob.kind().to_string(),
            velocity: [ob.velocity.x, ob.velocity.y, ob.velocity.z],
            referring: detoured.map_or(Real::NAN, |a| a.referring_clearance[o]),
            links: links[o].map(|x| x.0),
            link: links[o].map(|x| shapes.link_name(x.1).to_string()),
            links_time: links[o].map(|x| x.2),
            object: objects[o].map(|x| x.0),
            object_time: objects[o].map(|x| x.1),
            approach_links: approach_links.get(o).copied().flatten(),
            rest_links: rest_links.get(o).copied().flatten(),
        })
        .collect();
    let held = clearances.iter().all(|c| {
        [c.links, c.object, c.approach_links]
            .iter()
            .all(|v| v.is_none_or(|d| d >= scene.margin))
    });
    ObstacleReport {
        scene: scene.source.clone(),
        margin: scene.margin,
        object_size,
        referring_needed: detoured.map_or(Real::NAN, |a| a.needed),
        detours: detoured.map(|a| a.detours.clone()).unwrap_or_default(),
        no_detour: detoured.map(|a| a.blocked.clone()).unwrap_or_default(),
        clearances,
        held,
    }
}

/// The miss of a carry that came closer to an obstacle than the margin.
fn obstacle_miss(r: &ObstacleReport) -> Option<Miss> {
    if r.held {
        return None;
    }
    let short: Vec<(&ObstacleClearance, Real, String)> = r
        .clearances
        .iter()
        .flat_map(|c| {
            let link = c
                .links
                .filter(|&d| d < r.margin)
                .map(|d| (c, d, format!("link `{}`", c.link.as_deref().unwrap_or("?"))));
            let object = c
                .object
                .filter(|&d| d < r.margin)
                .map(|d| (c, d, "the carried object".to_string()));
            let approach = c.approach_links.filter(|&d| d < r.margin).map(|d| {
                let what = if c.rest_links.is_some_and(|r| r <= d) {
                    "the rest posture, where the approach starts,"
                } else {
                    "a link on the approach"
                };
                (c, d, what.to_string())
            });
            link.into_iter().chain(object).chain(approach)
        })
        .collect();
    let (c, worst, what) = short.iter().min_by(|a, b| a.1.total_cmp(&b.1))?;
    Some(Miss {
        kind: MissKind::ObstacleClearance,
        count: short.len(),
        worst: *worst,
        message: if *worst < 0.0 {
            format!(
                "{what} overlaps obstacle `{}` by {:.1} mm (the scene's margin is {:.1} mm)",
                c.name,
                -worst * 1e3,
                r.margin * 1e3
            )
        } else {
            format!(
                "{what} comes within {:.1} mm of obstacle `{}` (the scene's margin is {:.1} mm)",
                worst * 1e3,
                c.name,
                r.margin * 1e3
            )
        },
        hint: if c.rest_links.is_some_and(|d| d <= *worst) {
            format!(
                "the robot starts within the margin of `{}`: move the obstacle away from the rest posture, or give one clear of it ([left] / [right] rest in the robot TOML)",
                c.name
            )
        } else if r.no_detour.contains(&c.name) {
            format!(
                "no detour of the object's path clears `{}` (it is within the clearance at the start or the goal, or leaves no way through): move the start and goal away from it",
                c.name
            )
        } else {
            "give a start and goal farther from the obstacle, a longer --duration, or a smaller --object-size"
                .into()
        },
    })
}

/// The sampled reach is a lower bound of the true one (by well under 5 %): a hand is out of
/// reach only beyond this factor on it.
const REACH_SLACK: Real = 1.05;

/// Where the generated path puts a hand beyond its arm's reach from its shoulder point, the
/// sample where a hand is farthest beyond it (by its share of the reach; a NaN position
/// first): its time (s), the arm, the distance and the reach (m).
fn out_of_reach(
    path: &SkillPath,
    geometry: &PerArm<RobotArmGeometry>,
    box_width: Option<Real>,
) -> Option<(Real, Side, Real, Real)> {
    let mut worst: Option<(Real, (Real, Side, Real, Real))> = None;
    for k in 0..path.trajectory.len() {
        let arms = path.arms(k, box_width);
        for side in Side::BOTH {
            let g = &geometry[side];
            let d = (arms[side].0 - g.shoulder).norm();
            if d.is_nan() {
                return Some((path.trajectory.times[k], side, d, g.length));
            }
            let share = d / g.length;
            if d > REACH_SLACK * g.length && worst.is_none_or(|(w, _)| share > w) {
                worst = Some((share, (path.trajectory.times[k], side, d, g.length)));
            }
        }
    }
    worst.map(|(_, w)| w)
}

/// Offsets (forward, vertical; in the robot's arm lengths) tried for a demonstrated start or
/// goal placed at the robot's body, nearest first: the first at which the carry holds the
/// run's tolerance is kept.
const DEFAULT_OFFSETS: [(Real, Real); 9] = [
    (0.0, 0.0),
    (0.1, 0.0),
    (0.0, 0.1),
    (0.1, 0.1),
    (0.2, 0.0),
    (0.2, 0.1),
    (0.0, 0.2),
    (0.2, 0.2),
    (0.3, 0.1),
];

/// [`generate_with`] without progress.
///
/// # Errors
/// [`PipelineError`].
pub fn generate(job: &GenerateJob) -> Result<Generated, PipelineError> {
    generate_with(job, &mut |_| {})
}

/// Rolls the skill out to the job's start, goal and duration on its robot, and tracks and
/// times it (module docs); `progress` sees each stage and each tracked sample.
///
/// # Errors
/// [`PipelineError`]: the settings, the robot, the skill's rollout (e.g. a non-positive
/// duration). A carry that misses its tolerances is not an error but a report whose verdict
/// says so.
pub fn generate_with(
    g: &GenerateJob,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<Generated, PipelineError> {
    generate_cancellable(g, progress, &Cancel::default())
}

/// [`generate_with`] that stops once `cancel` is cancelled ([`Cancel`]).
///
/// # Errors
/// As [`generate_with`], and [`PipelineError::Cancelled`].
pub fn generate_cancellable(
    g: &GenerateJob,
    progress: &mut dyn FnMut(Progress<'_>),
    cancel: &Cancel,
) -> Result<Generated, PipelineError> {
    let started = Instant::now();
    match run_generate(g, progress, false, cancel, started, 1.0)? {
        // Where the grip held at every tracked posture but not between them at the written
        // samples (the spline through closed-chain postures does not close the chain between
        // them), again with the path tracked at twice the rate, so that the spline
        // interpolates half as far, written at the job's rate; kept where its verdict holds
        // (as a retargeting does). A retry that fails leaves the first run and its miss; only
        // a cancellation ends the job.
        Outcome::Generated(done) if done.report.robot.only_written_grip_misses() => {
            match run_generate(g, progress, false, cancel, started, 2.0) {
                Ok(Outcome::Generated(finer)) if finer.report.robot.verdict.ok => Ok(*finer),
                Err(PipelineError::Cancelled) => Err(PipelineError::Cancelled),
                _ => Ok(*done),
            }
        }
        Outcome::Generated(done) => Ok(*done),
        // Not asked for: a check-only run returns before tracking.
        Outcome::Checked(_) => Err(PipelineError::Track(TrackError::Lengths { targets: 0, times: 0 })),
    }
}

/// Whether the job's start and goal are reachable with the grip held (multi-start IK at both
/// ends, palm axes as a carry picks them), without tracking the carry: what
/// `generate --check-only` prints. The reach pre-check runs first (its refusal is an error, as
/// for [`generate`]).
///
/// # Errors
/// As [`generate`].
pub fn check_feasibility(g: &GenerateJob) -> Result<Checked, PipelineError> {
    match run_generate(g, &mut |_| {}, true, &Cancel::default(), Instant::now(), 1.0)? {
        Outcome::Checked(c) => Ok(c),
        Outcome::Generated(_) => Err(PipelineError::Track(TrackError::Lengths { targets: 0, times: 0 })),
    }
}

/// What [`run_generate`] gives.
enum Outcome {
    Generated(Box<Generated>),
    Checked(Checked),
}

/// A check-only run's answer.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Checked {
    /// The start checked (the request's, or the demonstrated one at the robot's body).
    pub start: ObjectPose,
    /// The goal checked.
    pub goal: ObjectPose,
    /// The answer.
    pub feasibility: Feasibility,
}

/// [`generate_with`], or with `check_only` the feasibility of its ends alone; the job started
/// at `start_clock`, and its path is rolled out and tracked at `track_factor` times the rate
/// it is written at.
fn run_generate(
    g: &GenerateJob,
    progress: &mut dyn FnMut(Progress<'_>),
    check_only: bool,
    cancel: &Cancel,
    start_clock: Instant,
    track_factor: Real,
) -> Result<Outcome, PipelineError> {
    let job = job_of(g);
    job.validate()?;
    let rate = job.timing.rate.unwrap_or(TimingSettings::DEFAULT_RATE);
    let path_dt = 1.0 / (rate * track_factor);
    {
        // At least three samples at the rate (the timing needs them), at most an hour (a
        // carry's samples are held in memory); without --duration, the skill's own.
        let d = g.duration.unwrap_or(g.skill.dmp.tau);
        crate::settings::within(
            if g.duration.is_some() {
                "duration"
            } else {
                "the skill's duration (its DMP's tau)"
            },
            d,
            (3.0 / rate).max(0.1),
            MAX_DURATION,
            "a duration of at least 0.1 s and three samples at the rate, at most 3600 s",
        )?;
    }
    let robot = job.robot.load()?;
    let mut lap = Instant::now();
    let mut stages = StageTimes::default();
    let mut geometry = PerArm::try_from_fn(|side| RobotArmGeometry::of(&robot, side))?;
    let (mid, robot_length) = robot_body(&geometry);
    let c = &g.skill.constraints;
    let human_length = 0.5 * (c.upper_arm.left + c.forearm.left + c.upper_arm.right + c.forearm.right);
    let ratio = robot_length / human_length;
    let demo = &g.skill.demonstrated;
    let facing = job.facing();
    let object = job.human.box_width.map(|_| CarriedObject { size: g.object_size });
    let mut shapes = CollisionModel::new(&robot);
    let has_shapes = shapes.has_arm_shapes(Side::Left) && shapes.has_arm_shapes(Side::Right);
    if let Some(scene) = &g.scene {
        shapes = shapes.with_scene(scene.clone(), object.clone());
    }
    // With obstacles, the links' and the object's distances to them are constrained even where
    // the arms have no shapes to keep apart.
    let shapes_used = (has_shapes || g.scene.is_some()).then_some(&shapes);
    let mut settings = job.track_settings(facing, job.human.box_width.is_some());
    if let Some(scene) = &g.scene {
        settings.step.obstacle_rows = OBSTACLE_ROWS;
        settings.step.obstacle_distance = scene.margin + OBSTACLE_SLACK;
    }
    stages.robot_s = lap_seconds(&mut lap);
    let axes_given = robot.left.config.tool_axis.is_some() && robot.right.config.tool_axis.is_some();
    if facing && !axes_given {
        progress(Progress::Placing);
    }
    // The request's start and goal, or the demonstrated ones at the robot's body, moved
    // forward and up (DEFAULT_OFFSETS) until the carry holds the run's tolerance.
    let offsets: &[(Real, Real)] = if g.start.is_some() && g.goal.is_some() {
        &DEFAULT_OFFSETS[..1]
    } else {
        &DEFAULT_OFFSETS
    };
    // `axes`: the palm axes to keep (the first offset's choice, at the later offsets: each
    // offset trying every pair would multiply the search by six).
    type Planned = (ObjectPose, ObjectPose, SkillPath, Option<super::around::Around>);
    let plan = |(dx, dz): (Real, Real)| -> Result<Planned, PipelineError> {
        let shift = Vector3::new(dx, 0.0, dz) * robot_length;
        let start = g.start.unwrap_or_else(|| at_body(demo.start, mid + shift, ratio));
        let goal = g.goal.unwrap_or_else(|| at_body(demo.goal, mid + shift, ratio));
        let mut path = g
            .skill
            .rollout(start.as_array(), goal.as_array(), g.duration, path_dt)
            .map_err(PipelineError::Skill)?;
        let mut detoured = None;
        if let (Some(scene), Some(object)) = (&g.scene, &object) {
            let plain = &path;
            let reach_share = |k: usize, shift: &Vector3| {
                let arms = plain.arms(k, job.human.box_width);
                Side::BOTH
                    .iter()
                    .map(|&side| {
                        let g = &geometry[side];
                        (arms[side].0 + shift - g.shoulder).norm() / g.length
                    })
                    .fold(0.0, Real::max)
            };
            let a = around(
                &g.skill,
                plain,
                scene,
                object,
                start.as_array(),
                goal.as_array(),
                g.duration,
                path_dt,
                &reach_share,
                REACH_SLACK,
            )
            .map_err(PipelineError::Skill)?;
            path = a.path.clone();
            detoured = Some(a);
        }
        // A request that cannot work at all says so before tracking.
        if let Some((time, side, distance, reach)) = out_of_reach(&path, &geometry, job.human.box_width) {
            return Err(PipelineError::OutOfReach {
                robot: robot.config.name.clone(),
                time,
                arm: side.name(),
                distance,
                reach,
            });
        }
        Ok((start, goal, path, detoured))
    };
    let box_band = job.human.box_width.map(|w| (w, job.human.margin));
    if check_only {
        // The start and goal the run would take: the request's, or the demonstrated ones at
        // the first offset whose ends are both reachable (the closest of all otherwise).
        let pairs = if axes_given || !facing {
            vec![(geometry.left.tool_axis, geometry.right.tool_axis)]
        } else {
            super::placement::mirrored_axes(&geometry)
        };
        let mut best: Option<(Real, Checked)> = None;
        'offsets: for &offset in offsets {
            let (start, goal, path, _) = match plan(offset) {
                Ok(p) => p,
                // A later offset out of reach is no candidate; the first one's refusal is the
                // answer.
                Err(PipelineError::OutOfReach { .. }) if best.is_some() => continue,
                Err(e) => return Err(e),
            };
            for &(l, r) in &pairs {
                let mut gm = geometry;
                (gm.left.tool_axis, gm.right.tool_axis) = (l, r);
                let (a, b) = end_checks(&robot, shapes_used, &settings, &path, &gm, box_band, facing, None)?;
                let miss = a.miss() + b.miss();
                let both = a.reachable && b.reachable;
                if best.as_ref().is_none_or(|x| miss < x.0) {
                    let feasibility = Feasibility {
                        start: a,
                        goal: b,
                        shortest_duration: None,
                        seconds: 0.0,
                    };
                    best = Some((
                        miss,
                        Checked {
                            start,
                            goal,
                            feasibility,
                        },
                    ));
                }
                if both {
                    break 'offsets;
                }
            }
        }
        let Some((_, mut checked)) = best else {
            return Err(PipelineError::Track(TrackError::Lengths { targets: 0, times: 0 }));
        };
        checked.feasibility.seconds = start_clock.elapsed().as_secs_f64();
        return Ok(Outcome::Checked(checked));
    }
    let attempt = |offset: (Real, Real), axes: Option<PerArm<Vector3>>| -> Result<Attempt, PipelineError> {
        let (start, goal, path, detoured) = plan(offset)?;
        let mut with_axes = geometry;
        if let Some(a) = axes {
            for side in Side::BOTH {
                with_axes[side].tool_axis = a[side];
            }
        }
        let given = axes_given || axes.is_some();
        let tried = best_tracking(
            &robot,
            shapes_used,
            &with_axes,
            &path,
            &job,
            &settings,
            facing,
            given,
            cancel,
        );
        // A cancelled search stops short of any complete pair: cancelled, not an error.
        cancel.check()?;
        let tried = tried?;
        Ok(Attempt {
            start,
            goal,
            path,
            tried,
            detoured,
        })
    };
    let mut chosen = attempt(offsets[0], None)?;
    let first_axes = chosen.tried.axes;
    // A default start is where the object is picked up: one the tips reach only to within
    // more than END_DISTANCE (at the edge of the arms' reach) is no better than a miss while a
    // later offset holds the run's tolerance with the start reached.
    let start_off = |a: &Attempt| {
        g.start.is_none()
            && a.tried
                .tracked
                .steps
                .first()
                .is_some_and(|s| s.tip_error.left.max(s.tip_error.right) > super::END_DISTANCE)
    };
    let good = |a: &Attempt| a.tried.beyond == 0 && !start_off(a);
    for &offset in &offsets[1..] {
        if good(&chosen) {
            break;
        }
        // An offset that puts a hand out of reach is no candidate.
        let next = match attempt(offset, Some(first_axes)) {
            Ok(next) => next,
            Err(PipelineError::OutOfReach { .. }) => continue,
            Err(e) => return Err(e),
        };
        if next.tried.miss < chosen.tried.miss || (good(&next) && chosen.tried.beyond == 0) {
            chosen = next;
        }
    }
    let Attempt {
        start,
        goal,
        path,
        tried,
        detoured,
    } = chosen;
    for side in Side::BOTH {
        geometry[side].tool_axis = tried.axes[side];
    }
    let (searched, damped_ahead) = (Some(tried.tracked), tried.damped);
    stages.placement_s = lap_seconds(&mut lap);
    let targets = targets_of(&path, &geometry, job.human.box_width, facing);
    let times = &path.trajectory.times;
    let first = RobotHalf {
        end_distance: Some(super::END_DISTANCE),
        job: &job,
        robot: &robot,
        shapes: shapes_used,
        targets: &targets,
        times,
        settings: &settings,
        rate,
        facing,
        cancel,
    };
    let mut done = track_and_time(&first, searched, damped_ahead, &mut stages, progress)?;
    // A moving obstacle is where it is at the written trajectory's time, which the timing
    // (and the clock's slowdown) may stretch: track again with each step meeting the
    // obstacles at its written time, until those times settle (a sample's period).
    //
    // The passes need not settle: each pass's timing moves its written times, and so where
    // the next pass meets the obstacle (the bundled Panda pair's carry across a sphere moving
    // at 0.1 m/s: the last written time went 7.11, 8.30, 7.42 s, the last pass meeting the
    // sphere 0.9 s from where it is written, 9 mm from a link). Where they do not, the first
    // pass whose written samples keep the margin from the obstacles where they are at those
    // samples' times is written, if any (the report's clearances are computed the same way).
    // The obstacles' clearances of a timed pass and its approach (each obstacle where it is at
    // their written times): the moving passes' check and the report's.
    let clearances = |scene: &Scene, timed: &JointTrajectory, approach: &JointTrajectory| {
        obstacle_report(
            &robot,
            &shapes,
            scene,
            g.object_size,
            detoured.as_ref(),
            timed,
            approach,
        )
    };
    if let Some(scene) = g.scene.as_ref().filter(|s| s.moves()) {
        let holds = |d: &RobotDone| clearances(scene, &d.timed.trajectory, &d.approach.trajectory).held;
        let mut step_times = written_step_times(times, &done.timed);
        let mut settled = false;
        let mut holding = None;
        for _ in 0..MOVING_PASSES {
            let timed_shapes = shapes.clone().with_step_times(step_times.clone());
            let half = RobotHalf {
                shapes: Some(&timed_shapes),
                ..first
            };
            let again = track_and_time(&half, None, None, &mut stages, progress)?;
            let next = written_step_times(times, &again.timed);
            let moved = next
                .iter()
                .zip(&step_times)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, Real::max);
            step_times = next;
            settled = moved <= 1.0 / rate;
            if !settled && holding.is_none() && holds(&again) {
                holding = Some(again);
            } else {
                done = again;
            }
            if settled {
                break;
            }
        }
        if let Some(h) = holding.filter(|_| !settled) {
            done = h;
        }
    }
    let RobotDone {
        tracked,
        slowdown,
        damped,
        timed,
        approach,
        too_long,
    } = done;
    lap = Instant::now();
    let duration = times[times.len() - 1] - times[0];
    // The shortest duration times the path once more (a third of the report's time): beside
    // the rest of the report, on another core.
    let (shortest, rest) = rayon::join(
        || shortest_duration(&robot, &tracked, times, rate),
        || -> Result<_, PipelineError> {
            let retarget = RetargetSettings {
                box_width: job.human.box_width,
                facing,
                ..RetargetSettings::default()
            };
            let robot_report = RobotReport::new(&RobotFigures {
                robot: &robot,
                source: &job.robot,
                tracked: &tracked,
                timed: &timed,
                approach: &approach,
                rate,
                demo_duration: duration,
                fidelity: None,
                settings: &settings,
                retarget: &retarget,
                margin: job.human.margin,
                has_shapes,
                collision: shapes.summary,
                shapes: shapes_used,
                safety_distance: job.ik.safety_distance,
                slowdown,
                damped: &damped,
                placement: None,
                too_long,
            });
            let mut robot_report = robot_report;
            robot_report.trajectory.tracking_rate = rate * track_factor;
            super::report::hints_for_generated(&mut robot_report.verdict);
            let object = object_figures(&robot, &path, &timed.trajectory, &timed.path_times);
            let obstacles = g
                .scene
                .as_ref()
                .map(|scene| clearances(scene, &timed.trajectory, &approach.trajectory));
            let n = robot.joints().count();
            let steps = tracked.positions.len() / n.max(1);
            let warm = (steps > 0).then(|| {
                [
                    &tracked.positions[..n],
                    &tracked.positions[(steps - 1) * n..steps * n],
                ]
            });
            let (start_check, goal_check) = end_checks(
                &robot,
                shapes_used,
                &settings,
                &path,
                &geometry,
                box_band,
                facing,
                warm,
            )?;
            Ok((robot_report, object, obstacles, start_check, goal_check))
        },
    );
    let (mut robot_report, object, obstacles, start_check, goal_check) = rest?;
    let feasibility = Feasibility {
        start: start_check,
        goal: goal_check,
        shortest_duration: shortest,
        seconds: start_clock.elapsed().as_secs_f64(),
    };
    if let Some(miss) = obstacles.as_ref().and_then(obstacle_miss) {
        // A collision is the most serious miss: first.
        robot_report.verdict.misses.insert(0, miss);
        robot_report.verdict.ok = false;
    }
    stages.report_s = lap_seconds(&mut lap);
    let p = &g.skill.provenance;
    let report = GenerateReport {
        skill: SkillSummary {
            file: g.skill_file.clone(),
            format: g.skill.format.clone(),
            version: g.skill.version,
            learned_by: p.crate_version.clone(),
            demonstrations: demo.demonstrations,
            demonstrations_hash: p.demonstrations_hash.clone(),
            box_width: c.box_width,
            margin: c.margin,
        },
        request: Request {
            start,
            goal,
            start_default: g.start.is_none(),
            goal_default: g.goal.is_none(),
            duration,
            rate,
        },
        object,
        obstacles,
        feasibility,
        robot: robot_report,
        timing: TimingReport::new(&tracked, start_clock.elapsed().as_secs_f64(), stages),
    };
    Ok(Outcome::Generated(Box::new(Generated {
        robot,
        path,
        targets,
        tracked,
        trajectory: timed.trajectory,
        path_times: timed.path_times,
        approach: approach.trajectory,
        report,
        scene: g.scene.clone(),
    })))
}

/// `object.csv`: the generated object path — time, centre, heading, and the hands as
/// targeted (m, rad; the robot's root frame).
pub fn object_csv(g: &Generated) -> String {
    use std::fmt::Write as _;
    let mut out = String::from(
        "time,centre_x,centre_y,centre_z,heading,left_hand_x,left_hand_y,left_hand_z,right_hand_x,right_hand_y,right_hand_z\n",
    );
    for (k, t) in g.path.trajectory.times.iter().enumerate() {
        let (c, h) = g.path.object(k);
        let hands = g.path.arms(k, g.report.skill.box_width);
        let (l, r) = (hands.left.0, hands.right.0);
        let _ = writeln!(
            out,
            "{t},{},{},{},{h},{},{},{},{},{},{}",
            c.x, c.y, c.z, l.x, l.y, l.z, r.x, r.y, r.z
        );
    }
    out
}

/// Skill errors of a generated carry's request are the user's (a duration or a file).
pub(crate) fn skill_is_bad_input(e: &SkillError) -> bool {
    !matches!(e, SkillError::Demonstrations(_))
}
