//! Tracking whole paths with `ik::track`: the linearised arm–arm distance constraint keeps
//! the arms apart where unconstrained tracking drives them into each other, and the exported
//! velocities stay within the limits even where the targets move faster than the robot may.

mod common;

use bimanual::arms::{PerArm, Side};
use bimanual::ik::{track, ArmTarget, StepSettings, TrackSettings, Tracked};
use bimanual::robot::{CollisionModel, DualArm};
use bimanual::trajectory::JointTrajectory;
use bimanual::{Real, Vector3};

fn robot(name: &str) -> DualArm {
    DualArm::from_config_file(common::root().join("robots").join(name)).unwrap()
}

/// Position targets moving each tip from its rest position by `shift(s)` (s from 0 to 1).
fn targets(
    robot: &DualArm,
    n: usize,
    shift: impl Fn(Real) -> [Vector3; 2],
) -> Vec<Option<PerArm<ArmTarget>>> {
    let mut st = [robot.left.chain.state(), robot.right.chain.state()];
    robot.left.chain.forward(&robot.left.rest, &mut st[0]).unwrap();
    robot.right.chain.forward(&robot.right.rest, &mut st[1]).unwrap();
    let rest = [st[0].tip_position(), st[1].tip_position()];
    (0..n)
        .map(|k| {
            let d = shift(k as Real / (n - 1) as Real);
            Some(PerArm::from_fn(|side| {
                let a = if side == Side::Left { 0 } else { 1 };
                ArmTarget {
                    position: rest[a] + d[a],
                    orientation: None,
                    align: None,
                    elbow: Vector3::zeros(),
                }
            }))
        })
        .collect()
}

/// `targets` with each palm's tool axis (the robot TOML's `tool_axis`) aligned towards the
/// other tip: the box-holding grip.
fn facing(robot: &DualArm, path: Vec<Option<PerArm<ArmTarget>>>) -> Vec<Option<PerArm<ArmTarget>>> {
    let tool = |side: Side| {
        let a = robot.arm(side).config.tool_axis.unwrap();
        Vector3::new(a[0], a[1], a[2])
    };
    path.into_iter()
        .map(|t| {
            t.map(|t| {
                let (l, r) = (t.left.position, t.right.position);
                let align = |side, d: Vector3| {
                    Some(bimanual::ik::Align {
                        tool: tool(side),
                        direction: d.normalize(),
                    })
                };
                PerArm::new(
                    ArmTarget {
                        align: align(Side::Left, r - l),
                        ..t.left
                    },
                    ArmTarget {
                        align: align(Side::Right, l - r),
                        ..t.right
                    },
                )
            })
        })
        .collect()
}

/// The step settings of the tests that track a held box with the bundled pair's light
/// posture spring and the smoothness task.
fn box_step() -> StepSettings {
    StepSettings {
        posture_weight: 1e-5,
        smoothness_weight: 1e-3,
        hold_relative: true,
        ..StepSettings::default()
    }
}

fn min_distance(t: &Tracked) -> Real {
    t.steps
        .iter()
        .filter_map(|s| s.min_arm_distance)
        .fold(Real::INFINITY, Real::min)
}

#[test]
fn the_arm_distance_constraint_keeps_crossing_arms_apart() {
    let robot = robot("dual_anthro.toml");
    let shapes = CollisionModel::new(&robot);
    // Each hand is sent 0.45 m across towards the other side: the forearms would cross.
    let n = 150;
    let path = targets(&robot, n, |s| {
        let y = 0.45 * (std::f64::consts::PI * s).sin().powi(2).min(1.0) * s.min(0.5) * 2.0;
        [Vector3::new(0.0, -y, 0.0), Vector3::new(0.0, y, 0.0)]
    });
    let times: Vec<Real> = (0..n).map(|k| k as Real * 0.02).collect();
    let run = |max_pairs: usize| {
        let settings = TrackSettings {
            step: StepSettings {
                orientation_weight: 0.0,
                posture_weight: 1e-5,
                max_pairs,
                safety_distance: 0.03,
                ..StepSettings::default()
            },
            ..TrackSettings::default()
        };
        track(&robot, Some(&shapes), &path, &times, &settings, |_| {}).unwrap()
    };
    let free = run(0);
    let kept = run(4);
    // Without the rows the arms collide (parry's signed distance after each step, computed
    // independently of the linearisation) — so the test can fail.
    assert!(
        min_distance(&free) < 0.0,
        "unconstrained min distance {}",
        min_distance(&free)
    );
    // With them the distance stays at the safety distance: the linearised rows plus the
    // tracker's check of each increment against parry's distance, which lets it dip by at most
    // 0.1 mm (its slack); 0.2 mm here.
    assert!(
        min_distance(&kept) > 0.03 - 2e-4,
        "constrained min distance {}",
        min_distance(&kept)
    );
    // The rows did bind: the hands were held back (they end up off their crossed targets).
    assert!(kept.unreachable(0.01) > 0);
    assert_eq!(kept.failures().count(), 0);
}

