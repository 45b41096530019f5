//! Helpers shared by the integration tests.
#![allow(dead_code, unreachable_pub)]

use std::path::PathBuf;

/// The project root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `../shared/data/<rel>` if it exists; otherwise prints why the caller skips and returns None.
/// With `BIMANUAL_REQUIRE_SHARED=1` (set by `.ci/run` whenever `../shared/data` exists) a
/// missing file fails the test instead: a test that needs the data cannot pass silently.
pub fn shared_data(rel: &str) -> Option<PathBuf> {
    let p = root().join("..").join("shared").join("data").join(rel);
    if p.exists() {
        Some(p)
    } else {
        assert!(
            std::env::var("BIMANUAL_REQUIRE_SHARED").as_deref() != Ok("1"),
            "{} is absent and BIMANUAL_REQUIRE_SHARED=1: the test would have skipped",
            p.display()
        );
        eprintln!(
            "SKIP: {} is absent (the shared real-data folder is not beside this checkout)",
            p.display()
        );
        None
    }
}

/// TOMLs naming only base and tips (what a new user writes) for the two shared robots that
/// ship none, YuMi and the dual Panda, written into `dir`: (name, path) each; `None` (and a
/// SKIP line) when `../shared` is absent.
pub fn base_tips_robots(dir: &std::path::Path) -> Option<Vec<(String, PathBuf)>> {
    let mut out = Vec::new();
    for (name, urdf, base, left, right) in [
        (
            "yumi",
            "urdf/urdf_yumi/yumi.urdf",
            "yumi_body",
            "yumi_link_7_l",
            "yumi_link_7_r",
        ),
        (
            "dual_panda",
            "urdf/urdf_dual_panda/dual_panda.urdf",
            "base",
            "panda_left_hand",
            "panda_right_hand",
        ),
    ] {
        let urdf = shared_data(urdf)?;
        let toml = format!(
            "name = {name:?}\nurdf = {urdf:?}\n[left]\nbase = {base:?}\ntip = {left:?}\n[right]\nbase = {base:?}\ntip = {right:?}\n"
        );
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, toml).unwrap();
        out.push((name.to_string(), path));
    }
    Some(out)
}

/// The bundled robot TOML `robots/<name>.toml` with its URDF path made absolute (so that it
/// can be written anywhere) and `extra` appended (e.g. a `[retarget]` or `[limits]` table).
pub fn bundled_toml(name: &str, extra: &str) -> String {
    let urdf = format!("urdf = \"{name}.urdf\"");
    let text = std::fs::read_to_string(root().join(format!("robots/{name}.toml"))).expect("bundled TOML");
    assert!(
        text.contains(&urdf),
        "robots/{name}.toml names its URDF differently"
    );
    text.replace(
        &urdf,
        &format!("urdf = {:?}", root().join(format!("robots/{name}.urdf"))),
    ) + extra
}

/// Rows of a CSV file with a header, as numbers (empty or unreadable fields NaN).
pub fn csv_rows(path: &std::path::Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("header")
        .split(',')
        .map(str::to_string)
        .collect();
    let data = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap_or(f64::NAN)).collect())
        .collect();
    (header, data)
}

/// The joint values of `traj` (rows of trajectory.csv: time, then the joints) at time `t`,
/// linear between the two written samples around it.
pub fn posture_at(traj: &[Vec<f64>], t: f64) -> Vec<f64> {
    let k = traj.partition_point(|r| r[0] <= t).clamp(1, traj.len() - 1) - 1;
    let w = ((t - traj[k][0]) / (traj[k + 1][0] - traj[k][0])).clamp(0.0, 1.0);
    (1..traj[k].len())
        .map(|j| traj[k][j] * (1.0 - w) + traj[k + 1][j] * w)
        .collect()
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
    /// The rate of the time stamps (Hz), every step equal to 1/rate within 1 ns.
    pub rate: f64,
    /// Smallest and largest distance between the tips, by the crate's FK of the written
    /// positions.
    pub tip_distance: (f64, f64),
    /// Largest |differenced velocity| / velocity limit over joints and samples.
    pub velocity_ratio: f64,
    /// Largest |differenced acceleration| / acceleration limit.
    pub acceleration_ratio: f64,
    /// Largest |differenced jerk| / jerk limit.
    pub jerk_ratio: f64,
}

