//! The move from the rest posture to the path's first posture.
//!
//! A straight line in joint space, timed rest to rest as fast as the limits allow. Where the
//! arms would collide on it, one arm moves first and then the other (left first, else right
//! first), each a straight line. Where a scene's obstacles are closer to a link than the
//! scene's margin on every one of those (at the obstacles' places at the carry's start), the
//! move goes through one via posture: a small sampling planner, since neither the rest
//! posture nor the first posture is where the obstacle is and one bend in joint space gets
//! round a compact obstacle. Candidates are drawn (a fixed seed: the same job, the same move)
//! around the straight line's midpoint, at growing distances (shares of each joint's range);
//! each is kept when it and both straight lines to it are clear (checked every
//! [`CHECK_STEP`] rad, the arms apart and every link [`VIA_SLACK`] beyond the margin), and
//! among the clear ones of the nearest distance that has any, the one with the shortest path.
//! Where no order and no via posture is clear, the straight line (the verdict reports the
//! collision or the clearance).

use rand::{Rng, SeedableRng};

use crate::robot::{CollisionModel, DualArm};
use crate::trajectory::check::CheckOptions;
use crate::trajectory::param::{self, JointPath, Timed, TimingOptions};
use crate::trajectory::JointTrajectory;
use crate::Real;

use super::{report, PipelineError};

/// The largest joint change (rad or m) between two postures checked along a straight line.
const CHECK_STEP: Real = 0.01;
/// The clearance beyond the scene's margin a via posture's lines keep at their checked
/// postures (m): the written samples lie between them.
const VIA_SLACK: Real = 0.005;
/// The distances of the candidates from the straight line's midpoint, as shares of each
/// joint's range (±π for an unlimited joint).
const VIA_SPREADS: [Real; 4] = [0.1, 0.2, 0.35, 0.5];
/// Candidates drawn at each distance.
const VIA_TRIES: usize = 24;
/// The candidates' seed.
const VIA_SEED: u64 = 0x05ee_da77;

/// The move from the rest posture to `first` (the path's first posture, which may sit a few
/// µrad inside a limit), as the module docs say.
pub(super) fn approach(
    robot: &DualArm,
    shapes: Option<&CollisionModel>,
    names: &[String],
    first: &[Real],
    rate: Real,
    check_options: &CheckOptions,
) -> Result<Timed, PipelineError> {
    let limits = robot.timing_limits();
    let options = TimingOptions {
        rate,
        speed_cap: None,
        max_duration: None,
    };
    let time_line = |from: &[Real], to: &[Real]| -> Result<Timed, PipelineError> {
        Ok(param::parameterize(
            &JointPath::line(from, to)?,
            names.to_vec(),
            limits,
            &options,
        )?)
    };
    let rest = robot.rest_posture();
    let straight = time_line(&rest, first)?;
    let Some(shapes) = shapes else {
        return Ok(straight);
    };
    let margin = shapes.scene().map(|s| s.margin);
    let clear = |t: &JointTrajectory| {
        report::min_arm_distance(robot, shapes, t).is_none_or(|d| d > 0.0)
            && margin.is_none_or(|m| {
                link_clearances(robot, shapes, &t.positions)
                    .iter()
                    .flatten()
                    .all(|&d| d >= m)
            })
    };
    if clear(&straight.trajectory) {
        return Ok(straight);
    }
    let nl = robot.left.chain.dof();
    for left_first in [true, false] {
        let mut via = rest.clone();
        let moved = if left_first { 0..nl } else { nl..rest.len() };
        via[moved.clone()].copy_from_slice(&first[moved]);
        let (a, b) = (time_line(&rest, &via)?, time_line(&via, first)?);
        let joined = a.then(&b, limits, check_options);
        if clear(&joined.trajectory) {
            return Ok(joined);
        }
    }
    if let Some(m) = margin {
        let checker = Checker {
            robot,
            shapes,
            clearance: m + VIA_SLACK,
        };
        for via in checker.vias(&rest, first) {
            let (a, b) = (time_line(&rest, &via)?, time_line(&via, first)?);
            let joined = a.then(&b, limits, check_options);
            if clear(&joined.trajectory) {
                return Ok(joined);
            }
        }
    }
    Ok(straight)
}