#[test]
fn exported_velocities_stay_within_the_limits_when_the_targets_are_too_fast() {
    let robot = robot("dual_panda.toml");
    // 0.3 m in 0.2 s and back: far beyond what the joints' velocity limits allow.
    let n = 41;
    let path = targets(&robot, n, |s| {
        let z = 0.3 * (2.0 * std::f64::consts::PI * s).sin();
        [Vector3::new(0.0, 0.0, z), Vector3::new(0.0, 0.0, z)]
    });
    let times: Vec<Real> = (0..n).map(|k| k as Real * 0.01).collect();
    let settings = TrackSettings {
        step: StepSettings {
            orientation_weight: 0.0,
            ..StepSettings::default()
        },
        ..TrackSettings::default()
    };
    let t = track(&robot, None, &path, &times, &settings, |_| {}).unwrap();
    // The bounds bind (else the test says nothing) and the robot lags.
    assert!(t.steps.iter().filter(|s| s.velocity_limited).count() > 10);
    assert!(t.lagging(0.01) > 0);
    // Velocities by three-point differences, ends included, against the URDF limits (the
    // trajectory module's differences, not the tracker's windows).
    let names: Vec<String> = robot.joints().map(|j| j.name.clone()).collect();
    let traj = JointTrajectory::from_positions(names, times, t.positions.clone()).unwrap();
    let limits: Vec<Option<Real>> = robot.joints().map(|j| j.limits.velocity).collect();
    // Rounding: positions are sums of increments, 1e-12 relative slack.
    let slack: Vec<Option<Real>> = limits.iter().map(|l| l.map(|v| v * (1.0 + 1e-9))).collect();
    assert!(
        traj.velocity_violations(&slack).is_empty(),
        "{:?}",
        traj.velocity_violations(&slack).first()
    );
}

#[test]
fn the_bounding_sphere_prefilter_drops_no_close_pair() {
    // arm_pairs(within) skips pairs whose enclosing spheres are farther apart than `within`;
    // it must return exactly the pairs of the unfiltered query closer than `within`, and the
    // nearest-pair query (which prunes by the best so far) the smallest of their distances.
    use bimanual::robot::{random_joint_value, ArmPair};
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for name in ["dual_anthro.toml", "dual_panda.toml"] {
        let robot = robot(name);
        let shapes = CollisionModel::new(&robot);
        let (mut all, mut near) = (Vec::<ArmPair>::new(), Vec::<ArmPair>::new());
        let mut st = [robot.left.chain.state(), robot.right.chain.state()];
        let mut compared = 0;
        for _ in 0..50 {
            for (i, arm) in [&robot.left, &robot.right].into_iter().enumerate() {
                let q: Vec<Real> = arm
                    .chain
                    .joints()
                    .iter()
                    .map(|j| random_joint_value(j.kind, j.limits.lower, j.limits.upper, &mut rng))
                    .collect();
                arm.chain.forward(&q, &mut st[i]).unwrap();
            }
            let mut poses = Vec::new();
            shapes.arm_pairs((&st[0], &st[1]), Real::INFINITY, &mut poses, &mut all);
            shapes.arm_pairs((&st[0], &st[1]), 0.15, &mut poses, &mut near);
            // The branch-and-bound nearest pair is the smallest of all pairs' distances.
            let smallest = all.iter().map(|p| p.distance).fold(Real::INFINITY, Real::min);
            let nearest = shapes.arm_distance((&st[0], &st[1]), &mut poses).unwrap();
            assert_eq!(nearest, smallest, "{name}");
            assert_eq!(
                shapes.min_arm_distance(&st[0], &st[1]).unwrap().distance,
                smallest
            );
            let want: Vec<(usize, usize)> = all
                .iter()
                .filter(|p| p.distance < 0.15)
                .map(|p| (p.link_left, p.link_right))
                .collect();
            let got: Vec<(usize, usize)> = near.iter().map(|p| (p.link_left, p.link_right)).collect();
            assert_eq!(got, want, "{name}");
            compared += want.len();
        }
        assert!(compared > 0, "{name}: no close pair in 50 random postures");
    }
}

