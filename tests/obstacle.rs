//! The paper's obstacle experiments: the margin holds, the path clears every obstacle, and the
//! goal is reached — checked from the paths, not from the rollout's own counters.

use bimanual::obstacle::{moving_scenario, static_scenario, ObstacleRun, GOAL};

fn check(run: &ObstacleRun, margin: f64) {
    let f = &run.figures;
    assert_eq!(f.margin, margin);
    assert_eq!(f.violations, 0, "{f:?}");
    assert!(f.constrained_samples > 5, "the constraint acted: {f:?}");
    assert!(f.max_deviation <= margin, "{f:?}");
    // The plain DMP runs into an obstacle; the constrained one keeps clear of all of them.
    assert!(
        f.plain_min_obstacle_distance < 0.0,
        "the scene must need the constraint: {f:?}"
    );
    assert!(f.min_obstacle_distance > 0.0, "{f:?}");
    // The bound: 0.05 cm.
    assert!(f.goal_error < 0.05, "{f:?}");
    let last = run.constrained.xy.last().unwrap();
    let e = ((last[0] - GOAL[0]).powi(2) + (last[1] - GOAL[1]).powi(2)).sqrt();
    assert!((e - f.goal_error).abs() < 1e-12);
    // Recompute the deviation from the recorded reference and path.
    let offset = run.constrained.xy.len() - run.reference.xy.len();
    for (k, r) in run.reference.xy.iter().enumerate() {
        if run.active[k + offset] {
            let p = run.constrained.xy[k + offset];
            let d = ((r[0] - p[0]).powi(2) + (r[1] - p[1]).powi(2)).sqrt();
            assert!(d < margin, "sample {k}: {d}");
        }
    }
    assert!(run
        .constrained
        .xy
        .iter()
        .all(|p| p[0].is_finite() && p[1].is_finite()));
}

#[test]
fn static_obstacle_with_a_preferred_route() {
    for seed in [1, 2, 3] {
        let run = static_scenario(seed).expect("static scenario runs");
        check(&run, 0.5);
        assert!(run.extended.is_some());
    }
}

#[test]
fn moving_convex_obstacle() {
    for seed in [1, 2, 3] {
        let run = moving_scenario(seed).expect("moving scenario runs");
        check(&run, 0.8);
        assert_eq!(run.figures.samples, 201, "200 steps");
    }
}

#[test]
fn obstacle_command_writes_its_report() {
    let dir = tempfile::tempdir().unwrap();
    for scenario in ["static", "moving"] {
        let out = dir.path().join(scenario);
        let status = std::process::Command::new(env!("CARGO_BIN_EXE_bimanual"))
            .args(["obstacle", "--scenario", scenario, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(
            status.status.success(),
            "{}",
            String::from_utf8_lossy(&status.stderr)
        );
        let report: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
        for key in [
            "scenario",
            "margin",
            "max_deviation",
            "min_obstacle_distance",
            "goal_error",
            "samples",
            "violations",
        ] {
            assert!(report.get(key).is_some(), "{key} in report.json");
        }
        assert_eq!(report["scenario"], scenario);
        assert_eq!(report["violations"], 0);
        let png = std::fs::read(out.join(if scenario == "static" {
            "fig3_static.png"
        } else {
            "fig4_moving.png"
        }))
        .unwrap();
        assert_eq!(&png[1..4], b"PNG");
        // No temporary file left behind.
        assert!(std::fs::read_dir(&out).unwrap().all(|e| !e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .starts_with('.')));
    }
}

/// Exp. B's path from the written `path.csv` (issue 15, in part): the referring point's push
/// now blends in (C¹, along the ray from the obstacle's centre) instead of a nearest-point
/// projection, so the path's peak acceleration is at most half of the 783 cm/s² measured
/// before, by second differences here; and its sharpest turn between steps that both move at
/// least half the median step stays well below the 86.7° of the projection (30°: an interim
/// bound, the issue asks for 15°, which is not reached yet).
#[test]
fn the_moving_scene_path_has_no_corner_where_the_obstacle_takes_over() {
    let dir = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_bimanual"))
        .args(["obstacle", "--scenario", "moving", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(dir.path().join("path.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').take(3).map(|x| x.parse().unwrap()).collect())
        .collect();
    let mut peak: f64 = 0.0;
    for k in 1..rows.len() - 1 {
        let (h1, h2) = (rows[k][0] - rows[k - 1][0], rows[k + 1][0] - rows[k][0]);
        for d in 1..3 {
            let a =
                2.0 * ((rows[k + 1][d] - rows[k][d]) / h2 - (rows[k][d] - rows[k - 1][d]) / h1) / (h1 + h2);
            peak = peak.max(a.abs());
        }
    }
    assert!(peak <= 783.0 / 2.0, "peak acceleration {peak} cm/s²");
    let steps: Vec<(f64, f64)> = rows
        .windows(2)
        .map(|w| (w[1][1] - w[0][1], w[1][2] - w[0][2]))
        .collect();
    let len: Vec<f64> = steps.iter().map(|s| s.0.hypot(s.1)).collect();
    let mut sorted = len.clone();
    sorted.sort_by(f64::total_cmp);
    let half = sorted[sorted.len() / 2] / 2.0;
    let mut turn: f64 = 0.0;
    for k in 0..steps.len() - 1 {
        if len[k] >= half && len[k + 1] >= half {
            let c = (steps[k].0 * steps[k + 1].0 + steps[k].1 * steps[k + 1].1) / (len[k] * len[k + 1]);
            turn = turn.max(c.clamp(-1.0, 1.0).acos().to_degrees());
        }
    }
    assert!(turn < 30.0, "the path turns {turn}° between two steps");
}
