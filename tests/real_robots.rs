//! Any real dual-arm robot, no hand tuning: the nine robots of `../shared/data/urdf` with TOMLs
//! that name only the base and the tips (plus the SRDF where one is shipped), on the bundled box
//! lift, the four MSRC-12 recordings and the other real recordings. Everything is checked from
//! the written files: positions within the URDF limits and finite-difference velocities within
//! the velocity limits (`common::check_written`), and the box — the distance between the tips
//! and their relative rotation — by the crate's FK of the written positions. Skipped, with a
//! message, when `../shared/data` is absent.

mod common;

use std::path::{Path, PathBuf};

use bimanual::pipeline::{
    run, write_outputs, HumanSettings, Job, LinkLengths, MissKind, RobotSource, WriteOptions,
};
use bimanual::robot::DualArm;

/// The seven robots of example-robot-data (with their SRDF, if shipped), YuMi and the dual
/// Panda, as TOMLs naming only base and tips, written into `dir`.
fn robots(dir: &Path) -> Option<Vec<(String, PathBuf)>> {
    let erd = common::shared_data("urdf/example_robot_data")?;
    let mut out = Vec::new();
    for name in ["baxter", "centauro", "g1", "pr2", "romeo", "talos", "tiago_dual"] {
        let folder = erd.join(name);
        let shipped = std::fs::read_to_string(folder.join(format!("{name}.toml"))).unwrap();
        // The URDF path made absolute (the TOML is written elsewhere); nothing else changed.
        let mut toml = shipped.replace("urdf = \"", &format!("urdf = \"{}/", folder.display()));
        let srdf = std::fs::read_dir(&folder)
            .unwrap()
            .filter_map(Result::ok)
            .map(|e| e.path())
            .find(|p| p.extension().is_some_and(|e| e == "srdf"));
        if let Some(srdf) = srdf {
            toml.push_str(&format!("\n[collision]\nsrdf = {:?}\n", srdf));
        }
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, toml).unwrap();
        out.push((name.to_string(), path));
    }
    out.extend(common::base_tips_robots(dir)?);
    Some(out)
}

/// The box held at every written sample of `out`'s trajectory.csv (by [`box_from_files`]): the
/// tips 0.33 m ± h (0.01) apart and the grip's rotation within 1e-3 rad of the first sample's.
fn box_held(out: &Path, robot: &DualArm) {
    let ((lo, hi), turn) = common::box_from_files(out, robot);
    assert!(lo >= 0.32 && hi <= 0.34, "tips {lo}–{hi} m apart");
    assert!(turn <= 1e-3, "the box turned {turn} rad");
}

