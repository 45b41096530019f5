//! Execution-ready trajectories (issue 12), checked from the written files alone by the
//! differences of `tests/common` (not the crate's): at 250 Hz and 1 kHz, the bundled dual Panda
//! (Franka's published acceleration and jerk limits) and the anthropomorphic pair with the box
//! lift, and the real YuMi with each of the four MSRC-12 recordings (the documented default
//! limits): rest at both ends, velocity/acceleration/jerk within the limits at every sample,
//! the exact rate, stated velocities that are the positions' derivatives, the approach from the
//! rest posture likewise; and the duration against the demonstration's.

mod common;

use bimanual::pipeline::{
    run, write_outputs, HumanSettings, Job, LinkLengths, RobotSource, TimingSettings, WriteOptions,
};
use bimanual::robot::BundledRobot;

/// Runs `job` at `rate`, writes its files and checks them; returns the duration ratio.
fn timed(job: Job, rate: f64, name: &str) -> f64 {
    let job = Job {
        timing: TimingSettings {
            rate: Some(rate),
            ..TimingSettings::default()
        },
        ..job
    };
    let r = run(&job).unwrap_or_else(|e| panic!("{name}: {e}"));
    let dir = tempfile::tempdir().unwrap();
    write_outputs(dir.path(), &r, &WriteOptions { plots: false }).unwrap();
    let rb = &r.report.robot;
    // This file is about timing: every timing and limit criterion must hold. Tips out of reach
    // (an honest `unreachable` miss: YuMi's p21 at 250 Hz since the body-relative mapping, the
    // placement search having checked it at the recording's own samples) are not its concern,
    // and are printed.
    assert!(
        rb.verdict
            .misses
            .iter()
            .all(|m| m.kind == bimanual::pipeline::MissKind::Unreachable),
        "{name} at {rate} Hz: {:?}",
        rb.verdict.misses
    );
    for m in &rb.verdict.misses {
        eprintln!("{name} at {rate} Hz: {}", m.message);
    }
    let w = common::check_written(dir.path(), &r.robot);
    assert!(
        (w.rate - rate).abs() < 1e-6 * rate,
        "{name}: {} Hz written, {rate} asked",
        w.rate
    );
    // The duration from the file's own time stamps against the demonstration's.
    let duration = w.times[w.times.len() - 1];
    let ratio = duration / rb.trajectory.demo_duration;
    assert!((rb.trajectory.duration - duration).abs() < 1e-9);
    eprintln!(
        "{name} at {rate} Hz: {duration:.3} s for a {:.3} s demonstration (×{ratio:.2}), peaks v {:.2} a {:.2} j {:.2} of the limits",
        rb.trajectory.demo_duration, w.velocity_ratio, w.acceleration_ratio, w.jerk_ratio
    );
    ratio
}

#[test]
fn bundled_robots_with_the_box_lift_are_rest_to_rest_within_their_limits() {
    for rate in [250.0, 1000.0] {
        for robot in [BundledRobot::DualPanda, BundledRobot::DualAnthro] {
            let job = Job {
                robot: RobotSource::Bundled(robot),
                ..Job::default()
            };
            let ratio = timed(job, rate, &format!("{robot:?}"));
            // Both arms have room in their limits for the human's timing: within 1.5×.
            assert!(ratio < 1.5, "{robot:?} at {rate} Hz: ×{ratio}");
        }
    }
}

#[test]
fn yumi_with_msrc12_gestures_is_rest_to_rest_within_its_limits() {
    let Some(urdf) = common::shared_data("urdf/urdf_yumi/yumi.urdf") else {
        return;
    };
    let Some(msrc) = common::shared_data("kinect/msrc12_kinect1") else {
        return;
    };
    let (_dir, toml) = common::temp_file(
        "yumi.toml",
        &format!(
            "name = \"yumi\"\nurdf = {urdf:?}\n[left]\nbase = \"yumi_body\"\ntip = \"yumi_link_7_l\"\n[right]\nbase = \"yumi_body\"\ntip = \"yumi_link_7_r\"\n"
        ),
    );
    for rate in [250.0, 1000.0] {
        for p in ["p06", "p19", "p21", "p22"] {
            let job = Job {
                demos: vec![msrc.join(format!("P1_1_1_{p}.csv"))],
                robot: RobotSource::File(toml.clone()),
                human: HumanSettings {
                    box_width: None,
                    links: LinkLengths::Auto,
                    ..HumanSettings::default()
                },
                ..Job::default()
            };
            // The duration is reported (stderr), not bounded: YuMi's default limits may need
            // more time than the human took.
            timed(job, rate, &format!("yumi {p}"));
        }
    }
}

