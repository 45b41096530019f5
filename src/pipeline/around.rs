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
//!    within [`COMFORT`] of their arms' reach, the one that moves the object least (the least
//!    departure from the skill), else the least stretched. Along it, each
//!    sample of the stretch where the object is too close is moved by the least that clears it
//!    ([`required_shift`]), and the bump is the smooth cover of those ([`smooth_cover`]): it
//!    follows the obstacle's shape — a sphere on a lift's top lowers the lift's top, not the
//!    whole lift — and ramps to zero over up to [`RAMP_SHARE`] of the duration on either side
//!    (less where the start or the goal is nearer). Encounters are taken until every obstacle
//!    is cleared or [`ROUNDS`] per obstacle are spent; the start and the goal are never moved.
//! 2. **The BLF.** The skill's DMP is rolled out again with the paper's "stay within" term
//!    (eq. 12) on all its dimensions, referring path as above, margin `h`, active from start to
//!    end; then its end error (≤ `h`) is removed as in [`Skill::rollout`].
//!
//! What the robot does near the obstacles (its links and the object kept at the margin) is the
//! IK's obstacle rows ([`crate::robot::CollisionModel::obstacle_rows`]); this module only gives
//! the object a path that leaves room.

use rayon::prelude::*;
use serde::Serialize;

use crate::arms::PerArm;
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
    /// Where the object's plain path came closer than the clearance it needs: from, to (s
    /// since the start of the carry). The displacement ramps up before and down after.
    pub near: [Real; 2],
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

