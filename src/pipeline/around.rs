//! A generated carry around obstacles: the paper's referring-path construction (Exp. A/B) in
//! 3-D for the carried object, and the BLF that keeps the skill's DMP within its margin of it.
//!
//! 1. **The referring path.** The skill's plain rollout, with the object's centre displaced
//!    wherever the object (a box between the hands, [`CarriedObject`]) comes closer to an
//!    obstacle than the clearance it needs: the scene's margin plus twice the skill's margin `h`
//!    (the BLF's allowance around the path, and the end correction's, each at most `h`) plus
//!    [`SLACK`]. Per encounter — the sample where the object is deepest, each obstacle at that
//!    sample's time, so a moving obstacle is met where it is then — the displacement is one
//!    smooth bump across the path's motion. Its direction is one of five (away from the
//!    obstacle's centre, up, down, the two horizontal ones): of those that keep both hands
//!    within [`COMFORT`] of their arms' reach, the one whose bump adds least to the hands'
//!    share of the reach plus its amplitude in metres, else the least stretched. Its amplitude
//!    is grown until the bump clears the obstacle; it is full over the stretch where the object
//!    is too close and falls to zero over [`RAMP_SHARE`] of the duration on either side (less
//!    where the start or the goal is nearer) with the quintic smoothstep (C², so the path's
//!    velocity and acceleration stay continuous). Encounters are taken until every obstacle is
//!    cleared or [`ROUNDS`] per obstacle are spent; the start and the goal are never moved.
//! 2. **The BLF.** The skill's DMP is rolled out again with the paper's "stay within" term
//!    (eq. 12) on all its dimensions, referring path as above, margin `h`, active from start to
//!    end; then its end error (≤ `h`) is removed as in [`Skill::rollout`].
//!
//! What the robot does near the obstacles (its links and the object kept at the margin) is the
//! IK's obstacle rows ([`crate::robot::CollisionModel::obstacle_rows`]); this module only gives
//! the object a path that leaves room.

use serde::Serialize;

use crate::blf::{constrained_rollout, BlfWorkspace, Constraint, CubicSpline, PathReference, SplineEnds};
use crate::scene::{CarriedObject, Scene};
use crate::skill::{end_corrected, Skill, SkillError, SkillPath, POSE_DIMS};
use crate::{Real, Vector3};

/// Extra clearance the referring path keeps beyond what the object needs (m): the IK tracks
/// the hands with a lag of millimetres.
const SLACK: Real = 0.01;
/// The bump's ramps last this share of the carry's duration on either side of an encounter.
const RAMP_SHARE: Real = 0.2;
/// A detour that keeps both hands within this share of their arms' reach is preferred.
const COMFORT: Real = 0.95;
/// Encounters tried per obstacle.
const ROUNDS: usize = 3;
/// No detour wider than this (m): beyond it the obstacle leaves no way through.
const MAX_AMPLITUDE: Real = 1.0;
/// A ramp of fewer samples than this (the encounter at the start or the goal) is no detour.
const MIN_RAMP_SAMPLES: Real = 3.0;

/// One displacement of the object's path around an obstacle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Detour {
    /// The obstacle.
    pub obstacle: String,
    /// How far the path is moved at the bump's top (m).
    pub amplitude: Real,
    /// The direction it is moved in (unit, root frame).
    pub direction: [Real; 3],
    /// Where the bump is full: from, to (s since the start of the carry).
    pub full: [Real; 2],
}

/// The object path of a carry around a scene's obstacles.
#[derive(Debug, Clone)]
pub(super) struct Around {
    /// The skill's rollout under the BLF, end-corrected.
    pub path: SkillPath,
    /// The detours of the referring path.
    pub detours: Vec<Detour>,
    /// The referring path's smallest object clearance to each obstacle (m).
    pub referring_clearance: Vec<Real>,
    /// The clearance the referring path aimed at (m).
    pub needed: Real,
    /// Obstacles no detour clears: met at the start or the goal, or not cleared by a bump of
    /// [`MAX_AMPLITUDE`].
    pub blocked: Vec<String>,
}