#[test]
fn a_trajectory_slower_than_the_human_names_the_limit_that_binds() {
    // The anthropomorphic pair with an acceleration limit of 1 rad/s² on every joint (its own,
    // from [limits], not a default): the box lift must slow down, and the report must say that
    // acceleration binds, at a joint that reaches its limit in the written file.
    let toml = common::bundled_toml("dual_anthro", "\n[limits]\nacceleration = 1.0\n");
    let (dir, cfg) = common::temp_file("slow.toml", &toml);
    let out = dir.path().join("out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_bimanual"))
        .args([
            "retarget",
            "--robot",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let t = &report["robot"]["trajectory"];
    let slower = &t["slower"];
    let joint = slower["joint"].as_str().unwrap_or_else(|| panic!("{t}"));
    assert_eq!(slower["limit"], "acceleration", "{slower}");
    assert_eq!(slower["default_limit"], false, "{slower}");
    // From the file: the duration ratio, and the named joint's peak acceleration by finite
    // differences within 10 % of its 1 rad/s² limit (it binds; the timing holds ≤ 1, the
    // differences add their own few per cent).
    let (header, rows) = common::csv_rows(&out.join("trajectory.csv"));
    let col = header.iter().position(|h| h == joint).unwrap();
    let times: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let q: Vec<f64> = rows.iter().map(|r| r[col]).collect();
    let (_, a, _) = common::differences(&q, times[1] - times[0]);
    let peak = a.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    assert!(peak > 0.9 && peak < 1.1, "{joint}: peak {peak} rad/s²");
    let ratio = times[times.len() - 1] / t["demo_duration"].as_f64().unwrap();
    assert!((slower["ratio"].as_f64().unwrap() - ratio).abs() < 1e-9);
    assert!(ratio > 1.25, "×{ratio}");
    assert!(
        stderr.contains("slower than the human: the acceleration limit binds at") && stderr.contains(joint),
        "{stderr}"
    );
    // With its default limits the same robot and job: no slower-than-1.25 warning, and where
    // the trajectory is slower at all, the limit named is a default.
    let out2 = dir.path().join("out2");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_bimanual"))
        .args(["retarget", "--out", out2.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out2.join("report.json")).unwrap()).unwrap();
    let s = &report["robot"]["trajectory"]["slower"];
    if !s.is_null() {
        assert_eq!(s["default_limit"], true, "{s}");
    }
    assert!(!String::from_utf8_lossy(&o.stderr).contains("slower than the human"));
}

mod rough_paths {
    //! The timing of rough joint paths — what a tracker out of reach gives: 3–4.2 s of
    //! postures every 10 ms zig-zagging by up to ±0.03 rad per step on top of a slow drift,
    //! three joints. The time-optimal profile once braked to rest at the sharp turns such paths
    //! have (about 30 stops and a stage of 2.4·10⁶ s on the bundled pair's miss; on these paths,
    //! timings of hours: without `param::steady` this test fails, e.g. "would last 6721 s").
    //! Here, for any such path: the timing succeeds within 20× the path's own span, its samples
    //! checked by this file's own differences are within the limits (5 % slack for the
    //! differencing, as `check_written`), and the path parameter advances at every sample
    //! between the rests at the ends.
    use super::common;
    use bimanual::trajectory::param::{parameterize, JointPath, TimingOptions};
    use bimanual::trajectory::Limits;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 40, ..ProptestConfig::default() })]
        #[test]
        fn a_zig_zag_path_is_timed_within_its_limits_without_stopping(
            steps in proptest::collection::vec([-0.03f64..0.03, -0.03f64..0.03, -0.03f64..0.03], 300..420),
            drift in [-0.5f64..0.5, -0.5f64..0.5, -0.5f64..0.5],
            acceleration in 5.0f64..40.0,
        ) {
            let n = steps.len() + 1;
            let s: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
            let mut q = vec![0.0; n * 3];
            for (k, z) in steps.iter().enumerate() {
                for j in 0..3 {
                    // Alternating sign: a 2-cycle on top of the drift.
                    let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
                    q[(k + 1) * 3 + j] = q[k * 3 + j] + drift[j] * 0.01 + sign * z[j].abs();
                }
            }
            let limits = [Limits { lower: None, upper: None, velocity: 2.0, acceleration, jerk: 100.0 * acceleration }; 3];
            let path = JointPath::new(&s, &q, 3).unwrap();
            let span = s[n - 1];
            let rate = 100.0;
            let t = parameterize(
                &path,
                vec!["a".into(), "b".into(), "c".into()],
                &limits,
                &TimingOptions { rate, speed_cap: Some(1.0), max_duration: Some(20.0 * span) },
            );
            let t = match t {
                Ok(t) => t,
                Err(e) => return Err(TestCaseError::fail(format!("{e}"))),
            };
            let m = 3;
            let len = t.trajectory.times.len();
            for j in 0..m {
                let x: Vec<f64> = (0..len).map(|k| t.trajectory.positions[k * m + j]).collect();
                let (v, a, jerk) = common::differences(&x, 1.0 / rate);
                let l = &limits[j];
                prop_assert!(v.iter().all(|v| v.abs() <= 1.05 * l.velocity), "velocity");
                prop_assert!(a.iter().all(|a| a.abs() <= 1.05 * l.acceleration), "acceleration");
                prop_assert!(jerk.iter().all(|x| x.abs() <= 1.05 * l.jerk), "jerk");
            }
            // Strictly advancing between the held rests (two samples at each end) and the
            // filter's ramps, where ṡ starts from and returns to 0.
            let p = &t.path_times;
            let ramp = (t.filter_width * rate).ceil() as usize + 3;
            for k in ramp..len.saturating_sub(ramp) {
                prop_assert!(p[k + 1] > p[k], "at rest at sample {} of {} (s = {})", k, len, p[k]);
            }
        }
    }
}
