//! Malformed input never panics, hangs or aborts: the reproducers of issue 11 that the loaders
//! and settings now refuse. Each runs the binary with a time limit and checks the exit status
//! (2: bad input, with a message naming what was wrong; never 101, a panic) and that nothing
//! was written.

mod common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Runs `bimanual args...` in `cwd`, killed after 30 s (a hang fails the test); returns the
/// exit code and what it printed (stderr, then stdout).
fn bimanual(cwd: &Path, args: &[&str]) -> (Option<i32>, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_bimanual"))
        .current_dir(cwd)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let (mut err, mut out) = (String::new(), String::new());
            use std::io::Read;
            child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
            child.stdout.take().unwrap().read_to_string(&mut out).unwrap();
            return (status.code(), err + &out);
        }
        if start.elapsed() > Duration::from_secs(30) {
            let _ = child.kill();
            panic!("bimanual {args:?} did not finish within 30 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A two-link URDF whose second joint carries `limit` and whose links carry `collision`.
fn urdf(limit: &str, collision: &str) -> String {
    format!(
        "<robot name='r'><link name='base'><collision><geometry><box size='0.1 0.1 0.1'/></geometry></collision></link>\
         <link name='a'/><link name='b'>{collision}</link>\
         <joint name='j1' type='revolute'><parent link='base'/><child link='a'/><axis xyz='0 0 1'/>\
           <limit lower='-1' upper='1' effort='1' velocity='1'/></joint>\
         <joint name='j2' type='revolute'><parent link='a'/><child link='b'/><origin xyz='0.5 0 0'/><axis xyz='0 0 1'/>\
           {limit}</joint></robot>"
    )
}

#[test]
fn bad_joint_limits_are_refused_with_the_joint_name() {
    let dir = tempfile::tempdir().unwrap();
    for (limit, what) in [
        (
            "<limit lower='1' upper='-1' effort='1' velocity='1'/>",
            "above its upper limit",
        ),
        (
            "<limit lower='nan' upper='1' effort='1' velocity='1'/>",
            "NaN limit",
        ),
    ] {
        std::fs::write(dir.path().join("r.urdf"), urdf(limit, "")).unwrap();
        let (code, err) = bimanual(dir.path(), &["check", "--urdf", "r.urdf"]);
        assert_eq!(code, Some(2), "{limit}: {err}");
        assert!(err.contains("`j2`") && err.contains(what), "{err}");
    }
    // Limits of ±1e308 (and ±inf) are "no limit": a warning, and the check runs to the end.
    for (lo, hi) in [("-1e308", "1e308"), ("-inf", "inf")] {
        let limit = format!("<limit lower='{lo}' upper='{hi}' effort='1' velocity='1'/>");
        std::fs::write(dir.path().join("r.urdf"), urdf(&limit, "")).unwrap();
        let (code, err) = bimanual(dir.path(), &["check", "--urdf", "r.urdf"]);
        assert!(matches!(code, Some(0 | 1)), "{lo}: {code:?} {err}");
        assert!(err.contains("treated as unlimited"), "{err}");
    }
}

#[test]
fn a_huge_collision_box_is_skipped_not_a_panic_in_parry() {
    let dir = tempfile::tempdir().unwrap();
    let huge = "<collision><geometry><box size='1e200 1e200 1e200'/></geometry></collision>";
    std::fs::write(
        dir.path().join("r.urdf"),
        urdf("<limit lower='-1' upper='1' effort='1' velocity='1'/>", huge),
    )
    .unwrap();
    let (code, err) = bimanual(dir.path(), &["check", "--urdf", "r.urdf"]);
    assert!(matches!(code, Some(0 | 1)), "{code:?} {err}");
    assert!(err.contains("implausible collision geometry"), "{err}");
}

#[test]
fn a_nan_mimic_factor_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let text = urdf(
        "<limit lower='-1' upper='1' effort='1' velocity='1'/><mimic joint='j1' multiplier='nan'/>",
        "",
    );
    std::fs::write(dir.path().join("r.urdf"), text).unwrap();
    std::fs::write(dir.path().join("q.json"), "[{\"j1\": 0.1}]").unwrap();
    let (code, err) = bimanual(
        dir.path(),
        &["fk", "--urdf", "r.urdf", "--tip", "b", "--joints", "q.json"],
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("mimic multiplier"), "{err}");
}

#[test]
fn counts_read_from_a_recording_never_size_an_allocation() {
    let dir = tempfile::tempdir().unwrap();
    for (name, text) in [
        ("max.skeleton", "18446744073709551615\n"),
        ("frames.skeleton", "4294967296\n1\n"),
        ("msr.txt", "4294967296 20\n"),
    ] {
        std::fs::write(dir.path().join(name), text).unwrap();
        let out = dir.path().join(format!("out-{name}"));
        let (code, err) = bimanual(
            dir.path(),
            &["correct", "--demos", name, "--out", out.to_str().unwrap()],
        );
        assert_eq!(code, Some(2), "{name}: {err}");
        assert!(err.contains(name), "{name}: {err}");
        assert!(!out.exists(), "{name}: output written");
    }
}

/// Found by the fuzz harness at scale (`FUZZ_SCALE=300`): a skill file whose DMP lasts
/// 4.021e200 s made its rollout ask for more memory than there is (an abort, or the OOM
/// killer); one of 2³² basis functions did the same while it was read. Now the file is refused on reading, naming the duration, and a DMP rollout of more
/// samples than it can hold is an error, not an allocation.
#[test]
fn a_skill_lasting_forever_or_of_endless_bases_is_refused_not_an_allocation() {
    let dir = tempfile::tempdir().unwrap();
    let skill = dir.path().join("skill.json");
    let (code, err) = bimanual(dir.path(), &["learn", "--out", skill.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    let learned: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&skill).unwrap()).unwrap();
    // A DMP of 4.021e200 s, and one of 2³² basis functions (found the same way: 32 GB asked
    // for while reading it): refused naming the value.
    let forever = dir.path().join("forever.json");
    let out = dir.path().join("out");
    for (key, value, needle) in [
        ("tau", serde_json::json!(4.021e200), "3600"),
        ("n_basis", serde_json::json!(4294967296u64), "10,000"),
    ] {
        let mut damaged = learned.clone();
        if key == "tau" {
            damaged["dmp"]["tau"] = value;
        } else {
            damaged["dmp"]["settings"]["n_basis"] = value;
        }
        std::fs::write(&forever, serde_json::to_string(&damaged).unwrap()).unwrap();
        let (code, err) = bimanual(
            dir.path(),
            &[
                "generate",
                "--skill",
                "forever.json",
                "--out",
                out.to_str().unwrap(),
            ],
        );
        assert_eq!(code, Some(2), "{key}: {err}");
        assert!(err.contains(key) && err.contains(needle), "{key}: {err}");
        assert!(!out.exists(), "{key}: output written");
    }
    // The DMP itself: a rollout of an hour at 1 µs steps (3.6e9 samples) is refused.
    let (times, positions) = ([0.0, 0.01, 0.02, 0.03], [0.0, 0.5, 1.0, 1.0]);
    let demo = bimanual::dmp::Demo {
        times: &times,
        positions: &positions,
        weights: None,
    };
    let dmp = bimanual::dmp::Dmp::learn(&[demo], 1, bimanual::dmp::DmpSettings::default()).unwrap();
    let plan = bimanual::dmp::Rollout {
        start: vec![0.0],
        goal: vec![1.0],
        tau: 3600.0,
        dt: 1e-6,
        duration: 3600.0,
    };
    let e = dmp.rollout(&plan).unwrap_err();
    assert!(e.to_string().contains("4,194,304"), "{e}");
}

#[test]
fn coordinates_no_kinect_measures_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let mut csv = String::from("time,joint,x,y,z\n");
    for k in 0..20 {
        for j in [
            "shoulder_left",
            "elbow_left",
            "wrist_left",
            "shoulder_right",
            "elbow_right",
            "wrist_right",
        ] {
            let x = if k == 7 && j == "wrist_left" {
                "1e200"
            } else {
                "0.1"
            };
            csv.push_str(&format!("{},{j},{x},{},2.0\n", k as f64 / 30.0, 0.01 * k as f64));
        }
    }
    std::fs::write(dir.path().join("far.csv"), csv).unwrap();
    let (code, err) = bimanual(dir.path(), &["retarget", "--demos", "far.csv", "--out", "o"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("frame 8") && err.contains("1e200"), "{err}");
    assert!(!dir.path().join("o").exists());
}

#[test]
fn bad_robot_settings_are_refused_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let base = common::bundled_toml("dual_anthro", "");
    for (edit, what) in [
        ("\n[retarget]\nreach = nan\n", "reach"),
        ("\n[retarget]\nscale = 0.0\n", "scale"),
        ("\n[retarget]\noffset = [1e30, 0.0, 0.0]\n", "offset"),
    ] {
        std::fs::write(dir.path().join("r.toml"), format!("{base}{edit}")).unwrap();
        let (code, err) = bimanual(dir.path(), &["retarget", "--robot", "r.toml", "--out", "o"]);
        assert_eq!(code, Some(2), "{edit}: {err}");
        assert!(err.contains(what), "{edit}: {err}");
        assert!(!dir.path().join("o").exists());
    }
    let zero_axis = base.replace("tool_axis = [0.0, -1.0, 0.0]", "tool_axis = [0.0, 0.0, 0.0]");
    std::fs::write(dir.path().join("r.toml"), zero_axis).unwrap();
    let (code, err) = bimanual(dir.path(), &["retarget", "--robot", "r.toml", "--out", "o"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("tool_axis"), "{err}");
}

#[test]
fn an_output_path_that_is_a_file_is_refused_and_nothing_is_left_beside_it() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("o"), "not a folder").unwrap();
    let (code, err) = bimanual(dir.path(), &["retarget", "--out", "o"]);
    assert_eq!(code, Some(2), "{err}");
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left.len(), 1, "{left:?}");
}

