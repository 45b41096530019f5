//! The two-loop correction on the bundled synthetic demonstrations and on real recordings:
//! link lengths (and the wrist distance) within ±h in 100 % of samples, recomputed from the
//! corrected paths; the plain DMP leaves the margin.

mod common;

use bimanual::arms::Link;
use bimanual::correction::Corrected;
use bimanual::pipeline::{human, HumanSettings, Job, LinkLengths};
use bimanual::skeleton::read_recording;
use bimanual::skeleton::synth::{box_lift_demos, bundled_recordings, to_ntu};

fn bundled() -> Vec<std::path::PathBuf> {
    (1..=10)
        .map(|i| common::root().join(format!("examples/data/synthetic_box_lift_{i:02}.skeleton")))
        .collect()
}

/// Each link (and, with a box, the wrist distance) with its target.
fn links(c: &Corrected) -> Vec<(Link, f64)> {
    let s = &c.settings;
    Link::ALL
        .into_iter()
        .filter_map(|l| match l {
            Link::UpperArm(side) => Some((l, s.upper_arm[side])),
            Link::Forearm(side) => Some((l, s.forearm[side])),
            Link::Wrists => s.box_width.map(|d| (l, d)),
        })
        .collect()
}

/// The distances along a link, sample by sample, computed here from the paths' positions.
fn lengths(paths: &bimanual::arms::Skeleton<bimanual::dmp::Trajectory>, l: Link) -> Vec<f64> {
    let [(sa, pa), (sb, pb)] = l.ends();
    let (a, b) = (&paths[sa][pa], &paths[sb][pb]);
    (0..a.len())
        .map(|k| {
            let (p, q) = (a.position(k), b.position(k));
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        })
        .collect()
}

fn all_within(c: &Corrected) {
    let h = c.settings.margin;
    for (l, target) in links(c) {
        for (k, d) in lengths(&c.corrected, l).iter().enumerate() {
            assert!(
                (d - target).abs() < h,
                "{} sample {k}: {d} vs {target} ± {h}",
                l.name()
            );
        }
    }
}

#[test]
fn bundled_files_are_what_the_generator_writes() {
    for (i, frames) in box_lift_demos(10, 1).iter().enumerate() {
        let text = std::fs::read_to_string(&bundled()[i]).expect("bundled demonstration");
        assert_eq!(
            text,
            to_ntu(frames, 1, i + 1),
            "file {} differs from `bimanual demo --seed 1`",
            i + 1
        );
        assert!(text.trim_end().ends_with("not a real Kinect recording"));
    }
}

#[test]
fn bundled_recordings_in_memory_equal_the_files() {
    // What an installed binary uses (generated, read back) is what examples/data holds.
    for (rec, path) in bundled_recordings().unwrap().iter().zip(bundled()) {
        let file = read_recording(&path, None, None).unwrap();
        assert_eq!(rec.times, file.times);
        assert_eq!(rec.frames, file.frames);
    }
}

#[test]
fn bundled_demonstrations_are_corrected_within_the_margin() {
    let h = human(&Job::default(), &mut |_| {}).unwrap();
    assert_eq!(h.demonstrations.len(), 10, "one lift per file");
    let c = &h.corrected;
    all_within(c);
    // The plain DMP leaves the margin on every link and on the wrist distance.
    for (l, target) in links(c) {
        let worst = lengths(&c.plain, l)
            .iter()
            .map(|d| (d - target).abs())
            .fold(0.0, f64::max);
        assert!(
            worst > c.settings.margin,
            "plain {} stays within {worst}",
            l.name()
        );
    }
}