#[test]
fn the_approach_to_a_crossed_first_target_does_not_pass_the_arms_through_each_other() {
    // The first target already asks for crossed hands: the approach (no clock, long
    // increments) starts with no body pair within range, so the linearised rows are empty at
    // first; the check of each increment against parry's distance must still stop the arms.
    let robot = robot("dual_anthro.toml");
    let shapes = CollisionModel::new(&robot);
    let n = 20;
    let path = targets(&robot, n, |_| {
        [Vector3::new(0.0, -0.45, 0.0), Vector3::new(0.0, 0.45, 0.0)]
    });
    let times: Vec<Real> = (0..n).map(|k| k as Real * 0.02).collect();
    let settings = TrackSettings {
        step: StepSettings {
            orientation_weight: 0.0,
            max_pairs: 4,
            safety_distance: 0.03,
            ..StepSettings::default()
        },
        ..TrackSettings::default()
    };
    let t = track(&robot, Some(&shapes), &path, &times, &settings, |_| {}).unwrap();
    assert!(
        min_distance(&t) > 0.03 - 2e-4,
        "min distance {}",
        min_distance(&t)
    );
    assert!(t.steps[0].backtracked, "the approach must have been held back");
}

use common::reversals;

#[test]
fn out_of_reach_targets_do_not_make_the_joints_zig_zag() {
    // The anthropomorphic pair with the box lift placed 25 cm forward and 15 cm up of its
    // shoulders (issue 22's reproducer): every step is out of reach. Before the tracker kept
    // only increments that do not grow the miss, the Gauss–Newton increments 2-cycled between
    // the edges of each step's velocity window: nearly every joint reversed at nearly every
    // step (~400 reversals of more than 0.02 rad in 402 steps). Counted here from
    // trajectory.csv: at most a tenth of the steps per joint. (The human's wrists and elbows
    // reverse at most twice per coordinate by 2 cm, the components of the human's arms'
    // directions (`robot.fidelity.reversals`) at most 6 times by 0.02; the robot's worst
    // joint still reverses 8 times: not yet what issue 22 asks.)
    // And no slower than the demonstration's clock allows: a step out of reach lags at any
    // clock, so the tracking clock is not slowed for it (it was, ×3.8, and the trajectory
    // lasted 2.2× the demonstration). Timed within the robot's limits (checked from the
    // written positions by `check_written`; until the timing's greedy pass stopped braking to
    // rest at joints turning sharply, this path's timing would have lasted 2.4·10⁶ s and it
    // was written at the demonstration's clock, past the limits), and within issue 22's
    // bound: trajectory.csv at most 2× the corrected recording's span
    // (skeleton_corrected.csv) plus the approach (approach.csv, written apart).
    let dir = tempfile::tempdir().unwrap();
    let toml = common::bundled_toml("dual_anthro", "\n[retarget]\noffset = [0.25, 0.0, 0.15]\n");
    let cfg = dir.path().join("far.toml");
    std::fs::write(&cfg, toml).unwrap();
    let out = dir.path().join("out");
    let o = common::retarget(&[std::ffi::OsStr::new("--robot"), cfg.as_os_str()], &out);
    assert_eq!(o.status.code(), Some(3), "{}", String::from_utf8_lossy(&o.stderr));
    let steps = common::csv_rows(&out.join("tracking.csv")).1.len();
    let (_, rows) = common::csv_rows(&out.join("trajectory.csv"));
    for j in 1..rows[0].len() {
        let x: Vec<f64> = rows.iter().map(|r| r[j]).collect();
        let n = reversals(&x, 0.02);
        assert!(n <= steps / 10, "joint {j}: {n} reversals in {steps} steps");
    }
    let span = |rows: &[Vec<f64>]| rows[rows.len() - 1][0] - rows[0][0];
    let demo = span(&common::csv_rows(&out.join("skeleton_corrected.csv")).1);
    let approach = span(&common::csv_rows(&out.join("approach.csv")).1);
    let written = span(&rows);
    assert!(
        written <= 2.0 * demo + approach,
        "the trajectory lasts {written} s for a {demo} s demonstration (approach {approach} s)"
    );
    let anthro = robot("dual_anthro.toml");
    let w = common::check_written(&out, &anthro);
    assert!(w.velocity_ratio <= 1.05 && w.acceleration_ratio <= 1.05 && w.jerk_ratio <= 1.05);
    // A miss is not projected onto the closed chain where its written samples already hold
    // the box (the projections cost half of this job): by this test's own FK of every written
    // sample, the tips 0.33 m apart within the margin (1 cm) and the box turned by at most
    // 1e-3 rad, the verdict's tolerances.
    let ((lo, hi), turn) = common::box_from_files(&out, &anthro);
    assert!(lo >= 0.32 && hi <= 0.34, "tips {lo}..{hi} m apart");
    assert!(turn <= 1e-3, "the box turns by {turn} rad");
    let report = common::report(&out);
    assert_eq!(report["robot"]["slowdown"].as_f64(), Some(1.0));
    // A miss is tracked again with the damper, and that pass written (it holds what the
    // first held): out of reach, the joints wobble all the more. Against the same job
    // undamped (`--motion-weight 0`), from the two trajectory.csv: fewer reversals over all
    // joints (60 against 68 here; bound: fewer, strictly) and a trajectory no longer
    // (7.31 s against 8.66 s).
    assert_eq!(
        report["robot"]["damped_pass"]["kept"], true,
        "{}",
        report["robot"]["damped_pass"]
    );
    let plain = dir.path().join("plain");
    let o = common::retarget(
        &["--robot", cfg.to_str().unwrap(), "--motion-weight", "0"],
        &plain,
    );
    assert_eq!(o.status.code(), Some(3), "{}", String::from_utf8_lossy(&o.stderr));
    let (_, plain_rows) = common::csv_rows(&plain.join("trajectory.csv"));
    let (damped, undamped) = (
        common::joint_reversals(&rows),
        common::joint_reversals(&plain_rows),
    );
    assert!(
        damped < undamped,
        "{damped} reversals damped, {undamped} undamped"
    );
    assert!(
        written <= span(&plain_rows),
        "{written} s damped, {} s undamped",
        span(&plain_rows)
    );
    // Like for like, the arms' directions (upper arm, forearm; 12 components, by 0.02):
    // damped, the robot's arms reverse no more often than the human's (34 against 38 here).
    // Its worst component still reverses 8 times, the human's 6: not yet issue 22's bar
    // series by series.
    let (human, arms) = common::arm_directions(&out, &anthro);
    let (h, a) = (common::tally(&human), common::tally(&arms));
    assert!(
        a.0 <= h.0,
        "the robot's arms reverse {} times, the human's {}",
        a.0,
        h.0
    );
    // The one miss is the reach.
    let misses = report["robot"]["verdict"]["misses"].as_array().unwrap();
    let kinds: Vec<&str> = misses.iter().map(|m| m["kind"].as_str().unwrap()).collect();
    assert_eq!(kinds, ["unreachable"], "{misses:?}");
}

