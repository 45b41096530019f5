//! Fidelity (`report.json` → `robot.fidelity`) and the grip, recomputed from the written files
//! on real robots: the robot's hands by FK of `trajectory.csv`, the human as `tracking.csv`
//! places it on the robot, matched by the written time of each tracked step.

mod common;

use std::path::Path;

use bimanual::pipeline::{run, write_outputs, Job, RobotSource, WriteOptions};
use bimanual::robot::DualArm;
use bimanual::Vector3;

use common::{csv_rows as rows, posture_at};

/// What [`from_files`] measures.
struct Measured {
    /// Mean |robot − human| of the hands' midpoint height above the shoulders' midpoint (arm
    /// lengths).
    height: f64,
    /// The same of its distance from the shoulders' midpoint.
    reach: f64,
    /// The hands' midpoint's largest distance from its first tracked place, robot / human.
    travel: f64,
    /// The smallest and largest distance between the tips over the written samples (m).
    width: (f64, f64),
    /// The box's largest turn between the hands over the written samples (rad).
    turn: f64,
}

/// Height error, reach error (arm lengths), travel ratio and the box's width range and
/// largest turn, from the files in `out`: at each tracked step, the written sample at its
/// written time (linear between the two around it) against the placed human of that step.
fn from_files(out: &Path, robot: &DualArm, scale: f64, offset: Vector3, length: f64) -> Measured {
    let (_, traj) = rows(&out.join("trajectory.csv"));
    let (header, steps) = rows(&out.join("tracking.csv"));
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let point = |row: &[f64], side: &str, p: &str| {
        Vector3::new(
            row[col(&format!("human_{side}_{p}_x"))],
            row[col(&format!("human_{side}_{p}_y"))],
            row[col(&format!("human_{side}_{p}_z"))],
        )
    };
    let nl = robot.left.chain.dof();
    let mut st = [robot.left.chain.state(), robot.right.chain.state()];
    let mut hands_at = |q: &[f64]| {
        robot.left.chain.forward(&q[..nl], &mut st[0]).unwrap();
        robot.right.chain.forward(&q[nl..], &mut st[1]).unwrap();
        (st[0].tip_position() + st[1].tip_position()) * 0.5
    };
    let (mut height, mut reach, mut n) = (0.0, 0.0, 0);
    let (mut start, mut travel): (Option<(Vector3, Vector3)>, (f64, f64)) = (None, (0.0, 0.0));
    for s in &steps {
        let t = s[col("written_time")];
        let q = posture_at(&traj, t);
        // The placed shoulders' midpoint is the robot's shoulders' midpoint plus the offset;
        // the placed human is scaled by scale × robot / human arm length about it.
        let shoulders = (point(s, "left", "shoulder") + point(s, "right", "shoulder")) * 0.5;
        let human =
            ((point(s, "left", "wrist") + point(s, "right", "wrist")) * 0.5 - shoulders) / (scale * length);
        let robot_rel = (hands_at(&q) - (shoulders - offset)) / length;
        height += (robot_rel.z - human.z).abs();
        reach += (robot_rel.norm() - human.norm()).abs();
        n += 1;
        let (r0, h0) = *start.get_or_insert((robot_rel, human));
        travel = (
            travel.0.max((robot_rel - r0).norm()),
            travel.1.max((human - h0).norm()),
        );
    }
    // The grip at every written sample.
    let (mut lo, mut hi, mut turn) = (f64::INFINITY, 0.0_f64, 0.0_f64);
    let mut first = None;
    for r in &traj {
        let q = &r[1..];
        robot.left.chain.forward(&q[..nl], &mut st[0]).unwrap();
        robot.right.chain.forward(&q[nl..], &mut st[1]).unwrap();
        let d = (st[0].tip_position() - st[1].tip_position()).norm();
        (lo, hi) = (lo.min(d), hi.max(d));
        let m = st[0].tip_pose().rotation.inverse() * st[1].tip_pose().rotation;
        turn = turn.max(first.get_or_insert(m).angle_to(&m));
    }
    Measured {
        height: height / n as f64,
        reach: reach / n as f64,
        travel: travel.0 / travel.1,
        width: (lo, hi),
        turn,
    }
}