/// The quintic smoothstep on [0, 1] (0 before, 1 after).
fn smoothstep(u: Real) -> Real {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
}

/// The bump profile at `t`: 1 on `[a, b]`, rising over `[a − ra, a]` and falling over
/// `[b, b + rb]`.
fn bump(t: Real, a: Real, b: Real, ra: Real, rb: Real) -> Real {
    if t < a {
        if ra > 0.0 {
            smoothstep((t - (a - ra)) / ra)
        } else {
            0.0
        }
    } else if t <= b {
        1.0
    } else if rb > 0.0 {
        1.0 - smoothstep((t - b) / rb)
    } else {
        0.0
    }
}

/// The object's distance to obstacle `o` at sample `k` of `path`, its centre displaced by `d`:
/// distance and the normal at the object towards the obstacle.
fn object_distance(
    path: &SkillPath,
    k: usize,
    d: &Vector3,
    scene: &Scene,
    o: usize,
    object: &CarriedObject,
    box_width: Option<Real>,
) -> Option<(Real, Vector3)> {
    let hands = path.arms(k, box_width);
    let (shape, pose) = object.placed(&(hands.left.0 + d), &(hands.right.0 + d))?;
    let t = path.trajectory.times[k] - path.trajectory.times[0];
    scene.obstacles[o]
        .distance_to(t, &shape, &pose)
        .map(|(dist, _, n)| (dist, n))
}