/// Finite differences of one joint's samples `q` at step `h`, written out here (not the
/// crate's): velocity and acceleration central inside and one-sided (three points) at the
/// ends; jerk from four points (centred on k, k+1 inside; the first/last four at the ends).
pub fn differences(q: &[f64], h: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = q.len();
    assert!(n >= 4);
    let mut v = vec![0.0; n];
    let mut a = vec![0.0; n];
    let mut j = vec![0.0; n];
    for k in 0..n {
        let (p, c, f) = if k == 0 {
            (0, 1, 2)
        } else if k == n - 1 {
            (n - 3, n - 2, n - 1)
        } else {
            (k - 1, k, k + 1)
        };
        a[k] = (q[p] - 2.0 * q[c] + q[f]) / (h * h);
        v[k] = if k == 0 {
            (-3.0 * q[0] + 4.0 * q[1] - q[2]) / (2.0 * h)
        } else if k == n - 1 {
            (3.0 * q[n - 1] - 4.0 * q[n - 2] + q[n - 3]) / (2.0 * h)
        } else {
            (q[k + 1] - q[k - 1]) / (2.0 * h)
        };
        let s = k.saturating_sub(1).min(n - 4);
        j[k] = (q[s + 3] - 3.0 * q[s + 2] + 3.0 * q[s + 1] - q[s]) / (h * h * h);
    }
    (v, a, j)
}

/// The written trajectory's tip distances and the largest turn of the tips' relative rotation
/// from the first sample's (the box held from the end of the approach on), by FK.
pub fn box_from_files(out: &std::path::Path, robot: &bimanual::robot::DualArm) -> ((f64, f64), f64) {
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let nl = robot.left.chain.dof();
    let mut st = [robot.left.chain.state(), robot.right.chain.state()];
    let (mut lo, mut hi, mut turn) = (f64::INFINITY, 0.0_f64, 0.0_f64);
    let mut first = None;
    for line in csv.lines().skip(1) {
        let q: Vec<f64> = line.split(',').skip(1).map(|x| x.parse().unwrap()).collect();
        robot.left.chain.forward(&q[..nl], &mut st[0]).unwrap();
        robot.right.chain.forward(&q[nl..], &mut st[1]).unwrap();
        let d = (st[0].tip_position() - st[1].tip_position()).norm();
        (lo, hi) = (lo.min(d), hi.max(d));
        let m = st[0].tip_pose().rotation.inverse() * st[1].tip_pose().rotation;
        let m0 = *first.get_or_insert(m);
        turn = turn.max(m0.angle_to(&m));
    }
    ((lo, hi), turn)
}