/// `bimanual retarget --demos <demo> --out <out>` on the bundled robot.
fn retarget_demo(demo: &Path, out: &Path) -> std::process::Output {
    retarget_demo_on(demo, out, &common::root().join("robots/dual_anthro.toml"))
}

/// The same on the robot of the TOML `robot`.
fn retarget_demo_on(demo: &Path, out: &Path, robot: &Path) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_bimanual"))
        .arg("retarget")
        .arg("--robot")
        .arg(robot)
        .arg("--demos")
        .arg(demo)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn fidelity_and_grip_from_the_written_files_on_four_real_robots() {
    let dir = tempfile::tempdir().unwrap();
    let mut robots = Vec::new();
    for name in ["baxter", "g1", "romeo"] {
        let Some(d) = common::shared_data(&format!("urdf/example_robot_data/{name}")) else {
            return;
        };
        robots.push((name.to_string(), d.join(format!("{name}.toml"))));
    }
    let Some(more) = common::base_tips_robots(dir.path()) else {
        return;
    };
    robots.extend(more.into_iter().filter(|(n, _)| n == "yumi"));
    for (name, toml) in robots {
        let r = run(&Job {
            robot: RobotSource::File(toml),
            ..Job::default()
        })
        .unwrap_or_else(|e| panic!("{name}: {e}"));
        let out = dir.path().join(&name);
        write_outputs(&out, &r, &WriteOptions { plots: false }).unwrap();
        let rb = &r.report.robot;
        assert!(rb.verdict.ok, "{name}: {:?}", rb.verdict.misses);
        let f = rb
            .fidelity
            .as_ref()
            .expect("a retargeting run has fidelity figures");
        let p = rb.placement_search.as_ref().unwrap();
        let Measured {
            height,
            reach,
            travel,
            width: (lo, hi),
            turn,
        } = from_files(
            &out,
            &r.robot,
            p.scale_factor,
            Vector3::from(p.offset),
            f.robot_arm_length,
        );
        // The report's figures are over every written sample weighted by the demonstration
        // time it stands for, ours over the tracked steps (evenly spaced in that time) at
        // their written times: the same mean up to the sampling, 1e-3 arm lengths (within
        // 1e-4 on these four; unweighted, the report's means were up to 3e-3 off where the
        // timing slows a stretch).
        assert!(
            (height - f.height_error).abs() < 1e-3,
            "{name}: height {height} vs {}",
            f.height_error
        );
        assert!(
            (reach - f.reach_error).abs() < 1e-3,
            "{name}: reach {reach} vs {}",
            f.reach_error
        );
        // The travel over the tracked steps against the written samples': within 0.02.
        assert!(
            (travel - f.travel_ratio).abs() < 0.02,
            "{name}: travel {travel} vs {}",
            f.travel_ratio
        );
        // The bounds where the robot reaches the body-relative motion.
        assert!(
            height <= 0.2 && reach <= 0.2,
            "{name}: height {height}, reach {reach}"
        );
        assert!((0.6..=1.6).contains(&travel), "{name}: travel {travel}");
        // The grip at every written sample: width within ±h, rotation within 1e-3 rad.
        assert!(lo >= 0.32 && hi <= 0.34, "{name}: tips {lo}–{hi} m apart");
        assert!(turn < 1e-3, "{name}: the box turned {turn} rad");
    }
}

