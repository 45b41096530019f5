//! Readers against the real Kinect samples in ../shared/data/kinect (figures from their
//! PROVENANCE.txt files and from DESIGN.md), plus small hand-written Azure JSON and CSV files.

mod common;

use bimanual::skeleton::{read_recording, ArmJoint, Format, SkeletonError, Tracking};

fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn ntu_skeletons_keep_inferred_joints_and_the_subjects_sides() {
    let Some(dir) = common::shared_data("kinect/ntu_rgbd_kinect2") else {
        return;
    };
    for (name, frames) in [
        ("A001", 103),
        ("A002", 158),
        ("A003", 104),
        ("A004", 99),
        ("A005", 54),
    ] {
        let r = read_recording(&dir.join(format!("S001C001P001R001{name}.skeleton")), None, None).unwrap();
        assert_eq!(r.format, Format::Ntu);
        assert_eq!(r.len(), frames, "{name}");
        assert!((r.times[1] - 1.0 / 30.0).abs() < 1e-12, "30 Hz nominal");
    }
    let r = read_recording(&dir.join("S001C001P001R001A001.skeleton"), None, None).unwrap();
    // PROVENANCE.txt, frame 0 (rounded to 1 mm there).
    let f = &r.frames[0];
    let p = |j| f.get(j).unwrap().position;
    assert!(close(p(ArmJoint::ShoulderLeft), [0.111, 0.611, 3.717], 6e-4));
    assert!(close(p(ArmJoint::WristLeft), [0.119, 0.343, 3.557], 6e-4));
    assert!(close(p(ArmJoint::ElbowRight), [0.421, 0.385, 3.628], 6e-4));
    // The subject's left shoulder has the smaller x (camera space mirrors the subject).
    assert!(p(ArmJoint::ShoulderLeft)[0] < p(ArmJoint::ShoulderRight)[0]);
    // DESIGN.md: in A001 the left wrist is inferred in 86 of 103 frames.
    let inferred = r
        .frames
        .iter()
        .filter(|f| {
            f.get(ArmJoint::WristLeft)
                .is_some_and(|s| s.tracking == Tracking::Inferred)
        })
        .count();
    assert_eq!(inferred, 86);
    let stats = r.tracking(ArmJoint::WristLeft);
    assert!((stats.inferred - 86.0 / 103.0).abs() < 1e-12);
}

#[test]
fn msrc12_gestures_have_microsecond_stamps_and_wandering_forearms() {
    let Some(dir) = common::shared_data("kinect/msrc12_kinect1") else {
        return;
    };
    for name in ["P1_1_1_p06", "P1_1_1_p19", "P1_1_1_p21", "P1_1_1_p22"] {
        let r = read_recording(&dir.join(format!("{name}.csv")), None, None).unwrap();
        assert_eq!(
            r.format,
            Format::Msrc12,
            "81 space-separated numbers despite .csv"
        );
        // The median step (real recordings drop frames now and then, so not the mean).
        let mut steps: Vec<f64> = r.times.windows(2).map(|w| w[1] - w[0]).collect();
        steps.sort_by(f64::total_cmp);
        let dt = steps[steps.len() / 2];
        assert!((dt - 0.0332).abs() < 0.002, "{name}: ~30 Hz, median dt {dt}");
        assert!(
            r.frames[0].get(ArmJoint::ShoulderLeft).is_some(),
            "leading all-zero rows skipped"
        );
    }
    // DESIGN.md: MSRC-12 p19 forearm 0.226–0.342 m.
    let r = read_recording(&dir.join("P1_1_1_p19.csv"), None, None).unwrap();
    let ranges: Vec<(f64, f64)> = [
        (ArmJoint::ElbowLeft, ArmJoint::WristLeft),
        (ArmJoint::ElbowRight, ArmJoint::WristRight),
    ]
    .iter()
    .map(|&(a, b)| {
        let d = r.distances(a, b);
        (
            d.iter().copied().fold(f64::INFINITY, f64::min),
            d.iter().copied().fold(0.0, f64::max),
        )
    })
    .collect();
    assert!(
        ranges
            .iter()
            .any(|(lo, hi)| (lo - 0.226).abs() < 1e-3 && (hi - 0.342).abs() < 1e-3),
        "forearm ranges {ranges:?}"
    );
}