#[test]
fn real_recordings_are_corrected_within_the_margin_of_their_estimated_lengths() {
    let mut files = Vec::new();
    if let Some(d) = common::shared_data("kinect/msrc12_kinect1") {
        files.extend(
            [
                "P1_1_1_p06.csv",
                "P1_1_1_p19.csv",
                "P1_1_1_p21.csv",
                "P1_1_1_p22.csv",
            ]
            .map(|f| d.join(f)),
        );
    }
    if let Some(d) = common::shared_data("kinect/ntu_rgbd_kinect2") {
        files.extend(
            ["A001", "A002", "A003", "A004", "A005"].map(|a| d.join(format!("S001C001P001R001{a}.skeleton"))),
        );
    }
    if let Some(p) = common::shared_data("kinect/pku_mmd_kinect2/A10N08-L.txt") {
        files.push(p);
    }
    if let Some(p) = common::shared_data("kinect/msr_daily_activity3d_kinect1/a03_s01_e01_skeleton.txt") {
        files.push(p);
    }
    for f in files {
        let job = Job {
            demos: vec![f.clone()],
            human: HumanSettings {
                box_width: None,
                links: LinkLengths::Auto,
                ..HumanSettings::default()
            },
            ..Job::default()
        };
        let h = human(&job, &mut |_| {}).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        // The lengths held are the recording's medians.
        let est = &h.estimated;
        assert_eq!(h.corrected.settings.upper_arm.left, est.upper_arm.left.unwrap());
        assert_eq!(h.corrected.settings.forearm.right, est.forearm.right.unwrap());
        all_within(&h.corrected);
    }
}

#[test]
fn correct_command_writes_the_report_and_rejects_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let run = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_bimanual"))
            .arg("correct")
            .args(args)
            .output()
            .unwrap()
    };
    let out = dir.path().join("c");
    let o = run(&["--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(r["human"]["margin"], 0.01);
    for link in [
        "left_upper_arm",
        "left_forearm",
        "right_upper_arm",
        "right_forearm",
    ] {
        for key in ["target", "raw", "plain", "constrained"] {
            assert!(!r["human"]["links"][link][key].is_null(), "{link}.{key}");
        }
    }
    assert_eq!(r["human"]["wrist_distance"]["target"], 0.33);
    // The written skeleton holds the links at 0.22 / 0.28 m and the wrists 0.33 m apart, ±h,
    // recomputed here from the file's columns.
    let csv = std::fs::read_to_string(out.join("skeleton_corrected.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        &header[..4],
        ["time", "shoulder_left_x", "shoulder_left_y", "shoulder_left_z"]
    );
    let col = |name: &str| header.iter().position(|h| *h == format!("{name}_x")).unwrap();
    let pairs = [
        ("shoulder_left", "elbow_left", 0.22),
        ("elbow_left", "wrist_left", 0.28),
        ("shoulder_right", "elbow_right", 0.22),
        ("elbow_right", "wrist_right", 0.28),
        ("wrist_left", "wrist_right", 0.33),
    ];
    let mut rows = 0;
    for line in lines {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        for (a, b, target) in pairs {
            let (i, j) = (col(a), col(b));
            let d = ((v[i] - v[j]).powi(2) + (v[i + 1] - v[j + 1]).powi(2) + (v[i + 2] - v[j + 2]).powi(2))
                .sqrt();
            assert!((d - target).abs() < 0.01, "{a}–{b}: {d}");
        }
        rows += 1;
    }
    assert_eq!(rows, 100);
    let out2 = dir.path().join("n");
    let o = run(&["--box-width", "none", "--out", out2.to_str().unwrap()]);
    assert!(o.status.success());
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out2.join("report.json")).unwrap()).unwrap();
    assert!(r["human"]["wrist_distance"].is_null());
    // Bad input: exit 2, a message, no output folder written.
    let (_d, bad) = common::temp_file("bad.skeleton", "3\n1\n");
    let out3 = dir.path().join("bad");
    let o = run(&["--demos", bad.to_str().unwrap(), "--out", out3.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("bad.skeleton"));
    assert!(!out3.exists());
    let o = run(&["--margin=-1", "--out", out3.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("margin"));
}