#[test]
fn the_box_lift_holds_on_nine_real_robots_with_no_tuning() {
    let dir = tempfile::tempdir().unwrap();
    let Some(robots) = robots(dir.path()) else {
        return;
    };
    let mut missed = Vec::new();
    let count = robots.len();
    for (name, toml) in robots {
        let job = Job {
            robot: RobotSource::File(toml),
            ..Job::default()
        };
        let r = run(&job).unwrap_or_else(|e| panic!("{name}: {e}"));
        let out = dir.path().join(&name);
        write_outputs(&out, &r, &WriteOptions { plots: false }).unwrap();
        let rb = &r.report.robot;
        // The inferred palm axes let the palms face each other near the rest posture without
        // turning a wrist by more than 90°: at rest (FK here), each axis points at most 90°
        // from the other tip (all nine robots have such a pair).
        let p = rb.placement_search.as_ref().expect("placement searched");
        assert!(p.tool_axis_inferred, "{name}");
        let rest = r.robot.rest_posture();
        let nl = r.robot.left.chain.dof();
        let mut st = [r.robot.left.chain.state(), r.robot.right.chain.state()];
        r.robot.left.chain.forward(&rest[..nl], &mut st[0]).unwrap();
        r.robot.right.chain.forward(&rest[nl..], &mut st[1]).unwrap();
        let towards = st[1].tip_position() - st[0].tip_position();
        for (s, axis, to) in [(0, p.tool_axis.left, towards), (1, p.tool_axis.right, -towards)] {
            let a = st[s].tip_pose().rotation * bimanual::Vector3::from(axis);
            let angle = a.angle(&to).to_degrees();
            // At most 90° (1e-6°: rounding; rest frames often sit square to the tips' line).
            assert!(
                angle <= 90.0 + 1e-6,
                "{name}: tool axis {axis:?} of arm {s} is {angle:.0}° from facing at rest"
            );
            eprintln!("{name} arm {s}: tool axis {axis:?} {angle:.0}° from facing at rest");
        }
        if !rb.verdict.ok {
            // An honest miss: it names what was missed and what could help.
            let m = &rb.verdict.misses[0];
            assert!(!m.message.is_empty() && !m.hint.is_empty(), "{name}: {m:?}");
            missed.push(format!("{name}: {}", m.message));
            continue;
        }
        let w = common::check_written(&out, &r.robot);
        assert!((w.rate - 100.0).abs() < 1e-6, "{name}: {} Hz", w.rate);
        // The box width 0.33 m within its margin 0.01 m at every written sample, and the box's
        // relative rotation within 1e-3 rad (the tolerances), from the files.
        let ((lo, hi), turn) = common::box_from_files(&out, &r.robot);
        assert!(lo >= 0.32 && hi <= 0.34, "{name}: tips {lo}–{hi} m apart");
        assert!(turn < 1e-3, "{name}: the box turned {turn} rad");
        // The report's figures of the written samples are those of the file (the CSV prints
        // every digit: 1e-12).
        let wr = &rb.trajectory.written;
        assert!(
            (wr.tip_distance_min - lo).abs() < 1e-12 && (wr.tip_distance_max - hi).abs() < 1e-12,
            "{name}: {wr:?}"
        );
        assert!(
            (wr.relative_rotation_max - turn).abs() < 1e-9,
            "{name}: {wr:?} against {turn}"
        );
        // Tip RMS ≤ 5 mm (the tip targets are not written: the report's figure).
        for side in bimanual::arms::Side::BOTH {
            assert!(rb.ee_position_error[side].rms <= 5e-3, "{name} {side:?}");
        }
        // Faithful: the hands where the human's are relative to the shoulders, in arm lengths
        // (the bounds; tests/fidelity.rs recomputes these figures from the files).
        let f = rb
            .fidelity
            .as_ref()
            .expect("a retargeting run has fidelity figures");
        assert!(
            f.height_error <= 0.2 && f.reach_error <= 0.2 && (0.6..=1.6).contains(&f.travel_ratio),
            "{name}: {f:?}"
        );
        // The search stayed within its budget (1 s in release; debug builds are ~5× slower).
        assert!(p.seconds < 10.0, "{name}: placement took {} s", p.seconds);
    }
    // Centauro reaches its box lift at the body-relative mapping exactly (height and reach
    // error 0), but the written box turns by up to 0.0019 rad between its tracked postures:
    // the grip's projection there would break an acceleration limit. At most that one.
    assert!(
        missed.len() <= 1,
        "{} of {count} missed: {missed:#?}",
        missed.len()
    );
}

/// A job on one recording without a box, link lengths from the recording.
fn gesture(robot: RobotSource, demo: PathBuf) -> Job {
    Job {
        demos: vec![demo],
        robot,
        human: HumanSettings {
            box_width: None,
            links: LinkLengths::Auto,
            ..HumanSettings::default()
        },
        ..Job::default()
    }
}

#[test]
fn msrc12_gestures_are_tracked_on_nine_real_robots() {
    let dir = tempfile::tempdir().unwrap();
    let (Some(robots), Some(msrc)) = (robots(dir.path()), common::shared_data("kinect/msrc12_kinect1"))
    else {
        return;
    };
    let mut missed = Vec::new();
    for (name, toml) in &robots {
        for p in ["p06", "p19", "p21", "p22"] {
            let job = gesture(
                RobotSource::File(toml.clone()),
                msrc.join(format!("P1_1_1_{p}.csv")),
            );
            let r = run(&job).unwrap_or_else(|e| panic!("{name} {p}: {e}"));
            let out = dir.path().join(format!("{name}-{p}"));
            write_outputs(&out, &r, &WriteOptions { plots: false }).unwrap();
            common::check_written(&out, &r.robot);
            let v = &r.report.robot.verdict;
            if !v.ok {
                // A miss must say why.
                assert!(!v.misses[0].message.is_empty() && !v.misses[0].hint.is_empty());
                missed.push(format!("{name} {p}: {}", v.misses[0].message));
            }
        }
    }
    // The issue allows at most 2 of the 36 cases to miss (with their reason).
    assert!(missed.len() <= 2, "{} of 36 missed: {missed:#?}", missed.len());
}

