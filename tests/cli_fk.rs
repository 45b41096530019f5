//! The `bimanual fk` JSON contract, including its error cases.

mod common;

use std::process::{Command, Output};

use serde_json::Value;

fn fk(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bimanual"))
        .arg("fk")
        .args(args)
        .output()
        .expect("run bimanual")
}

fn panda() -> String {
    common::root()
        .join("robots/dual_panda.urdf")
        .display()
        .to_string()
}

#[test]
fn pose_and_jacobian_per_joint_map() {
    let (_d, joints) = common::temp_file("q.json", r#"[{}, {"left_joint1": 1.5707963267948966}]"#);
    let out = fk(&[
        "--urdf",
        &panda(),
        "--tip",
        "left_hand",
        "--joints",
        joints.to_str().unwrap(),
        "--jacobian",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    let arr = v.as_array().expect("array");
    assert_eq!(arr.len(), 2);
    let p0: Vec<f64> = serde_json::from_value(arr[0]["position"].clone()).unwrap();
    // Hand-derived (see robot_kinematics.rs): TCP at (0.088, 0.25, 1.8226) at zero. Tolerance
    // 1e-12: round-off only.
    for (a, b) in p0.iter().zip([0.088, 0.25, 1.8226]) {
        assert!((a - b).abs() < 1e-12, "{p0:?}");
    }
    let qn: f64 = arr[0]["quaternion"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap().powi(2))
        .sum();
    assert!((qn - 1.0).abs() < 1e-12, "unit quaternion [w, x, y, z]");
    let jac = arr[1]["jacobian"].as_object().expect("jacobian object");
    let names: Vec<&String> = jac.keys().collect();
    assert_eq!(
        names.len(),
        7,
        "the 7 joints between root and tip, in chain order: {names:?}"
    );
    assert_eq!(names[0], "left_joint1");
    // Joint 1 turns about world z through (0, 0.25, ·): v = z × (p - p1) = (-(y - 0.25), x, 0);
    // at q1 = 90° the TCP is at (0, 0.338, ·), so v = (-0.088, 0, 0), w = (0, 0, 1).
    let c: Vec<f64> = serde_json::from_value(jac["left_joint1"].clone()).unwrap();
    for (a, b) in c.iter().zip([-0.088, 0.0, 0.0, 0.0, 0.0, 1.0]) {
        assert!((a - b).abs() < 1e-12, "{c:?}");
    }
}

#[test]
fn base_frame_output() {
    let (_d, joints) = common::temp_file("q.json", "[{}]");
    let out = fk(&[
        "--urdf",
        &panda(),
        "--tip",
        "left_hand",
        "--base",
        "left_link0",
        "--joints",
        joints.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let p: Vec<f64> = serde_json::from_value(v[0]["position"].clone()).unwrap();
    for (a, b) in p.iter().zip([0.088, 0.0, 0.8226]) {
        assert!((a - b).abs() < 1e-12, "{p:?}");
    }
}

fn fails_with(json: &str, extra: &[&str], needle: &str) {
    let (_d, joints) = common::temp_file("q.json", json);
    let mut args = vec!["--urdf".to_owned(), panda(), "--tip".into(), "left_hand".into()];
    args.extend(extra.iter().map(|s| s.to_string()));
    args.extend(["--joints".into(), joints.display().to_string()]);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = fk(&refs);
    assert_eq!(out.status.code(), Some(2), "exit code 2 for {json} {extra:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(needle), "stderr should mention {needle:?}: {err}");
    assert!(out.stdout.is_empty(), "no partial output on stdout");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn errors_exit_2_with_a_message() {
    fails_with(r#"[{"left_joint9": 0.1}]"#, &[], "left_joint9");
    fails_with(r#"[{"left_joint1": "x"}]"#, &[], "expected a number");
    fails_with(r#"[{"left_joint1": NaN}]"#, &[], "JSON");
    fails_with(r#"[{"left_joint1": 1e999}]"#, &[], "JSON");
    fails_with(r#"{"left_joint1": 0.1}"#, &[], "JSON array");
    fails_with("[{}", &[], "JSON");
    fails_with("[{}]", &["--base", "nowhere"], "nowhere");
    fails_with("[{}]", &["--base", "right_hand"], "not an ancestor");
    fails_with(r#"[{"left_mount": 0.0}]"#, &[], "fixed");
    let out = fk(&[
        "--urdf",
        "/nonexistent.urdf",
        "--tip",
        "a",
        "--joints",
        "/nonexistent.json",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("nonexistent.urdf"));
}