#[test]
fn deep_xml_and_collapsed_skeletons_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    // 30,000 nested elements inside a joint overflowed the stack (in urdf-rs, then in the
    // pre-pass's writer).
    let n = 30_000;
    let deep = format!(
        "<robot name='r'><link name='a'/><link name='b'/><joint name='j' type='fixed'><parent link='a'/><child link='b'/>{}{}</joint></robot>",
        "<x>".repeat(n),
        "</x>".repeat(n)
    );
    std::fs::write(dir.path().join("deep.urdf"), deep).unwrap();
    let (code, err) = bimanual(dir.path(), &["check", "--urdf", "deep.urdf"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("nested deeper"), "{err}");
    // Every joint at one point: the estimated link lengths are 0, which the correction refuses.
    let mut csv = String::from("time,joint,x,y,z\n");
    for k in 0..20 {
        for j in [
            "shoulder_left",
            "elbow_left",
            "wrist_left",
            "shoulder_right",
            "elbow_right",
            "wrist_right",
        ] {
            csv.push_str(&format!("{},{j},0.1,0.2,2.0\n", k as f64 / 30.0));
        }
    }
    std::fs::write(dir.path().join("point.csv"), csv).unwrap();
    let (code, err) = bimanual(
        dir.path(),
        &[
            "correct",
            "--demos",
            "point.csv",
            "--links",
            "auto",
            "--box-width",
            "none",
            "--out",
            "o",
        ],
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("length"), "{err}");
    assert!(!dir.path().join("o").exists());
}