#[test]
fn a_set_stop_flag_ends_the_approach_after_its_first_seed() {
    use bimanual::ik::{seeds, track_while, Start};
    use std::ops::ControlFlow;
    use std::sync::atomic::AtomicBool;
    let robot = robot("dual_anthro.toml");
    // Out of reach (5 m up): no seed ends within the approach's "good enough", so without the
    // flag every seed is tried.
    let path = targets(&robot, 2, |_| [Vector3::new(0.0, 0.0, 5.0); 2]);
    let times = [0.0, 0.02];
    let settings = TrackSettings::default();
    let all = seeds(&robot, 4);
    let run = |seeds: &[Vec<Real>], stop: Option<&AtomicBool>| {
        let start = Start {
            seeds,
            box_width: None,
            stop,
        };
        track_while(
            &robot,
            None,
            &path[..1],
            &times[..1],
            &settings,
            &start,
            |_, _, _| ControlFlow::Continue(()),
        )
        .unwrap()
    };
    let qps = |t: &Tracked| t.closed_form + t.active_set + t.clarabel;
    let set = AtomicBool::new(true);
    let stopped = run(&all, Some(&set));
    let first = run(&all[..1], None);
    let every = run(&all, Some(&AtomicBool::new(false)));
    // The same QPs solved, bit for bit the same posture as the first seed alone.
    assert_eq!(stopped.positions, first.positions);
    assert_eq!(qps(&stopped), qps(&first));
    // Not set, the other five seeds are tried: more QPs (at least one per seed).
    assert!(
        qps(&every) >= qps(&first) + all.len() - 1,
        "{} vs {}",
        qps(&every),
        qps(&first)
    );
}