/// The referring path's displacement of the object's centre per sample (module docs, 1.).
fn displacement(
    plain: &SkillPath,
    scene: &Scene,
    object: &CarriedObject,
    box_width: Option<Real>,
    needed: Real,
    reach_share: &dyn Fn(usize, &Vector3) -> Real,
    max_share: Real,
) -> (Vec<Vector3>, Vec<Detour>, Vec<String>) {
    let times = &plain.trajectory.times;
    let n = times.len();
    let (t0, t_end) = (times[0], times[n - 1]);
    let ramp = RAMP_SHARE * (t_end - t0);
    let dt = (t_end - t0) / (n - 1).max(1) as Real;
    let mut shift = vec![Vector3::zeros(); n];
    let mut detours = Vec::new();
    // Obstacles met at the start or the goal, which no detour can leave.
    let mut blocked = vec![false; scene.obstacles.len()];
    let distance = |shift: &[Vector3], o: usize, k: usize| {
        object_distance(plain, k, &shift[k], scene, o, object, box_width).map_or(Real::INFINITY, |d| d.0)
    };
    for _ in 0..ROUNDS * scene.obstacles.len() {
        // The deepest encounter left.
        let mut worst: Option<(usize, usize, Real)> = None;
        for o in (0..scene.obstacles.len()).filter(|&o| !blocked[o]) {
            for k in 0..n {
                let d = distance(&shift, o, k);
                if d < needed && worst.is_none_or(|w| d < w.2) {
                    worst = Some((o, k, d));
                }
            }
        }
        let Some((o, k, _)) = worst else {
            break;
        };
        // Its stretch: the samples around k closer than the clearance.
        let near = |j: usize| distance(&shift, o, j) < needed;
        let (mut a, mut b) = (k, k);
        while a > 0 && near(a - 1) {
            a -= 1;
        }
        while b + 1 < n && near(b + 1) {
            b += 1;
        }
        // Candidate directions across the path's motion: away from the obstacle's centre, up,
        // down, and the two horizontal ones. (Not parry's contact normal: deep inside an
        // obstacle it is the shallowest way out, which may point along the path.) The one
        // whose bump stretches the arms least (the share of reach it adds, plus its amplitude
        // in m) is taken.
        let t = times[k] - t0;
        let centre = |j: usize| plain.object(j).0 + shift[j];
        let away = centre(k) - scene.obstacles[o].bounding_sphere(t).0;
        let tangent = (centre((k + 1).min(n - 1)) - centre(k.saturating_sub(1))).try_normalize(1e-12);
        let across = |v: Vector3| tangent.map_or(v, |u| v - u * u.dot(&v)).try_normalize(1e-3);
        let side = tangent.map_or(Vector3::y(), |u| u.cross(&Vector3::z()));
        let candidates = [away, Vector3::z(), -Vector3::z(), side, -side];
        let (ta, tb) = (times[a], times[b]);
        let (ra, rb) = (ramp.min(ta - t0), ramp.min(t_end - tb));
        if ra < MIN_RAMP_SAMPLES * dt || rb < MIN_RAMP_SAMPLES * dt {
            // The encounter reaches the start or the goal, which are not moved.
            blocked[o] = true;
            continue;
        }
        let profile: Vec<Real> = times.iter().map(|&t| bump(t, ta, tb, ra, rb)).collect();
        // The smallest amplitude (by factors of 1.25 from the depth) that clears the obstacle
        // along the whole bump, with the hands within reach.
        let clears = |direction: &Vector3, amp: Real| {
            (0..n).filter(|&j| profile[j] > 0.0).all(|j| {
                let s = shift[j] + direction * (amp * profile[j]);
                object_distance(plain, j, &s, scene, o, object, box_width).is_none_or(|d| d.0 >= needed)
            })
        };
        // How far the bump stretches the hands: the largest share of an arm's reach, and the
        // largest share it adds to the path's own (negative: it brings them in).
        let stretch = |direction: &Vector3, amp: Real| {
            (0..n)
                .filter(|&j| profile[j] > 0.0)
                .map(|j| {
                    let s = reach_share(j, &(shift[j] + direction * (amp * profile[j])));
                    (s, s - reach_share(j, &shift[j]))
                })
                .fold((0.0 as Real, Real::NEG_INFINITY), |a, b| {
                    (a.0.max(b.0), a.1.max(b.1))
                })
        };
        let depth = (needed - distance(&shift, o, k)).max(0.01);
        let best = candidates
            .iter()
            .filter_map(|&c| across(c))
            .filter_map(|direction| {
                let mut amp = depth;
                while !clears(&direction, amp) {
                    amp *= 1.25;
                    if amp > MAX_AMPLITUDE {
                        return None;
                    }
                }
                let (most, added) = stretch(&direction, amp);
                (most <= max_share).then_some((most, added + amp, amp, direction))
            })
            // Those that keep the hands within COMFORT of the reach by their score, else the
            // one that stretches them least.
            .min_by(|a, b| {
                let key =
                    |c: &(Real, Real, Real, Vector3)| (c.0 > COMFORT, if c.0 > COMFORT { c.0 } else { c.1 });
                let (ka, kb) = (key(a), key(b));
                ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
            });
        let Some((_, _, amp, direction)) = best else {
            // No bump clears it within reach: no way through here.
            blocked[o] = true;
            continue;
        };
        for (s, p) in shift.iter_mut().zip(&profile) {
            *s += direction * (amp * p);
        }
        detours.push(Detour {
            obstacle: scene.obstacles[o].name.clone(),
            amplitude: amp,
            direction: [direction.x, direction.y, direction.z],
            full: [ta - t0, tb - t0],
        });
    }
    let blocked = scene
        .obstacles
        .iter()
        .zip(&blocked)
        .filter(|(_, b)| **b)
        .map(|(o, _)| o.name.clone())
        .collect();
    (shift, detours, blocked)
}