#[test]
fn other_real_recordings_are_tracked_or_say_the_true_reason() {
    let dir = tempfile::tempdir().unwrap();
    let Some(kinect) = common::shared_data("kinect") else {
        return;
    };
    let mut files: Vec<PathBuf> = ["A001", "A002", "A003", "A004", "A005"]
        .iter()
        .map(|a| kinect.join(format!("ntu_rgbd_kinect2/S001C001P001R001{a}.skeleton")))
        .collect();
    files.push(kinect.join("pku_mmd_kinect2/A10N08-L.txt"));
    files.push(kinect.join("msr_daily_activity3d_kinect1/a03_s01_e01_skeleton.txt"));
    let robots = [
        RobotSource::default(),
        RobotSource::File(common::root().join("robots/dual_panda.toml")),
    ];
    let mut others = Vec::new();
    let mut approach_collisions = Vec::new();
    for robot in robots {
        for f in &files {
            let r =
                run(&gesture(robot.clone(), f.clone())).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            let out = dir.path().join("o");
            write_outputs(&out, &r, &WriteOptions { plots: false }).unwrap();
            common::check_written(&out, &r.robot);
            let rb = &r.report.robot;
            if rb.verdict.ok {
                assert_eq!(rb.unreachable_steps, 0);
                continue;
            }
            // NTU A002 ("eat meal"), A003 ("brush teeth"), A004 ("brush hair") and PKU-MMD's
            // sequence bring the hands together in front of the face or body: with the
            // body-relative mapping the robot's hands go there too, the arms are held at the
            // safety distance, and the verdict says so rather than "out of reach".
            let m = &rb.verdict.misses[0];
            let name = f.file_name().unwrap().to_string_lossy();
            if m.kind == MissKind::TrajectoryCheck && m.message.contains("collide on the way from the rest") {
                // KNOWN (issue 21, session 8): NTU A003 on the Panda pair, now placed by the
                // search (its TOML no longer fixes the placement), starts with the hands
                // together in front of the face; the approach from the rest posture, a joint
                // line or one arm after the other, is not planned around the other arm, and
                // the verdict says it collides. At most one such case.
                approach_collisions.push(format!("{name} on {}", rb.name));
                continue;
            }
            assert_eq!(m.kind, MissKind::Unreachable, "{}: {m:?}", f.display());
            if m.message.contains("safety distance") {
                eprintln!("{name} on {}: {}", rb.name, m.message);
            } else {
                // KNOWN (issue 21, session 7): NTU A005 on the anthropomorphic pair leaves 5 of
                // 177 steps up to 18 mm short at the body-relative mapping. At most one such
                // case, and it must say what helps.
                assert!(!m.hint.is_empty(), "{name}: {m:?}");
                others.push(format!("{name} on {}: {}", rb.name, m.message));
            }
        }
    }
    assert!(others.len() <= 1, "{others:#?}");
    assert!(approach_collisions.len() <= 1, "{approach_collisions:#?}");
}

