//! Forward kinematics against hand-derived poses, and the Jacobian against central finite
//! differences, for the project robots and the real URDFs in ../shared/data/urdf.

mod common;

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

use approx::assert_relative_eq;
use bimanual::arms::Side;
use bimanual::robot::{jacobian_fd_error, random_joint_value, DualArm, KinematicChain, RobotModel};
use bimanual::{Rotation3, Vector3};
use rand::{Rng, SeedableRng};

fn robot(name: &str) -> DualArm {
    DualArm::from_config_file(common::root().join("robots").join(name)).expect("bundled robot loads")
}

fn tip_at(robot: &DualArm, side: Side, set: &[(&str, f64)]) -> (Vector3, Rotation3) {
    let chain = &robot.arm(side).chain;
    let mut q = vec![0.0; chain.dof()];
    for (name, v) in set {
        q[chain.joint_index(name).expect("joint on chain")] = *v;
    }
    let mut st = chain.state();
    chain.forward(&q, &mut st).expect("fk");
    let pose = st.tip_pose();
    (pose.translation.vector, pose.rotation.to_rotation_matrix())
}

fn rot(axis: Vector3, angle: f64) -> Rotation3 {
    Rotation3::from_axis_angle(&bimanual::Unit::new_normalize(axis), angle)
}

// Tolerance for hand-derived poses: the URDF stores the DH lengths exactly as decimals and the
// angles as the shortest round-trip text of pi/2, so the only error is f64 round-off through
// ~10 products of transforms: 1e-12 m is ~1000 ulps of metre-scale values.
const EXACT: f64 = 1e-12;

#[test]
fn panda_zero_pose_matches_the_dh_table() {
    let r = robot("dual_panda.toml");
    // Flange at (a4 + a5 + a7, 0, d1 + d3 + d5 - d_F) = (0.088, 0, 0.926) in link0, pointing
    // down (the alphas sum to pi); the hand turns -45 deg about z and its TCP is 0.1034 m out.
    // link0 of the left arm is mounted at (0, +0.25, 1.0) on the torso.
    let (p, r_tip) = tip_at(&r, Side::Left, &[]);
    assert_relative_eq!(
        p,
        Vector3::new(0.088, 0.25, 1.0 + 0.926 - 0.1034),
        epsilon = EXACT
    );
    let expected = rot(Vector3::x(), PI) * rot(Vector3::z(), -FRAC_PI_4);
    assert_relative_eq!(r_tip.matrix(), expected.matrix(), epsilon = EXACT);
    let (p, _) = tip_at(&r, Side::Right, &[]);
    assert_relative_eq!(p, Vector3::new(0.088, -0.25, 1.8226), epsilon = EXACT);
}

#[test]
fn panda_single_joints_at_90_degrees() {
    let r = robot("dual_panda.toml");
    // Joint 1 (+z through link0) by +90 deg: the x offset of 0.088 turns onto +y.
    let (p, _) = tip_at(&r, Side::Left, &[("left_joint1", FRAC_PI_2)]);
    assert_relative_eq!(p, Vector3::new(0.0, 0.25 + 0.088, 1.8226), epsilon = EXACT);
    let (p, _) = tip_at(&r, Side::Right, &[("right_joint1", -FRAC_PI_2)]);
    assert_relative_eq!(p, Vector3::new(0.0, -0.25 - 0.088, 1.8226), epsilon = EXACT);
    // Joint 4 sits at (0.0825, 0, 0.649) in link0 with axis -y. At -90 deg the TCP, at
    // (0.0055, 0, 0.1736) from it, turns +90 deg about +y: to (0.1736, 0, -0.0055).
    let (p, r_tip) = tip_at(&r, Side::Left, &[("left_joint4", -FRAC_PI_2)]);
    assert_relative_eq!(
        p,
        Vector3::new(0.0825 + 0.1736, 0.25, 1.0 + 0.649 - 0.0055),
        epsilon = EXACT
    );
    let expected = rot(Vector3::y(), FRAC_PI_2) * rot(Vector3::x(), PI) * rot(Vector3::z(), -FRAC_PI_4);
    assert_relative_eq!(r_tip.matrix(), expected.matrix(), epsilon = EXACT);
}