/// Per obstacle of the scene, the smallest distance of any robot link to it over the postures
/// `positions` (the robot's joints, posture after posture), with the obstacles at the carry's
/// start (`None`: no link has a shape). The approach's figures: the report's `approach_links`
/// (and `rest_links`, of its first posture) too.
pub(super) fn link_clearances(
    robot: &DualArm,
    shapes: &CollisionModel,
    positions: &[Real],
) -> Vec<Option<Real>> {
    let nl = robot.left.chain.dof();
    let n = nl + robot.right.chain.dof();
    let mut st = [robot.left.chain.state(), robot.right.chain.state()];
    let mut best: Vec<Option<Real>> = vec![None; shapes.scene().map_or(0, |s| s.obstacles.len())];
    for q in positions.chunks_exact(n) {
        if robot.left.chain.forward(&q[..nl], &mut st[0]).is_err()
            || robot.right.chain.forward(&q[nl..], &mut st[1]).is_err()
        {
            continue;
        }
        for (b, c) in best.iter_mut().zip(shapes.clearances(&st[0], &st[1], 0.0)) {
            if let Some((d, _)) = c.link {
                *b = Some(b.map_or(d, |x: Real| x.min(d)));
            }
        }
    }
    best
}

/// Postures and straight lines checked against the arms and the obstacles.
struct Checker<'a> {
    robot: &'a DualArm,
    shapes: &'a CollisionModel,
    /// The clearance every link keeps from every obstacle (m).
    clearance: Real,
}

impl Checker<'_> {
    /// Whether the arms are apart and every link is `clearance` from every obstacle at `q`.
    fn posture(&self, q: &[Real]) -> bool {
        let nl = self.robot.left.chain.dof();
        let mut st = [self.robot.left.chain.state(), self.robot.right.chain.state()];
        if self.robot.left.chain.forward(&q[..nl], &mut st[0]).is_err()
            || self.robot.right.chain.forward(&q[nl..], &mut st[1]).is_err()
        {
            return false;
        }
        let mut poses = Vec::new();
        if self
            .shapes
            .arm_distance((&st[0], &st[1]), &mut poses)
            .is_some_and(|d| d <= 0.0)
        {
            return false;
        }
        self.shapes
            .clearances(&st[0], &st[1], 0.0)
            .iter()
            .all(|c| c.link.is_none_or(|(d, _)| d >= self.clearance))
    }

    /// Whether every posture of the straight line from `a` to `b` is, at most [`CHECK_STEP`]
    /// apart.
    fn line(&self, a: &[Real], b: &[Real]) -> bool {
        let span = a.iter().zip(b).map(|(x, y)| (y - x).abs()).fold(0.0, Real::max);
        let steps = (span / CHECK_STEP).ceil().max(1.0) as usize;
        let mut q = a.to_vec();
        (0..=steps).all(|i| {
            let u = i as Real / steps as Real;
            for ((v, x), y) in q.iter_mut().zip(a).zip(b) {
                *v = x + u * (y - x);
            }
            self.posture(&q)
        })
    }

    /// The clear via postures between `rest` and `first`, the nearest distance's first, each
    /// distance's by path length (module docs).
    fn vias(&self, rest: &[Real], first: &[Real]) -> Vec<Vec<Real>> {
        let ranges: Vec<(Real, Real)> = self
            .robot
            .joints()
            .map(|j| match (j.limits.lower, j.limits.upper) {
                (Some(lo), Some(hi)) => (lo, hi),
                _ => (-std::f64::consts::PI, std::f64::consts::PI),
            })
            .collect();
        let mid: Vec<Real> = rest.iter().zip(first).map(|(a, b)| 0.5 * (a + b)).collect();
        let length = |q: &[Real]| {
            let d = |a: &[Real]| a.iter().zip(q).map(|(x, y)| (x - y).powi(2)).sum::<Real>().sqrt();
            d(rest) + d(first)
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(VIA_SEED);
        for spread in VIA_SPREADS {
            let mut clear: Vec<(Real, Vec<Real>)> = Vec::new();
            for _ in 0..VIA_TRIES {
                let q: Vec<Real> = mid
                    .iter()
                    .zip(&ranges)
                    .map(|(m, &(lo, hi))| {
                        (m + spread * (hi - lo) * rng.random_range(-1.0..=1.0)).clamp(lo, hi)
                    })
                    .collect();
                if self.posture(&q) && self.line(rest, &q) && self.line(&q, first) {
                    clear.push((length(&q), q));
                }
            }
            if !clear.is_empty() {
                clear.sort_by(|a, b| a.0.total_cmp(&b.0));
                return clear.into_iter().map(|(_, q)| q).collect();
            }
        }
        Vec::new()
    }
}
