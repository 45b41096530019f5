//! Skills: learned from the bundled demonstrations, written and read back exactly, refused
//! when damaged or of another version, and generalised to new object poses and durations.

mod common;

use bimanual::arms::{ArmPoint, Side};
use bimanual::pipeline::{human, Job};
use bimanual::skill::{Skill, SkillError, FEATURES};
use bimanual::{Real, Vector3};

fn learned() -> (Skill, bimanual::pipeline::HumanStage) {
    let job = Job::default();
    let h = human(&job, &mut |_| {}).unwrap();
    let inputs = h.inputs.iter().map(|i| i.file.clone()).collect();
    let skill = Skill::learn(&h.demonstrations, &h.corrected.settings, inputs).unwrap();
    (skill, h)
}

/// The object's centre in the body frame at the first sample, from a skeleton's wrists and
/// shoulders: computed here from the points, not by the skill module.
fn centre_in_body_frame(sk: &bimanual::arms::Skeleton<bimanual::dmp::Trajectory>, k: usize) -> Vector3 {
    let p = |side: Side, point: ArmPoint, k: usize| {
        let x = sk[side][point].position(k);
        Vector3::new(x[0], x[1], x[2])
    };
    let (sl, sr) = (
        p(Side::Left, ArmPoint::Shoulder, 0),
        p(Side::Right, ArmPoint::Shoulder, 0),
    );
    // Camera frame: y up. Body frame: left = sl − sr horizontal, up = +y, forward = left × up.
    let up = Vector3::y();
    let mut left = sl - sr;
    left -= up * left.dot(&up);
    let left = left.normalize();
    let forward = left.cross(&up);
    let origin = (sl + sr) * 0.5;
    let c = (p(Side::Left, ArmPoint::Wrist, k) + p(Side::Right, ArmPoint::Wrist, k)) * 0.5 - origin;
    Vector3::new(c.dot(&forward), c.dot(&left), c.dot(&up))
}

#[test]
fn a_skill_reproduces_the_corrected_carry() {
    let (skill, h) = learned();
    assert_eq!(skill.features.len(), FEATURES.len());
    assert_eq!(skill.demonstrated.demonstrations, h.demonstrations.len());
    let d = &skill.demonstrated;
    let dt = 0.01;
    let path = skill.rollout(d.start, d.goal, None, dt).unwrap();
    let corrected = &h.corrected.corrected;
    let n = corrected.left.wrist.len();
    let t_end = corrected.left.wrist.times[n - 1] - corrected.left.wrist.times[0];
    let mut worst: Real = 0.0;
    for k in 0..n {
        let t = corrected.left.wrist.times[k] - corrected.left.wrist.times[0];
        let j = ((t / t_end) * (path.trajectory.len() - 1) as Real).round() as usize;
        let (c, _) = path.object(j);
        worst = worst.max((c - centre_in_body_frame(corrected, k)).norm());
    }
    // The skill learns each demonstration in its own subject's body frame, the corrected
    // carry is one DMP in the camera's: they differ by where the subjects stood (measured
    // 0.026 m over a carry of about 0.5 m); 0.035 m catches a wrong frame or feature (a
    // swapped axis moves the centre by decimetres).
    assert!(worst < 0.035, "{worst}");
}

#[test]
fn a_skill_file_reads_back_exactly_and_refuses_what_it_is_not() {
    let (skill, _) = learned();
    let text = skill.to_json().unwrap();
    assert!(text.contains("\"format\": \"bimanual-skill\"") && text.contains("\"version\": 1"));
    let back = Skill::from_json(&text).unwrap();
    assert_eq!(back, skill, "a float or field changed on the way");
    assert_eq!(back.to_json().unwrap(), text);
    // Another version, another kind of JSON, a damaged file, parts that do not fit.
    let v2 = text.replacen("\"version\": 1", "\"version\": 2", 1);
    assert!(matches!(
        Skill::from_json(&v2),
        Err(SkillError::Version { found: 2 })
    ));
    let other = r#"{"joint_names": ["a"], "points": []}"#;
    let e = Skill::from_json(other).unwrap_err();
    assert!(
        matches!(&e, SkillError::NotASkill { found } if found.is_empty()),
        "{e}"
    );
    let cut = &text[..text.len() / 2];
    let e = Skill::from_json(cut).unwrap_err();
    assert!(matches!(e, SkillError::Damaged { line, .. } if line > 1), "{e}");
    let renamed = text.replacen("\"centre_x\"", "\"center_x\"", 1);
    assert!(matches!(
        Skill::from_json(&renamed),
        Err(SkillError::Inconsistent(_))
    ));
    let unknown = text.replacen("\"format\"", "\"extra\": 1,\n  \"format\"", 1);
    assert!(matches!(
        Skill::from_json(&unknown),
        Err(SkillError::Damaged { .. })
    ));
    // A basis other than the settings give is refused on reading; absurd but finite settings
    // are read, and their rollout (which leaves the finite numbers) refused.
    let basis = text.replacen("\"widths\": [", "\"widths\": [1.5, ", 1);
    assert!(matches!(
        Skill::from_json(&basis),
        Err(SkillError::Inconsistent(_))
    ));
    let stiff = Skill::from_json(&text.replacen("\"alpha_z\": 25.0", "\"alpha_z\": 1e308", 1)).unwrap();
    let d = stiff.demonstrated;
    assert!(matches!(
        stiff.rollout(d.start, d.goal, None, 0.01),
        Err(SkillError::Inconsistent(_))
    ));
    // The provenance says where it comes from.
    assert_eq!(skill.provenance.crate_version, env!("CARGO_PKG_VERSION"));
    assert_eq!(skill.provenance.inputs.len(), 10);
    assert_eq!(skill.provenance.demonstrations_hash.len(), 16);
}