#[test]
fn a_placement_that_is_not_faithful_is_searched_again_with_the_other_palm_axes() {
    // PR2 on the second synthetic recording of seed 1: with the palm axes chosen at the
    // mapping (−z/−z) the best placement that holds is ×0.70, the hands 0.20 arm lengths off
    // the human's height on average and travelling 0.70 as far; with −y/+y ×0.95 holds, 0.02
    // off. Checked from the written files by our own FK.
    let Some(pr2) = common::shared_data("urdf/example_robot_data/pr2") else {
        return;
    };
    let toml = pr2.join("pr2.toml");
    let dir = tempfile::tempdir().unwrap();
    let demo = common::synthetic_demos(dir.path(), 1)[1].clone();
    let out = dir.path().join("out");
    let o = retarget_demo_on(&demo, &out, &toml);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let p = &report["robot"]["placement_search"];
    let number = |v: &serde_json::Value| v.as_f64().unwrap();
    let offset = Vector3::new(
        number(&p["offset"][0]),
        number(&p["offset"][1]),
        number(&p["offset"][2]),
    );
    let length = number(&report["robot"]["fidelity"]["robot_arm_length"]);
    let robot = DualArm::from_config_file(&toml).unwrap();
    let m = from_files(&out, &robot, number(&p["scale_factor"]), offset, length);
    // The bounds the first choice missed (height 0.20, travel 0.70), with a margin of the
    // tracked steps' sampling (0.01 arm lengths).
    assert!(m.height < 0.1, "height error {}", m.height);
    assert!(m.reach < 0.2, "reach error {}", m.reach);
    assert!(m.travel > 0.9, "travel ratio {}", m.travel);
    let why = p["why"].as_str().unwrap();
    assert!(why.contains("chosen again for fidelity"), "{why}");
    // The grip at every written sample still holds.
    assert!(
        m.width.0 >= 0.32 && m.width.1 <= 0.34,
        "tips {:?} m apart",
        m.width
    );
    assert!(m.turn < 1e-3, "the box turned {} rad", m.turn);
}

#[test]
fn written_times_match_the_tracked_steps_when_the_clock_is_slowed() {
    // One synthetic recording on which the anthropomorphic pair lags the human and the
    // tracking clock is slowed: tracking.csv's `written_time` must still find each
    // step's posture in trajectory.csv (the steps' own times are the slowed clock's, the
    // written samples' path parameters the demonstration's).
    let dir = tempfile::tempdir().unwrap();
    // The last of them (recording 10): the tracking clock is slowed ×1.56 there.
    let demo = common::synthetic_demos(dir.path(), 3).pop().unwrap();
    let out = dir.path().join("out");
    let o = retarget_demo(&demo, &out);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let slowdown = report["robot"]["slowdown"].as_f64().unwrap();
    assert!(
        slowdown > 1.0,
        "the clock was not slowed (×{slowdown}): the case no longer tests it"
    );
    let robot = DualArm::from_config_file(common::root().join("robots/dual_anthro.toml")).unwrap();
    let (_, traj) = rows(&out.join("trajectory.csv"));
    let (header, steps) = rows(&out.join("tracking.csv"));
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let nl = robot.left.chain.dof();
    let mut st = [robot.left.chain.state(), robot.right.chain.state()];
    let mut worst: f64 = 0.0;
    for s in &steps {
        let t = s[col("written_time")];
        let q = posture_at(&traj, t);
        robot.left.chain.forward(&q[..nl], &mut st[0]).unwrap();
        robot.right.chain.forward(&q[nl..], &mut st[1]).unwrap();
        for (i, side) in ["left", "right"].iter().enumerate() {
            let target = Vector3::new(
                s[col(&format!("target_{side}_x"))],
                s[col(&format!("target_{side}_y"))],
                s[col(&format!("target_{side}_z"))],
            );
            let miss = (st[i].tip_position() - target).norm() - s[col(&format!("tip_error_{side}"))];
            worst = worst.max(miss);
        }
    }
    // The written posture at a step's written time is that step's, up to the linear
    // interpolation between written samples and the grip's projection (2 mm); a step matched
    // on the wrong clock is off by the hands' travel in the clocks' difference (centimetres).
    assert!(worst < 2e-3, "a written sample is {worst} m off its step's tip");
}

