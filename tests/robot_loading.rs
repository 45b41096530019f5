//! Loading real-world URDF mess: gazebo/transmission blocks, missing meshes, empty textures,
//! mimic and continuous joints, joints out of order, xacro, bad names.

mod common;

use approx::assert_relative_eq;
use bimanual::robot::{JointKind, KinematicChain, RobotError, RobotModel};
use bimanual::Vector3;

/// A 3-link arm written by hand: j1 (revolute z) at 0.1 up, j2 (continuous y) 0.3 up,
/// a prismatic slider j3 along x, a finger that mimics j1 (x2, +0.1), listed out of order and
/// wrapped in the tags real files carry.
const MESSY: &str = r#"<?xml version="1.0"?>
<robot name="messy" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <material name="grey"><color rgba="0.5 0.5 0.5 1"/><texture/></material>
  <link name="base"/>
  <link name="l1">
    <visual><geometry><mesh filename="package://nowhere/meshes/l1.dae"/></geometry><material name="grey"/></visual>
    <collision><geometry><mesh filename="package://nowhere/meshes/l1.stl"/></geometry></collision>
  </link>
  <link name="l2"><collision><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.02" length="0.2"/></geometry></collision></link>
  <link name="l3"/>
  <link name="finger"/>
  <joint name="j3" type="prismatic">
    <parent link="l2"/><child link="l3"/><origin xyz="0 0 0.2"/><axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="0.1" effort="10" velocity="0.5"/>
  </joint>
  <joint name="finger_joint" type="revolute">
    <parent link="l3"/><child link="finger"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
    <mimic joint="j1" multiplier="2" offset="0.1"/>
  </joint>
  <joint name="j2" type="continuous">
    <parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>
  </joint>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/>
  </joint>
  <transmission name="t1"><type>transmission_interface/SimpleTransmission</type>
    <joint name="j1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="m1"><mechanicalReduction>1</mechanicalReduction></actuator></transmission>
  <gazebo reference="l1"><material>Gazebo/Grey</material></gazebo>
  <gazebo><plugin name="ros_control" filename="libgazebo_ros_control.so"/></gazebo>
</robot>
"#;

fn messy() -> RobotModel {
    let (_dir, path) = common::temp_file("messy.urdf", MESSY);
    RobotModel::from_file(&path).expect("messy URDF loads")
}

#[test]
fn messy_urdf_loads_with_a_warning_for_the_missing_mesh() {
    let m = messy();
    // The missing mesh has no shape, the cylinder is a primitive.
    let shapes = bimanual::robot::CollisionModel::for_model(&m, |_| 0.0);
    assert_eq!(
        shapes.summary,
        bimanual::robot::ShapeSummary {
            primitives: 1,
            mesh_hulls: 0,
            skipped: 1
        }
    );
    assert_eq!(m.links[m.root].name, "base");
    assert!(
        m.warnings
            .iter()
            .any(|w| w.contains("l1.stl") && w.contains("not on disk")),
        "{:?}",
        m.warnings
    );
    let j2 = m.joint("j2").expect("j2");
    assert_eq!(m.joints[j2].kind, JointKind::Continuous);
    assert_eq!(
        m.joints[j2].limits.lower, None,
        "continuous joints have no position limits"
    );
    let j3 = m.joint("j3").expect("j3");
    assert_eq!(m.joints[j3].limits.velocity, Some(0.5));
}

