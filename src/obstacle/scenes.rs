//! Experiment A: static obstacle avoidance with a preferred route.

use crate::blf::{
    constrained_rollout, extended_dmp_path, interpolation_path, BlfGains, BlfWorkspace, Constraint,
    PathReference,
};
use crate::dmp::{Demo, Dmp, DmpSettings, Rollout, Trajectory};
use crate::obstacle::{
    count_violations, min_distance, synthetic_demos, Obstacle, ObstacleError, ObstacleFigures, ObstacleRun,
    Path2, GOAL, START, VIA,
};
use crate::Real;

/// Margin of Exp. A (cm), eq. (22).
pub const STATIC_MARGIN: Real = 0.5;
/// Radius of the preferred arc around the block's corner (cm): the margin plus 0.8 cm of
/// clearance.
pub const ARC_RADIUS: Real = 1.3;

/// The phase left when a demonstration ends. The paper's γ = 0.7 with τ = the demonstration's
/// duration leaves s(τ) = 0.50: the forcing term is still at half strength after the
/// demonstration and pushes the end of the path 0.2 cm off the goal. γ is chosen from the
/// duration instead (γ = −ln 0.01 ≈ 4.6), so that the forcing term has faded at the end.
pub const FINAL_PHASE: Real = 0.01;

pub(crate) fn settings() -> DmpSettings {
    DmpSettings::default().with_final_phase(FINAL_PHASE)
}