#[test]
fn the_metric_mapping_keeps_the_humans_metres() {
    // The box lift on the anthropomorphic pair (arm length 0.57 m, the human's 0.22 + 0.28 m):
    // with `--mapping metric` the placed human (tracking.csv) keeps the human's metres times
    // the placement's factor — its wrists 0.33 m (the corrected box width, ±h = 0.01 m) times
    // that factor apart; the default body-relative mapping scales them by the arm lengths'
    // ratio as well (0.33 × 0.57 / 0.5 ≈ 0.38 m at factor 1).
    let dir = tempfile::tempdir().unwrap();
    let bin = env!("CARGO_BIN_EXE_bimanual");
    let mut spans = Vec::new();
    for mapping in ["metric", "body-relative"] {
        let out = dir.path().join(mapping);
        let o = std::process::Command::new(bin)
            .args(["retarget", "--mapping", mapping, "--out", out.to_str().unwrap()])
            .output()
            .unwrap();
        assert_eq!(
            o.status.code(),
            Some(0),
            "{mapping}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let report: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
        let p = &report["robot"]["placement_search"];
        assert_eq!(p["mapping"], mapping.replace('-', "_"));
        let factor = p["scale_factor"].as_f64().unwrap();
        let f = &report["robot"]["fidelity"];
        assert!(f["height_error_m"].as_f64().unwrap().is_finite(), "{f}");
        let (header, steps) = rows(&out.join("tracking.csv"));
        let col = |name: &str| header.iter().position(|h| h == name).unwrap();
        let wrist = |s: &[f64], side: &str| {
            Vector3::new(
                s[col(&format!("human_{side}_wrist_x"))],
                s[col(&format!("human_{side}_wrist_y"))],
                s[col(&format!("human_{side}_wrist_z"))],
            )
        };
        let (mut lo, mut hi) = (f64::INFINITY, 0.0_f64);
        for s in &steps {
            let d = (wrist(s, "left") - wrist(s, "right")).norm() / factor;
            (lo, hi) = (lo.min(d), hi.max(d));
        }
        spans.push((lo, hi));
    }
    let ((mlo, mhi), (blo, bhi)) = (spans[0], spans[1]);
    eprintln!("placed wrists apart / factor: metric {mlo:.4}–{mhi:.4} m, body-relative {blo:.4}–{bhi:.4} m");
    assert!(
        mlo >= 0.32 - 1e-9 && mhi <= 0.34 + 1e-9,
        "metric: the placed wrists {mlo}–{mhi} m apart"
    );
    // Body-relative: the same widths times robot / human arm length (0.57 / 0.5, within the
    // box's ±h and the reach sample's few per cent).
    assert!(
        blo > 1.05 * mhi && bhi < 1.25 * mhi,
        "body-relative: {blo}–{bhi} m against metric {mlo}–{mhi}"
    );
}

#[test]
fn single_recordings_out_of_reach_as_run_are_placed_where_the_run_holds() {
    // Two single synthetic recordings (`bimanual demo`, one per job) whose placement the
    // search's relaxed box ranked as reaching, while the run, with the box held by
    // equalities, left a tip off (Centauro: seed 1, recording 4, 12–31 mm, exited 3 before;
    // TALOS: seed 3, recording 1). The search now scales the motion down, step by step,
    // until a check as run holds the run's tolerance (Centauro ×0.765 = 0.85 × 0.9, TALOS
    // ×0.72 = 0.8 × 0.9). (PR2's seed 3, recording 3, was the second case: its palm axes are
    // now chosen again for fidelity, and the mapping itself holds with them.) From the written files, with our
    // own FK: every tracked step's written posture within the run's 10 mm of its target (plus
    // 2 mm for the linear interpolation between written samples), the tips 0.33 ± h apart at
    // every written sample; and a motion scaled below 0.7 of the mapping is said so.
    let dir = tempfile::tempdir().unwrap();
    let bin = env!("CARGO_BIN_EXE_bimanual");
    for (name, seed, index) in [("centauro", 1, 4), ("talos", 3, 1)] {
        let Some(d) = common::shared_data(&format!("urdf/example_robot_data/{name}")) else {
            return;
        };
        let toml = d.join(format!("{name}.toml"));
        let demos = dir.path().join(format!("demos{seed}"));
        let ok = std::process::Command::new(bin)
            .args(["demo", "--count", &index.to_string(), "--seed", &seed.to_string()])
            .args(["--out", demos.to_str().unwrap()])
            .status()
            .unwrap();
        assert!(ok.success());
        let demo = demos.join(format!("synthetic_box_lift_{index:02}.skeleton"));
        let out = dir.path().join(name);
        let o = std::process::Command::new(bin)
            .args(["retarget", "--robot", toml.to_str().unwrap()])
            .args(["--demos", demo.to_str().unwrap(), "--out", out.to_str().unwrap()])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(0), "{name}: {stderr}");
        let robot = DualArm::from_config_file(&toml).unwrap();
        let (_, traj) = rows(&out.join("trajectory.csv"));
        let (header, steps) = rows(&out.join("tracking.csv"));
        let col = |name: &str| header.iter().position(|h| h == name).unwrap();
        let nl = robot.left.chain.dof();
        let mut st = [robot.left.chain.state(), robot.right.chain.state()];
        let mut worst: f64 = 0.0;
        for s in &steps {
            let q = posture_at(&traj, s[col("written_time")]);
            robot.left.chain.forward(&q[..nl], &mut st[0]).unwrap();
            robot.right.chain.forward(&q[nl..], &mut st[1]).unwrap();
            for (i, side) in ["left", "right"].iter().enumerate() {
                let target = Vector3::new(
                    s[col(&format!("target_{side}_x"))],
                    s[col(&format!("target_{side}_y"))],
                    s[col(&format!("target_{side}_z"))],
                );
                worst = worst.max((st[i].tip_position() - target).norm());
            }
        }
        assert!(worst <= 0.012, "{name}: a tip {worst} m off its target");
        let (mut lo, mut hi) = (f64::INFINITY, 0.0_f64);
        for r in &traj {
            robot.left.chain.forward(&r[1..=nl], &mut st[0]).unwrap();
            robot.right.chain.forward(&r[nl + 1..], &mut st[1]).unwrap();
            let w = (st[0].tip_position() - st[1].tip_position()).norm();
            (lo, hi) = (lo.min(w), hi.max(w));
        }
        // The box is 0.33 m, its margin h = 0.01 m.
        assert!(lo >= 0.32 && hi <= 0.34, "{name}: tips {lo}–{hi} m apart");
        let report: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
        let p = &report["robot"]["placement_search"];
        let factor = p["scale_factor"].as_f64().unwrap();
        assert!(
            factor < 1.0,
            "{name}: the mapping itself reached: no longer the case"
        );
        let below = factor < 0.7 - 1e-9;
        assert_eq!(p["below_floor"].as_bool(), Some(below), "{name}: ×{factor}");
        assert_eq!(stderr.contains("below 0.7"), below, "{name}: {stderr}");
    }
}

