//! Experiment A: static obstacle avoidance with a preferred route.

use crate::blf::{
    constrained_rollout, extended_dmp_path, interpolation_path, BlfGains, BlfWorkspace, Constraint,
    PathReference,
};
use crate::dmp::{Demo, Dmp, DmpSettings, Rollout, Trajectory};
use crate::obstacle::{
    count_violations, listed, synthetic_demos, Measured, Obstacle, ObstacleError, ObstacleFigures,
    ObstacleRun, Path2, GOAL, START, VIA,
};
use crate::Real;

/// Margin of Exp. A (cm), eq. (22).
pub const STATIC_MARGIN: Real = 0.5;
/// How far the preferred route keeps from the block's corner (cm): the margin plus 0.8 cm
/// of clearance, so that the constrained path (within the margin of it) stays 0.8 cm away.
pub const ARC_RADIUS: Real = 1.3;

/// Arc length of the plain path over which the detour leaves it and rejoins it (cm).
pub const DETOUR_RAMP: Real = 3.5;

/// Samples (time, position) of a route.
type Route = Vec<(Real, [Real; 2])>;

/// The preferred route past the block's corner: the plain path moved sideways, away from the
/// block, along its normal by `D·b`, where the bump `b` is 1 over the stretch where the plain
/// path is within [`ARC_RADIUS`] of the corner and falls to 0 over [`DETOUR_RAMP`] of arc
/// length either side (less where the sub-skill begins or ends sooner) by the quintic
/// smoothstep; `D` is the smallest shift that keeps the route [`ARC_RADIUS`] from the corner
/// and nowhere nearer the block than the plain path (or [`ARC_RADIUS`] from it). The route
/// keeps the plain path's timing, and the bump's first and second derivatives vanish where
/// it leaves and rejoins it: position, direction and speed are continuous there (C² in
/// time). Returns the route's samples (time, position) from the last plain sample before
/// the bump to the first after it, and that interval.
fn detour(plain: &Trajectory, block: &Obstacle) -> Result<(Route, (Real, Real)), ObstacleError> {
    let n = plain.len();
    let p = |k: usize| [plain.position(k)[0], plain.position(k)[1]];
    let dist = |a: [Real; 2], b: [Real; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
    if n < 3 {
        return Err(ObstacleError::Scene("a sub-skill of fewer than 3 samples".into()));
    }
    let corner = *block
        .vertices
        .iter()
        .min_by(|a, b| {
            let d = |c: &[Real; 2]| (0..n).map(|k| dist(p(k), *c)).fold(Real::INFINITY, Real::min);
            d(a).total_cmp(&d(b))
        })
        .ok_or_else(|| ObstacleError::Scene("a block without vertices".into()))?;
    let near: Vec<usize> = (0..n).filter(|&k| dist(p(k), corner) < ARC_RADIUS).collect();
    let (Some(&first_near), Some(&last_near)) = (near.first(), near.last()) else {
        return Err(ObstacleError::Scene(
            "the demonstrated route does not pass the added block".into(),
        ));
    };
    let mut arc = vec![0.0; n];
    for k in 1..n {
        arc[k] = arc[k - 1] + dist(p(k - 1), p(k));
    }
    // Unit normals of the plain path (central differences of its samples), turned to the
    // side away from the block where the path passes nearest the corner.
    let normal = |k: usize| {
        let (a, b) = (p(k.saturating_sub(1)), p((k + 1).min(n - 1)));
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let l = dx.hypot(dy).max(1e-12);
        [-dy / l, dx / l]
    };
    let nearest = near
        .iter()
        .copied()
        .min_by(|&a, &b| dist(p(a), corner).total_cmp(&dist(p(b), corner)))
        .unwrap_or(first_near);
    let (centre, at, m) = (block.centre(0.0), p(nearest), normal(nearest));
    let side = if m[0] * (centre[0] - at[0]) + m[1] * (centre[1] - at[1]) > 0.0 {
        -1.0
    } else {
        1.0
    };
    let (from, to) = (arc[first_near], arc[last_near]);
    let (ramp_in, ramp_out) = (DETOUR_RAMP.min(from), DETOUR_RAMP.min(arc[n - 1] - to));
    let step = |v: Real| {
        let v = v.clamp(0.0, 1.0);
        v * v * v * (10.0 - 15.0 * v + 6.0 * v * v)
    };
    let bump = |k: usize| {
        let a = arc[k];
        if a < from {
            step((a - (from - ramp_in)) / ramp_in.max(1e-9))
        } else if a > to {
            step(((to + ramp_out) - a) / ramp_out.max(1e-9))
        } else {
            1.0
        }
    };
    let moved = |k: usize, d: Real| {
        let (q, m) = (p(k), normal(k));
        let s = side * d * bump(k);
        [q[0] + s * m[0], q[1] + s * m[1]]
    };
    let plain_distance: Vec<Real> = (0..n).map(|k| block.distance(p(k), 0.0).0).collect();
    let clear = |d: Real| {
        (0..n).all(|k| {
            let q = moved(k, d);
            dist(q, corner) >= ARC_RADIUS && block.distance(q, 0.0).0 >= plain_distance[k].min(ARC_RADIUS)
        })
    };
    let (mut lo, mut hi) = (0.0, 4.0 * ARC_RADIUS);
    if !clear(hi) {
        return Err(ObstacleError::Scene(
            "no sideways detour of the route clears the added block".into(),
        ));
    }
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if clear(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let inside: Vec<usize> = (0..n).filter(|&k| bump(k) > 0.0).collect();
    let (Some(&first), Some(&last)) = (inside.first(), inside.last()) else {
        return Err(ObstacleError::Scene("the detour is empty".into()));
    };
    // From the last sample before the bump to the first after it (where it is 0).
    let (ka, kb) = (first.saturating_sub(1), (last + 1).min(n - 1));
    if kb <= ka + 1 {
        return Err(ObstacleError::Scene("the detour is empty".into()));
    }
    let route = (ka..=kb).map(|k| (plain.times[k], moved(k, hi))).collect();
    Ok((route, (plain.times[ka], plain.times[kb])))
}

/// The phase left when a demonstration ends. The paper's γ = 0.7 with τ = the demonstration's
/// duration leaves s(τ) = 0.50: the forcing term is still at half strength after the
/// demonstration and pushes the end of the path 0.2 cm off the goal. γ is chosen from the
/// duration instead (γ = −ln 0.01 ≈ 4.6), so that the forcing term has faded at the end.
pub const FINAL_PHASE: Real = 0.01;

pub(crate) fn settings() -> DmpSettings {
    DmpSettings::default().with_final_phase(FINAL_PHASE)
}

/// A 2-D DMP with [`settings`] from `(times, positions)` demonstrations.
pub(crate) fn learn(demos: &[(&[Real], &[Real])]) -> Result<Dmp, ObstacleError> {
    let d: Vec<Demo<'_>> = demos
        .iter()
        .map(|(t, p)| Demo {
            times: t,
            positions: p,
            weights: None,
        })
        .collect();
    Ok(Dmp::learn(&d, 2, settings())?)
}

/// The original obstacles (which the demonstrations avoid) and the added triangular block.
pub fn static_obstacles() -> Result<(Vec<Obstacle>, Obstacle), ObstacleError> {
    let originals = vec![
        Obstacle::new(
            "block_1",
            &[[13.5, 7.0], [17.5, 7.0], [17.5, 10.0], [13.5, 10.0]],
            [0.0; 2],
        )?,
        Obstacle::new(
            "block_2",
            &[[1.5, 3.5], [5.5, 3.5], [5.5, 7.5], [1.5, 7.5]],
            [0.0; 2],
        )?,
        Obstacle::new(
            "block_3",
            &[[9.0, 12.0], [12.5, 12.0], [12.5, 15.0], [9.0, 15.0]],
            [0.0; 2],
        )?,
    ];
    let triangle = Obstacle::new(
        "added_triangle",
        &[[8.0, 7.6], [10.6, 6.0], [10.4, 8.8]],
        [0.0; 2],
    )?;
    Ok((originals, triangle))
}

fn sub_path(tr: &Trajectory, k0: usize, k1: usize) -> (Vec<Real>, Vec<Real>) {
    let t0 = tr.times[k0];
    let times = tr.times[k0..=k1].iter().map(|t| t - t0).collect();
    (times, tr.positions[2 * k0..2 * (k1 + 1)].to_vec())
}

/// Runs Exp. A with demonstrations generated from `seed`.
///
/// Kept whole: it is the experiment as the paper runs it, step by step
/// (demonstrations, plain DMP, the block and its detour, the two referring paths, the
/// constrained rollout, the figures), and each step feeds the next.
///
/// # Errors
/// DMP or BLF failures, or a scene in which the demonstrated route misses the block.
pub fn static_scenario(seed: u64) -> Result<ObstacleRun, ObstacleError> {
    let demos = synthetic_demos(5, seed);
    let d1: Vec<(&[Real], &[Real])> = demos.iter().map(|d| (&d.times1[..], &d.path1[..])).collect();
    let d2: Vec<(&[Real], &[Real])> = demos.iter().map(|d| (&d.times2[..], &d.path2[..])).collect();
    let (dmp1, dmp2) = (learn(&d1)?, learn(&d2)?);
    // Each sub-skill reshaped with 100 points over its duration (as the paper); the second one
    // continues for another duration so that it settles on the goal.
    let plan1 = Rollout {
        start: START.to_vec(),
        goal: VIA.to_vec(),
        tau: dmp1.tau,
        dt: dmp1.tau / 99.0,
        duration: dmp1.tau,
    };
    let plain1 = dmp1.rollout(&plan1)?;
    // Sub-skill 2 starts where sub-skill 1 ended (within its goal error of the via point), as
    // a robot's would: the path has no jump where they meet.
    let joint = plain1.position(plain1.len() - 1).to_vec();
    let plan2 = Rollout {
        start: joint.clone(),
        goal: GOAL.to_vec(),
        tau: dmp2.tau,
        dt: dmp2.tau / 99.0,
        duration: 2.0 * dmp2.tau,
    };
    let plain2 = dmp2.rollout(&plan2)?;

    let (originals, triangle) = static_obstacles()?;
    let (detour, (ta, tb)) = detour(&plain2, &triangle)?;
    let arc: Vec<(Real, Vec<Real>)> = detour.iter().map(|(t, p)| (*t, p.to_vec())).collect();
    let n_arc = arc.len();

    // Referring path by interpolation (Fig. 3 b) and the constrained rollout (Fig. 3 d).
    let spline = interpolation_path(&plain2, &[(ta, tb)], &arc)?;
    let mut reference = PathReference {
        path: spline.clone(),
        active: vec![(ta, tb)],
    };
    let mut ws = BlfWorkspace::new(&dmp2);
    let out = constrained_rollout(
        &dmp2,
        &plan2,
        &Constraint::within(STATIC_MARGIN),
        &mut reference,
        &BlfGains::default(),
        &mut ws,
    )?;

    // The extended-DMP referring path (Fig. 3 c): the interval before the detour rolled out
    // with its goal moved to the detour's start, the detour, and the interval after it
    // started from the detour's end. A gap of a tenth of the detour's duration separates the
    // intervals from it; an interval shorter than three samples is left out (the detour
    // then starts or ends the sub-skill).
    let gap = 0.1 * (tb - ta);
    let k1 = plain2.times.iter().rposition(|&t| t <= ta - gap);
    let k3 = plain2.times.iter().position(|&t| t >= tb + gap);
    let arc_first = arc[0].1.clone();
    let arc_last = arc[n_arc - 1].1.clone();
    let mut extended = Path2 {
        t: Vec::new(),
        xy: Vec::new(),
    };
    if let Some(k1) = k1.filter(|&k| k >= 2) {
        let (t_r1, p_r1) = sub_path(&plain2, 0, k1);
        let dmp_r1 = learn(&[(&t_r1, &p_r1)])?;
        extended = Path2::from_trajectory(&extended_dmp_path(
            &dmp_r1, &joint, &arc_first, 0.0, ta, plan2.dt,
        )?);
    }
    extended.t.extend(arc.iter().map(|a| a.0));
    extended.xy.extend(arc.iter().map(|a| [a.1[0], a.1[1]]));
    if let Some(k3) = k3.filter(|&k| k + 2 < plain2.len()) {
        let (t_r3, p_r3) = sub_path(&plain2, k3, plain2.len() - 1);
        let dmp_r3 = learn(&[(&t_r3, &p_r3)])?;
        let e3 = Path2::from_trajectory(&extended_dmp_path(
            &dmp_r3,
            &arc_last,
            &GOAL,
            tb,
            plan2.duration - tb,
            plan2.dt,
        )?);
        extended.t.extend(e3.t);
        extended.xy.extend(e3.xy);
    }

    // The whole path: sub-skill 1 then the constrained sub-skill 2.
    let t_off = plain1.times[plain1.len() - 1];
    let join = |a: &Trajectory, b: &Trajectory| {
        let mut p = Path2::from_trajectory(a);
        let q = Path2::from_trajectory(b);
        p.t.extend(q.t.iter().skip(1).map(|t| t + t_off));
        p.xy.extend(q.xy.iter().skip(1));
        p
    };
    let constrained = join(&plain1, &out.trajectory);
    let plain = join(&plain1, &plain2);
    let mut all = originals.clone();
    all.push(triangle.clone());
    let sub2 = Path2::from_trajectory(&out.trajectory);
    let violations = count_violations(&sub2, &out.reference, &out.constrained, STATIC_MARGIN);
    let mut active = vec![false; plain1.len() - 1];
    active.extend(out.constrained.iter().copied());
    let reference_path = Path2::reference_of(&out, t_off);
    let shift = |mut p: Path2| {
        p.t.iter_mut().for_each(|t| *t += t_off);
        p
    };
    Ok(ObstacleRun {
        figures: ObstacleFigures::measure(&Measured {
            scenario: "static",
            margin: STATIC_MARGIN,
            gamma: dmp2.settings.gamma,
            constrained: &constrained,
            plain: &plain,
            reference: &reference_path,
            obstacles: &all,
            constrained_flags: &out.constrained,
            violations,
        }),
        demos: demos
            .iter()
            .map(|d| {
                let mut p = Path2 {
                    t: d.times1.clone(),
                    xy: d.path1.chunks_exact(2).map(|c| [c[0], c[1]]).collect(),
                };
                let t1 = d.times1[d.times1.len() - 1];
                p.t.extend(d.times2.iter().skip(1).map(|t| t + t1));
                p.xy.extend(d.path2.chunks_exact(2).skip(1).map(|c| [c[0], c[1]]));
                p
            })
            .collect(),
        plain,
        constrained,
        reference: reference_path,
        constraint_points: arc.iter().map(|a| [a.1[0], a.1[1]]).collect(),
        extended: Some(shift(extended)),
        active,
        obstacles: listed(&all),
        snapshots: Vec::new(),
    })
}
