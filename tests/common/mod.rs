//! Helpers shared by the integration tests.
#![allow(dead_code, unreachable_pub)]

use std::path::PathBuf;

/// The project root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `../shared/data/<rel>` if it exists; otherwise prints why the caller skips and returns None.
pub fn shared_data(rel: &str) -> Option<PathBuf> {
    let p = root().join("..").join("shared").join("data").join(rel);
    if p.exists() {
        Some(p)
    } else {
        eprintln!(
            "SKIP: {} is absent (the shared real-data folder is not beside this checkout)",
            p.display()
        );
        None
    }
}

/// Writes `text` to a fresh temporary file named `name` and returns its folder and path.
pub fn temp_file(name: &str, text: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("temp dir");
    let p = dir.path().join(name);
    std::fs::write(&p, text).expect("write temp file");
    (dir, p)
}

/// What the written trajectory files say, recomputed here from the positions alone.
#[derive(Debug)]
pub struct Written {
    /// Rows of `trajectory.csv`.
    pub samples: usize,
    /// Time stamps.
    pub times: Vec<f64>,
    /// Smallest and largest distance between the tips, by the crate's FK of the written
    /// positions.
    pub tip_distance: (f64, f64),
    /// Largest |finite-difference velocity| / URDF velocity limit over joints and samples.
    pub velocity_ratio: f64,
}

/// Reads `trajectory.csv` and `trajectory.json` in `out` and checks them against `robot`:
/// the columns are the robot's joints in order; every position lies within its URDF limits
/// (1e-9 slack: the QP's bounds are exact up to rounding); the JSON's positions equal the CSV's;
/// velocities by finite differences of the positions (central inside, one-sided at the ends)
/// stay within the URDF limits (1e-6 relative slack: rounding of the CSV's printed digits).
/// Returns the figures for the caller's own tolerances.
pub fn check_written(out: &std::path::Path, robot: &bimanual::robot::DualArm) -> Written {
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).expect("trajectory.csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let joints: Vec<_> = robot.joints().collect();
    assert_eq!(header[0], "time");
    let names: Vec<&str> = joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(&header[1..], names.as_slice(), "trajectory.csv columns");
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse::<f64>().expect("number")).collect())
        .collect();
    let n = joints.len();
    let times: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    assert!(times.windows(2).all(|w| w[1] > w[0]), "times increase");
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), n + 1, "row {k}");
        for (j, jd) in joints.iter().enumerate() {
            let v = r[j + 1];
            assert!(v.is_finite(), "row {k} {}", jd.name);
            if let Some(lo) = jd.limits.lower {
                assert!(v >= lo - 1e-9, "row {k} {} = {v} below {lo}", jd.name);
            }
            if let Some(hi) = jd.limits.upper {
                assert!(v <= hi + 1e-9, "row {k} {} = {v} above {hi}", jd.name);
            }
        }
    }
    // trajectory.json holds the same positions (ROS JointTrajectory fields).
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("trajectory.json")).expect("trajectory.json"))
            .expect("json");
    let points = json["points"].as_array().expect("points");
    assert_eq!(points.len(), rows.len());
    for (k, p) in points.iter().enumerate() {
        let pos = p["positions"].as_array().expect("positions");
        for j in 0..n {
            assert!(
                (pos[j].as_f64().unwrap() - rows[k][j + 1]).abs() < 1e-12,
                "json row {k}"
            );
        }
        let t = p["time_from_start"]["sec"].as_f64().unwrap()
            + p["time_from_start"]["nanosec"].as_f64().unwrap() * 1e-9;
        assert!((t - times[k]).abs() < 1e-9, "json time {k}");
    }
    let mut velocity_ratio: f64 = 0.0;
    let m = rows.len();
    for (j, jd) in joints.iter().enumerate() {
        let Some(vmax) = jd.limits.velocity else { continue };
        for k in 0..m {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(m - 1));
            let v = (rows[b][j + 1] - rows[a][j + 1]) / (times[b] - times[a]);
            velocity_ratio = velocity_ratio.max(v.abs() / vmax);
        }
    }
    assert!(
        velocity_ratio <= 1.0 + 1e-6,
        "finite-difference velocity {velocity_ratio} × the limit"
    );
    let nl = robot.left.chain.dof();
    let mut st = [robot.left.chain.state(), robot.right.chain.state()];
    let mut tip_distance = (f64::INFINITY, 0.0_f64);
    for r in &rows {
        robot.left.chain.forward(&r[1..1 + nl], &mut st[0]).unwrap();
        robot.right.chain.forward(&r[1 + nl..], &mut st[1]).unwrap();
        let d = (st[0].tip_position() - st[1].tip_position()).norm();
        tip_distance = (tip_distance.0.min(d), tip_distance.1.max(d));
    }
    Written {
        samples: rows.len(),
        times,
        tip_distance,
        velocity_ratio,
    }
}
