//! The main job end to end on the bundled demonstrations and the anthropomorphic robot:
//! the files it writes, their contracts, and the figures that already hold.

mod common;

use serde_json::Value;

/// Runs `bimanual retarget --robot <robot> --out <dir>/rt <extra...>` and returns the report
/// and the folder.
fn retarget(robot: &std::path::Path, dir: &std::path::Path, extra: &[&str]) -> (Value, std::path::PathBuf) {
    let out = dir.join("rt");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_bimanual"))
        .args([
            "retarget",
            "--robot",
            robot.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(extra)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    (report, out)
}

/// Issue 5's figures: no failure, no limit violated, nothing out of reach, tip RMS ≤ 2 mm.
fn assert_tracked(r: &Value) {
    for key in [
        "solver_failures",
        "joint_limit_violations",
        "velocity_limit_violations",
        "unreachable_steps",
    ] {
        assert_eq!(r[key], 0, "{key}");
    }
    for side in ["left", "right"] {
        let rms = r["ee_position_error"][side]["rms"].as_f64().unwrap();
        assert!(rms <= 2e-3, "{side} rms {rms}");
    }
}

#[test]
fn retarget_onto_the_panda_pair_with_its_placement() {
    let dir = tempfile::tempdir().unwrap();
    let (report, _out) = retarget(&common::root().join("robots/dual_panda.toml"), dir.path(), &[]);
    let r = &report["robot"];
    assert_tracked(r);
    // The arm–arm constraint holds the safety distance (2 cm by default).
    assert!(r["min_arm_distance"].as_f64().unwrap() >= 0.02 - 2e-4);
}

#[test]
fn retarget_writes_a_trajectory_that_keeps_limits_and_the_box() {
    let dir = tempfile::tempdir().unwrap();
    let (report, out) = retarget(&common::root().join("robots/dual_anthro.toml"), dir.path(), &[]);
    let r = &report["robot"];
    assert_eq!(r["steps"], 100);
    assert_eq!(r["solver_failures"], 0);
    assert_eq!(r["joint_limit_violations"], 0);
    assert_eq!(r["velocity_limit_violations"], 0);
    // The tips are held at the box width by an equality in every QP: within the tolerance.
    let (lo, hi) = (
        r["ee_distance"]["min"].as_f64().unwrap(),
        r["ee_distance"]["max"].as_f64().unwrap(),
    );
    assert!(lo > 0.32 && hi < 0.34, "[{lo}, {hi}]");
    assert!(r["min_arm_distance"].as_f64().unwrap() > 0.0);
    // The box does not turn in the hands: R_lᵀR_r is held as an equality, met to the QP
    // iterations' convergence (1e-6 rad, a micro-radian).
    let turn = r["ee_relative_rotation_error_max"].as_f64().unwrap();
    assert!(turn < 1e-6, "{turn}");
    for side in ["left", "right"] {
        assert!(
            r["ee_position_error"][side]["rms"].as_f64().unwrap() <= 2e-3,
            "{side}"
        );
    }
    assert!(!report["human"]["links"]["left_forearm"].is_null());
    // ROS JointTrajectory fields, 14 joints, time stamps increasing.
    let traj: Value = serde_json::from_slice(&std::fs::read(out.join("trajectory.json")).unwrap()).unwrap();
    assert_eq!(traj["joint_names"].as_array().unwrap().len(), 14);
    let points = traj["points"].as_array().unwrap();
    assert_eq!(points.len(), 100);
    for key in ["positions", "velocities", "accelerations"] {
        assert_eq!(points[10][key].as_array().unwrap().len(), 14, "{key}");
    }
    let t = |p: &Value| {
        p["time_from_start"]["sec"].as_f64().unwrap()
            + p["time_from_start"]["nanosec"].as_f64().unwrap() * 1e-9
    };
    assert!(points.windows(2).all(|w| t(&w[1]) > t(&w[0])));
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert!(csv.starts_with("time,left_shoulder_flexion,"));
    for f in [
        "trajectory_velocities.csv",
        "trajectory_accelerations.csv",
        "skeleton_corrected.csv",
        "links.png",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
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
    let (dir, cfg) = common::temp_file("yumi.toml", &toml);
    let (report, _out) = retarget(&cfg, dir.path(), &[]);
    let r = &report["robot"];
    assert_tracked(r);
    let (lo, hi) = (
        r["ee_distance"]["min"].as_f64().unwrap(),
        r["ee_distance"]["max"].as_f64().unwrap(),
    );
    assert!(lo > 0.32 && hi < 0.34, "[{lo}, {hi}]");
}

#[test]
fn retarget_real_msrc12_recordings_without_a_box() {
    // "Start system / lift outstretched arms" by two participants: hands from the hips to
    // overhead and 1.4 m apart — near full reach. p22 is faster than the anthropomorphic arm's
    // velocity limits allow, so `--timing auto` slows its clock (reported as `slowdown`).
    for (file, robot) in [
        ("P1_1_1_p19.csv", "dual_anthro.toml"),
        ("P1_1_1_p22.csv", "dual_anthro.toml"),
        ("P1_1_1_p19.csv", "dual_panda.toml"),
    ] {
        let Some(demo) = common::shared_data(&format!("kinect/msrc12_kinect1/{file}")) else {
            return;
        };
        let dir = tempfile::tempdir().unwrap();
        let (report, _out) = retarget(
            &common::root().join("robots").join(robot),
            dir.path(),
            &[
                "--demos",
                demo.to_str().unwrap(),
                "--box-width",
                "none",
                "--links",
                "auto",
            ],
        );
        let r = &report["robot"];
        assert_tracked(r);
        assert!(r["ee_distance"].is_null(), "{file} {robot}");
        assert_eq!(r["orientation"], "free");
        assert_eq!(r["lagging_steps"], 0, "{file} {robot}");
        assert!(r["slowdown"].as_f64().unwrap() <= 4.0);
    }
}

#[test]
fn retarget_at_a_controller_rate() {
    // `--rate 50`: time stamps every 20 ms (before any slow-down; the bundled demonstrations
    // need none on this robot), limits still kept.
    let dir = tempfile::tempdir().unwrap();
    let (report, out) = retarget(
        &common::root().join("robots/dual_anthro.toml"),
        dir.path(),
        &["--rate", "50"],
    );
    let r = &report["robot"];
    assert_tracked(r);
    assert_eq!(r["slowdown"], 1.0);
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let times: Vec<f64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(times.len() as u64, r["steps"].as_u64().unwrap());
    assert!(times.len() > 100, "{}", times.len());
    // The CSV prints times to full precision: spacing 0.02 to 1e-12.
    assert!(times.windows(2).all(|w| (w[1] - w[0] - 0.02).abs() < 1e-12));
}