#[test]
fn out_of_reach_an_alignment_that_gave_way_is_solved_yielded_once() {
    // The anthropomorphic pair holding its rest tips' distance, the targets carried `ahead`
    // forward and swept 0.2 m up and 0.1 m across: out of reach at every step after the
    // first, palms facing each other. With `yield_out_of_reach` a step after a yielding one is
    // solved with the alignment yielded straight away; without it, at full weight and then
    // yielded, the closer of the two kept (issue 22: the cost of a miss).
    let robot = robot("dual_anthro.toml");
    let n = 150;
    let path = |ahead: Real| {
        facing(
            &robot,
            targets(&robot, n, |s| {
                let d = Vector3::new(ahead, 0.1 * (3.0 * s).sin(), 0.2 * s);
                [d, d]
            }),
        )
    };
    let times: Vec<Real> = (0..n).map(|k| k as Real * 0.02).collect();
    let run = |path: &[Option<PerArm<ArmTarget>>], yield_out_of_reach: bool| {
        let settings = TrackSettings {
            step: box_step(),
            yield_out_of_reach,
            ..TrackSettings::default()
        };
        track(&robot, None, path, &times, &settings, |_| {}).unwrap()
    };
    // The tips' larger miss per step, by FK of the tracked joints (not the tracker's records).
    let misses = |t: &Tracked, path: &[Option<PerArm<ArmTarget>>]| -> Vec<Real> {
        let nl = robot.left.chain.dof();
        let mut st = [robot.left.chain.state(), robot.right.chain.state()];
        t.positions
            .chunks(nl + robot.right.chain.dof())
            .zip(path)
            .map(|(q, target)| {
                let target = target.as_ref().unwrap();
                robot.left.chain.forward(&q[..nl], &mut st[0]).unwrap();
                robot.right.chain.forward(&q[nl..], &mut st[1]).unwrap();
                (st[0].tip_position() - target.left.position)
                    .norm()
                    .max((st[1].tip_position() - target.right.position).norm())
            })
            .collect()
    };
    let qps = |t: &Tracked| t.closed_form + t.active_set + t.clarabel;
    let yielded = |t: &Tracked| t.steps.iter().filter(|s| s.yielded).count();
    // 0.2 m ahead (misses of 3–10 cm): the two solves' yielded one was kept at every step, so
    // solving it alone gives the same joints, to the bit, for about a quarter fewer QPs.
    let near = path(0.2);
    let (once, twice) = (run(&near, true), run(&near, false));
    let m = misses(&twice, &near);
    assert!(m[1..].iter().all(|&m| m > 0.02), "not out of reach: {m:?}");
    assert_eq!(yielded(&twice), n);
    assert_eq!(once.failures().count() + twice.failures().count(), 0);
    assert!(
        once.positions
            .iter()
            .zip(&twice.positions)
            .all(|(a, b)| a.to_bits() == b.to_bits()),
        "the joints differ"
    );
    assert!(
        qps(&once) * 5 <= qps(&twice) * 4,
        "{} QPs against {}",
        qps(&once),
        qps(&twice)
    );
    // 0.45 m ahead (misses of ~0.3 m): the full-weight solve was closer at a few steps. Solving
    // yielded there leaves the tips farther by what the alignment would have bought: under
    // 1 mm at any step (0.35 mm seen), 0.01 mm on average.
    let far = path(0.45);
    let (once, twice) = (run(&far, true), run(&far, false));
    assert!(
        yielded(&twice) < n,
        "the full weight was never kept: the case tests nothing"
    );
    let (m_once, m_twice) = (misses(&once, &far), misses(&twice, &far));
    let worse = m_once
        .iter()
        .zip(&m_twice)
        .map(|(a, b)| a - b)
        .fold(Real::NEG_INFINITY, Real::max);
    let mean = |m: &[Real]| m.iter().sum::<Real>() / m.len() as Real;
    assert!(worse < 1e-3, "a step's tips farther by {worse} m");
    assert!(
        mean(&m_once) < mean(&m_twice) + 1e-5,
        "{} against {}",
        mean(&m_once),
        mean(&m_twice)
    );
    assert!(
        qps(&once) * 5 <= qps(&twice) * 4,
        "{} QPs against {}",
        qps(&once),
        qps(&twice)
    );
}