#[test]
fn a_fast_recording_keeps_the_humans_size_and_runs_slower_instead() {
    // One single synthetic recording (`bimanual demo --count 10 --seed 1`, the fourth) on the
    // bundled robot, whose arms have the human's lengths: the search, ranking at the
    // demonstration's clock, found 8 samples out of reach at the mapping (velocity windows
    // binding), and scaled the motion by 0.30 with the box 0.21 m higher — height error 0.72
    // arm lengths. The mapping's run only lags, which the slower clock mends: the mapping now
    // wins. From the written files, with our own FK (`from_files`): the hands' height and
    // reach error within the 0.2 arm lengths, the grip held at every written sample;
    // the report's placement is the mapping itself, and stderr says the run is slower.
    let dir = tempfile::tempdir().unwrap();
    let demo = common::synthetic_demos(dir.path(), 1).swap_remove(3);
    let out = dir.path().join("out");
    let o = retarget_demo(&demo, &out);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{stderr}");
    assert!(stderr.contains("slower than the human"), "{stderr}");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let p = &report["robot"]["placement_search"];
    assert_eq!(p["scale_factor"].as_f64(), Some(1.0), "{p}");
    assert_eq!(p["offset"], serde_json::json!([0.0, 0.0, 0.0]), "{p}");
    let robot = DualArm::from_config_file(common::root().join("robots/dual_anthro.toml")).unwrap();
    let length = report["robot"]["fidelity"]["robot_arm_length"].as_f64().unwrap();
    let Measured {
        height,
        reach,
        width: (lo, hi),
        turn,
        ..
    } = from_files(&out, &robot, 1.0, Vector3::zeros(), length);
    assert!(height <= 0.2 && reach <= 0.2, "height {height}, reach {reach}");
    assert!(lo >= 0.32 && hi <= 0.34, "tips {lo}–{hi} m apart");
    assert!(turn < 1e-3, "the box turned {turn} rad");
}