#[test]
fn anthropomorphic_arm_is_a_human_arm() {
    let r = robot("dual_anthro.toml");
    // Shoulders at (0, ±0.18, 0.45); upper arm 0.22, forearm 0.28, palm 0.07: hanging down.
    let (p, _) = tip_at(&r, Side::Left, &[]);
    assert_relative_eq!(p, Vector3::new(0.0, 0.18, 0.45 - 0.57), epsilon = EXACT);
    // Elbow flexed 90 deg: forearm and hand point forward (+x).
    let (p, _) = tip_at(&r, Side::Left, &[("left_elbow_flexion", FRAC_PI_2)]);
    assert_relative_eq!(p, Vector3::new(0.35, 0.18, 0.45 - 0.22), epsilon = EXACT);
    // Abduction 90 deg takes each arm outward: +y on the left, -y on the right.
    let (p, _) = tip_at(&r, Side::Left, &[("left_shoulder_abduction", FRAC_PI_2)]);
    assert_relative_eq!(p, Vector3::new(0.0, 0.18 + 0.57, 0.45), epsilon = EXACT);
    let (p, _) = tip_at(&r, Side::Right, &[("right_shoulder_abduction", FRAC_PI_2)]);
    assert_relative_eq!(p, Vector3::new(0.0, -0.18 - 0.57, 0.45), epsilon = EXACT);
    // Flexion 90 deg raises the straight arm forward.
    let (p, _) = tip_at(&r, Side::Right, &[("right_shoulder_flexion", FRAC_PI_2)]);
    assert_relative_eq!(p, Vector3::new(0.57, -0.18, 0.45), epsilon = EXACT);
}

/// Largest |J - J_fd| over random configurations of every chain root -> leaf of a model.
fn worst_fd_error(model: &RobotModel, base: &str, tips: &[String], samples: usize) -> f64 {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut worst: f64 = 0.0;
    for tip in tips {
        let chain = KinematicChain::new(model, base, tip, |_| 0.0).expect("chain");
        let mut st = chain.state();
        for _ in 0..samples {
            let q: Vec<f64> = chain
                .joints()
                .iter()
                .map(|j| random_joint_value(j.kind, j.limits.lower, j.limits.upper, &mut rng))
                .collect();
            worst = worst.max(jacobian_fd_error(&chain, &q, 1e-6, &mut st).expect("fd"));
        }
    }
    worst
}

// Central differences with h = 1e-6: truncation ~h^2 |x'''| ~ 1e-12, round-off ~eps/h ~ 1e-10
// for metre-scale arms. 1e-7 is three orders above both; a wrong column is off by ~0.1.
const FD_TOL: f64 = 1e-7;

#[test]
fn jacobian_matches_finite_differences_on_project_robots() {
    for name in ["dual_panda.toml", "dual_anthro.toml"] {
        let r = robot(name);
        for side in Side::BOTH {
            let a = r.arm(side);
            let base = a.chain.base_link().to_owned();
            let e = worst_fd_error(&r.model, &base, &[a.chain.tip_link().to_owned()], 100);
            assert!(e < FD_TOL, "{name} {}: |J - J_fd| = {e}", side.name());
        }
    }
}

#[test]
fn jacobian_matches_finite_differences_on_real_urdfs() {
    for (rel, base, tips) in [
        (
            "urdf/urdf_yumi/yumi.urdf",
            "world",
            vec!["yumi_link_7_l", "yumi_link_7_r", "gripper_l_finger_l"],
        ),
        (
            "urdf/urdf_dual_panda/dual_panda.urdf",
            "base",
            vec!["panda_left_hand", "panda_right_link8", "panda_right_rightfinger"],
        ),
    ] {
        let Some(path) = common::shared_data(rel) else {
            continue;
        };
        let model = RobotModel::from_file(&path).expect("real URDF loads");
        let tips: Vec<String> = tips.into_iter().map(String::from).collect();
        let e = worst_fd_error(&model, base, &tips, 100);
        assert!(e < FD_TOL, "{rel}: |J - J_fd| = {e}");
    }
}

#[test]
fn base_relative_jacobian_is_the_world_one_rotated() {
    // The k trap: a sub-chain whose base is off the world origin. Our chain relative to its
    // base must give the world Jacobian expressed in base axes, and the same tip pose.
    let r = robot("dual_panda.toml");
    let model = &r.model;
    let world = KinematicChain::new(model, "left_link0", "left_hand", |_| 0.0).expect("chain");
    let local = world.relative_to_base();
    let q = [0.3, -0.4, 0.5, -1.9, 0.2, 1.4, -0.6];
    let (mut sw, mut sl) = (world.state(), local.state());
    world.forward_with_jacobian(&q, &mut sw).expect("fk");
    local.forward_with_jacobian(&q, &mut sl).expect("fk");
    let base = *world.origin();
    assert_relative_eq!(
        base.translation.vector,
        Vector3::new(0.0, 0.25, 1.0),
        epsilon = EXACT
    );
    assert_relative_eq!(
        (base * sl.tip_pose()).translation.vector,
        sw.tip_pose().translation.vector,
        epsilon = EXACT
    );
    let r0 = base.rotation.to_rotation_matrix();
    for c in 0..7 {
        let (wl, ll) = (
            sw.jacobian.fixed_slice::<3, 1>(0, c),
            sl.jacobian.fixed_slice::<3, 1>(0, c),
        );
        assert_relative_eq!(wl.into_owned(), r0 * ll.into_owned(), epsilon = EXACT);
    }
}