#[test]
fn chain_follows_the_tree_and_resolves_mimic_joints() {
    let m = messy();
    let chain = KinematicChain::new(&m, "base", "finger", |_| 0.0).expect("chain");
    // File order is j3, finger_joint, j2, j1; the chain is j1, j2, j3 and the finger adds
    // 2 x (its leader j1) to j1's column: no variable of its own.
    assert_eq!(chain.joint_names().collect::<Vec<_>>(), ["j1", "j2", "j3"]);
    let (q1, q2, q3) = (0.4, 0.7, 0.05);
    let mut st = chain.state();
    chain.forward_with_jacobian(&[q1, q2, q3], &mut st).expect("fk");
    // By hand: j1 turns about z at (0,0,0.1); j2 about y at (0,0,0.4) in l1's frame; the slider
    // moves 0.05 along l2's x, 0.2 up l2's z. The finger turns about z by 2 q1 + 0.1.
    let (c1, s1, c2, s2) = (q1.cos(), q1.sin(), q2.cos(), q2.sin());
    let p_l2 = Vector3::new(q3 * c2 + 0.2 * s2, 0.0, -q3 * s2 + 0.2 * c2); // in l2's parent (l1) axes
    let p = Vector3::new(c1 * p_l2.x - s1 * p_l2.y, s1 * p_l2.x + c1 * p_l2.y, 0.4 + p_l2.z);
    // Exact formulas on both sides: agreement to round-off.
    assert_relative_eq!(st.tip_position(), p, epsilon = 1e-14);
    // The finger's z axis is l2's z: tilted by q2 about y, then yawed by q1.
    let z_axis = st.tip_rotation().column(2).into_owned();
    assert_relative_eq!(z_axis, Vector3::new(c1 * s2, s1 * s2, c2), epsilon = 1e-14);
    // Angular Jacobian column of j1 = (1 + 2) z: j1 and, through the mimic, the finger.
    // The finger's axis is l3's z = (c1 s2, s1 s2, c2).
    let w1 = st.jacobian.fixed_slice::<3, 1>(3, 0).into_owned();
    assert_relative_eq!(
        w1,
        Vector3::z() + 2.0 * Vector3::new(c1 * s2, s1 * s2, c2),
        epsilon = 1e-14
    );
}

#[test]
fn xacro_is_rejected_with_a_hint() {
    let (_d, p) = common::temp_file("arm.urdf.xacro", "<robot name='x'><link name='a'/></robot>");
    let e = RobotModel::from_file(&p).expect_err("xacro file name");
    assert!(matches!(e, RobotError::Xacro { .. }));
    assert!(e.to_string().contains("expand it first"), "{e}");
    let (_d, p) = common::temp_file(
        "arm.urdf",
        "<robot name='x' xmlns:xacro='http://www.ros.org/wiki/xacro'><xacro:include filename='a.xacro'/><link name='a'/></robot>",
    );
    assert!(matches!(RobotModel::from_file(&p), Err(RobotError::Xacro { .. })));
}

#[test]
fn bad_names_and_trees_are_clear_errors() {
    let m = messy();
    let e = KinematicChain::new(&m, "base", "no_such_link", |_| 0.0).expect_err("unknown link");
    assert!(
        matches!(e, RobotError::UnknownLink { ref link, .. } if link == "no_such_link"),
        "{e}"
    );
    let e = KinematicChain::new(&m, "l3", "l1", |_| 0.0).expect_err("base below tip");
    assert!(matches!(e, RobotError::NotAncestor { .. }), "{e}");
    let chain = KinematicChain::new(&m, "base", "l3", |_| 0.0).expect("chain");
    assert!(matches!(
        chain.joint_index("nope"),
        Err(RobotError::UnknownJoint { .. })
    ));
    let mut st = chain.state();
    assert!(matches!(
        chain.forward(&[0.0], &mut st),
        Err(RobotError::Dimension { expected: 3, got: 1 })
    ));

    let two_parents = "<robot name='x'><link name='a'/><link name='b'/><link name='c'/>\
        <joint name='j1' type='fixed'><parent link='a'/><child link='c'/></joint>\
        <joint name='j2' type='fixed'><parent link='b'/><child link='c'/></joint></robot>";
    let (_d, p) = common::temp_file("t.urdf", two_parents);
    let e = RobotModel::from_file(&p).expect_err("two parents");
    assert!(e.to_string().contains("child of two joints"), "{e}");
    let dangling = "<robot name='x'><link name='a'/>\
        <joint name='j1' type='fixed'><parent link='a'/><child link='zz'/></joint></robot>";
    let (_d, p) = common::temp_file("t.urdf", dangling);
    assert!(RobotModel::from_file(&p)
        .expect_err("dangling")
        .to_string()
        .contains("`zz`"));
    let bad_mimic = "<robot name='x'><link name='a'/><link name='b'/>\
        <joint name='j1' type='revolute'><parent link='a'/><child link='b'/>\
        <limit lower='-1' upper='1' effort='1' velocity='1'/><mimic joint='ghost'/></joint></robot>";
    let (_d, p) = common::temp_file("t.urdf", bad_mimic);
    assert!(RobotModel::from_file(&p)
        .expect_err("mimic")
        .to_string()
        .contains("ghost"));
    let (_d, p) = common::temp_file("t.urdf", "<robot name='x'><link name='a'>");
    assert!(matches!(
        RobotModel::from_file(&p),
        Err(RobotError::UrdfParse { .. })
    ));
    assert!(matches!(
        RobotModel::from_file("/nonexistent/robot.urdf"),
        Err(RobotError::Io { .. })
    ));
}

