//! Loads the bundled dual Panda, evaluates both arms at their rest posture and checks the
//! Jacobian against central finite differences and the arm–arm clearance. Asserts its results.

use bimanual::arms::Side;
use bimanual::robot::{jacobian_fd_error, CollisionModel, DualArm, RobotError};

fn main() -> Result<(), RobotError> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/robots/dual_panda.toml");
    let robot = DualArm::from_config_file(path)?;
    let mut states = Vec::new();
    for side in Side::BOTH {
        let arm = robot.arm(side);
        let mut st = arm.chain.state();
        let err = jacobian_fd_error(&arm.chain, &arm.rest, 1e-6, &mut st)?;
        let p = st.tip_position();
        println!(
            "{:>5} tip at ({:.4}, {:.4}, {:.4}) m, |J - J_fd| = {err:.2e}",
            side.name(),
            p.x,
            p.y,
            p.z
        );
        // Central differences: truncation ~1e-12, round-off ~1e-10; 1e-7 flags a wrong column.
        assert!(err < 1e-7);
        states.push(st);
    }
    // The rest posture is symmetric about the torso's x-z plane.
    let (l, r) = (states[0].tip_position(), states[1].tip_position());
    assert!((l.y + r.y).abs() < 1e-12 && (l.x - r.x).abs() < 1e-12 && (l.z - r.z).abs() < 1e-12);
    let shapes = CollisionModel::new(&robot);
    let d = shapes
        .min_arm_distance(&states[0], &states[1])
        .expect("both arms have shapes");
    println!(
        "arm–arm clearance {:.4} m between {} and {}",
        d.distance, d.link_a, d.link_b
    );
    assert!(d.distance > 0.0);
    Ok(())
}