#[test]
fn after_the_approach_the_tracking_follows_the_kept_seed_alone() {
    use bimanual::ik::{track_while, Start};
    use std::ops::ControlFlow;
    // Reachable targets 3 cm from the rest tips, palms facing; an approach of two iterations
    // leaves the rest seed a few millimetres off (reached, but not "good enough" to skip the
    // other seeds), and a second seed far from it ends out of reach with its alignment yielded.
    // The rest seed is kept, and the tracking after it must be the tracking from it alone (the
    // next step follows the kept seed's end, not the last one tried: with the last seed's
    // flags, the step after took the out-of-reach yield).
    let robot = robot("dual_anthro.toml");
    let path = facing(
        &robot,
        targets(&robot, 6, |s| {
            let d = Vector3::new(0.03, 0.0, 0.02 * s);
            [d, d]
        }),
    );
    let times: Vec<Real> = (0..path.len()).map(|k| k as Real * 0.02).collect();
    let settings = TrackSettings {
        first_iterations: 2,
        step: StepSettings {
            posture_weight: 1e-5,
            smoothness_weight: 1e-3,
            ..StepSettings::default()
        },
        ..TrackSettings::default()
    };
    let rest: Vec<Real> = robot.left.rest.iter().chain(&robot.right.rest).copied().collect();
    // Far: every joint 1.2 rad from rest, within the limits.
    let far: Vec<Real> = robot
        .joints()
        .zip(&rest)
        .map(|(j, &r)| {
            let (lo, hi) = (j.limits.lower.unwrap_or(-3.0), j.limits.upper.unwrap_or(3.0));
            if r + 1.2 <= hi {
                r + 1.2
            } else {
                (r - 1.2).max(lo)
            }
        })
        .collect();
    let run = |seeds: &[Vec<Real>]| {
        let start = Start {
            seeds,
            box_width: None,
            stop: None,
        };
        track_while(&robot, None, &path, &times, &settings, &start, |_, _, _| {
            ControlFlow::Continue(())
        })
        .unwrap()
    };
    let alone = run(std::slice::from_ref(&rest));
    let worse = run(std::slice::from_ref(&far));
    let both = run(&[rest, far]);
    let miss = |t: &Tracked| t.steps[0].tip_error.left.max(t.steps[0].tip_error.right);
    // The premises: the rest seed reaches but not within 0.1 mm (so the far one is tried);
    // the far seed ends out of reach, yielded.
    assert!(
        miss(&alone) > 1e-4 && miss(&alone) < 0.01,
        "rest seed {}",
        miss(&alone)
    );
    assert!(
        miss(&worse) > 0.01 && worse.steps[0].yielded,
        "far seed {}",
        miss(&worse)
    );
    assert!(
        both.positions
            .iter()
            .zip(&alone.positions)
            .all(|(a, b)| a.to_bits() == b.to_bits()),
        "the tracking after the approach is not the kept seed's alone"
    );
}

/// What [`damped_against_undamped`] measures from one job's files.
struct Figures {
    reversals: usize,
    duration: f64,
    worst: f64,
    rms: f64,
}

