//! The main job end to end: `bimanual retarget` (exit status, files) and the library call it
//! wraps, checked from what was written — positions within the URDF limits, finite-difference
//! velocities within the velocity limits, the tip distance by the crate's FK of the written
//! positions — not from the report's own counters.

mod common;

use std::path::{Path, PathBuf};

use bimanual::pipeline::{
    run, write_outputs, HumanSettings, Job, LinkLengths, RobotSource, TimingSettings, WriteOptions,
};
use bimanual::robot::{BundledRobot, CollisionModel, DualArm};
use serde_json::Value;

/// Runs `bimanual retarget --out <dir>/rt <args...>` in `cwd`; returns the exit status, the
/// report (if written), stderr and the output folder.
fn cli(cwd: &Path, dir: &Path, args: &[&str]) -> (Option<i32>, Option<Value>, String, PathBuf) {
    let out = dir.join("rt");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_bimanual"))
        .current_dir(cwd)
        .args(["retarget", "--out", out.to_str().unwrap()])
        .args(args)
        .output()
        .unwrap();
    let report = std::fs::read(out.join("report.json"))
        .ok()
        .map(|b| serde_json::from_slice(&b).unwrap());
    (
        o.status.code(),
        report,
        String::from_utf8_lossy(&o.stderr).into_owned(),
        out,
    )
}

/// Runs a job through the library and writes its files into a fresh folder.
fn job_files(job: &Job) -> (tempfile::TempDir, bimanual::pipeline::JobResult) {
    let dir = tempfile::tempdir().unwrap();
    let r = run(job).unwrap();
    write_outputs(dir.path(), &r, &WriteOptions { plots: false }).unwrap();
    (dir, r)
}

/// The smallest arm–arm distance over the written positions, by parry through the crate's
/// collision model.
fn min_arm_distance(out: &Path, robot: &DualArm) -> f64 {
    min_arm_distance_in(&out.join("trajectory.csv"), robot)
}

/// The same over the rows of any positions CSV (`time`, then the joints).
fn min_arm_distance_in(file: &Path, robot: &DualArm) -> f64 {
    let shapes = CollisionModel::new(robot);
    let csv = std::fs::read_to_string(file).unwrap();
    let nl = robot.left.chain.dof();
    let mut st = [robot.left.chain.state(), robot.right.chain.state()];
    let (mut pairs, mut poses) = (Vec::new(), Vec::new());
    let mut min = f64::INFINITY;
    for line in csv.lines().skip(1) {
        let q: Vec<f64> = line.split(',').skip(1).map(|x| x.parse().unwrap()).collect();
        robot.left.chain.forward(&q[..nl], &mut st[0]).unwrap();
        robot.right.chain.forward(&q[nl..], &mut st[1]).unwrap();
        shapes.arm_pairs((&st[0], &st[1]), f64::INFINITY, &mut poses, &mut pairs);
        min = pairs.iter().map(|p| p.distance).fold(min, f64::min);
    }
    min
}