/// A run killed (SIGKILL) at any moment leaves `--out` either absent or complete, never a
/// part of the files; the next run cleans the hidden staging folder the killed one left.
#[test]
fn a_run_killed_at_any_moment_leaves_no_partial_output() {
    let files = [
        "approach.csv",
        "approach.json",
        "links.png",
        "paths.png",
        "replay.html",
        "report.json",
        "robot.png",
        "skeleton_corrected.csv",
        "tracking.csv",
        "trajectory.csv",
        "trajectory.json",
        "trajectory_accelerations.csv",
        "trajectory_velocities.csv",
    ];
    let dir = tempfile::tempdir().unwrap();
    // How long an uninterrupted run takes here, so the kills spread over the whole of it.
    let start = Instant::now();
    let (code, err) = bimanual(dir.path(), &["retarget", "--out", "whole"]);
    assert_eq!(code, Some(0), "{err}");
    let whole = start.elapsed();
    let mut names: Vec<String> = std::fs::read_dir(dir.path().join("whole"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, files);
    let (mut absent, mut complete) = (0, 0);
    for i in 0..24u32 {
        let out = dir.path().join("o");
        let _ = std::fs::remove_dir_all(&out);
        let mut child = Command::new(env!("CARGO_BIN_EXE_bimanual"))
            .current_dir(dir.path())
            .args(["retarget", "--out", "o"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(whole.mul_f64(f64::from(i) / 16.0));
        let _ = child.kill();
        let _ = child.wait();
        if out.exists() {
            for f in files {
                let len = std::fs::metadata(out.join(f)).map(|m| m.len()).unwrap_or(0);
                assert!(
                    len > 0,
                    "kill {i}: {f} missing or empty in a partly written --out"
                );
            }
            complete += 1;
        } else {
            absent += 1;
        }
    }
    // Which moments fall inside the writing depends on the machine's load (other tests run
    // beside this one): the property is that no kill ever left a part, whatever the split.
    eprintln!("killed runs: {absent} left no folder, {complete} a complete one");
    assert!(absent > 0, "a kill at once must leave nothing");
    // The next run removes what the killed ones left beside `o`.
    let (code, err) = bimanual(dir.path(), &["retarget", "--out", "o"]);
    assert_eq!(code, Some(0), "{err}");
    let stale: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".partial-"))
        .collect();
    assert!(stale.is_empty(), "{stale:?}");
}
