//! `bimanual generate`: a skill learned from the bundled demonstrations carried by real robots
//! to new object poses and durations, checked from the written files with our own FK.

mod common;

use std::path::Path;
use std::process::Command;

use bimanual::robot::DualArm;
use bimanual::Vector3;

use common::csv_rows as rows;

/// `bimanual ARGS`: its exit status and stderr.
fn bimanual(args: &[&str]) -> (Option<i32>, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_bimanual"))
        .args(args)
        .output()
        .unwrap();
    (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
}

/// `bimanual generate --skill SKILL --out OUT EXTRA...`.
fn generate(skill: &Path, out: &Path, extra: &[&str]) -> (Option<i32>, String) {
    let mut args = vec![
        "generate",
        "--skill",
        skill.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    bimanual(&args)
}

/// The skill of the bundled demonstrations, written by `bimanual learn` into `dir`.
fn learn(dir: &Path) -> std::path::PathBuf {
    let skill = dir.join("skill.json");
    let (code, stderr) = bimanual(&["learn", "--out", skill.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{stderr}");
    skill
}

/// The skill of the bundled demonstrations (in `dir`), the bundled Panda pair's TOML and the
/// robot it loads: what most carries here run with.
fn panda_carry(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf, DualArm) {
    let skill = learn(dir);
    let toml = common::root().join("robots/dual_panda.toml");
    let robot = DualArm::from_config_file(&toml).unwrap();
    (skill, toml, robot)
}

/// `report.json` in `out`.
/// Writes at `path` a scene of one sphere of radius 0.04 m at `centre` (moving at `velocity`
/// m/s where given), kept 0.03 m from.
fn sphere_scene(path: &Path, centre: [f64; 3], velocity: Option<[f64; 3]>) {
    let [x, y, z] = centre;
    let mut text = format!("margin = 0.03\n[[sphere]]\ncenter = [{x}, {y}, {z}]\nradius = 0.04\n");
    if let Some([vx, vy, vz]) = velocity {
        text += &format!("velocity = [{vx}, {vy}, {vz}]\n");
    }
    std::fs::write(path, text).unwrap();
}

fn report_of(out: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap()
}

/// Both tips of each written sample of `trajectory.csv` in `out` (our FK).
fn tips(out: &Path, robot: &DualArm) -> Vec<(f64, Vector3, Vector3)> {
    let (_, traj) = rows(&out.join("trajectory.csv"));
    let nl = robot.left.chain.dof();
    let mut st = [robot.left.chain.state(), robot.right.chain.state()];
    traj.iter()
        .map(|r| {
            robot.left.chain.forward(&r[1..=nl], &mut st[0]).unwrap();
            robot.right.chain.forward(&r[nl + 1..], &mut st[1]).unwrap();
            (r[0], st[0].tip_position(), st[1].tip_position())
        })
        .collect()
}

/// The heading of the right-to-left tip axis about +z (0 along +y), computed here.
fn heading(l: Vector3, r: Vector3) -> f64 {
    let a = l - r;
    (-a.x).atan2(a.y)
}

#[test]
fn a_skill_is_carried_to_a_new_pose_in_a_new_time_on_real_robots() {
    // TALOS, PR2 and Baxter (TOMLs naming only base and tips): the object from a start
    // beside the demonstrated one to a goal moved sideways and up and turned by 0.3 rad, in
    // 2.5 s (the demonstrations took 4.0 s). From the written files, with our own FK: the
    // tips 0.33 ± h (0.01 m) apart at every written sample; their midpoint at the first and
    // last samples within the run's 10 mm (+ 2 mm: the tips' own tolerance is per tip) of the
    // requested start and goal, the tip axis's heading at the end within 0.02 rad of the
    // requested one; the trajectory at least as long as asked (the timing never runs faster
    // than the path) and `object.csv` from exactly the start to exactly the goal.
    let dir = tempfile::tempdir().unwrap();
    let skill = learn(dir.path());
    for (name, start, goal) in [
        ("talos", [0.38, 0.1, -0.12], [0.42, -0.15, 0.0]),
        ("pr2", [0.5, 0.09, 0.32], [0.56, -0.3, 0.4]),
        ("baxter", [0.67, 0.09, -0.45], [0.74, -0.33, -0.37]),
    ] {
        let Some(d) = common::shared_data(&format!("urdf/example_robot_data/{name}")) else {
            return;
        };
        let toml = d.join(format!("{name}.toml"));
        let out = dir.path().join(name);
        let arg = |p: [f64; 3], yaw: f64| format!("{},{},{},{yaw}", p[0], p[1], p[2]);
        let (code, stderr) = generate(
            &skill,
            &out,
            &[
                "--robot",
                toml.to_str().unwrap(),
                "--start",
                &arg(start, 0.0),
                "--goal",
                &arg(goal, 0.3),
                "--duration",
                "2.5",
            ],
        );
        assert_eq!(code, Some(0), "{name}: {stderr}");
        let robot = DualArm::from_config_file(&toml).unwrap();
        let written = tips(&out, &robot);
        for (t, l, r) in &written {
            let w = (l - r).norm();
            assert!((w - 0.33).abs() <= 0.01, "{name}: tips {w} m apart at t = {t}");
        }
        let mid = |k: usize| (written[k].1 + written[k].2) * 0.5;
        let last = written.len() - 1;
        let (s, g) = (Vector3::from(start), Vector3::from(goal));
        assert!(
            (mid(0) - s).norm() <= 0.012,
            "{name}: starts {} m off",
            (mid(0) - s).norm()
        );
        assert!(
            (mid(last) - g).norm() <= 0.012,
            "{name}: ends {} m off",
            (mid(last) - g).norm()
        );
        let h = heading(written[last].1, written[last].2);
        assert!((h - 0.3).abs() <= 0.02, "{name}: ends at heading {h}");
        assert!(
            written[last].0 >= 2.5 - 1e-9,
            "{name}: lasts {} s",
            written[last].0
        );
        let (header, object) = rows(&out.join("object.csv"));
        assert_eq!(header[0], "time");
        let (first, end) = (&object[0], &object[object.len() - 1]);
        for i in 0..3 {
            assert!((first[1 + i] - start[i]).abs() < 1e-9, "{name}: object.csv start");
            assert!((end[1 + i] - goal[i]).abs() < 1e-9, "{name}: object.csv goal");
        }
        assert!(
            (end[4] - 0.3).abs() < 1e-9 && (end[0] - 2.5).abs() < 1e-6,
            "{name}: {end:?}"
        );
        let report: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
        assert_eq!(report["robot"]["verdict"]["ok"], true, "{name}");
        assert!(
            report["robot"].get("fidelity").is_none(),
            "{name}: no human, no fidelity"
        );
        assert_eq!(report["request"]["goal"]["yaw"], 0.3);
    }
}

#[test]
fn the_demonstrated_carry_is_generated_at_the_robots_body_by_default() {
    // Without --start and --goal, the demonstrated ones at the bundled robot's body: exit 0,
    // and the written tips' midpoint ends where `object.csv` ends (our FK; 12 mm as above).
    let dir = tempfile::tempdir().unwrap();
    let skill = learn(dir.path());
    let out = dir.path().join("out");
    let (code, stderr) = generate(&skill, &out, &[]);
    assert_eq!(code, Some(0), "{stderr}");
    let robot = DualArm::from_config_file(common::root().join("robots/dual_anthro.toml")).unwrap();
    let written = tips(&out, &robot);
    let (_, object) = rows(&out.join("object.csv"));
    let end = &object[object.len() - 1];
    let goal = Vector3::new(end[1], end[2], end[3]);
    let (_, l, r) = written[written.len() - 1];
    assert!(((l + r) * 0.5 - goal).norm() <= 0.012);
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["request"]["goal_default"], true);
    for f in [
        "trajectory.json",
        "approach.json",
        "tracking.csv",
        "replay.html",
        "robot.png",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    // The replay's panel compares the duration with the one asked (there is no human), and
    // `bimanual view` writes the same page again from the files.
    let written = std::fs::read(out.join("replay.html")).unwrap();
    let page = String::from_utf8_lossy(&written);
    assert!(page.contains("the time asked") && !page.contains("the human)"));
    let (code, stderr) = bimanual(&["view", out.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(std::fs::read(out.join("replay.html")).unwrap(), written);
}

#[test]
fn a_request_that_cannot_work_is_refused_before_tracking() {
    // A goal 2 m above the bundled robot's shoulders: a miss (exit 3) refused before tracking,
    // `report.json` alone naming the arm, the distance and the reach (a previous carry's files
    // in the folder removed); `--check-only` says so
    // and writes nothing. A pose that is not X,Y,Z[,YAW], a duration of fewer than three
    // samples or of more than an hour: exit 2 and no output folder; so is a skill file that is
    // not one.
    let dir = tempfile::tempdir().unwrap();
    let skill = learn(dir.path());
    let out = dir.path().join("out");
    // Into a folder a carry was written to before: its files do not stay beside the refusal.
    let (code, stderr) = generate(&skill, &out, &[]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(out.join("trajectory.csv").exists() && out.join("replay.html").exists());
    let (code, stderr) = generate(&skill, &out, &["--goal", "0.3,0,2.5"]);
    assert_eq!(code, Some(3), "{stderr}");
    assert!(stderr.contains("beyond the arm's reach"), "{stderr}");
    let written: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(written, ["report.json"], "only the report");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let r = &report["robot"];
    assert_eq!(report["refused"], true);
    assert!(["left", "right"].contains(&r["arm"].as_str().unwrap()), "{r}");
    let (distance, reach) = (r["distance"].as_f64().unwrap(), r["reach"].as_f64().unwrap());
    assert!(distance > reach && reach > 0.3, "{r}");
    // The sample named is where the hand is farthest beyond its reach: at least as far as the
    // named hand is at the goal (the object's centre there ± half the box's 0.33 m along +y,
    // heading 0), from the arm's shoulder point.
    let robot = bimanual::robot::BundledRobot::DualAnthro.load().unwrap();
    let (side, dy) = match r["arm"].as_str().unwrap() {
        "left" => (bimanual::arms::Side::Left, 0.165),
        _ => (bimanual::arms::Side::Right, -0.165),
    };
    let shoulder = bimanual::retarget::RobotArmGeometry::of(&robot, side)
        .unwrap()
        .shoulder;
    let at_goal = (bimanual::Vector3::new(0.3, dy, 2.5) - shoulder).norm();
    assert!(
        distance >= at_goal - 1e-9,
        "named {distance} m, the goal's {at_goal} m"
    );
    assert_eq!(r["verdict"]["ok"], false);
    assert_eq!(r["verdict"]["misses"][0]["kind"], "out_of_reach");
    std::fs::remove_dir_all(&out).unwrap();
    let (code, stderr) = generate(&skill, &out, &["--goal", "0.3,0,2.5", "--check-only"]);
    assert_eq!(code, Some(3), "{stderr}");
    assert!(
        stderr.contains("NOT reachable") && stderr.contains("beyond the arm's reach"),
        "{stderr}"
    );
    assert!(!out.exists());
    for bad in [
        ["--goal", "0.3,0"],
        ["--start", "a,b,c"],
        ["--duration", "-1"],
        ["--duration", "0.001"],
        ["--duration", "1e9"],
    ] {
        let (code, stderr) = generate(&skill, &out, &bad);
        assert_eq!(code, Some(2), "{bad:?}: {stderr}");
        assert!(!out.exists());
    }
    let not_a_skill = dir.path().join("x.json");
    std::fs::write(&not_a_skill, "{\"format\": \"other\"}").unwrap();
    let (code, stderr) = generate(&not_a_skill, &out, &[]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("not a bimanual skill"), "{stderr}");
}

#[test]
fn a_task_file_gives_the_same_carry_as_the_options() {
    // The same request as options and as a task file (paths relative to it): the same
    // trajectory.csv byte for byte; an option overrides the file's field; an unknown key, a
    // pose of two numbers and a task without a skill are refused (exit 2) naming the problem.
    let dir = tempfile::tempdir().unwrap();
    let skill = learn(dir.path());
    let by_options = dir.path().join("options");
    let (code, stderr) = generate(
        &skill,
        &by_options,
        &["--goal", "0.35,-0.05,0.1,0.3", "--duration", "3"],
    );
    assert_eq!(code, Some(0), "{stderr}");
    let task = dir.path().join("task.toml");
    std::fs::write(
        &task,
        "skill = \"skill.json\"\ngoal = [0.35, -0.05, 0.1, 0.3]\nduration = 3.0\n",
    )
    .unwrap();
    let by_task = dir.path().join("task");
    let run = |task: &Path, extra: &[&str]| {
        let mut args = vec![
            "generate",
            "--task",
            task.to_str().unwrap(),
            "--out",
            by_task.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        bimanual(&args)
    };
    let (code, stderr) = run(&task, &[]);
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(
        std::fs::read(by_options.join("trajectory.csv")).unwrap(),
        std::fs::read(by_task.join("trajectory.csv")).unwrap()
    );
    let (code, stderr) = run(&task, &["--duration", "3.5"]);
    assert_eq!(code, Some(0), "{stderr}");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(by_task.join("report.json")).unwrap()).unwrap();
    assert!((report["request"]["duration"].as_f64().unwrap() - 3.5).abs() < 1e-9);
    for (text, needle) in [
        ("skill = \"skill.json\"\nspeed = 2\n", "unknown field"),
        ("skill = \"skill.json\"\ngoal = [0.3, 0.1]\n", "goal"),
        ("goal = [0.3, 0.1, 0.2]\n", "--skill"),
    ] {
        let bad = dir.path().join("bad.toml");
        std::fs::write(&bad, text).unwrap();
        let (code, stderr) = run(&bad, &[]);
        assert_eq!(code, Some(2), "{text}: {stderr}");
        assert!(stderr.contains(needle), "{text}: {stderr}");
    }
}

#[test]
fn the_demonstrated_carry_reproduces_the_retargeted_one() {
    // On the bundled robot, `retarget` of the bundled demonstrations and `generate` of their
    // skill with the demonstrated start, goal and duration place the object alike: the tips'
    // targets' midpoints (tracking.csv of each, step by step; both 403 steps at 100 Hz) within
    // 5 cm at every step, while the object travels more than 20 cm. The skill learns each
    // demonstration in its subject's body frame and the correction in the camera's: 2–3 cm
    // apart (measured: 3.4 cm at most, 2.4 cm on average).
    let dir = tempfile::tempdir().unwrap();
    let skill = learn(dir.path());
    let (rt, gn) = (dir.path().join("retarget"), dir.path().join("generate"));
    let (code, stderr) = bimanual(&["retarget", "--out", rt.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{stderr}");
    let (code, stderr) = generate(&skill, &gn, &[]);
    assert_eq!(code, Some(0), "{stderr}");
    let mids = |out: &Path| {
        let (header, steps) = rows(&out.join("tracking.csv"));
        let col = |name: &str| header.iter().position(|h| h == name).unwrap();
        steps
            .iter()
            .map(|s| {
                let p = |side: &str| {
                    Vector3::new(
                        s[col(&format!("target_{side}_x"))],
                        s[col(&format!("target_{side}_y"))],
                        s[col(&format!("target_{side}_z"))],
                    )
                };
                (p("left") + p("right")) * 0.5
            })
            .collect::<Vec<_>>()
    };
    let (a, b) = (mids(&rt), mids(&gn));
    assert_eq!(a.len(), b.len());
    let worst = a.iter().zip(&b).map(|(x, y)| (x - y).norm()).fold(0.0, f64::max);
    let travel = a.iter().map(|x| (x - a[0]).norm()).fold(0.0, f64::max);
    assert!(travel > 0.2, "the object travels {travel} m");
    assert!(worst <= 0.05, "{worst} m apart");
}

/// The signed distance from `p` (world) to one URDF collision primitive placed at `pose`,
/// computed here by hand (not parry): sphere, box, cylinder and capsule along local z.
/// `None` for a mesh.
fn primitive_distance(
    p: &Vector3,
    pose: &bimanual::Isometry3,
    g: &bimanual::robot::CollisionGeometry,
) -> Option<f64> {
    use bimanual::robot::CollisionGeometry as G;
    let l = pose.inverse_transform_point(&bimanual::Point3::from(*p)).coords;
    Some(match g {
        G::Sphere { radius } => l.norm() - radius,
        G::Box { size } => {
            let q = l.abs() - size * 0.5;
            let outside = q.map(|v| v.max(0.0)).norm();
            outside + q.x.max(q.y).max(q.z).min(0.0)
        }
        G::Cylinder { radius, length } => {
            let (dr, dz) = ((l.x * l.x + l.y * l.y).sqrt() - radius, l.z.abs() - length / 2.0);
            if dr <= 0.0 && dz <= 0.0 {
                dr.max(dz)
            } else {
                (dr.max(0.0).powi(2) + dz.max(0.0).powi(2)).sqrt()
            }
        }
        G::Capsule { radius, length } => {
            let z = l.z.clamp(-length / 2.0, length / 2.0);
            (l - Vector3::new(0.0, 0.0, z)).norm() - radius
        }
        _ => return None,
    })
}

/// The signed distance from `p` to the carried object: a box `width` (along the tips' axis) ×
/// `size[0]` × `size[1]` centred between the tips, its height along the vertical made
/// perpendicular to the tips' axis (by hand).
fn object_distance(p: &Vector3, l: &Vector3, r: &Vector3, size: [f64; 2]) -> f64 {
    let y = (l - r).normalize();
    let z = (Vector3::z() - y * y.z).normalize();
    let x = y.cross(&z);
    let d = p - (l + r) * 0.5;
    let q = Vector3::new(
        d.dot(&x).abs() - size[0] / 2.0,
        d.dot(&y).abs() - (l - r).norm() / 2.0,
        d.dot(&z).abs() - size[1] / 2.0,
    );
    q.map(|v| v.max(0.0)).norm() + q.x.max(q.y).max(q.z).min(0.0)
}

/// The smallest distance of any link of `robot` to the point `p` at the arms' joint values `q`
/// (a row of a written trajectory without its time; by hand, above).
fn links_to(robot: &DualArm, q: &[f64], p: &Vector3) -> f64 {
    let column: Vec<Option<usize>> = (0..robot.model.joints.len())
        .map(|j| robot.joints().position(|c| c.model_index == j))
        .collect();
    let poses = robot
        .model
        .link_poses(|j| column[j].map_or_else(|| robot.held_value(j), |k| q[k]));
    robot
        .model
        .links
        .iter()
        .enumerate()
        .flat_map(|(i, link)| {
            let pose = poses[i];
            link.collisions
                .iter()
                .filter_map(move |e| primitive_distance(p, &(pose * e.origin), &e.geometry))
        })
        .fold(f64::INFINITY, f64::min)
}

/// Per written sample of `out`'s `trajectory.csv`: its time, the smallest distance of any link
/// of `robot` to the point `c(t)` and the carried object's (by hand, above).
fn clearances_to(
    out: &Path,
    robot: &DualArm,
    c: impl Fn(f64) -> Vector3,
    size: [f64; 2],
) -> Vec<(f64, f64, f64)> {
    let (_, traj) = rows(&out.join("trajectory.csv"));
    let written = tips(out, robot);
    traj.iter()
        .zip(&written)
        .map(|(row, (t, l, r))| {
            let p = c(*t);
            (
                *t,
                links_to(robot, &row[1..], &p),
                object_distance(&p, l, r, size),
            )
        })
        .collect()
}

#[test]
fn a_carry_goes_around_a_sphere_and_every_link_and_the_object_keep_the_margin() {
    // The bundled Panda pair carries the demonstrated lift (the object rises by 0.2 m and comes
    // back) with a 4 cm sphere where the lifted object passes. From the written files, by hand
    // (point–primitive distances of every collision shape of the URDF, FK of each row of
    // trajectory.csv; the robot's shapes are primitives, so nothing is left out): every link and
    // the object (0.33 × 0.2 × 0.2 m) keep the scene's 3 cm from the sphere at every written
    // sample, the tips 0.33 ± h apart, the object's centre within 12 mm of the start and the goal
    // (the run's 10 mm plus 2: per tip). The same carry without the scene brings the object
    // within the margin (the sphere is in the way), and the report's figures say the same as
    // ours (to 1 µm: parry's distances against the hand-derived ones).
    let dir = tempfile::tempdir().unwrap();
    let skill = learn(dir.path());
    let scene = dir.path().join("scene.toml");
    sphere_scene(&scene, [0.40, -0.10, 1.15], None);
    let toml = common::root().join("robots/dual_panda.toml");
    let robot = DualArm::from_config_file(&toml).unwrap();
    let query = [
        "--robot",
        toml.to_str().unwrap(),
        "--start",
        "0.46,0,0.86",
        "--goal",
        "0.47,-0.22,0.86",
    ];
    let centre = Vector3::new(0.40, -0.10, 1.15);
    let plain = dir.path().join("plain");
    let (code, stderr) = generate(&skill, &plain, &query);
    assert_eq!(code, Some(0), "{stderr}");
    let closest = clearances_to(&plain, &robot, |_| centre, [0.2, 0.2])
        .iter()
        .map(|c| c.2 - 0.04)
        .fold(f64::INFINITY, f64::min);
    assert!(
        closest < 0.03,
        "without the scene the object keeps {closest} m anyway"
    );
    let out = dir.path().join("around");
    let mut args = query.to_vec();
    args.extend(["--obstacles", scene.to_str().unwrap()]);
    let (code, stderr) = generate(&skill, &out, &args);
    assert_eq!(code, Some(0), "{stderr}");
    let c = clearances_to(&out, &robot, |_| centre, [0.2, 0.2]);
    let links = c.iter().map(|c| c.1 - 0.04).fold(f64::INFINITY, f64::min);
    let object = c.iter().map(|c| c.2 - 0.04).fold(f64::INFINITY, f64::min);
    assert!(
        links >= 0.03 && object >= 0.03,
        "links {links} m, object {object} m"
    );
    let written = tips(&out, &robot);
    for (t, l, r) in &written {
        assert!(((l - r).norm() - 0.33).abs() <= 0.01, "tips apart at t = {t}");
    }
    let mid = |k: usize| (written[k].1 + written[k].2) * 0.5;
    assert!((mid(0) - Vector3::new(0.46, 0.0, 0.86)).norm() <= 0.012);
    assert!((mid(written.len() - 1) - Vector3::new(0.47, -0.22, 0.86)).norm() <= 0.012);
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let o = &report["obstacles"];
    assert_eq!(o["held"], true);
    assert!(o["detours"][0]["amplitude"].as_f64().unwrap() > 0.05, "{o}");
    let figure = |k: &str| o["clearances"][0][k].as_f64().unwrap();
    assert!(
        (figure("links") - links).abs() < 1e-6,
        "{} vs {links}",
        figure("links")
    );
    assert!(
        (figure("object") - object).abs() < 1e-6,
        "{} vs {object}",
        figure("object")
    );
    // The page draws the sphere, and `bimanual view` writes the same page again (it reads the
    // scene the report names).
    let page = std::fs::read(out.join("replay.html")).unwrap();
    let text = String::from_utf8_lossy(&page);
    assert!(text.contains("\"obstacles\":[{\"kind\":\"sphere\",\"center\":[0.4,-0.1,1.15]"));
    let (code, stderr) = bimanual(&["view", out.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(std::fs::read(out.join("replay.html")).unwrap(), page);
    // A sphere moving at 0.1 m/s across the lifted object's way (from y = 0.2 at t = 0): the
    // same checks with the sphere where it is at each written sample's time.
    sphere_scene(&scene, [0.40, 0.20, 1.15], Some([0.0, -0.1, 0.0]));
    let moving = dir.path().join("moving");
    let (code, stderr) = generate(&skill, &moving, &args);
    assert_eq!(code, Some(0), "{stderr}");
    let at = |t: f64| Vector3::new(0.40, 0.20 - 0.1 * t, 1.15);
    let c = clearances_to(&moving, &robot, at, [0.2, 0.2]);
    let links = c.iter().map(|c| c.1 - 0.04).fold(f64::INFINITY, f64::min);
    let object = c.iter().map(|c| c.2 - 0.04).fold(f64::INFINITY, f64::min);
    assert!(
        links >= 0.03 && object >= 0.03,
        "moving: links {links} m, object {object} m"
    );
    // Not tracked again with the damper: the passes meet the sphere at the written times they
    // were tracked for, which a damped pass, timed anew, would change (in the skill queries'
    // carry past this sphere the links then kept 7 mm of the 30).
    let report = report_of(&moving);
    let damped = &report["robot"]["damped_pass"];
    assert_eq!(damped["kept"], false);
    assert!(
        damped["why"].as_str().unwrap().starts_with("a moving obstacle"),
        "{damped}"
    );
    // Where it was at t = 0 it would not have been in the way of the written carry: the
    // clearance depends on the time.
    let still = clearances_to(&moving, &robot, |_| at(0.0), [0.2, 0.2]);
    assert!(still.iter().zip(&c).any(|(s, m)| (s.2 - m.2).abs() > 0.01));
}

#[test]
fn where_the_passes_past_a_moving_sphere_do_not_settle_one_that_keeps_the_margin_is_written() {
    // The skill queries' carry of the bundled Panda pair past a sphere moving at 0.1 m/s
    // (`python/skill_queries.py`, "moving sphere"). Each pass meets the sphere at the last
    // pass's written times and its own timing moves them: here the last written time went
    // 7.11, 8.30, 7.42 s, and the last pass, meeting the sphere 0.9 s from where it is
    // written, came within 9 mm of a link (exit 3). A pass whose written samples keep the
    // margin is written instead. From the files, by hand (the sphere where it is at each
    // written sample's time): every link and the object keep the scene's 3 cm.
    let dir = tempfile::tempdir().unwrap();
    let (skill, toml, robot) = panda_carry(dir.path());
    let scene = dir.path().join("moving.toml");
    sphere_scene(&scene, [0.5220, 0.0460, 1.0918], Some([0.0, -0.1, 0.0]));
    let out = dir.path().join("out");
    let (code, stderr) = generate(
        &skill,
        &out,
        &[
            "--robot",
            toml.to_str().unwrap(),
            "--obstacles",
            scene.to_str().unwrap(),
            "--start",
            "0.4584,0.0090,0.8557,-0.0281",
            "--goal",
            "0.4722,-0.2222,0.8625,-0.0071",
        ],
    );
    assert_eq!(code, Some(0), "{stderr}");
    let at = |t: f64| Vector3::new(0.5220, 0.0460 - 0.1 * t, 1.0918);
    let c = clearances_to(&out, &robot, at, [0.2, 0.2]);
    let links = c.iter().map(|c| c.1 - 0.04).fold(f64::INFINITY, f64::min);
    let object = c.iter().map(|c| c.2 - 0.04).fold(f64::INFINITY, f64::min);
    assert!(
        links >= 0.03 && object >= 0.03,
        "links {links} m, object {object} m"
    );
}

#[test]
fn a_sphere_on_the_lifts_top_lowers_the_lift_and_one_at_the_rest_posture_is_named() {
    // The bundled Panda pair's carry of the README's query, plain, then with a 4 cm sphere where
    // the plain carry's object is highest (the top of its lift, from FK of the plain run's
    // written trajectory). The carry goes under it: exit 0, by hand (as above) every link and
    // the object keep the scene's 3 cm at every written sample, the tips 0.33 ± 0.01 m apart,
    // the ends within 12 mm (as above); the object never rises as high as the sphere's centre
    // less the object's half-height, the sphere's radius and the margin; and sideways it stays
    // within 3 cm of the plain carry's path (the lift is lowered, not moved aside).
    let dir = tempfile::tempdir().unwrap();
    let (skill, toml, robot) = panda_carry(dir.path());
    let query = [
        "--robot",
        toml.to_str().unwrap(),
        "--start",
        "0.46,0,0.86",
        "--goal",
        "0.47,-0.22,0.86",
    ];
    let plain = dir.path().join("plain");
    let (code, stderr) = generate(&skill, &plain, &query);
    assert_eq!(code, Some(0), "{stderr}");
    let plain_mid: Vec<Vector3> = tips(&plain, &robot)
        .iter()
        .map(|(_, l, r)| (l + r) * 0.5)
        .collect();
    let top = *plain_mid.iter().max_by(|a, b| a.z.total_cmp(&b.z)).unwrap();
    let scene = dir.path().join("scene.toml");
    sphere_scene(&scene, [top.x, top.y, top.z], None);
    let out = dir.path().join("under");
    let mut args = query.to_vec();
    args.extend(["--obstacles", scene.to_str().unwrap()]);
    let (code, stderr) = generate(&skill, &out, &args);
    assert_eq!(code, Some(0), "{stderr}");
    let c = clearances_to(&out, &robot, |_| top, [0.2, 0.2]);
    let links = c.iter().map(|c| c.1 - 0.04).fold(f64::INFINITY, f64::min);
    let object = c.iter().map(|c| c.2 - 0.04).fold(f64::INFINITY, f64::min);
    assert!(
        links >= 0.03 && object >= 0.03,
        "links {links} m, object {object} m"
    );
    let written = tips(&out, &robot);
    for (t, l, r) in &written {
        assert!(((l - r).norm() - 0.33).abs() <= 0.01, "tips apart at t = {t}");
    }
    let mid: Vec<Vector3> = written.iter().map(|(_, l, r)| (l + r) * 0.5).collect();
    assert!((mid[0] - Vector3::new(0.46, 0.0, 0.86)).norm() <= 0.012);
    assert!((mid[mid.len() - 1] - Vector3::new(0.47, -0.22, 0.86)).norm() <= 0.012);
    let highest = mid.iter().map(|m| m.z).fold(f64::NEG_INFINITY, f64::max);
    assert!(
        highest <= top.z - 0.1 - 0.04 - 0.03,
        "the object rises to {highest} m, the sphere is at {} m",
        top.z
    );
    let aside = mid
        .iter()
        .map(|m| {
            plain_mid
                .iter()
                .map(|p| (m.xy() - p.xy()).norm())
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max);
    assert!(aside <= 0.03, "{aside} m aside of the plain path");
    // The same sphere at the bundled anthropomorphic pair's right hand at rest: no approach
    // starts clear of it. Exit 3, the miss names the rest posture, and the report's figure is
    // our distance at approach.csv's first row.
    let anthro = bimanual::robot::BundledRobot::DualAnthro.load().unwrap();
    let mut st = anthro.right.chain.state();
    anthro.right.chain.forward(&anthro.right.rest, &mut st).unwrap();
    let hand = st.tip_position();
    sphere_scene(&scene, [hand.x, hand.y, hand.z], None);
    let at_rest = dir.path().join("at_rest");
    let (code, stderr) = generate(&skill, &at_rest, &["--obstacles", scene.to_str().unwrap()]);
    assert_eq!(code, Some(3), "{stderr}");
    assert!(
        stderr.contains("the rest posture, where the approach starts,"),
        "{stderr}"
    );
    let (_, approach) = rows(&at_rest.join("approach.csv"));
    let ours = links_to(&anthro, &approach[0][1..], &hand) - 0.04;
    assert!(ours < 0.03, "{ours}");
    let report = report_of(&at_rest);
    let figure = report["obstacles"]["clearances"][0]["rest_links"]
        .as_f64()
        .unwrap();
    assert!((figure - ours).abs() < 1e-6, "{figure} vs {ours}");
}

#[test]
fn a_grip_lost_between_written_samples_is_tracked_again_at_twice_the_rate() {
    // The bundled Panda pair carrying the object from a start low at the edge of its arms'
    // reach (tips 5 mm short there, within the run's 10 mm) to a goal turned by 0.2 rad: at
    // 100 Hz the spline between tracked postures turns the box by more than 1e-3 rad; tracked
    // at 200 Hz and written at 100 Hz it holds. From the written files (our FK): the tips
    // 0.33 ± 0.01 m apart and their relative rotation within 1e-3 rad of the first sample's at
    // every written sample, the samples 0.01 s apart; the report says it was tracked at 200 Hz.
    let dir = tempfile::tempdir().unwrap();
    let (skill, toml, robot) = panda_carry(dir.path());
    let out = dir.path().join("turned");
    let args = [
        "--robot",
        toml.to_str().unwrap(),
        "--start",
        "0.4584,0.0090,0.6662,-0.0281",
        "--goal",
        "0.5222,-0.2722,0.9125,0.2",
    ];
    let (code, stderr) = generate(&skill, &out, &args);
    assert_eq!(code, Some(0), "{stderr}");
    let ((lo, hi), turn) = common::box_from_files(&out, &robot);
    assert!(lo >= 0.32 && hi <= 0.34, "tips {lo}–{hi} m apart");
    assert!(turn <= 1e-3, "the box turned {turn} rad");
    let (_, traj) = rows(&out.join("trajectory.csv"));
    assert!(traj.windows(2).all(|w| ((w[1][0] - w[0][0]) - 0.01).abs() < 1e-9));
    let report = report_of(&out);
    assert_eq!(report["robot"]["trajectory"]["tracking_rate"], 200.0);
}

#[test]
fn a_fast_carry_puts_the_object_down_at_its_goal_and_a_default_start_is_reached_within_two_millimetres() {
    // The README's query in 2.2 s (0.55 of the demonstration's time) on the bundled Panda
    // pair: at the demonstration's clock the arms end at their velocity limits 4 mm short of
    // the goal; a last sample that lags beyond 2 mm slows the clock as a lagging step does.
    // From the written files (our FK): the tips' midpoint at the last written sample within
    // 2 mm of the goal (the tips within 2 mm of theirs; the midpoint of two points each within
    // 2 mm is), and the first within 2 mm of the start.
    let dir = tempfile::tempdir().unwrap();
    let (skill, toml, robot) = panda_carry(dir.path());
    let out = dir.path().join("fast");
    let args = [
        "--robot",
        toml.to_str().unwrap(),
        "--start",
        "0.46,0,0.86",
        "--goal",
        "0.47,-0.22,0.86",
        "--duration",
        "2.2",
    ];
    let (code, stderr) = generate(&skill, &out, &args);
    assert_eq!(code, Some(0), "{stderr}");
    let written = tips(&out, &robot);
    let mid = |k: usize| (written[k].1 + written[k].2) * 0.5;
    let end = (mid(written.len() - 1) - Vector3::new(0.47, -0.22, 0.86)).norm();
    let start = (mid(0) - Vector3::new(0.46, 0.0, 0.86)).norm();
    assert!(end <= 2e-3 && start <= 2e-3, "start {start} m, end {end} m");
    // A goal turned by 0.3 rad without --start: the demonstrated start at the robot's body is
    // 5 mm beyond the arms' reach there, so the next offset is taken. The first written sample
    // within 2 mm of the start the report says it was asked to start from.
    let out = dir.path().join("default_start");
    let args = [
        "--robot",
        toml.to_str().unwrap(),
        "--goal",
        "0.5222,-0.2722,0.9125,0.2929",
    ];
    let (code, stderr) = generate(&skill, &out, &args);
    assert_eq!(code, Some(0), "{stderr}");
    let report = report_of(&out);
    let c: Vec<f64> = report["request"]["start"]["centre"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let written = tips(&out, &robot);
    let first = (written[0].1 + written[0].2) * 0.5;
    let start = (first - Vector3::new(c[0], c[1], c[2])).norm();
    assert!(start <= 2e-3, "start {start} m");
}

#[test]
fn the_approach_goes_round_an_obstacle_on_its_straight_line() {
    // The bundled Panda pair carries the demonstrated lift with a 4 cm sphere beside where the
    // lift peaks: the carry itself clears it, but the straight joint-space line from the rest
    // posture to the carry's first posture brings a link within the 3 cm margin (computed here,
    // by hand, at 400 postures along it). The approach goes through a via posture instead: from
    // the written approach.csv, every link keeps the margin at every sample, and it still starts
    // at rest and ends at the first written posture.
    let dir = tempfile::tempdir().unwrap();
    let skill = learn(dir.path());
    let scene = dir.path().join("scene.toml");
    sphere_scene(&scene, [0.412, -0.215, 1.172], None);
    let toml = common::root().join("robots/dual_panda.toml");
    let robot = DualArm::from_config_file(&toml).unwrap();
    let out = dir.path().join("out");
    let (code, stderr) = generate(
        &skill,
        &out,
        &[
            "--robot",
            toml.to_str().unwrap(),
            "--obstacles",
            scene.to_str().unwrap(),
        ],
    );
    assert_eq!(code, Some(0), "{stderr}");
    let centre = Vector3::new(0.412, -0.215, 1.172);
    let (_, approach) = rows(&out.join("approach.csv"));
    let (_, traj) = rows(&out.join("trajectory.csv"));
    let rest = robot.rest_posture();
    let first = &traj[0][1..];
    // Written to 17 digits: the ends are the rest posture and the first posture to 1e-12.
    let ends = [
        (&approach[0][1..], &rest[..]),
        (&approach[approach.len() - 1][1..], first),
    ];
    for (a, b) in ends {
        assert!(a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12));
    }
    let straight = (0..=400)
        .map(|i| {
            let u = f64::from(i) / 400.0;
            let q: Vec<f64> = rest.iter().zip(first).map(|(a, b)| a + u * (b - a)).collect();
            links_to(&robot, &q, &centre) - 0.04
        })
        .fold(f64::INFINITY, f64::min);
    assert!(straight < 0.03, "the straight line keeps {straight} m anyway");
    let steered = approach
        .iter()
        .map(|row| links_to(&robot, &row[1..], &centre) - 0.04)
        .fold(f64::INFINITY, f64::min);
    assert!(steered >= 0.03, "the approach comes within {steered} m");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let figure = report["obstacles"]["clearances"][0]["approach_links"]
        .as_f64()
        .unwrap();
    // parry's distance against ours: the same primitives, to 1 µm.
    assert!((figure - steered).abs() < 1e-6, "{figure} vs {steered}");
}

#[test]
fn an_obstacle_at_the_start_is_a_miss_with_a_report_and_a_bad_scene_is_refused() {
    // A sphere on the object's start: no detour can leave it (the start is not moved), so the
    // carry is exit 3 with a report naming the obstacle and `feasibility.start` not reachable
    // (the robot and the object inside the sphere there); `--check-only` says so before
    // tracking (exit 3, nothing written) and exit 0 without the sphere; a scene with a
    // negative radius or an unknown key is exit 2 naming the key, and writes nothing.
    let dir = tempfile::tempdir().unwrap();
    let skill = learn(dir.path());
    let toml = common::root().join("robots/dual_panda.toml");
    let query = [
        "--robot",
        toml.to_str().unwrap(),
        "--start",
        "0.46,0,0.86",
        "--goal",
        "0.47,-0.22,0.86",
    ];
    let scene = dir.path().join("scene.toml");
    std::fs::write(
        &scene,
        "[[sphere]]\nname = \"post\"\ncenter = [0.46, 0.0, 0.86]\nradius = 0.05\n",
    )
    .unwrap();
    let out = dir.path().join("blocked");
    let mut args = query.to_vec();
    args.extend(["--obstacles", scene.to_str().unwrap()]);
    let (code, stderr) = generate(&skill, &out, &args);
    assert_eq!(code, Some(3), "{stderr}");
    assert!(stderr.contains("`post`"), "{stderr}");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["obstacles"]["held"], false);
    assert_eq!(report["obstacles"]["no_detour"][0], "post");
    assert_eq!(
        report["feasibility"]["start"]["reachable"], false,
        "{}",
        report["feasibility"]
    );
    assert!(
        report["feasibility"]["start"]["obstacle_clearance"]
            .as_f64()
            .unwrap()
            < 0.0
    );
    // --check-only says the same before tracking, and writes nothing; without the post both
    // ends are reachable (exit 0).
    let checked = dir.path().join("checked");
    let mut check = args.clone();
    check.push("--check-only");
    let o = Command::new(env!("CARGO_BIN_EXE_bimanual"))
        .args([
            "generate",
            "--skill",
            skill.to_str().unwrap(),
            "--out",
            checked.to_str().unwrap(),
        ])
        .args(&check)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(3), "{stdout}");
    assert!(stdout.contains("NOT reachable") && !checked.exists(), "{stdout}");
    let mut plain = query.to_vec();
    plain.push("--check-only");
    let (code, stderr) = generate(&skill, &checked, &plain);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(!checked.exists());
    for (text, key) in [
        (
            "[[sphere]]\ncenter = [0.5, 0, 1]\nradius = -0.1\n",
            "sphere[0].radius",
        ),
        ("[[sphere]]\ncentre = [0.5, 0, 1]\nradius = 0.1\n", "centre"),
    ] {
        std::fs::write(&scene, text).unwrap();
        let out = dir.path().join("bad");
        let mut args = query.to_vec();
        args.extend(["--obstacles", scene.to_str().unwrap()]);
        let (code, stderr) = generate(&skill, &out, &args);
        assert_eq!(code, Some(2), "{stderr}");
        assert!(stderr.contains(key), "{stderr}");
        assert!(!out.exists());
    }
}