/// Reads `trajectory.csv` and `trajectory.json` in `out` and checks them against `robot`,
/// from the positions alone: the columns are the robot's joints in order; time stamps at one
/// exact rate; every position within its URDF limits (1e-9 slack: rounding); the JSON's
/// positions equal the CSV's; velocity, acceleration and jerk by finite differences within
/// the robot's limits (URDF velocities, the TOML's `[limits]` or their defaults) with 5 %
/// slack for the differencing; at rest at the first and last sample (|v| ≤ 1e-3, |a| ≤ 1e-2);
/// the JSON's stated velocities within 1 % of the limit of the differenced ones. The same
/// holds for `approach.json`, which starts at the rest posture and ends at the trajectory's
/// first posture. Returns the figures for the caller's own tolerances.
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
    let positions: Vec<Vec<f64>> = rows.iter().map(|r| r[1..].to_vec()).collect();
    let figures = check_motion("trajectory.json", &times, &positions, points, robot);
    // The approach: from the rest posture to the first written posture.
    let approach: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("approach.json")).expect("approach.json"))
            .expect("approach json");
    let apoints = approach["points"].as_array().expect("points");
    let apos: Vec<Vec<f64>> = apoints
        .iter()
        .map(|p| {
            p["positions"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect()
        })
        .collect();
    let atimes: Vec<f64> = apoints
        .iter()
        .map(|p| {
            p["time_from_start"]["sec"].as_f64().unwrap()
                + p["time_from_start"]["nanosec"].as_f64().unwrap() * 1e-9
        })
        .collect();
    let rest = robot.rest_posture();
    for j in 0..n {
        assert!(
            (apos[0][j] - rest[j]).abs() < 1e-12,
            "approach starts at rest ({})",
            names[j]
        );
        assert!(
            (apos[apos.len() - 1][j] - positions[0][j]).abs() < 1e-9,
            "approach ends at the first posture ({})",
            names[j]
        );
    }
    let arate = check_motion("approach.json", &atimes, &apos, apoints, robot).0;
    assert!(
        (arate - figures.0).abs() < 1e-6 * figures.0,
        "approach rate {arate}"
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
    let (rate, velocity_ratio, acceleration_ratio, jerk_ratio) = figures;
    Written {
        samples: rows.len(),
        times,
        rate,
        tip_distance,
        velocity_ratio,
        acceleration_ratio,
        jerk_ratio,
    }
}

/// The checks of [`check_written`] on one motion; returns the rate and the peak ratios.
fn check_motion(
    what: &str,
    times: &[f64],
    positions: &[Vec<f64>],
    points: &[serde_json::Value],
    robot: &bimanual::robot::DualArm,
) -> (f64, f64, f64, f64) {
    let m = times.len();
    assert!(m >= 4, "{what}: {m} samples");
    let h = (times[m - 1] - times[0]) / (m - 1) as f64;
    for w in times.windows(2) {
        assert!(
            (w[1] - w[0] - h).abs() < 1e-9,
            "{what}: uneven time step {}",
            w[1] - w[0]
        );
    }
    let limits = robot.timing_limits();
    let (mut rv, mut ra, mut rj): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for (j, l) in limits.iter().enumerate() {
        let q: Vec<f64> = positions.iter().map(|r| r[j]).collect();
        let (v, a, jk) = differences(&q, h);
        for k in 0..m {
            rv = rv.max(v[k].abs() / l.velocity);
            ra = ra.max(a[k].abs() / l.acceleration);
            rj = rj.max(jk[k].abs() / l.jerk);
            let stated = points[k]["velocities"][j].as_f64().unwrap();
            assert!(
                (stated - v[k]).abs() <= 0.01 * l.velocity,
                "{what}: joint {j} at sample {k}: stated velocity {stated} against {} from the positions",
                v[k]
            );
        }
        for k in [0, m - 1] {
            assert!(
                v[k].abs() <= 1e-3 && a[k].abs() <= 1e-2,
                "{what}: joint {j} not at rest at sample {k}: v {} a {}",
                v[k],
                a[k]
            );
        }
    }
    // 5 %: the differences average the true derivative over their span, and at a coarse rate
    // round a profile's corners.
    assert!(
        rv <= 1.05 && ra <= 1.05 && rj <= 1.05,
        "{what}: peaks v {rv} a {ra} j {rj} × the limits"
    );
    (1.0 / h, rv, ra, rj)
}

/// The recordings `bimanual demo --count 10 --seed <seed>` writes into `dir/demos`, sorted
/// (one synthetic box lift each, `synthetic_box_lift_01` … `_10`).
pub fn synthetic_demos(dir: &std::path::Path, seed: u64) -> Vec<PathBuf> {
    let demos = dir.join("demos");
    let made = std::process::Command::new(env!("CARGO_BIN_EXE_bimanual"))
        .args(["demo", "--count", "10", "--seed", &seed.to_string(), "--out"])
        .arg(&demos)
        .status()
        .unwrap();
    assert!(made.success());
    let mut out: Vec<PathBuf> = std::fs::read_dir(&demos)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "skeleton"))
        .collect();
    out.sort();
    out
}

/// `bimanual retarget <args> --out <out>` through the binary; its output.
pub fn retarget<S: AsRef<std::ffi::OsStr>>(args: &[S], out: &std::path::Path) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_bimanual"))
        .arg("retarget")
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// The `report.json` a job wrote into `out`.
pub fn report(out: &std::path::Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap()
}

/// Reversals of direction of `x` by more than `h`: a reversal counts once the value has come
/// back by `h` from its last extreme (the direction set once it has moved by `h` from its
/// first value).
pub fn reversals(x: &[f64], h: f64) -> usize {
    let (mut n, mut dir, mut ext) = (0, 0i8, x[0]);
    for &v in &x[1..] {
        match dir {
            0 if (v - ext).abs() > h => (dir, ext) = (if v > ext { 1 } else { -1 }, v),
            1 if v > ext => ext = v,
            -1 if v < ext => ext = v,
            1 if ext - v > h => (n, dir, ext) = (n + 1, -1, v),
            -1 if v - ext > h => (n, dir, ext) = (n + 1, 1, v),
            _ => {}
        }
    }
    n
}

/// Reversals by 0.02 rad over the joint columns of a `trajectory.csv`'s rows (column 0 is the
/// time).
pub fn joint_reversals(rows: &[Vec<f64>]) -> usize {
    (1..rows[0].len())
        .map(|j| reversals(&rows.iter().map(|r| r[j]).collect::<Vec<_>>(), 0.02))
        .sum()
}