#[test]
fn every_shared_urdf_loads_and_srdf_robots_check_clean() {
    let dir = tempfile::tempdir().unwrap();
    let Some(robots) = robots(dir.path()) else {
        return;
    };
    for (name, toml) in &robots {
        let robot = DualArm::from_config_file(toml).unwrap_or_else(|e| panic!("{name}: {e}"));
        let has_srdf = !robot.config.collision.srdf_pairs.is_empty();
        let report = bimanual::robot::check_dual_arm(&robot, 20, 1).unwrap();
        if has_srdf {
            assert!(report.ok, "{name}: {:?}", report.rest_collisions);
        }
    }
    // `check --robot` through the binary, for one of them: exit 0.
    let baxter = dir.path().join("baxter.toml");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_bimanual"))
        .args(["check", "--robot", baxter.to_str().unwrap(), "--samples", "20"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
}

#[test]
fn the_elbow_is_found_by_geometry() {
    // PR2's middle joint's child is its upper-arm roll link, 0.10 m from the shoulder; the
    // link that best splits shoulder–tip is the elbow flex link (0.40 m along the upper arm).
    let dir = tempfile::tempdir().unwrap();
    let Some(robots) = robots(dir.path()) else {
        return;
    };
    let pr2 = &robots.iter().find(|(n, _)| n == "pr2").unwrap().1;
    let robot = DualArm::from_config_file(pr2).unwrap();
    assert_eq!(robot.elbow_link(bimanual::arms::Side::Left), "l_elbow_flex_link");
    assert_eq!(robot.elbow_link(bimanual::arms::Side::Right), "r_elbow_flex_link");
}

/// A single synthetic recording (`demo --count 10 --seed <seed>`, number `index` from 0) on
/// one robot of example-robot-data with its shipped base-and-tips TOML, through the binary:
/// the TOML, the output folder and the command's output (`None` without `../shared`).
fn single_recording(
    dir: &Path,
    name: &str,
    seed: u64,
    index: usize,
) -> Option<(PathBuf, PathBuf, std::process::Output)> {
    single_recording_with(dir, name, seed, index, "")
}

/// [`single_recording`] with `extra` appended to the TOML.
fn single_recording_with(
    dir: &Path,
    name: &str,
    seed: u64,
    index: usize,
    extra: &str,
) -> Option<(PathBuf, PathBuf, std::process::Output)> {
    let folder = common::shared_data("urdf/example_robot_data")?.join(name);
    let shipped = std::fs::read_to_string(folder.join(format!("{name}.toml"))).unwrap();
    let toml = dir.join(format!("{name}.toml"));
    std::fs::write(
        &toml,
        shipped.replace("urdf = \"", &format!("urdf = \"{}/", folder.display())) + extra,
    )
    .unwrap();
    let demo = common::synthetic_demos(dir, seed).swap_remove(index);
    let out = dir.join("out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_bimanual"))
        .args(["retarget", "--robot"])
        .arg(&toml)
        .arg("--demos")
        .arg(&demo)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    Some((toml, out, o))
}

#[test]
fn palm_axes_that_miss_as_run_give_way_to_a_pair_that_faces() {
    // Romeo (base and tips only) on one synthetic recording (`demo --count 10 --seed 1`, the
    // second): the palm axes ranked best at the mapping (±z, mirror images) missed as run at
    // every placement the search tried (8 steps out of reach, 6 with the box relaxed: exit 3).
    // The search is now made again with the other candidate pairs; with ±y it holds. Checked
    // from the files: exit 0, the box held (width ±h, rotation ≤ 1e-3 rad by FK) and the palms
    // facing — each tip's tool axis (report.json's, turned by the FK of trajectory.csv) within
    // 0.5 rad of the direction to the other tip on average.
    let dir = tempfile::tempdir().unwrap();
    let Some((toml, out, o)) = single_recording(dir.path(), "romeo", 1, 1) else {
        return;
    };
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let robot = DualArm::from_config_file(&toml).unwrap();
    box_held(&out, &robot);
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    for (i, mean) in palms_off_facing(&out, &robot, &report).iter().enumerate() {
        assert!(
            *mean < 0.5,
            "arm {i}: the palm is {mean} rad off facing on average"
        );
    }
}

/// report.json's tool axes (tip frames), left and right.
fn tool_axes(report: &serde_json::Value) -> [bimanual::Vector3; 2] {
    let axis = |side: &str| {
        let a = &report["robot"]["placement_search"]["tool_axis"][side];
        bimanual::Vector3::new(
            a[0].as_f64().unwrap(),
            a[1].as_f64().unwrap(),
            a[2].as_f64().unwrap(),
        )
    };
    [axis("left"), axis("right")]
}

/// Per arm, the mean angle (rad) over trajectory.csv's samples between the tip's tool axis
/// (report.json's, turned by FK) and the direction to the other tip.
fn palms_off_facing(out: &Path, robot: &DualArm, report: &serde_json::Value) -> [f64; 2] {
    let axes = tool_axes(report);
    let (_, rows) = common::csv_rows(&out.join("trajectory.csv"));
    let nl = robot.left.chain.dof();
    let mut st = [robot.left.chain.state(), robot.right.chain.state()];
    let mut off = [0.0; 2];
    for row in &rows {
        robot.left.chain.forward(&row[1..1 + nl], &mut st[0]).unwrap();
        robot.right.chain.forward(&row[1 + nl..], &mut st[1]).unwrap();
        let tips = [st[0].tip_position(), st[1].tip_position()];
        for i in 0..2 {
            let palm = st[i].tip_pose().rotation * axes[i];
            off[i] += palm.angle(&(tips[1 - i] - tips[i]));
        }
    }
    off.map(|total| total / rows.len() as f64)
}

#[test]
fn palms_that_cannot_follow_the_box_give_way_to_a_grip_with_one_wrist_turned() {
    // Romeo (base and tips only) on one synthetic recording (`demo --count 10 --seed 3`, the
    // last): the box turns about the vertical as it rises, and no mirrored pair of palm axes
    // (its palms, +y/+y, the only pair facing at rest) holds it at any placement, turn or
    // slower clock (113 steps out of reach, exit 3). A pair that is not a mirror image — the
    // hands' edges, one wrist turned by about π from rest — is now the last resort. Checked
    // from the files: exit 0 with stderr's warning; report.json's grip `one_wrist_turned`,
    // and its axes, by FK of the rest posture here, with exactly one of the two within 90° of
    // the other tip (a mirrored pair has both); the palms facing over the written trajectory
    // (mean within 0.5 rad: the facing is a cost, given way at some steps), every tracked
    // target reached and the box held (width ±h, rotation ≤ 1e-3 rad).
    let dir = tempfile::tempdir().unwrap();
    let Some((toml, out, o)) = single_recording(dir.path(), "romeo", 3, 9) else {
        return;
    };
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{stderr}");
    assert!(stderr.contains("one wrist turned from rest"), "{stderr}");
    let robot = DualArm::from_config_file(&toml).unwrap();
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let p = &report["robot"]["placement_search"];
    assert_eq!(p["grip"], "one_wrist_turned", "{p}");
    let rest = robot.rest_posture();
    let nl = robot.left.chain.dof();
    let mut st = [robot.left.chain.state(), robot.right.chain.state()];
    robot.left.chain.forward(&rest[..nl], &mut st[0]).unwrap();
    robot.right.chain.forward(&rest[nl..], &mut st[1]).unwrap();
    let towards = st[1].tip_position() - st[0].tip_position();
    let axes = tool_axes(&report);
    let facing = [
        (st[0].tip_pose().rotation * axes[0]).dot(&towards) > 0.0,
        (st[1].tip_pose().rotation * axes[1]).dot(&-towards) > 0.0,
    ];
    assert_ne!(facing[0], facing[1], "{axes:?}: facing at rest {facing:?}");
    for (i, mean) in palms_off_facing(&out, &robot, &report).iter().enumerate() {
        assert!(
            *mean < 0.5,
            "arm {i}: the palm is {mean} rad off facing on average"
        );
    }
    reached_and_held(&out, &robot);
}

#[test]
fn palm_axes_that_lag_past_any_slower_clock_are_chosen_again() {
    // TIAGo++ (base and tips only) on one synthetic recording (`demo --count 10 --seed 3`,
    // the first): the pair ranked best at the mapping (−x/−x) misses as run only where a
    // velocity window binds, so it was kept for the slower clock to mend; slowed ×1.25 to
    // ×1.95, 142 steps stayed out of reach (exit 3). The axes are now chosen again with those
    // lagging steps counted against them. Checked from the files: exit 0, report.json's
    // `first_choice` names other tool axes than the chosen ones, every tracked step's target
    // (tracking.csv) within 10 mm of the tip by FK of trajectory.csv at the step's written
    // time (+ 2 mm: linear interpolation between written samples, as in tests/fidelity.rs),
    // and the box held (width ±h, rotation ≤ 1e-3 rad).
    let dir = tempfile::tempdir().unwrap();
    let Some((toml, out, o)) = single_recording(dir.path(), "tiago_dual", 3, 0) else {
        return;
    };
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("chosen again"), "{stdout}");
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let p = &report["robot"]["placement_search"];
    assert!(p["first_choice"].is_object(), "{p}");
    assert_ne!(p["first_choice"]["tool_axis"], p["tool_axis"], "{p}");
    reached_and_held(&out, &DualArm::from_config_file(&toml).unwrap());
}