#[test]
fn dual_arm_config_errors_name_the_problem() {
    let robots = common::root().join("robots");
    let cfg = std::fs::read_to_string(robots.join("dual_panda.toml")).expect("toml");
    let urdf = robots.join("dual_panda.urdf");
    let with = |from: &str, to: &str| {
        let text = cfg
            .replace(from, to)
            .replace("urdf = \"dual_panda.urdf\"", &format!("urdf = {:?}", urdf));
        let (d, p) = common::temp_file("r.toml", &text);
        let r = bimanual::robot::DualArm::from_config_file(&p);
        drop(d);
        r
    };
    let e = with("tip = \"left_hand\"", "tip = \"left_paw\"").expect_err("unknown tip");
    assert!(e.to_string().contains("left_paw"), "{e}");
    let e = with("left_joint4 = -2.2", "left_joint4 = 0.5").expect_err("rest outside limits");
    assert!(e.to_string().contains("outside its limits"), "{e}");
    let e = with("left_joint4 = -2.2", "left_elbow = -2.2").expect_err("unknown joint");
    assert!(e.to_string().contains("left_elbow"), "{e}");
    let e = with(
        "base = \"torso\"\ntip = \"right_hand\"",
        "base = \"right_hand\"\ntip = \"torso\"",
    )
    .expect_err("base below tip");
    assert!(e.to_string().contains("not an ancestor"), "{e}");
    // Cross-checks of keys that name things elsewhere in the robot (exit 2 at load, not a
    // failed job later): a shoulder link of the other arm; a rest value outside its joint's
    // limits for a joint that is not in the arm's chain (the arm stops at link 4, joint 6 is
    // held: [-0.0175, 3.7525]); a [retarget] value out of range.
    let e = with("shoulder = \"left_link2\"", "shoulder = \"right_link2\"")
        .expect_err("a shoulder on the other arm");
    assert!(e.to_string().contains("[left] shoulder = \"right_link2\""), "{e}");
    let short = format!(
        "name = \"t\"\nurdf = {urdf:?}\n[left]\nbase = \"torso\"\ntip = \"left_link4\"\n\
         rest = {{ left_joint6 = 9.0 }}\n[right]\nbase = \"torso\"\ntip = \"right_hand\"\n"
    );
    let (_d, p) = common::temp_file("short.toml", &short);
    let e =
        bimanual::robot::DualArm::from_config_file(&p).expect_err("a held joint's rest outside its limits");
    assert!(
        e.to_string()
            .contains("rest position 9 of joint `left_joint6` is outside its limits"),
        "{e}"
    );
    let e = with("ignore = []", "ignore = []\n\n[retarget]\nscale = -inf").expect_err("scale -inf");
    assert!(e.to_string().contains("[retarget] scale"), "{e}");
    // A turn beyond half a revolution (4 rad > π) is refused by name.
    let e = with("ignore = []", "ignore = []\n\n[retarget]\nyaw = 4.0").expect_err("yaw 4 rad");
    assert!(e.to_string().contains("[retarget] yaw"), "{e}");
    assert!(with("ignore = []", "ignore = []\n\n[retarget]\nyaw = -0.3").is_ok());
}

/// A unit cube as OBJ text, centred at the origin.
fn cube_obj() -> String {
    let mut s = String::new();
    for x in [-0.5, 0.5] {
        for y in [-0.5, 0.5] {
            for z in [-0.5, 0.5] {
                s.push_str(&format!("v {x} {y} {z}\n"));
            }
        }
    }
    s.push_str("f 1 2 4 3\nf 5 6 8 7\nf 1 2 6 5\nf 3 4 8 7\nf 1 3 7 5\nf 2 4 8 6\n");
    s
}