/// Named series of values.
pub type Series = Vec<(String, Vec<f64>)>;

/// Reversals by 0.02 over `series` (name, values): the total, and the worst series' count
/// and name (the first of equals).
pub fn tally(series: &[(String, Vec<f64>)]) -> (usize, usize, String) {
    let counts: Vec<(usize, &str)> = series
        .iter()
        .map(|(n, x)| (reversals(x, 0.02), n.as_str()))
        .collect();
    let total = counts.iter().map(|c| c.0).sum();
    let worst = counts
        .iter()
        .fold(counts[0], |w, &c| if c.0 > w.0 { c } else { w });
    (total, worst.0, worst.1.to_owned())
}

/// The arms' directions of a job's files in `out`, as 12 named series each (`left_upper_arm_x`
/// … `right_forearm_z`: the upper arm's shoulder → elbow and the forearm's elbow → wrist unit
/// vectors per component): the human's from `skeleton_corrected.csv` in the body frame of
/// each sample (built here from the shoulders, camera y up), the robot's by FK of
/// `trajectory.csv` in its root frame (shoulder points, elbow links, tips).
pub fn arm_directions(out: &std::path::Path, robot: &bimanual::robot::DualArm) -> (Series, Series) {
    use bimanual::Vector3;
    let names: Vec<String> = ["left", "right"]
        .iter()
        .flat_map(|s| {
            ["upper_arm", "forearm"]
                .iter()
                .flat_map(move |p| ["x", "y", "z"].map(|a| format!("{s}_{p}_{a}")))
        })
        .collect();
    let series = |per_sample: Vec<[Vector3; 4]>| -> Series {
        names
            .iter()
            .enumerate()
            .map(|(i, n)| (n.clone(), per_sample.iter().map(|d| d[i / 3][i % 3]).collect()))
            .collect()
    };
    let (h, skel) = csv_rows(&out.join("skeleton_corrected.csv"));
    let p = |row: &[f64], name: &str| {
        let c = h.iter().position(|x| x == &format!("{name}_x")).unwrap();
        Vector3::new(row[c], row[c + 1], row[c + 2])
    };
    let human: Vec<[Vector3; 4]> = skel
        .iter()
        .map(|row| {
            let (sl, sr) = (p(row, "shoulder_left"), p(row, "shoulder_right"));
            let y = (sl - sr).normalize();
            let up = Vector3::y();
            let z = (up - y * up.dot(&y)).normalize();
            let x = y.cross(&z);
            let body = |v: Vector3| Vector3::new(x.dot(&v), y.dot(&v), z.dot(&v));
            let arm = |s: &str| {
                let (sh, el, wr) = (
                    p(row, &format!("shoulder_{s}")),
                    p(row, &format!("elbow_{s}")),
                    p(row, &format!("wrist_{s}")),
                );
                [body((el - sh).normalize()), body((wr - el).normalize())]
            };
            let (l, r) = (arm("left"), arm("right"));
            [l[0], l[1], r[0], r[1]]
        })
        .collect();
    let (_, traj) = csv_rows(&out.join("trajectory.csv"));
    let sides = [bimanual::arms::Side::Left, bimanual::arms::Side::Right];
    let shoulders = sides.map(|s| {
        bimanual::retarget::RobotArmGeometry::of(robot, s)
            .unwrap()
            .shoulder
    });
    let elbows = sides.map(|s| robot.anchor(s, robot.elbow_link(s)).unwrap().unwrap());
    let nl = robot.left.chain.dof();
    let mut st = [robot.left.chain.state(), robot.right.chain.state()];
    let arms: Vec<[Vector3; 4]> = traj
        .iter()
        .map(|row| {
            robot.left.chain.forward(&row[1..1 + nl], &mut st[0]).unwrap();
            robot.right.chain.forward(&row[1 + nl..], &mut st[1]).unwrap();
            let arm = |i: usize| {
                let a = elbows[i];
                let elbow = (st[i].segment_pose(a.segment.unwrap()) * a.offset)
                    .translation
                    .vector;
                [
                    (elbow - shoulders[i]).normalize(),
                    (st[i].tip_position() - elbow).normalize(),
                ]
            };
            let (l, r) = (arm(0), arm(1));
            [l[0], l[1], r[0], r[1]]
        })
        .collect();
    (series(human), series(arms))
}