/// Every tracked step's target (tracking.csv) within 10 mm of the tip by FK of trajectory.csv
/// at the step's written time (+ 2 mm: linear interpolation between written samples, as in
/// tests/fidelity.rs), and the box held at every written sample (width ±h of 0.33 m, rotation
/// ≤ 1e-3 rad).
fn reached_and_held(out: &Path, robot: &DualArm) {
    let (_, traj) = common::csv_rows(&out.join("trajectory.csv"));
    let (header, steps) = common::csv_rows(&out.join("tracking.csv"));
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let nl = robot.left.chain.dof();
    let mut st = [robot.left.chain.state(), robot.right.chain.state()];
    let mut worst: f64 = 0.0;
    for s in &steps {
        let q = common::posture_at(&traj, s[col("written_time")]);
        robot.left.chain.forward(&q[..nl], &mut st[0]).unwrap();
        robot.right.chain.forward(&q[nl..], &mut st[1]).unwrap();
        for (i, side) in ["left", "right"].iter().enumerate() {
            let target = bimanual::Vector3::new(
                s[col(&format!("target_{side}_x"))],
                s[col(&format!("target_{side}_y"))],
                s[col(&format!("target_{side}_z"))],
            );
            worst = worst.max((st[i].tip_position() - target).norm());
        }
    }
    assert!(worst < 0.012, "a tip is {worst} m from its target");
    box_held(out, robot);
}