/// The bundled box lift on the robot of `toml`, with the damped pass (the default) and
/// without it (`--motion-weight 0`), both exit 0; checks the damped job's files against the
/// undamped's (below) and returns its `robot.damped_pass`. From the written files, by this
/// test's own FK: at every tracked step the tips within the verdict's 1 cm of the targets
/// written in tracking.csv (the written joints at that step's written time, linear between
/// samples: the interpolation adds ~1e-5 rad), their RMS error no worse than undamped by more
/// than `rms_slack` (m), the box held (0.33 m within the 1 cm margin, turned ≤ 1e-3 rad), the
/// limits (`check_written`, 5 % for the finite differences); joint reversals by 0.02 rad at
/// most `share` of the undamped count, and a trajectory at most `longer` times as long.
fn damped_against_undamped(
    toml: &std::path::Path,
    share: f64,
    rms_slack: f64,
    longer: f64,
) -> serde_json::Value {
    let robot = DualArm::from_config_file(toml).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let args = [&["--robot", toml.to_str().unwrap()], extra].concat();
        let o = common::retarget(&args, &out);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        out
    };
    let (damped, plain) = (run("damped", &[]), run("plain", &["--motion-weight", "0"]));
    let (rd, rp) = (common::report(&damped), common::report(&plain));
    assert_eq!(
        rd["robot"]["damped_pass"]["kept"], true,
        "{}",
        rd["robot"]["damped_pass"]
    );
    assert_eq!(rp["robot"]["damped_pass"]["kept"], false);
    let figures = |out: &std::path::Path| {
        let (_, traj) = common::csv_rows(&out.join("trajectory.csv"));
        let reversals = common::joint_reversals(&traj);
        let (h, steps) = common::csv_rows(&out.join("tracking.csv"));
        let col = |name: &str| h.iter().position(|c| c == name).unwrap();
        let written = col("written_time");
        let targets = [col("target_left_x"), col("target_right_x")];
        let nl = robot.left.chain.dof();
        let mut st = [robot.left.chain.state(), robot.right.chain.state()];
        let (mut worst, mut sum, mut n) = (0.0_f64, 0.0, 0);
        for s in &steps {
            let q = common::posture_at(&traj, s[written]);
            robot.left.chain.forward(&q[..nl], &mut st[0]).unwrap();
            robot.right.chain.forward(&q[nl..], &mut st[1]).unwrap();
            for arm in 0..2 {
                let t = Vector3::new(s[targets[arm]], s[targets[arm] + 1], s[targets[arm] + 2]);
                let e = (st[arm].tip_position() - t).norm();
                worst = worst.max(e);
                sum += e * e;
                n += 1;
            }
        }
        let duration = traj[traj.len() - 1][0] - traj[0][0];
        Figures {
            reversals,
            duration,
            worst,
            rms: (sum / n as f64).sqrt(),
        }
    };
    let (d, p) = (figures(&damped), figures(&plain));
    eprintln!(
        "damped: {} reversals, {:.2} s, tips worst {:.2} mm RMS {:.3} mm; undamped: {} reversals, {:.2} s, worst {:.2} mm RMS {:.3} mm",
        d.reversals, d.duration, d.worst * 1e3, d.rms * 1e3, p.reversals, p.duration, p.worst * 1e3, p.rms * 1e3
    );
    assert!(
        (d.reversals as f64) <= share * p.reversals as f64,
        "damped {} reversals against {} undamped",
        d.reversals,
        p.reversals
    );
    assert!(
        d.duration <= longer * p.duration + 1e-9,
        "damped {} s against {} s",
        d.duration,
        p.duration
    );
    assert!(d.worst <= 0.01, "a tip {} m off", d.worst);
    assert!(
        d.rms <= p.rms + rms_slack,
        "tip RMS {} m damped against {} m",
        d.rms,
        p.rms
    );
    let ((lo, hi), turn) = common::box_from_files(&damped, &robot);
    assert!(lo >= 0.32 && hi <= 0.34, "tips {lo}..{hi} m apart");
    assert!(turn <= 1e-3, "the box turns by {turn} rad");
    let w = common::check_written(&damped, &robot);
    assert!(w.velocity_ratio <= 1.05 && w.acceleration_ratio <= 1.05 && w.jerk_ratio <= 1.05);
    rd["robot"]["damped_pass"].clone()
}

#[test]
fn the_damped_pass_takes_the_wobble_out_of_the_redundant_joints() {
    // TIAGo++ (its shared TOML: base and tips) on the bundled box lift. Undamped, the
    // smoothness task with the elbow and posture springs is a lightly damped oscillator in
    // the 7-joint arms' redundant directions: the joints wobble by 0.05–0.2 rad about every
    // half second while the tips follow (86 reversals by 0.02 rad over the 14 joints; damped,
    // 57). Bound: at most 80 % of the undamped count (the margin for other machines'
    // rounding: 66 % here), the tips' RMS error at most 0.2 mm worse (0.103 against 0.099 mm
    // here), no longer a trajectory; the rest as `damped_against_undamped` checks. Written at
    // the damper's own weight.
    let Some(toml) = common::shared_data("urdf/example_robot_data/tiago_dual/tiago_dual.toml") else {
        return;
    };
    let d = damped_against_undamped(&toml, 0.8, 2e-4, 1.0);
    assert_eq!(
        d["written_weight"].as_f64(),
        Some(bimanual::pipeline::MOTION_WEIGHT),
        "{d}"
    );
    assert!(d["why"].is_null(), "{d}");
}