#[test]
fn pku_mmd_and_msr_daily() {
    if let Some(p) = common::shared_data("kinect/pku_mmd_kinect2/A10N08-L.txt") {
        let r = read_recording(&p, None, None).unwrap();
        assert_eq!(r.format, Format::Pku);
        assert_eq!(r.len(), 1040);
        let second = read_recording(&p, None, Some(1)).unwrap();
        let present = second
            .frames
            .iter()
            .filter(|f| f.get(ArmJoint::WristLeft).is_some())
            .count();
        assert_eq!(
            present, 728,
            "PROVENANCE: the second person is in 728 of 1040 frames"
        );
    }
    if let Some(p) = common::shared_data("kinect/msr_daily_activity3d_kinect1/a03_s01_e01_skeleton.txt") {
        let r = read_recording(&p, None, None).unwrap();
        assert_eq!(r.format, Format::MsrDaily);
        assert_eq!(r.len(), 311);
        let d = r.distances(ArmJoint::ShoulderLeft, ArmJoint::ElbowLeft);
        let mut s = d.clone();
        s.sort_by(f64::total_cmp);
        let median = s[s.len() / 2];
        assert!((0.15..0.40).contains(&median), "upper arm median {median}");
    }
}

#[test]
fn azure_json_and_csv() {
    // Azure Kinect offline-processor JSON: millimetres, k4abt joint order, microsecond stamps.
    let mut joints = vec![[0.0, 0.0, 0.0]; 32];
    joints[5] = [-200.0, -300.0, 2000.0]; // SHOULDER_LEFT
    joints[12] = [200.0, -300.0, 2000.0]; // SHOULDER_RIGHT
    let frame = |t: u64| serde_json::json!({"timestamp_usec": t, "bodies": [{"body_id": 1, "joint_positions": joints}]});
    let json = serde_json::json!({"frames": [frame(1_000_000), frame(1_033_333)]}).to_string();
    let (_d, p) = common::temp_file("bt.json", &json);
    let r = read_recording(&p, None, None).unwrap();
    assert_eq!(r.format, Format::Azure);
    assert_eq!(
        r.frames[1].get(ArmJoint::ShoulderLeft).unwrap().position,
        [-0.2, -0.3, 2.0]
    );
    assert!((r.times[1] - 0.033333).abs() < 1e-9);
    assert!(
        r.frames[0].get(ArmJoint::ElbowLeft).is_none(),
        "all-zero joints are gaps"
    );

    let long = "time,joint,x,y,z,confidence\n0.0,ShoulderLeft,0.1,0.2,0.3,2\n0.0,WristLeft,0.1,0.0,0.3,1\n0.1,ShoulderLeft,0.1,0.2,0.31,2\n0.1,Head,0,1,2,2\n";
    let (_d, p) = common::temp_file("long.csv", long);
    let r = read_recording(&p, None, None).unwrap();
    assert_eq!(r.format, Format::Csv);
    assert_eq!(r.len(), 2);
    assert_eq!(
        r.frames[0].get(ArmJoint::WristLeft).unwrap().tracking,
        Tracking::Inferred
    );
    assert_eq!(
        r.frames[1].get(ArmJoint::ShoulderLeft).unwrap().position,
        [0.1, 0.2, 0.31]
    );
    let wide = "time,shoulder_left_x,shoulder_left_y,shoulder_left_z,right_wrist_x,right_wrist_y,right_wrist_z\n0,1,2,3,4,5,6\n0.5,1,2,3,4,5,7\n";
    let (_d, p) = common::temp_file("wide.csv", wide);
    let r = read_recording(&p, None, None).unwrap();
    assert_eq!(
        r.frames[1].get(ArmJoint::WristRight).unwrap().position,
        [4.0, 5.0, 7.0]
    );
    assert_eq!(r.times, vec![0.0, 0.5]);
}

#[test]
fn bad_files_are_clear_errors() {
    let (_d, p) = common::temp_file(
        "t.skeleton",
        "2\n1\n72057594037931101 0 1 1 1 1 0 0.1 0.1 2\n25\n0.1 0.2\n",
    );
    let e = read_recording(&p, None, None).unwrap_err();
    assert!(matches!(e, SkeletonError::Malformed { line: 5, .. }), "{e}");
    let (_d, p) = common::temp_file("t.csv", "time,joint,x,y,z\n0,ShoulderLeft,NaN,0,0\n");
    let e = read_recording(&p, None, None).unwrap_err();
    assert!(e.to_string().contains("not a finite number"), "{e}");
    let (_d, p) = common::temp_file("t.txt", "hello world\n");
    assert!(matches!(
        read_recording(&p, None, None),
        Err(SkeletonError::UnknownFormat { .. })
    ));
    let (_d, p) = common::temp_file("t.txt", &format!("1{}\n", " 0".repeat(80)));
    assert!(matches!(
        read_recording(&p, None, None),
        Err(SkeletonError::NoArmFrames { .. })
    ));
    assert!(matches!(
        read_recording(std::path::Path::new("/no/such.skeleton"), None, None),
        Err(SkeletonError::Io { .. })
    ));
}
