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

/// Issue 15, Exp. B: the referring path is the plain DMP displaced, planned ahead from the
/// plain DMP and the obstacles' known motion, with the step's turn and change of length
/// held to what the plain DMP leaves of 15° and 25 % (no switch, no stall against the
/// obstacle). So, from `path.csv`: neither the path nor its referring point turns by more
/// than 15° or changes its step length by more than 25 % between samples where the plain DMP
/// does not already (its start from rest and its slow-down at the via point change the step
/// by up to 63 % and turn up to 19° by themselves); the peak acceleration is at most half of
/// the 783 cm/s² measured when the issue was filed; every referring point is the margin plus
/// the clearance (0.8 + 0.25 cm) from both obstacles where they are at its time and every
/// path point the clearance, by a polygon distance computed here. Three seeds: the planner
/// is not tuned to one set of demonstrations.
#[test]
fn the_moving_scene_path_has_no_corner_where_the_obstacle_takes_over() {
    for seed in [1, 3, 8] {
        let (csv, report) = run_scenario("moving", seed);
        assert_smooth(&csv, &report, &format!("seed {seed}"), 783.0 / 2.0);
        // Solver tolerance: the QP meets its constraints to ~1e-7 cm.
        let (path, reference, plain) = clearances(&csv, &report);
        // The plain DMP runs into the obstacles; this distance and the crate's (parry's)
        // agree to rounding.
        let crate_plain = report["plain_min_obstacle_distance"].as_f64().unwrap();
        assert!(
            plain < 0.0 && (plain - crate_plain).abs() < 1e-9,
            "{plain} vs {crate_plain}"
        );
        assert!(
            path >= 0.25 - 1e-6,
            "seed {seed}: the path comes {path} cm from an obstacle"
        );
        assert!(
            reference >= 1.05 - 1e-6,
            "seed {seed}: a referring point comes {reference} cm from an obstacle"
        );
    }
}

/// The least distance (cm) of the path, of the referring points and of the plain DMP in
/// `path.csv` from the obstacles of `report.json`, each moved by its velocity to the row's
/// time: distance to the polygon's edges, negative inside (computed here, not by the crate's
/// parry shapes).
fn clearances(csv: &str, report: &serde_json::Value) -> (f64, f64, f64) {
    let obstacles: Vec<(Vec<[f64; 2]>, [f64; 2])> = report["obstacles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| {
            let v = o["vertices"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
                .collect();
            let u = &o["velocity_cm_s"];
            (v, [u[0].as_f64().unwrap(), u[1].as_f64().unwrap()])
        })
        .collect();
    let distance = |p: [f64; 2], t: f64| {
        obstacles
            .iter()
            .map(|(vertices, v)| {
                let q: Vec<[f64; 2]> = vertices
                    .iter()
                    .map(|a| [a[0] + v[0] * t, a[1] + v[1] * t])
                    .collect();
                let mut d = f64::INFINITY;
                let mut inside = true;
                for i in 0..q.len() {
                    let (a, b) = (q[i], q[(i + 1) % q.len()]);
                    let (e, w) = ([b[0] - a[0], b[1] - a[1]], [p[0] - a[0], p[1] - a[1]]);
                    let s = ((w[0] * e[0] + w[1] * e[1]) / (e[0] * e[0] + e[1] * e[1])).clamp(0.0, 1.0);
                    d = d.min((w[0] - s * e[0]).hypot(w[1] - s * e[1]));
                    // Counter-clockwise polygon: inside is left of every edge.
                    inside &= e[0] * w[1] - e[1] * w[0] > 0.0;
                }
                if inside {
                    -d
                } else {
                    d
                }
            })
            .fold(f64::INFINITY, f64::min)
    };
    let (mut path, mut reference, mut plain) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    for line in csv.lines().skip(1) {
        let r: Vec<Option<f64>> = line.split(',').map(|x| x.parse().ok()).collect();
        let t = r[0].unwrap();
        path = path.min(distance([r[1].unwrap(), r[2].unwrap()], t));
        plain = plain.min(distance([r[6].unwrap(), r[7].unwrap()], t));
        if let (Some(x), Some(y)) = (r[4], r[5]) {
            reference = reference.min(distance([x, y], t));
        }
    }
    (path, reference, plain)
}