#[test]
fn where_the_damper_holds_less_a_lighter_one_is_written() {
    // YuMi (a TOML naming base and tips) on the bundled box lift: damped at 3e-4, the left
    // tip lags 10.1 mm at one step (t = 3.18 s) where the first pass held it within 1 cm, so
    // that pass is not written; at a third of the weight the pass holds, and is written
    // (joint reversals 79 against 104 undamped; bound: at most 90 %). The report says both.
    // The lighter damper still lags the tips where the motion is fast: their RMS error
    // 0.69 mm against 0.04 mm undamped, the worst 4.8 mm, within the verdict's 1 cm (bounds:
    // 1 mm worse, 1 cm); the trajectory 5.70 s against 5.67 s (bound: 2 % longer).
    let dir = tempfile::tempdir().unwrap();
    let Some(robots) = common::base_tips_robots(dir.path()) else {
        return;
    };
    let yumi = &robots.iter().find(|(n, _)| n == "yumi").unwrap().1;
    let d = damped_against_undamped(yumi, 0.9, 1e-3, 1.02);
    let lighter = bimanual::pipeline::MOTION_WEIGHT * bimanual::pipeline::LIGHTER_DAMPER;
    assert_eq!(d["written_weight"].as_f64(), Some(lighter), "{d}");
    let why = d["why"].as_str().unwrap();
    assert!(why.starts_with("at 3e-4, the left tip ends"), "{why}");
}

#[test]
fn a_step_started_at_the_prediction_ends_where_it_would_in_fewer_iterations() {
    // The bundled pair's tips on circles of 8 cm (opposite senses), 2 s at 100 Hz, palms
    // facing, the box's width held as an equality and a smoothness task, as a job tracks.
    let robot = robot("dual_anthro.toml");
    let n = 200;
    let path = facing(
        &robot,
        targets(&robot, n, |s| {
            let a = std::f64::consts::TAU * s;
            let c = Vector3::new(0.0, 0.08 * a.sin(), 0.08 * (1.0 - a.cos()));
            [c, Vector3::new(0.0, -c.y, c.z)]
        }),
    );
    let times: Vec<Real> = (0..n).map(|k| k as Real * 0.01).collect();
    let run = |start_at_prediction: bool, converged_step: Real| {
        let settings = TrackSettings {
            step: box_step(),
            iterations: 100,
            converged_step,
            start_at_prediction,
            ..TrackSettings::default()
        };
        track(&robot, None, &path, &times, &settings, |_| {}).unwrap()
    };
    let iterations = |t: &Tracked| t.steps.iter().map(|s| s.iterations).sum::<usize>();
    let defaults = TrackSettings::default();
    let predicted = run(true, defaults.converged_step);
    let from_last = run(false, defaults.converged_step);
    // Each step's optimum, to the last digits: from the last step's end, iterated until an
    // increment moves no joint by more than 1e-13 rad.
    let reference = run(false, 1e-13);
    assert!(predicted
        .steps
        .iter()
        .all(|s| s.tip_error.left.max(s.tip_error.right) < 1e-3));
    // The iterations contract by some 1e-3 each: stopped once an increment is below 1e-6 rad,
    // a posture is within about 1e-7 rad of the step's optimum (5e-8 rad here, 9e-8 rad on
    // the bench's carry). Bound 5e-7 rad, 0.5 µm at a 1 m arm's tip.
    let off = predicted
        .positions
        .iter()
        .zip(&reference.positions)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, Real::max);
    assert!(off <= 5e-7, "{off} rad from the reference");
    // Started at the prediction, the first increment is the change of motion, not the whole
    // motion: some two iterations a step instead of three at the same convergence (bound:
    // at most 80 % of them).
    let (p, l) = (iterations(&predicted), iterations(&from_last));
    assert!(
        (p as Real) <= 0.8 * l as Real,
        "{p} iterations started at the prediction, {l} from the last step's end"
    );
}