#[test]
fn yumi_chain_follows_the_tree_not_the_names() {
    let Some(path) = common::shared_data("urdf/urdf_yumi/yumi.urdf") else {
        return;
    };
    let model = RobotModel::from_file(&path).expect("yumi loads");
    let chain = KinematicChain::new(&model, "yumi_body", "yumi_link_7_l", |_| 0.0).expect("chain");
    let names: Vec<&str> = chain.joint_names().collect();
    assert_eq!(
        names,
        [
            "yumi_joint_1_l",
            "yumi_joint_2_l",
            "yumi_joint_7_l",
            "yumi_joint_3_l",
            "yumi_joint_4_l",
            "yumi_joint_5_l",
            "yumi_joint_6_l"
        ]
    );
}

#[test]
fn check_passes_on_project_robots_and_real_urdfs() {
    for name in ["dual_panda.toml", "dual_anthro.toml"] {
        let report = bimanual::robot::check_dual_arm(&robot(name), 30, 1).expect("check runs");
        assert!(report.ok, "{name}: {:?}", report.failures);
        assert!(
            report.rest_min_arm_distance.is_some_and(|d| d > 0.0),
            "{name}: arms have shapes and clear"
        );
    }
    for rel in ["urdf/urdf_yumi/yumi.urdf", "urdf/urdf_dual_panda/dual_panda.urdf"] {
        let Some(path) = common::shared_data(rel) else {
            continue;
        };
        let model = RobotModel::from_file(&path).expect("loads");
        let report = bimanual::robot::check_model(&model, 30, 1).expect("check runs");
        assert!(report.ok, "{rel}: {:?}", report.failures);
        assert_eq!(report.chains.len(), 4, "{rel}: two fingers per arm");
    }
}

#[test]
fn real_dual_arm_urdfs_load_as_dual_arms() {
    for (rel, base, tips, ndof) in [
        (
            "urdf/urdf_yumi/yumi.urdf",
            "yumi_body",
            ["yumi_link_7_l", "yumi_link_7_r"],
            7,
        ),
        (
            "urdf/urdf_dual_panda/dual_panda.urdf",
            "base",
            ["panda_left_hand", "panda_right_hand"],
            7,
        ),
    ] {
        let Some(urdf) = common::shared_data(rel) else {
            continue;
        };
        let toml = format!(
            "name = \"real\"\nurdf = {:?}\n[left]\nbase = \"{base}\"\ntip = \"{}\"\n[right]\nbase = \"{base}\"\ntip = \"{}\"\n",
            urdf, tips[0], tips[1]
        );
        let (_d, cfg) = common::temp_file("real.toml", &toml);
        let r = DualArm::from_config_file(&cfg).expect("real dual arm");
        assert_eq!((r.left.chain.dof(), r.right.chain.dof()), (ndof, ndof), "{rel}");
        let report = bimanual::robot::check_dual_arm(&r, 20, 2).expect("check runs");
        assert!(report.ok, "{rel}: {:?}", report.failures);
        // Meshes are not shipped with these files: no arm-arm distance, said as a warning.
        assert!(report.rest_min_arm_distance.is_none());
        assert!(report.warnings.iter().any(|w| w.contains("no collision shapes")));
    }
}