#[test]
fn a_grip_lost_between_tracked_postures_is_tracked_again_at_twice_the_rate() {
    // Centauro (base and tips only) on one synthetic recording (`demo --count 10 --seed 1`,
    // the last), placed where the search used to place it (×0.8 of the mapping, 4.9 cm
    // forward, 14.7 cm up; the search now keeps the mapping itself, where the grip holds at
    // 100 Hz): tracked at 100 Hz, the box is held at every tracked posture, but between
    // them the written box turned by up to 0.0017 rad (allowed 1e-3): exit 3. Tracked again at
    // 200 Hz and written at 100 Hz, it holds. Checked from the files: exit 0, trajectory.csv
    // at 100 Hz, tracking.csv with a row per posture tracked at 200 Hz (its times 5 ms
    // apart), and the box at every written sample by the crate's FK: width within ±h of 0.33 m,
    // rotation from the first sample's within 1e-3 rad.
    let dir = tempfile::tempdir().unwrap();
    let placed = "\n[retarget]\nreach = 0.8\noffset = [0.048903540988338524, 0.0, 0.14671062296501558]\n";
    let Some((toml, out, o)) = single_recording_with(dir.path(), "centauro", 1, 9, placed) else {
        return;
    };
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let (_, written) = common::csv_rows(&out.join("trajectory.csv"));
    assert!((written[1][0] - written[0][0] - 0.01).abs() < 1e-9);
    let (header, steps) = common::csv_rows(&out.join("tracking.csv"));
    let time = header.iter().position(|h| h == "time").unwrap();
    assert!(
        (steps[2][time] - steps[1][time] - 0.005).abs() < 1e-6,
        "{}",
        steps[2][time] - steps[1][time]
    );
    let robot = DualArm::from_config_file(&toml).unwrap();
    box_held(&out, &robot);
}