/// The smallest displacement `a ≥ 0` (to 1/1024 of the last growth step, so within 0.3 mm
/// below 0.5 m) at which `distance(a)` reaches `needed`, found by growing `a` by factors of 1.5
/// from 1 cm and bisecting the last step; `None` beyond [`MAX_AMPLITUDE`].
fn required_shift(distance: impl Fn(Real) -> Real, needed: Real) -> Option<Real> {
    if distance(0.0) >= needed {
        return Some(0.0);
    }
    let (mut lo, mut hi) = (0.0, 0.01);
    while distance(hi) < needed {
        lo = hi;
        hi *= 1.5;
        if hi > MAX_AMPLITUDE {
            return None;
        }
    }
    for _ in 0..10 {
        let mid = 0.5 * (lo + hi);
        if distance(mid) >= needed {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

/// A smooth profile at least `required` at every sample: the largest requirement within
/// `half` samples (a running maximum), averaged over `half` samples either side with the
/// weights `(1 − x²)³` (a compact kernel whose first two derivatives vanish at its ends: the
/// average of any bounded sequence with it has no kink and no jump in its slope; the unit
/// test bounds its second differences). Each average is over samples whose
/// running maximum is at least the requirement at its centre, so it is never below it; it is
/// 0 wherever no requirement lies within `2 half` samples.
fn smooth_cover(required: &[Real], half: usize) -> Vec<Real> {
    let n = required.len();
    let dilated: Vec<Real> = (0..n)
        .map(|j| {
            required[j.saturating_sub(half)..(j + half + 1).min(n)]
                .iter()
                .copied()
                .fold(0.0, Real::max)
        })
        .collect();
    let weights: Vec<Real> = (0..=2 * half)
        .map(|i| {
            let x = (i as Real - half as Real) / (half as Real + 1.0);
            (1.0 - x * x).powi(3)
        })
        .collect();
    let total: Real = weights.iter().sum();
    (0..n)
        .map(|j| {
            let sum: Real = weights
                .iter()
                .enumerate()
                .filter_map(|(i, w)| {
                    let k = (j + i).checked_sub(half)?;
                    dilated.get(k).map(|d| w * d)
                })
                .sum();
            sum / total
        })
        .collect()
}

/// The object's distance to obstacle `o` at time `t` since the carry's start, held by `hands`
/// (a sample's, [`SkillPath::arms`]) with its centre displaced by `d`: distance and the normal
/// at the object towards the obstacle.
fn object_distance(
    hands: &PerArm<(Vector3, Vector3)>,
    t: Real,
    d: &Vector3,
    scene: &Scene,
    o: usize,
    object: &CarriedObject,
) -> Option<(Real, Vector3)> {
    let (shape, pose) = object.placed(&(hands.left.0 + d), &(hands.right.0 + d))?;
    scene.obstacles[o]
        .distance_to(t, &shape, &pose)
        .map(|(dist, _, n)| (dist, n))
}

/// The referring path's displacement of the object's centre per sample (module docs, 1.).
fn displacement(
    plain: &SkillPath,
    hands: &[PerArm<(Vector3, Vector3)>],
    scene: &Scene,
    object: &CarriedObject,
    needed: Real,
    reach_share: &(dyn Fn(usize, &Vector3) -> Real + Sync),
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
    // The object's distance at sample j displaced by s.
    let distance_at = |j: usize, s: &Vector3, o: usize| {
        object_distance(&hands[j], times[j] - t0, s, scene, o, object).map_or(Real::INFINITY, |d| d.0)
    };
    let distance = |shift: &[Vector3], o: usize, k: usize| distance_at(k, &shift[k], o);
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
        // obstacle it is the shallowest way out, which may point along the path.)
        let t = times[k] - t0;
        let centre = |j: usize| plain.object(j).0 + shift[j];
        let away = centre(k) - scene.obstacles[o].bounding_sphere(t).0;
        let tangent = (centre((k + 1).min(n - 1)) - centre(k.saturating_sub(1))).try_normalize(1e-12);
        let across = |v: Vector3| tangent.map_or(v, |u| v - u * u.dot(&v)).try_normalize(1e-3);
        let side = tangent.map_or(Vector3::y(), |u| u.cross(&Vector3::z()));
        let candidates = [away, Vector3::z(), -Vector3::z(), side, -side];
        let (ta, tb) = (times[a], times[b]);
        // The profile's ramps: at most RAMP_SHARE of the duration, and no nearer the start or
        // the goal than the encounter is (they are not moved).
        let ramp = ramp.min(ta - t0).min(t_end - tb);
        if ramp < MIN_RAMP_SAMPLES * dt {
            // The encounter reaches the start or the goal, which are not moved.
            blocked[o] = true;
            continue;
        }
        let half = ((0.5 * ramp / dt).floor() as usize).max(1);
        let distance_at = |j: usize, s: &Vector3| distance_at(j, s, o);
        // Per candidate: the displacement along it that clears the obstacle at every sample
        // (`profile`, its largest value first), or None when none within MAX_AMPLITUDE does.
        let displaced = |direction: &Vector3| -> Option<(Real, Vec<Real>)> {
            let mut required = vec![0.0; n];
            for j in a..=b {
                required[j] = required_shift(|amp| distance_at(j, &(shift[j] + direction * amp)), needed)?;
            }
            let profile = smooth_cover(&required, half);
            let clear = (0..n)
                .filter(|&j| profile[j] > 0.0)
                .all(|j| distance_at(j, &(shift[j] + direction * profile[j])) >= needed);
            let top = profile.iter().copied().fold(0.0, Real::max);
            (clear && top <= MAX_AMPLITUDE).then_some((top, profile))
        };
        // How far the displacement stretches the hands: the largest share of an arm's reach.
        let stretch = |direction: &Vector3, profile: &[Real]| {
            (0..n)
                .filter(|&j| profile[j] > 0.0)
                .map(|j| reach_share(j, &(shift[j] + direction * profile[j])))
                .fold(0.0, Real::max)
        };
        // The candidates on all cores (their distances are most of a detour's work), kept in
        // their order.
        let tried: Vec<_> = candidates
            .par_iter()
            .filter_map(|&c| across(c))
            .filter_map(|direction| {
                let (amp, profile) = displaced(&direction)?;
                let most = stretch(&direction, &profile);
                (most <= max_share).then_some((most, amp, direction, profile))
            })
            .collect();
        let best = tried
            .into_iter()
            // Of those that keep the hands within COMFORT of the reach, the smallest (the
            // least departure from the skill); else the one that stretches them least.
            .min_by(|a, b| {
                let key = |c: &(Real, Real, Vector3, Vec<Real>)| {
                    (c.0 > COMFORT, if c.0 > COMFORT { c.0 } else { c.1 })
                };
                let (ka, kb) = (key(a), key(b));
                ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
            });
        let Some((_, amp, direction, profile)) = best else {
            // No bump clears it within reach: no way through here.
            blocked[o] = true;
            continue;
        };
        for (s, p) in shift.iter_mut().zip(&profile) {
            *s += direction * *p;
        }
        detours.push(Detour {
            obstacle: scene.obstacles[o].name.clone(),
            amplitude: amp,
            direction: [direction.x, direction.y, direction.z],
            near: [ta - t0, tb - t0],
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
    reach_share: &(dyn Fn(usize, &Vector3) -> Real + Sync),
    max_share: Real,
) -> Result<Around, SkillError> {
    let box_width = skill.constraints.box_width;
    let h = skill.constraints.margin;
    let needed = scene.margin + 2.0 * h + SLACK;
    // The hands of each sample of the plain rollout (every distance below is the object's
    // between them, displaced).
    let hands: Vec<PerArm<(Vector3, Vector3)>> = (0..plain.trajectory.len())
        .map(|k| plain.arms(k, box_width))
        .collect();
    let (shift, detours, blocked) =
        displacement(plain, &hands, scene, object, needed, reach_share, max_share);
    let times = &plain.trajectory.times;
    let referring_clearance: Vec<Real> = (0..scene.obstacles.len())
        .map(|o| {
            (0..times.len())
                .filter_map(|k| {
                    object_distance(&hands[k], times[k] - times[0], &shift[k], scene, o, object).map(|d| d.0)
                })
                .fold(Real::INFINITY, Real::min)
        })
        .collect();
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
    fn the_cover_is_never_below_the_requirement_and_zero_away_from_it() {
        // A tall narrow requirement beside a long low one, 200 samples, half-window 10.
        let mut required = vec![0.0; 200];
        required[60] = 0.3;
        for r in &mut required[61..120] {
            *r = 0.1;
        }
        let cover = smooth_cover(&required, 10);
        for (j, (c, r)) in cover.iter().zip(&required).enumerate() {
            // Never below: each average is over values at least r (up to the sum's rounding).
            assert!(*c >= r * (1.0 - 1e-12), "sample {j}: {c} < {r}");
        }
        // Zero farther than 2 half-windows from any requirement, positive nearer.
        assert!(cover[..40].iter().chain(&cover[140..]).all(|&c| c == 0.0));
        assert!(cover[41..139].iter().all(|&c| c > 0.0));
        // Where the requirement is the same for more than 2 half-windows either way, the cover
        // is that value (the weights sum to one).
        assert!((cover[100] - 0.1).abs() < 1e-12, "{}", cover[100]);
        // Smooth: second differences stay far below the 0.3 step's (a kink would give ~0.3).
        let worst = (1..199)
            .map(|j| (cover[j + 1] - 2.0 * cover[j] + cover[j - 1]).abs())
            .fold(0.0, Real::max);
        assert!(worst < 0.03, "second difference {worst}");
    }

    #[test]
    fn the_required_shift_is_the_smallest_that_clears_to_a_third_of_a_millimetre() {
        // distance(a) = a − 0.3: clear (≥ 0.05) from a = 0.35 on, by hand.
        let a = required_shift(|a| a - 0.3, 0.05).unwrap();
        assert!((0.35..0.35 + 3e-4).contains(&a), "{a}");
        assert_eq!(required_shift(|a| a + 1.0, 0.05), Some(0.0));
        assert_eq!(required_shift(|_| 0.0, 0.05), None);
    }
}