#[test]
fn point_jacobians_match_finite_differences_on_every_segment() {
    // A point fixed in the child frame of each segment (the elbow, a collision witness...):
    // its world position moved by central differences of each joint, step 1e-6, against
    // `point_jacobian`. Truncation O(h²) ≈ 1e-12 and rounding ≈ 1e-16/h = 1e-10: 1e-8.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    for name in ["dual_panda.toml", "dual_anthro.toml"] {
        let robot = robot(name);
        for side in Side::BOTH {
            let chain = &robot.arm(side).chain;
            let n = chain.dof();
            let local = Vector3::new(0.03, -0.02, 0.05);
            for _ in 0..20 {
                let q: Vec<f64> = chain
                    .joints()
                    .iter()
                    .map(|j| random_joint_value(j.kind, j.limits.lower, j.limits.upper, &mut rng))
                    .collect();
                let mut st = chain.state();
                chain.forward(&q, &mut st).unwrap();
                let segments = chain.segment_links().len();
                for seg in 0..segments {
                    let p = st.segment_point(seg, &local);
                    let mut jac = bimanual::Matrix3xX::zeros(n);
                    chain.point_jacobian(&st, Some(seg), &p, &mut jac);
                    for c in 0..n {
                        let h = 1e-6;
                        let at = |d: f64| {
                            let mut qq = q.clone();
                            qq[c] += d;
                            let mut s = chain.state();
                            chain.forward(&qq, &mut s).unwrap();
                            s.segment_point(seg, &local)
                        };
                        let fd = (at(h) - at(-h)) / (2.0 * h);
                        let err = (fd - jac.column(c)).amax();
                        assert!(err < 1e-8, "{name} {side:?} segment {seg} joint {c}: {err}");
                    }
                }
                // On the base: no joint moves it.
                let mut jac = bimanual::Matrix3xX::zeros(n);
                chain.point_jacobian(&st, None, &local, &mut jac);
                assert_eq!(jac.amax(), 0.0);
            }
        }
    }
}

#[test]
fn the_tip_stays_within_the_curvature_bound_of_its_first_order_prediction() {
    // `KinematicChain::lever_bound` and `motion_sum`: along q + t·dq the tip is within
    // t²·L·S² of p + t·J·dq. Checked by FK (not by the bound's own terms) on both arms of
    // both bundled robots and of the real revolute arms at hand, at random postures within
    // the limits and random increments of up to 0.3 rad per joint, t = 1, 1/2, …, 1/64. The
    // bound is loose (its worst ratio is printed); it must never be exceeded (slack 1e-12 m
    // for the FK's rounding).
    let mut chains: Vec<(String, KinematicChain)> = Vec::new();
    for name in ["dual_anthro.toml", "dual_panda.toml"] {
        let r = robot(name);
        chains.push((format!("{name} left"), r.left.chain.clone()));
        chains.push((format!("{name} right"), r.right.chain.clone()));
    }
    for (rel, base, tips) in [
        (
            "urdf/urdf_yumi/yumi.urdf",
            "yumi_body",
            ["yumi_link_7_l", "yumi_link_7_r"],
        ),
        (
            "urdf/example_robot_data/talos/talos_reduced.urdf",
            "torso_2_link",
            ["gripper_left_base_link", "gripper_right_base_link"],
        ),
    ] {
        let Some(path) = common::shared_data(rel) else {
            continue;
        };
        let model = RobotModel::from_file(&path).expect("real URDF loads");
        for tip in tips {
            let chain = KinematicChain::new(&model, base, tip, |_| 0.0).expect("chain");
            chains.push((format!("{rel} {tip}"), chain));
        }
    }
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    let mut worst: f64 = 0.0;
    for (name, chain) in &chains {
        let lever = chain.lever_bound().expect("revolute arms");
        let n = chain.dof();
        let mut st = chain.state();
        let mut moved = chain.state();
        for _ in 0..200 {
            let q: Vec<f64> = chain
                .joints()
                .iter()
                .map(|j| random_joint_value(j.kind, j.limits.lower, j.limits.upper, &mut rng))
                .collect();
            let dq: Vec<f64> = (0..n).map(|_| rng.random_range(-0.3..=0.3)).collect();
            chain.forward_with_jacobian(&q, &mut st).unwrap();
            let jd = st.jacobian.fixed_rows::<3>(0) * bimanual::nalgebra::DVector::from_column_slice(&dq);
            let s = chain.motion_sum(&dq);
            for k in 0..7 {
                let t = 0.5f64.powi(k);
                let qt: Vec<f64> = q.iter().zip(&dq).map(|(a, d)| a + t * d).collect();
                chain.forward(&qt, &mut moved).unwrap();
                let off = (moved.tip_position() - st.tip_position() - jd * t).norm();
                let bound = t * t * lever * s * s;
                assert!(
                    off <= bound + 1e-12,
                    "{name}: {off} m off the prediction, bound {bound} m"
                );
                if bound > 1e-9 {
                    worst = worst.max(off / bound);
                }
            }
        }
    }
    eprintln!(
        "curvature bound: worst share used {worst:.3} over {} chains",
        chains.len()
    );
}