#[test]
fn a_miss_reports_the_choice_that_left_the_fewest_steps_out_of_reach() {
    // NTU RGB+D A001 ("drink water": a hand to the mouth) on the bundled robot, no box: the
    // first choice's run leaves 256 steps out of reach even at a slower clock, and no second
    // choice holds; the miss written was the first's. It is now the second choice that left
    // the fewest steps out of reach (the motion turned by +0.30 rad: 108). Checked from the
    // files: exit 3; report.json's `first_choice` names the run given up and its count; the
    // steps whose target (tracking.csv) is more than 12 mm from the tip by FK of
    // trajectory.csv at the step's written time (10 mm, + 2 mm for the linear interpolation
    // between written samples) are fewer than that count.
    let Some(kinect) = common::shared_data("kinect") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_bimanual"))
        .args(["retarget", "--box-width", "none", "--demos"])
        .arg(kinect.join("ntu_rgbd_kinect2/S001C001P001R001A001.skeleton"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let first = &report["robot"]["placement_search"]["first_choice"];
    let given_up = first["unreachable_steps"]
        .as_u64()
        .expect("a first choice given up") as usize;
    let robot = DualArm::from_config_file(common::root().join("robots/dual_anthro.toml")).unwrap();
    let (_, traj) = common::csv_rows(&out.join("trajectory.csv"));
    let (header, steps) = common::csv_rows(&out.join("tracking.csv"));
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let nl = robot.left.chain.dof();
    let mut st = [robot.left.chain.state(), robot.right.chain.state()];
    let mut off = 0;
    for s in &steps {
        let q = common::posture_at(&traj, s[col("written_time")]);
        robot.left.chain.forward(&q[..nl], &mut st[0]).unwrap();
        robot.right.chain.forward(&q[nl..], &mut st[1]).unwrap();
        let far = ["left", "right"].iter().enumerate().any(|(i, side)| {
            let target = bimanual::Vector3::new(
                s[col(&format!("target_{side}_x"))],
                s[col(&format!("target_{side}_y"))],
                s[col(&format!("target_{side}_z"))],
            );
            (st[i].tip_position() - target).norm() > 0.012
        });
        off += usize::from(far);
    }
    assert!(off > 0, "a miss with every step within 12 mm");
    assert!(
        off < given_up,
        "{off} steps off in the files, the first choice left {given_up}"
    );
}

#[test]
fn a_motion_out_of_reach_at_the_humans_heading_is_turned_about_the_vertical() {
    // Baxter (base and tips only) on one synthetic recording (`demo --count 10 --seed 3`, the
    // sixth): at the human's heading the first choice leaves 12 steps out of reach at any
    // clock. The first second choice that held (the palm axes chosen again with the lag
    // counted: ×0.45 of the mapping, palms down) was written, its wrists spinning at their
    // velocity limits: the trajectory lasted 6.93 times the 3.9 s demonstration. A held second
    // choice lasting more than twice the demonstration no longer ends the search, and the one
    // most like the demonstration is kept: the motion turned about the vertical, at ×1.77.
    // (Romeo with the third recording, which tested the turns before, now keeps a grip with
    // one wrist turned, its rank 0.44 against the turns' 0.63–0.76 at ×2.27–2.46.) Checked
    // from the files: exit 0; trajectory.csv lasts at most twice the recording (its frame
    // count at the Kinect's 30 Hz); report.json names the choice passed over, its yaw is one of
    // the turns tried and its first choice's 0; the placed human in tracking.csv is turned by
    // that yaw (the line from its right shoulder to its left, seen from above, is the robot's
    // +y turned by the yaw: the body-relative mapping puts the human's lateral axis on the
    // root's +y); the targets reached and the box held (FK of trajectory.csv).
    let dir = tempfile::tempdir().unwrap();
    let Some((toml, out, o)) = single_recording(dir.path(), "baxter", 3, 5) else {
        return;
    };
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let demo = common::synthetic_demos(&dir.path().join("again"), 3).swap_remove(5);
    let frames: f64 = std::fs::read_to_string(&demo)
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    let demo_duration = (frames - 1.0) / 30.0;
    let (_, traj) = common::csv_rows(&out.join("trajectory.csv"));
    let duration = traj[traj.len() - 1][0] - traj[0][0];
    assert!(
        duration <= 2.0 * demo_duration,
        "the trajectory lasts {duration} s for a {demo_duration} s demonstration"
    );
    let report = common::report(&out);
    let p = &report["robot"]["placement_search"];
    let why = p["why"].to_string();
    assert!(why.contains("passed over: scale ×0.450"), "{why}");
    let yaw = p["yaw"].as_f64().unwrap();
    assert!([0.15, -0.15, 0.3, -0.3].contains(&yaw), "{p}");
    assert_eq!(p["first_choice"]["yaw"].as_f64(), Some(0.0), "{p}");
    let (header, steps) = common::csv_rows(&out.join("tracking.csv"));
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    for s in &steps {
        let d = |axis: &str| {
            s[col(&format!("human_left_shoulder_{axis}"))] - s[col(&format!("human_right_shoulder_{axis}"))]
        };
        // atan2(−x, y): the angle from +y, counter-clockwise seen from above; rounding of the
        // placed points only (1e-9 rad).
        let heading = (-d("x")).atan2(d("y"));
        assert!(
            (heading - yaw).abs() < 1e-9,
            "placed shoulders at {heading} rad, yaw {yaw}"
        );
    }
    reached_and_held(&out, &DualArm::from_config_file(&toml).unwrap());
}