/// A binary STL of one triangle per face of a tetrahedron with vertices `v`.
fn tetra_stl(v: [[f32; 3]; 4]) -> Vec<u8> {
    let faces = [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]];
    let mut b = vec![0u8; 80];
    b.extend_from_slice(&(faces.len() as u32).to_le_bytes());
    for f in faces {
        b.extend_from_slice(&[0u8; 12]); // normal (unused)
        for &i in &f {
            for c in v[i] {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        b.extend_from_slice(&[0u8; 2]);
    }
    b
}

#[test]
fn meshes_on_disk_become_convex_hull_shapes() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(dir.path().join("meshes")).unwrap();
    std::fs::write(dir.path().join("meshes/cube.obj"), cube_obj()).unwrap();
    // A tetrahedron whose vertex (0, 0, 0) is the point nearest the cube.
    std::fs::write(
        dir.path().join("meshes/tetra.stl"),
        tetra_stl([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
    )
    .unwrap();
    let urdf = r#"<robot name="m"><link name="base"><collision><geometry><mesh filename="meshes/cube.obj"/></geometry></collision></link>
      <link name="arm"><collision><geometry><mesh filename="package://pkg/meshes/tetra.stl" scale="1 1 1"/></geometry></collision></link>
      <link name="mid"/><joint name="f" type="prismatic"><parent link="base"/><child link="mid"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="j" type="prismatic"><parent link="mid"/><child link="arm"/><origin xyz="1.5 0 0"/><axis xyz="1 0 0"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"#;
    let path = dir.path().join("m.urdf");
    std::fs::write(&path, urdf).unwrap();
    let model = RobotModel::from_file(&path).unwrap();
    assert!(
        model.warnings.is_empty(),
        "both meshes are found: {:?}",
        model.warnings
    );
    let shapes = bimanual::robot::CollisionModel::for_model(&model, |_| 0.0);
    assert_eq!(shapes.body_count(), 2);
    // What the report's `robot.collision_shapes` says: two meshes as hulls, nothing else.
    assert_eq!(
        shapes.summary,
        bimanual::robot::ShapeSummary {
            primitives: 0,
            mesh_hulls: 2,
            skipped: 0
        }
    );
    let base = KinematicChain::new(&model, "base", "base", |_| 0.0)
        .unwrap()
        .state();
    // (Links joined by a single movable joint, or fixed to either side of one, are never
    // checked; the movable joint `f` to `mid` separates these two.)
    // Within 10 m every pair is reported: the cube's face x = 0.5 and the tetrahedron's vertex
    // at x = 1.5 are 1.0 apart (hand-derived; GJK converges to ~1e-10 on polytopes).
    let (count, pairs) = shapes.collisions(&base, &base, 10.0, 10);
    assert_eq!((count, pairs.len()), (1, 1));
    assert!((pairs[0].distance - 1.0).abs() < 1e-9, "{:?}", pairs[0]);
    assert!((pairs[0].point_b - bimanual::Point3::new(1.5, 0.0, 0.0)).norm() < 1e-9);
}

#[test]
fn check_skips_chains_through_floating_joints() {
    let urdf = "<robot name='f'><link name='world'/><link name='base'/><link name='arm'/>\
        <joint name='free' type='floating'><parent link='world'/><child link='base'/></joint>\
        <joint name='j' type='revolute'><parent link='base'/><child link='arm'/><origin xyz='0 0 0.5'/>\
        <limit lower='-1' upper='1' effort='1' velocity='1'/></joint></robot>";
    let (_d, p) = common::temp_file("f.urdf", urdf);
    let model = RobotModel::from_file(&p).unwrap();
    let report = bimanual::robot::check_model(&model, 5, 1).expect("no error for a floating base");
    assert!(report.chains.is_empty());
    assert!(
        report.warnings.iter().any(|w| w.contains("floating")),
        "{:?}",
        report.warnings
    );
    // A chain that starts below the floating joint is fine.
    let chain = KinematicChain::new(&model, "base", "arm", |_| 0.0).unwrap();
    assert_eq!(chain.dof(), 1);
}

#[test]
fn unnamed_joints_rest_at_zero_or_mid_range_where_zero_is_at_a_limit() {
    // j1's range [−1, 1] holds 0; j2's [0.5, 1.5] does not (rest at the middle, 1.0); j3's
    // [0, 2] has 0 at its lower limit, where the joint could move one way only (rest 1.0).
    let urdf = "<robot name='r'><link name='base'/><link name='a'/><link name='b'/><link name='c'/>\
        <joint name='j1' type='revolute'><parent link='base'/><child link='a'/><axis xyz='0 0 1'/>\
          <limit lower='-1' upper='1' effort='1' velocity='1'/></joint>\
        <joint name='j2' type='revolute'><parent link='a'/><child link='b'/><origin xyz='0.3 0 0'/><axis xyz='0 0 1'/>\
          <limit lower='0.5' upper='1.5' effort='1' velocity='1'/></joint>\
        <joint name='j3' type='revolute'><parent link='b'/><child link='c'/><origin xyz='0.3 0 0'/><axis xyz='0 0 1'/>\
          <limit lower='0' upper='2' effort='1' velocity='1'/></joint></robot>";
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("r.urdf"), urdf).unwrap();
    let toml =
        "name = 'r'\nurdf = 'r.urdf'\n[left]\nbase = 'base'\ntip = 'c'\n[right]\nbase = 'base'\ntip = 'c'\n";
    std::fs::write(dir.path().join("r.toml"), toml).unwrap();
    // Both "arms" share joints, which a dual arm refuses: read the rest through the model.
    let e = bimanual::robot::DualArm::from_config_file(dir.path().join("r.toml")).unwrap_err();
    assert!(e.to_string().contains("share"), "{e}");
    let toml =
        "name = 'r'\nurdf = 'r.urdf'\n[left]\nbase = 'base'\ntip = 'b'\n[right]\nbase = 'b'\ntip = 'c'\n";
    std::fs::write(dir.path().join("r.toml"), toml).unwrap();
    let robot = bimanual::robot::DualArm::from_config_file(dir.path().join("r.toml")).unwrap();
    assert_eq!(robot.left.rest, vec![0.0, 1.0]);
    assert_eq!(robot.right.rest, vec![1.0]);
}

#[test]
fn srdf_pairs_are_read() {
    let dir = tempfile::tempdir().unwrap();
    let srdf = "<robot name='r'><disable_collisions link1='a' link2='b' reason='Adjacent'/>\
        <disable_collisions link1='c' link2='d' reason='Never'/><group name='g'/></robot>";
    std::fs::write(dir.path().join("r.srdf"), srdf).unwrap();
    let pairs = bimanual::robot::read_srdf_pairs(&dir.path().join("r.srdf")).unwrap();
    assert_eq!(
        pairs,
        vec![
            ["a".to_string(), "b".to_string()],
            ["c".to_string(), "d".to_string()]
        ]
    );
    let e = bimanual::robot::read_srdf_pairs(&dir.path().join("missing.srdf")).unwrap_err();
    assert!(e.to_string().contains("missing.srdf"), "{e}");
}

#[test]
fn rest_collisions_are_every_touching_pair_and_the_deepest_listed() {
    // A star of 80 leaves with spheres of radius 0.05 at random points of a 0.6 m cube: the
    // sweep's count must equal the pairs whose centres are closer than 0.1 m (sphere–sphere
    // distance |c₁ − c₂| − 2r, by hand), and the listed ones the smallest of those distances.
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let centres: Vec<[f64; 3]> = (0..80)
        .map(|_| [0.0; 3].map(|_: f64| rng.random_range(0.0..0.6)))
        .collect();
    let mut urdf = String::from("<robot name='s'><link name='l0'/>");
    for (i, c) in centres.iter().enumerate() {
        urdf.push_str(&format!(
            "<link name='l{n}'><collision><geometry><sphere radius='0.05'/></geometry></collision></link>\
             <joint name='j{n}' type='revolute'><parent link='l0'/><child link='l{n}'/>\
             <origin xyz='{} {} {}'/><axis xyz='0 0 1'/>\
             <limit lower='-1' upper='1' effort='1' velocity='1'/></joint>",
            c[0],
            c[1],
            c[2],
            n = i + 1
        ));
    }
    urdf.push_str("</robot>");
    let (_d, p) = common::temp_file("s.urdf", &urdf);
    let model = RobotModel::from_file(&p).unwrap();
    let shapes = bimanual::robot::CollisionModel::for_model(&model, |_| 0.0);
    let root = KinematicChain::new(&model, "l0", "l0", |_| 0.0).unwrap().state();
    let mut want: Vec<f64> = Vec::new();
    for a in 0..centres.len() {
        for b in a + 1..centres.len() {
            let d: f64 = (0..3)
                .map(|k| (centres[a][k] - centres[b][k]).powi(2))
                .sum::<f64>()
                .sqrt()
                - 0.1;
            if d <= 0.0 {
                want.push(d);
            }
        }
    }
    want.sort_by(f64::total_cmp);
    assert!(
        want.len() > 10,
        "the cloud is dense enough to test: {} pairs",
        want.len()
    );
    let (count, listed) = shapes.collisions(&root, &root, 0.0, 10);
    assert_eq!(count, want.len());
    assert_eq!(listed.len(), 10);
    for (got, want) in listed.iter().zip(&want) {
        // Sphere–sphere contact in parry is closed form: rounding only.
        assert!((got.distance - want).abs() < 1e-12, "{} vs {want}", got.distance);
    }
}