#[test]
fn a_skill_carries_the_box_to_a_new_pose_in_a_new_time() {
    let (skill, _) = learned();
    let d = skill.demonstrated;
    let dt = 0.01;
    let shift = [0.3, 0.2, 0.1, -0.4];
    let goal: [Real; 4] = std::array::from_fn(|i| d.goal[i] + shift[i]);
    let start = d.start;
    // The demonstrated carry (in 4 s, about the demonstrations' 4.02 s: whole steps of dt),
    // and the same to the new goal in twice the time.
    let demo = skill.rollout(start, d.goal, Some(4.0), dt).unwrap();
    let duration = 8.0;
    let path = skill.rollout(start, goal, Some(duration), dt).unwrap();
    let n = path.trajectory.len();
    assert_eq!(n, (duration / dt).round() as usize + 1);
    assert!(
        (path.trajectory.times[n - 1] - duration).abs() < 1e-9,
        "{}",
        path.trajectory.times[n - 1]
    );
    let (c0, h0) = path.object(0);
    assert!(
        (c0 - Vector3::new(start[0], start[1], start[2])).norm() < 1e-12 && (h0 - start[3]).abs() < 1e-12
    );
    // The carry ends at the goal exactly (the DMP's end error removed by a smoothstep), and
    // so the new carry's end is the demonstrated one's moved by the goal's change.
    let end = |p: &bimanual::skill::SkillPath| {
        let (c, h) = p.object(p.trajectory.len() - 1);
        [c.x, c.y, c.z, h]
    };
    let (a, b) = (end(&demo), end(&path));
    for i in 0..4 {
        assert!(
            (b[i] - goal[i]).abs() < 1e-12 && (a[i] - d.goal[i]).abs() < 1e-12,
            "dimension {i}"
        );
        assert!(((b[i] - a[i]) - shift[i]).abs() < 1e-12, "dimension {i}");
    }
    // The velocities are still the positions' derivatives: against central differences
    // (their error is dt²/6 of the third derivative, well under 1e-3 m/s here).
    let tr = &path.trajectory;
    let mut worst: Real = 0.0;
    for k in 1..n - 1 {
        for i in 0..tr.dim {
            let fd = (tr.positions[(k + 1) * tr.dim + i] - tr.positions[(k - 1) * tr.dim + i]) / (2.0 * dt);
            worst = worst.max((fd - tr.velocities[k * tr.dim + i]).abs());
        }
    }
    assert!(
        worst < 1e-3,
        "velocities off their positions' differences by {worst}"
    );
    // And at the same phase (half-way in time), the same shape moved by a part of the shift:
    // the new carry at t is the demonstrated one at t / 2 plus b(t)·shift, b between 0 and 1.
    let k = n / 2;
    let (cn, _) = path.object(k);
    let (cd, _) = demo.object(demo.trajectory.len() / 2);
    let along = (cn - cd).dot(&Vector3::new(shift[0], shift[1], shift[2]).normalize());
    assert!(
        along > 0.0 && along < Vector3::new(shift[0], shift[1], shift[2]).norm() + 1e-9,
        "{along}"
    );
    // The hands hold the box's width exactly at every sample, whatever the pose.
    let w = skill.constraints.box_width.unwrap();
    let mut worst: Real = 0.0;
    for k in 0..n {
        let arms = path.arms(k, Some(w));
        worst = worst.max(((arms.left.0 - arms.right.0).norm() - w).abs());
    }
    assert!(worst < 1e-12, "{worst}");
}

#[test]
fn bimanual_learn_writes_the_skill_the_library_learns() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("skill.json");
    let run = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_bimanual"))
            .args(args)
            .current_dir(dir.path())
            .output()
            .unwrap()
    };
    let o = run(&["learn", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let written = Skill::from_json(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let (skill, _) = learned();
    assert_eq!(written, skill);
    // A recording that is not there: exit 2, the message names it, nothing written.
    let bad = dir.path().join("bad.json");
    let o = run(&[
        "learn",
        "--demos",
        "missing.skeleton",
        "--out",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.skeleton"));
    assert!(!bad.exists());
}