#[test]
fn a_fast_recording_that_does_not_reach_at_the_mapping_is_not_shrunk_for_speed() {
    // The same kind of recording (`demo --count 10 --seed 1`, the first) on the bundled Panda
    // pair: at the mapping its run leaves 2 steps 11 mm off (10 mm allowed) that the slower
    // clock does not mend, and the grid, ranking at the demonstration's clock where a fast
    // motion misses only because a velocity window binds, chose ×0.2 with the box 0.355 m
    // higher: height error 0.765 arm lengths. The grid is now searched again with the lagging
    // steps excused, and its winner (its run only lagging) taken: from the written files with
    // our own FK, the hands' height and reach error within the 0.2 arm lengths and
    // the motion at least 0.7 of the mapping's size; the grip held at every written sample.
    let dir = tempfile::tempdir().unwrap();
    let toml = common::root().join("robots/dual_panda.toml");
    assert_demo_faithful(dir.path(), 1, 0, &toml);
}

/// Recording `index` of `bimanual demo --count 10 --seed seed` (written in `dir`) retargeted
/// alone on `toml`, checked by [`assert_faithful`].
fn assert_demo_faithful(dir: &Path, seed: u64, index: usize, toml: &Path) {
    let demo = common::synthetic_demos(dir, seed).swap_remove(index);
    let out = dir.join("out");
    let o = retarget_demo_on(&demo, &out, toml);
    assert_faithful(&out, toml, &o);
}

/// Exit 0, the motion at least 0.7 of the mapping's size (report.json), and from the written
/// files with our own FK (`from_files`): height and reach error within the 0.2 arm
/// lengths, the grip held at every written sample (tips 0.33 m ± 1 cm, the box turned by at
/// most 1e-3 rad).
fn assert_faithful(out: &Path, toml: &Path, o: &std::process::Output) {
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{stderr}");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let p = &report["robot"]["placement_search"];
    let factor = p["scale_factor"].as_f64().unwrap();
    assert!(factor >= 0.7, "{p}");
    let offset = &p["offset"];
    let offset = Vector3::new(
        offset[0].as_f64().unwrap(),
        offset[1].as_f64().unwrap(),
        offset[2].as_f64().unwrap(),
    );
    let robot = DualArm::from_config_file(toml).unwrap();
    let length = report["robot"]["fidelity"]["robot_arm_length"].as_f64().unwrap();
    let Measured {
        height,
        reach,
        width: (lo, hi),
        turn,
        ..
    } = from_files(out, &robot, factor, offset, length);
    assert!(height <= 0.2 && reach <= 0.2, "height {height}, reach {reach}");
    assert!(lo >= 0.32 && hi <= 0.34, "tips {lo}–{hi} m apart");
    assert!(turn < 1e-3, "the box turned {turn} rad");
}

