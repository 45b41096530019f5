//! The two-loop correction on the bundled synthetic demonstrations and on real recordings:
//! link lengths (and the wrist distance) within ±h in 100 % of samples, recomputed from the
//! corrected paths; the plain DMP leaves the margin.

mod common;

use bimanual::correction::{correct, distances, Corrected, CorrectionSettings};
use bimanual::skeleton::prep::{
    complete_stretch, estimate_lengths, resample, segment_repetitions, ArmDemo, PrepSettings,
};
use bimanual::skeleton::synth::{box_lift_demos, to_ntu};
use bimanual::skeleton::{read_recording, Recording};

fn bundled() -> Vec<std::path::PathBuf> {
    (1..=10)
        .map(|i| common::root().join(format!("examples/data/synthetic_box_lift_{i:02}.skeleton")))
        .collect()
}

fn demos_of(recs: &[Recording]) -> Vec<ArmDemo> {
    let s = PrepSettings::default();
    recs.iter()
        .flat_map(|r| {
            let st = complete_stretch(r, &s);
            segment_repetitions(&st.times, &st.joints)
                .into_iter()
                .map(|(a, b)| resample(&st.times, &st.joints, &st.weights, a, b, s.samples))
                .collect::<Vec<_>>()
        })
        .collect()
}

/// (pair, target) for the four links and, with a box, the wrist distance.
fn links(c: &Corrected) -> Vec<((usize, usize), f64)> {
    let s = &c.settings;
    let mut v = vec![
        ((0, 1), s.upper_arm[0]),
        ((1, 2), s.forearm[0]),
        ((3, 4), s.upper_arm[1]),
        ((4, 5), s.forearm[1]),
    ];
    if let Some(d) = s.box_width {
        v.push(((2, 5), d));
    }
    v
}

fn all_within(c: &Corrected) {
    let h = c.settings.margin;
    for ((a, b), target) in links(c) {
        for (k, d) in distances(&c.corrected[a], &c.corrected[b]).iter().enumerate() {
            assert!(
                (d - target).abs() < h,
                "pair ({a}, {b}) sample {k}: {d} vs {target} ± {h}"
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
fn bundled_demonstrations_are_corrected_within_the_margin() {
    let recs: Vec<Recording> = bundled()
        .iter()
        .map(|p| read_recording(p, None, None).unwrap())
        .collect();
    let demos = demos_of(&recs);
    assert_eq!(demos.len(), 10, "one lift per file");
    let c = correct(&demos, &CorrectionSettings::default()).unwrap();
    all_within(&c);
    // The plain DMP leaves the margin on every link and on the wrist distance.
    for ((a, b), target) in links(&c) {
        let worst = distances(&c.plain[a], &c.plain[b])
            .iter()
            .map(|d| (d - target).abs())
            .fold(0.0, f64::max);
        assert!(
            worst > c.settings.margin,
            "plain pair ({a}, {b}) stays within {worst}"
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
        let rec = read_recording(&f, None, None).unwrap();
        let l = estimate_lengths(&[&rec]);
        let settings = CorrectionSettings {
            box_width: None,
            upper_arm: [l[0].unwrap(), l[2].unwrap()],
            forearm: [l[1].unwrap(), l[3].unwrap()],
            ..CorrectionSettings::default()
        };
        let c = correct(&demos_of(&[rec]), &settings).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        all_within(&c);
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
    assert!(std::fs::read_to_string(out.join("skeleton_corrected.csv"))
        .unwrap()
        .starts_with("time,shoulder_left_x"));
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