/// The smoothness bounds from `path.csv`, for the path and for the referring point:
/// neither turns by more than 15° nor changes its step length by more than 25 % between
/// samples where the plain DMP does not already ([`beyond_plain`]); and `report.json`'s own
/// figure for the path agrees with this one (to rounding); the peak acceleration is at most
/// `peak_bound` (cm/s²), no margin is violated and the goal is reached within 0.05 cm.
fn assert_smooth(csv: &str, report: &serde_json::Value, what: &str, peak_bound: f64) {
    for (name, cx, cy) in [("path", 1, 2), ("referring point", 4, 5)] {
        let (turn, change) = beyond_plain(csv, cx, cy);
        assert!(
            turn <= 15.0,
            "{what}: the {name} turns {turn}° between two samples"
        );
        assert!(
            change <= 0.25,
            "{what}: the {name}'s step changes by {change} between two samples"
        );
    }
    let (turn, change) = beyond_plain(csv, 1, 2);
    let b = &report["smoothness"]["path_beyond_plain"];
    assert!((b["max_turn_deg"].as_f64().unwrap() - turn).abs() < 1e-9);
    assert!((b["max_step_change"].as_f64().unwrap() - change).abs() < 1e-9);
    let peak = peak_acceleration(csv);
    assert!(peak <= peak_bound, "{what}: peak acceleration {peak} cm/s²");
    assert_eq!(report["violations"], 0, "{what}");
    assert!(report["goal_error"].as_f64().unwrap() < 0.05, "{what}");
}

/// `bimanual obstacle --scenario NAME --seed SEED`: its `path.csv` and `report.json`.
fn run_scenario(name: &str, seed: u64) -> (String, serde_json::Value) {
    let dir = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_bimanual"))
        .args([
            "obstacle",
            "--scenario",
            name,
            "--seed",
            &seed.to_string(),
            "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let read = |f: &str| std::fs::read_to_string(dir.path().join(f)).unwrap();
    (
        read("path.csv"),
        serde_json::from_str(&read("report.json")).unwrap(),
    )
}

/// The largest |acceleration| of the path in `path.csv`, by second differences on its time
/// stamps (cm/s²).
fn peak_acceleration(csv: &str) -> f64 {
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
    peak
}

/// From `path.csv`: for a series (columns `cx`, `cy`) and the plain DMP at the same rows,
/// over the pairs of consecutive steps that both move at least half the series' median step,
/// the largest turn (degrees) and relative change of step length at pairs where they exceed
/// the plain DMP's by more than 0.1° / 0.005 (the plain DMP's own start from rest changes
/// its step by ~30 % per sample; where the constraint does not move the path the two agree
/// to 1e-9). Computed here, independently of the crate's `Smoothness`.
fn beyond_plain(csv: &str, cx: usize, cy: usize) -> (f64, f64) {
    let rows: Vec<Vec<Option<f64>>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().ok()).collect())
        .collect();
    let series: Vec<([f64; 2], [f64; 2])> = rows
        .iter()
        .filter_map(|r| Some(([r[cx]?, r[cy]?], [r[6]?, r[7]?])))
        .collect();
    let step = |a: [f64; 2], b: [f64; 2]| [b[0] - a[0], b[1] - a[1]];
    let figures = |s: [f64; 2], t: [f64; 2]| {
        let (ls, lt) = (s[0].hypot(s[1]), t[0].hypot(t[1]));
        if ls == 0.0 || lt == 0.0 {
            return (0.0, 0.0);
        }
        let cos = (s[0] * t[0] + s[1] * t[1]) / (ls * lt);
        (cos.clamp(-1.0, 1.0).acos().to_degrees(), (lt - ls).abs() / ls)
    };
    let lens: Vec<f64> = series
        .windows(2)
        .map(|w| {
            let s = step(w[0].0, w[1].0);
            s[0].hypot(s[1])
        })
        .collect();
    let mut sorted = lens.clone();
    sorted.sort_by(f64::total_cmp);
    let half = sorted[sorted.len() / 2] / 2.0;
    let (mut turn, mut change): (f64, f64) = (0.0, 0.0);
    for k in 0..series.len() - 2 {
        if lens[k] < half || lens[k + 1] < half {
            continue;
        }
        let (t, c) = figures(
            step(series[k].0, series[k + 1].0),
            step(series[k + 1].0, series[k + 2].0),
        );
        let (pt, pc) = figures(
            step(series[k].1, series[k + 1].1),
            step(series[k + 1].1, series[k + 2].1),
        );
        if t > pt + 0.1 {
            turn = turn.max(t);
        }
        if c > pc + 0.005 {
            change = change.max(c);
        }
    }
    (turn, change)
}

/// Issue 15, Exp. A: the detour past the block leaves and rejoins the plain path with matching
/// position, direction and speed (a C² sideways bump on the DMP's own timing), so neither the
/// constrained path nor its referring path turns by more than 15° or changes its step by
/// more than 25 % between samples where the plain DMP does not already; the peak
/// acceleration is a fraction of the 1,710 cm/s² of the arc it replaces; margins, clearance
/// and goal as before.
#[test]
fn the_static_scene_leaves_and_rejoins_the_dmp_path_without_a_corner() {
    // Seeds 7 and 27 have the detour begin where sub-skill 2 does (their referring path's
    // first step crossed a 0.01 cm jump between the sub-skills until sub-skill 2 started
    // where sub-skill 1 ended).
    for seed in [1, 7, 27] {
        let (csv, report) = run_scenario("static", seed);
        assert_smooth(&csv, &report, &format!("seed {seed}"), 1710.0 / 4.0);
        assert!(report["min_obstacle_distance"].as_f64().unwrap() > 0.0);
    }
}