#[test]
fn the_default_job_holds_the_box_and_the_limits() {
    let dir = tempfile::tempdir().unwrap();
    // From an empty folder, as an installed binary runs: the bundled robot and demonstrations
    // are compiled in.
    let empty = tempfile::tempdir().unwrap();
    let (code, report, stderr, out) = cli(empty.path(), dir.path(), &[]);
    assert_eq!(code, Some(0), "{stderr}");
    let robot = BundledRobot::DualAnthro.load().unwrap();
    let w = common::check_written(&out, &robot);
    assert!((w.rate - 100.0).abs() < 1e-6, "{} Hz", w.rate);
    // The tips are held at the box width (0.33 m) by an equality in every QP: within the
    // margin 0.01 m at every written sample.
    assert!(
        w.tip_distance.0 > 0.32 && w.tip_distance.1 < 0.34,
        "{:?}",
        w.tip_distance
    );
    assert!(min_arm_distance(&out, &robot) >= 0.02 - 2e-4);
    let r = report.unwrap();
    assert_eq!(r["robot"]["verdict"]["ok"], true);
    // The box does not turn in the hands: R_lᵀR_r is held as an equality, met to the QP
    // iterations' convergence (1e-6 rad).
    assert!(r["robot"]["ee_relative_rotation_error_max"].as_f64().unwrap() < 1e-6);
    for f in [
        "trajectory_velocities.csv",
        "trajectory_accelerations.csv",
        "skeleton_corrected.csv",
        "links.png",
        "paths.png",
        "robot.png",
        "tracking.csv",
        "replay.html",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
}

#[test]
fn a_result_that_misses_its_tolerances_exits_3_and_says_why() {
    // The Panda pair with its placement pushed 3 m forward: every target is out of reach.
    let toml = common::bundled_toml(
        "dual_panda",
        "\n[retarget]\nscale = 1.0\noffset = [3.0, 0.0, 0.45]\n",
    );
    assert!(
        !toml.contains("[retarget]\nscale = 1.0\noffset = [0.15"),
        "the bundled TOML has a [retarget] table again"
    );
    let (d, cfg) = common::temp_file("far.toml", &toml);
    let (code, report, stderr, out) = cli(
        d.path(),
        d.path(),
        &["--robot", cfg.to_str().unwrap(), "--timing", "demo"],
    );
    assert_eq!(code, Some(3), "{stderr}");
    assert!(
        stderr.contains("missed tolerance") && stderr.contains("from its target"),
        "{stderr}"
    );
    let r = report.unwrap();
    assert_eq!(r["robot"]["verdict"]["ok"], false);
    assert_eq!(r["robot"]["verdict"]["misses"][0]["kind"], "unreachable");
    // The files are written all the same, and they are what they say.
    let robot = DualArm::from_config_file(&cfg).unwrap();
    common::check_written(&out, &robot);
}

#[test]
fn bad_settings_exit_2_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    for args in [
        &["--iterations", "0"][..],
        &["--posture-weight", "NaN"],
        &["--safety-distance=-1"],
        &["--max-slowdown", "0.5"],
        &["--rate", "1e9"],
        &["--robot", "/nonexistent.toml"],
    ] {
        let (code, report, stderr, out) = cli(dir.path(), dir.path(), args);
        assert_eq!(code, Some(2), "{args:?}: {stderr}");
        assert!(stderr.starts_with("error: "), "{args:?}: {stderr}");
        assert!(report.is_none() && !out.exists(), "{args:?} wrote output");
    }
}

#[test]
fn the_panda_pair_keeps_the_arm_distance() {
    let job = Job {
        robot: RobotSource::Bundled(BundledRobot::DualPanda),
        ..Job::default()
    };
    let (dir, r) = job_files(&job);
    assert!(r.report.robot.verdict.ok, "{:?}", r.report.robot.verdict);
    // Its TOML gives no placement: the search's check as run of the chosen placement is the
    // tracking run's first pass, and its time is counted as tracking, not as search (wall
    // times: only their order and sums are checked).
    let p = r.report.robot.placement_search.as_ref().unwrap();
    let (stages, total) = (r.report.timing.stages, r.report.timing.total_s);
    assert!(
        p.first_pass_seconds > 0.0 && p.first_pass_seconds <= p.seconds,
        "{p:?}"
    );
    assert!(stages.tracking_s >= p.first_pass_seconds, "{stages:?} {p:?}");
    assert!(
        stages.placement_s >= 0.0 && (stages.placement_s + stages.tracking_s) <= total,
        "{stages:?} {total}"
    );
    let w = common::check_written(dir.path(), &r.robot);
    assert!(
        w.tip_distance.0 > 0.32 && w.tip_distance.1 < 0.34,
        "{:?}",
        w.tip_distance
    );
    // The arm–arm constraint holds the safety distance (2 cm by default; parry's check of each
    // increment lets it dip by 0.1 mm at most).
    assert!(min_arm_distance(dir.path(), &r.robot) >= 0.02 - 2e-4);
    // The approach from the rest posture: the report's smallest arm–arm distance is that of
    // approach.csv's rows by parry's closest pairs here (a different query: 1e-9), and clear.
    let approach = min_arm_distance_in(&dir.path().join("approach.csv"), &r.robot);
    let reported = r.report.robot.trajectory.approach.min_arm_distance.unwrap();
    assert!(
        (approach - reported).abs() < 1e-9,
        "{approach} against {reported}"
    );
    assert!(approach > 0.02, "{approach}");
}