/// The skill's carry around `scene`'s obstacles (module docs), from its plain rollout
/// `plain` to `start`, `goal` in `duration` at step `dt`; `reach_share(k, shift)` is the larger
/// share of its arm's reach that a hand of sample `k` moved by `shift` is from its shoulder, and
/// no detour stretches a hand beyond `max_share`.
///
/// # Errors
/// The BLF's refusal (it starts on its referring path, so only absurd settings), or a rollout
/// that leaves the finite numbers.
#[allow(clippy::too_many_arguments)]
pub(super) fn around(
    skill: &Skill,
    plain: &SkillPath,
    scene: &Scene,
    object: &CarriedObject,
    start: [Real; POSE_DIMS],
    goal: [Real; POSE_DIMS],
    duration: Option<Real>,
    dt: Real,
    reach_share: &dyn Fn(usize, &Vector3) -> Real,
    max_share: Real,
) -> Result<Around, SkillError> {
    let box_width = skill.constraints.box_width;
    let h = skill.constraints.margin;
    let needed = scene.margin + 2.0 * h + SLACK;
    let (shift, detours, blocked) =
        displacement(plain, scene, object, box_width, needed, reach_share, max_share);
    let clearance = |path: &SkillPath, shift: Option<&[Vector3]>| -> Vec<Real> {
        (0..scene.obstacles.len())
            .map(|o| {
                (0..path.trajectory.len())
                    .filter_map(|k| {
                        let s = shift.map_or(Vector3::zeros(), |s| s[k]);
                        object_distance(path, k, &s, scene, o, object, box_width).map(|d| d.0)
                    })
                    .fold(Real::INFINITY, Real::min)
            })
            .collect()
    };
    let referring_clearance = clearance(plain, Some(&shift));
    if detours.is_empty() {
        return Ok(Around {
            path: plain.clone(),
            detours,
            referring_clearance,
            needed,
            blocked,
        });
    }
    let tr = &plain.trajectory;
    let dim = tr.dim;
    let mut values = tr.positions.clone();
    for (k, s) in shift.iter().enumerate() {
        for i in 0..3 {
            values[k * dim + i] += s[i];
        }
    }
    let n = tr.len();
    let spline = CubicSpline::new(
        &tr.times,
        &values,
        dim,
        &SplineEnds::Clamped {
            start: tr.velocities[..dim].to_vec(),
            end: tr.velocities[(n - 1) * dim..].to_vec(),
        },
    )
    .map_err(|e| SkillError::Inconsistent(format!("its referring path around the obstacles: {e}")))?;
    let mut reference = PathReference {
        path: spline,
        active: vec![(tr.times[0], tr.times[n - 1])],
    };
    let plan = skill.plan(start, goal, duration, dt);
    let gains = skill.provenance.settings.gains;
    let mut ws = BlfWorkspace::new(&skill.dmp);
    let out = constrained_rollout(
        &skill.dmp,
        &plan,
        &Constraint::within(h),
        &mut reference,
        &gains,
        &mut ws,
    )
    .map_err(|e| SkillError::Inconsistent(format!("its constrained rollout around the obstacles: {e}")))?;
    let mut trajectory = out.trajectory;
    if trajectory.positions.iter().any(|v| !v.is_finite()) || trajectory.len() != n {
        return Err(SkillError::Inconsistent(
            "its constrained rollout around the obstacles leaves the finite numbers".into(),
        ));
    }
    end_corrected(&mut trajectory, &goal);
    Ok(Around {
        path: SkillPath { trajectory },
        detours,
        referring_clearance,
        needed,
        blocked,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bump_is_flat_between_its_ramps_and_zero_outside() {
        // Hand-derived values of the quintic smoothstep: φ(0.5) = 0.5.
        assert_eq!(bump(0.0, 1.0, 2.0, 0.5, 0.5), 0.0);
        assert!((bump(0.75, 1.0, 2.0, 0.5, 0.5) - 0.5).abs() < 1e-15);
        assert_eq!(bump(1.5, 1.0, 2.0, 0.5, 0.5), 1.0);
        assert!((bump(2.25, 1.0, 2.0, 0.5, 0.5) - 0.5).abs() < 1e-15);
        assert_eq!(bump(3.0, 1.0, 2.0, 0.5, 0.5), 0.0);
        // No room for a ramp at the start: full from the first sample.
        assert_eq!(bump(0.0, 0.0, 2.0, 0.0, 0.5), 1.0);
    }
}