#[test]
fn a_mapping_kept_for_its_lag_that_no_clock_mends_gives_way_to_a_small_deviation() {
    // One single synthetic recording (`demo --count 10 --seed 3`, the tenth) on the bundled
    // Panda pair: the search, ranking at the demonstration's clock, misses at the mapping,
    // and its grid's winner is not faithful; the mapping's check as run only lags, so it is
    // kept for the slower clock to mend, which does not mend it. The second choice counted
    // the lag against every candidate and took ×0.20 (height error 0.29, reach error 0.33
    // arm lengths). The search is now made again without the mapping, its lagging steps
    // still excused, before the lag is counted: the human's size 14 cm back, 7 cm up, which
    // the slower clock mends. Checked from the written files (`assert_faithful`).
    let dir = tempfile::tempdir().unwrap();
    let toml = common::root().join("robots/dual_panda.toml");
    assert_demo_faithful(dir.path(), 3, 9, &toml);
}

#[test]
fn a_mapping_kept_for_its_lag_gives_way_on_tiago_too() {
    // TIAGo++ (base and tips only) on `demo --count 10 --seed 1`, the seventh: 66 samples out
    // of reach at the mapping in the search, whose grid ranks ×0.30 lifted 0.36 m first. With
    // the QP's solutions exact to 1e-12 the mapping's check as run only lags, so it is kept;
    // slowed ×1.25 to ×3.05, 44 steps stay out of reach, and counting the lag chose ×0.30
    // (height error 0.74) while 7 cm higher at the human's size the run holds at ×3.05.
    // Checked from the written files (`assert_faithful`).
    let Some(folder) = common::shared_data("urdf/example_robot_data/tiago_dual") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let shipped = std::fs::read_to_string(folder.join("tiago_dual.toml")).unwrap();
    let toml = dir.path().join("tiago_dual.toml");
    std::fs::write(
        &toml,
        shipped.replace("urdf = \"", &format!("urdf = \"{}/", folder.display())),
    )
    .unwrap();
    assert_demo_faithful(dir.path(), 1, 6, &toml);
}

#[test]
fn the_reversals_in_the_report_are_counted_from_the_written_files() {
    // `robot.fidelity.reversals` against this test's own count (hysteresis 0.02) from the
    // files of the bundled job: the joints from trajectory.csv; the human's arms' directions
    // from skeleton_corrected.csv (the body frame built here from the shoulders, camera y
    // up; upper arm shoulder → elbow, forearm elbow → wrist, unit, per component); the
    // robot's from FK of trajectory.csv (shoulder points, elbow links and tips). The files
    // carry every digit, so the counts are the same integers (a count could differ only where
    // a value came back by 0.02 to the last bit).
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = common::retarget::<&str>(&[], &out);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let report = common::report(&out);
    let r = &report["robot"]["fidelity"]["reversals"];
    let check = |what: &str, (total, worst, name): (usize, usize, String), series: usize| {
        let c = &r[what];
        assert_eq!(c["series"].as_u64(), Some(series as u64), "{what}: {c}");
        assert_eq!(c["total"].as_u64(), Some(total as u64), "{what}: {c}");
        assert_eq!(c["worst"].as_u64(), Some(worst as u64), "{what}: {c}");
        assert_eq!(c["worst_series"].as_str(), Some(name.as_str()), "{what}: {c}");
    };
    // The joints.
    let (header, traj) = rows(&out.join("trajectory.csv"));
    let joints: Vec<(String, Vec<f64>)> = (1..header.len())
        .map(|j| (header[j].clone(), traj.iter().map(|row| row[j]).collect()))
        .collect();
    check("joints", common::tally(&joints), joints.len());
    let robot = DualArm::from_config_file(common::root().join("robots/dual_anthro.toml")).unwrap();
    let (human, arms) = common::arm_directions(&out, &robot);
    check("human_arms", common::tally(&human), 12);
    check("robot_arms", common::tally(&arms), 12);
    // The default job is not a single demonstration's: its human reverses (38 by 0.02 over
    // the 12 components), and so does the robot; neither count is zero by construction.
    assert!(r["human_arms"]["total"].as_u64().unwrap() > 0 && r["joints"]["total"].as_u64().unwrap() > 0);
}