#[test]
fn retarget_onto_the_real_yumi_urdf() {
    let Some(urdf) = common::shared_data("urdf/urdf_yumi/yumi.urdf") else {
        return;
    };
    // A TOML for ABB's YuMi: arms from the body to link 7, shoulder at link 2, elbow at
    // link 4, a rest posture with the forearms in front of the body.
    let toml = format!(
        "name = \"yumi\"\nurdf = {urdf:?}\n\
         [left]\nbase = \"yumi_body\"\ntip = \"yumi_link_7_l\"\nshoulder = \"yumi_link_2_l\"\nelbow = \"yumi_link_4_l\"\n\
         rest = {{ yumi_joint_1_l = -1.0, yumi_joint_2_l = -1.2, yumi_joint_7_l = 0.8, yumi_joint_3_l = 0.3, yumi_joint_4_l = 0.5, yumi_joint_5_l = 0.5 }}\n\
         [right]\nbase = \"yumi_body\"\ntip = \"yumi_link_7_r\"\nshoulder = \"yumi_link_2_r\"\nelbow = \"yumi_link_4_r\"\n\
         rest = {{ yumi_joint_1_r = 1.0, yumi_joint_2_r = -1.2, yumi_joint_7_r = -0.8, yumi_joint_3_r = 0.3, yumi_joint_4_r = -0.5, yumi_joint_5_r = 0.5 }}\n"
    );
    let (_d, cfg) = common::temp_file("yumi.toml", &toml);
    let (dir, r) = job_files(&Job {
        robot: RobotSource::File(cfg),
        ..Job::default()
    });
    assert!(r.report.robot.verdict.ok, "{:?}", r.report.robot.verdict);
    let w = common::check_written(dir.path(), &r.robot);
    assert!(
        w.tip_distance.0 > 0.32 && w.tip_distance.1 < 0.34,
        "{:?}",
        w.tip_distance
    );
}

#[test]
fn retarget_real_msrc12_recordings_without_a_box() {
    // "Start system / lift outstretched arms" by two participants: hands from the hips to
    // overhead and 1.4 m apart — near full reach. p22 is faster than the anthropomorphic arm's
    // velocity limits allow, so `timing = auto` slows its clock (reported as `slowdown`).
    for (file, robot) in [
        ("P1_1_1_p19.csv", BundledRobot::DualAnthro),
        ("P1_1_1_p22.csv", BundledRobot::DualAnthro),
        ("P1_1_1_p19.csv", BundledRobot::DualPanda),
    ] {
        let Some(demo) = common::shared_data(&format!("kinect/msrc12_kinect1/{file}")) else {
            return;
        };
        let job = Job {
            demos: vec![demo],
            robot: RobotSource::Bundled(robot),
            human: HumanSettings {
                box_width: None,
                links: LinkLengths::Auto,
                ..HumanSettings::default()
            },
            ..Job::default()
        };
        let (dir, r) = job_files(&job);
        let rb = &r.report.robot;
        assert!(rb.verdict.ok, "{file} {robot:?}: {:?}", rb.verdict);
        assert!(rb.ee_distance.is_none() && rb.orientation == "free");
        assert!(rb.slowdown <= 4.0);
        let w = common::check_written(dir.path(), &r.robot);
        assert!((w.rate - 100.0).abs() < 1e-6, "{} Hz", w.rate);
    }
}