fn learn(demos: &[(&[Real], &[Real])]) -> Result<Dmp, ObstacleError> {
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
/// Kept whole (about 210 lines): it is the experiment as the paper runs it, step by step
/// (demonstrations, plain DMP, the block, the two referring paths, the constrained rollout,
/// the figures), and each step feeds the next; it is due a rework with issue 15.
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
    let plan2 = Rollout {
        start: VIA.to_vec(),
        goal: GOAL.to_vec(),
        tau: dmp2.tau,
        dt: dmp2.tau / 99.0,
        duration: 2.0 * dmp2.tau,
    };
    let plain1 = dmp1.rollout(&plan1)?;
    let plain2 = dmp2.rollout(&plan2)?;

    let (originals, triangle) = static_obstacles()?;
    // The corner the plain path passes nearest: the preferred route goes around it.
    let dist_to = |c: [Real; 2], k: usize| {
        let p = plain2.position(k);
        ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)).sqrt()
    };
    let corner = *triangle
        .vertices
        .iter()
        .min_by(|a, b| {
            let da = (0..plain2.len())
                .map(|k| dist_to(**a, k))
                .fold(Real::INFINITY, Real::min);
            let db = (0..plain2.len())
                .map(|k| dist_to(**b, k))
                .fold(Real::INFINITY, Real::min);
            da.total_cmp(&db)
        })
        .ok_or_else(|| ObstacleError::Scene("triangle without vertices".into()))?;
    let inside: Vec<usize> = (0..plain2.len())
        .filter(|&k| dist_to(corner, k) < ARC_RADIUS)
        .collect();
    let (Some(&first), Some(&last)) = (inside.first(), inside.last()) else {
        return Err(ObstacleError::Scene(
            "the demonstrated route does not pass the added block".into(),
        ));
    };
    if first == 0 || last + 1 >= plain2.len() {
        return Err(ObstacleError::Scene(
            "the block is at an end of the sub-skill".into(),
        ));
    }
    let (ka, kb) = (first - 1, last + 1);
    let (ta, tb) = (plain2.times[ka], plain2.times[kb]);

    // The preferred route: an arc around the corner from the path's entry into the circle to
    // its exit, on the side away from the block.
    let pa = plain2.position(ka);
    let pb = plain2.position(kb);
    let (tha, thb) = (
        (pa[1] - corner[1]).atan2(pa[0] - corner[0]),
        (pb[1] - corner[1]).atan2(pb[0] - corner[0]),
    );
    let (ra, rb) = (dist_to(corner, ka), dist_to(corner, kb));
    let centroid = triangle
        .vertices
        .iter()
        .fold([0.0, 0.0], |s, v| [s[0] + v[0] / 3.0, s[1] + v[1] / 3.0]);
    let wrap =
        |d: Real| (d + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
    let short = wrap(thb - tha);
    let long = short - short.signum() * 2.0 * std::f64::consts::PI;
    let mid_dist = |sweep: Real| {
        let th = tha + 0.5 * sweep;
        let r = 0.5 * (ra + rb);
        let m = [corner[0] + r * th.cos(), corner[1] + r * th.sin()];
        ((m[0] - centroid[0]).powi(2) + (m[1] - centroid[1]).powi(2)).sqrt()
    };
    let sweep = if mid_dist(short) >= mid_dist(long) {
        short
    } else {
        long
    };
    let n_arc = 15;
    let arc: Vec<(Real, Vec<Real>)> = (0..n_arc)
        .map(|j| {
            let u = j as Real / (n_arc - 1) as Real;
            let th = tha + sweep * u;
            let r = ra + (rb - ra) * u;
            (
                ta + (tb - ta) * u,
                vec![corner[0] + r * th.cos(), corner[1] + r * th.sin()],
            )
        })
        .collect();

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

    // The extended-DMP referring path (Fig. 3 c): the interval before the arc rolled out with
    // its goal moved to the arc's start, the arc, and the interval after it started from the
    // arc's end. A gap of a tenth of the arc's duration separates the intervals from the arc.
    let gap = 0.1 * (tb - ta);
    let k1 = plain2
        .times
        .iter()
        .rposition(|&t| t <= ta - gap)
        .unwrap_or(2)
        .max(2);
    let k3 = plain2
        .times
        .iter()
        .position(|&t| t >= tb + gap)
        .unwrap_or(plain2.len() - 3);
    let (t_r1, p_r1) = sub_path(&plain2, 0, k1);
    let (t_r3, p_r3) = sub_path(&plain2, k3, plain2.len() - 1);
    let (dmp_r1, dmp_r3) = (learn(&[(&t_r1, &p_r1)])?, learn(&[(&t_r3, &p_r3)])?);
    let arc_first = arc[0].1.clone();
    let arc_last = arc[n_arc - 1].1.clone();
    let ext1 = extended_dmp_path(&dmp_r1, &VIA, &arc_first, 0.0, ta, plan2.dt)?;
    let ext3 = extended_dmp_path(&dmp_r3, &arc_last, &GOAL, tb, plan2.duration - tb, plan2.dt)?;
    let mut extended = Path2::from_trajectory(&ext1);
    extended.t.extend(arc.iter().map(|a| a.0));
    extended.xy.extend(arc.iter().map(|a| [a.1[0], a.1[1]]));
    let e3 = Path2::from_trajectory(&ext3);
    extended.t.extend(e3.t);
    extended.xy.extend(e3.xy);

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
    let (min_d, nearest) = min_distance(&constrained, &all);
    let (plain_min, _) = min_distance(&plain, &all);
    let sub2 = Path2::from_trajectory(&out.trajectory);
    let (violations, max_dev) = count_violations(&sub2, &out.reference, &out.constrained, STATIC_MARGIN);
    let mut active = vec![false; plain1.len() - 1];
    active.extend(out.constrained.iter().copied());
    let reference_path = Path2::reference_of(&out, t_off);
    let shift = |mut p: Path2| {
        p.t.iter_mut().for_each(|t| *t += t_off);
        p
    };
    Ok(ObstacleRun {
        figures: ObstacleFigures {
            scenario: "static".into(),
            units: "cm".into(),
            margin: STATIC_MARGIN,
            max_deviation: max_dev,
            min_obstacle_distance: min_d,
            nearest_obstacle: nearest,
            goal_error: constrained.goal_error(),
            samples: constrained.xy.len(),
            constrained_samples: out.constrained.iter().filter(|c| **c).count(),
            violations,
            plain_min_obstacle_distance: plain_min,
            gamma: dmp2.settings.gamma,
            smoothness: crate::obstacle::SmoothnessFigures {
                path: crate::obstacle::Smoothness::of(&constrained),
                reference: crate::obstacle::Smoothness::of(&reference_path),
                plain: crate::obstacle::Smoothness::of(&plain),
            },
        },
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
        obstacles: all
            .iter()
            .map(|o| (o.name.clone(), o.vertices.clone(), o.velocity))
            .collect(),
        snapshots: Vec::new(),
    })
}