#[test]
fn retarget_at_a_controller_rate() {
    // rate 50 Hz: time stamps every 20 ms in the written file (before any slow-down; the
    // bundled demonstrations need none on this robot), limits still kept.
    let job = Job {
        timing: TimingSettings {
            rate: Some(50.0),
            ..TimingSettings::default()
        },
        ..Job::default()
    };
    let (dir, r) = job_files(&job);
    assert!(r.report.robot.verdict.ok, "{:?}", r.report.robot.verdict);
    assert_eq!(r.report.robot.slowdown, 1.0);
    let w = common::check_written(dir.path(), &r.robot);
    assert!(w.samples > 100, "{}", w.samples);
    // The CSV prints times to full precision: spacing 0.02 to 1e-12.
    assert!(w.times.windows(2).all(|t| (t[1] - t[0] - 0.02).abs() < 1e-12));
}

#[test]
fn palms_facing_gives_way_to_the_tips_where_it_cannot_be_had() {
    // Both palms on the tip frames' +y: the right arm's +y points away from the left hand,
    // so facing cannot be had. The tips and the box come first: they stay on target (5 mm RMS,
    // the bound; 0 unreachable) and the steps where facing gave way are reported.
    let toml = std::fs::read_to_string(common::root().join("robots/dual_anthro.toml"))
        .unwrap()
        .replace("tool_axis = [0.0, -1.0, 0.0]", "tool_axis = [0.0, 1.0, 0.0]")
        .replace(
            "urdf = \"dual_anthro.urdf\"",
            &format!("urdf = {:?}", common::root().join("robots/dual_anthro.urdf")),
        );
    assert_eq!(
        toml.matches("tool_axis = [0.0, 1.0, 0.0]").count(),
        2,
        "the bundled TOML changed"
    );
    let (d, cfg) = common::temp_file("axes.toml", &toml);
    let (dir, r) = job_files(&Job {
        robot: RobotSource::File(cfg),
        ..Job::default()
    });
    let rb = &r.report.robot;
    assert!(rb.verdict.ok, "{:?}", rb.verdict.misses);
    // Either facing gives way at the tracked steps (reported), or — since the body-relative
    // mapping — the placement search finds where the swapped axes can face only by shrinking
    // the motion below 0.7 of the mapping, and the report says so and why.
    let y = rb.facing_yielded.unwrap();
    let p = rb.placement_search.as_ref().unwrap();
    assert!(
        (y.steps > 50 && y.worst_angle > 0.1 && r.tracked.steps.iter().any(|s| s.yielded))
            || (p.below_floor && !p.why.is_empty()),
        "{y:?} {p:?}"
    );
    for side in bimanual::arms::Side::BOTH {
        assert!(rb.ee_position_error[side].rms <= 5e-3, "{side:?}");
    }
    let w = common::check_written(dir.path(), &r.robot);
    assert!(
        w.tip_distance.0 >= 0.32 && w.tip_distance.1 <= 0.34,
        "{:?}",
        w.tip_distance
    );
    drop(d);
}

#[test]
fn a_box_wider_than_both_arms_can_span_is_refused_before_tracking() {
    // The anthropomorphic pair's shoulders are 0.5 m apart and each arm reaches about 0.57 m:
    // a 5 m box cannot be held by any placement. Exit 2 with the figures, before any
    // tracking, and no output written.
    let dir = tempfile::tempdir().unwrap();
    let (code, report, stderr, out) = cli(dir.path(), dir.path(), &["--box-width", "5"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("the box is 5.000 m wide") && stderr.contains("no placement can hold it"),
        "{stderr}"
    );
    assert!(!stderr.contains("searching the placement"), "{stderr}");
    assert!(report.is_none() && !out.join("trajectory.csv").exists());
    // A box the arms can span is not refused.
    let (code, _, stderr, _) = cli(
        dir.path(),
        dir.path(),
        &["--box-width", "0.5", "--timing", "demo"],
    );
    assert!(code == Some(0) || code == Some(3), "{stderr}");
}
