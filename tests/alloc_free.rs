//! The IK's hot loop allocates nothing: FK + Jacobians of both arms, the dual-arm QP filled in
//! place and solved on the closed-form path, and the arm–arm pair search once its buffer has
//! grown. Counted by a global allocator that counts only while this thread has armed it.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use bimanual::ik::{DualArmProblem, StepInput, StepPath, StepSettings, StepSolver, StepStatus};
use bimanual::robot::{ArmPair, CollisionModel, DualArm};

struct Counting;

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if ARMED.with(Cell::get) {
            COUNT.with(|c| c.set(c.get() + 1));
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if ARMED.with(Cell::get) {
            COUNT.with(|c| c.set(c.get() + 1));
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `f` on this thread.
fn allocations(f: impl FnOnce()) -> usize {
    COUNT.with(|c| c.set(0));
    ARMED.with(|a| a.set(true));
    f();
    ARMED.with(|a| a.set(false));
    COUNT.with(Cell::get)
}

#[test]
fn the_step_loop_allocates_nothing() {
    let robot =
        DualArm::from_config_file(concat!(env!("CARGO_MANIFEST_DIR"), "/robots/dual_anthro.toml")).unwrap();
    let shapes = CollisionModel::new(&robot);
    // Pose tasks, posture, elbows, the relative position held, up to 4 arm–arm rows.
    let settings = StepSettings {
        dt: 0.01,
        orientation_weight: 0.1,
        elbow_weight: 1e-4,
        hold_relative: true,
        max_pairs: 4,
        influence_distance: 10.0,
        ..StepSettings::default()
    };
    let mut problem = DualArmProblem::new(&robot, &settings).unwrap();
    let (n, m_eq, m_in) = problem.qp.shape();
    let mut solver = StepSolver::new(n, m_eq, m_in);
    let nl = robot.left.chain.dof();
    let mut st = [robot.left.chain.state(), robot.right.chain.state()];
    let mut q: Vec<f64> = robot.left.rest.iter().chain(&robot.right.rest).copied().collect();
    let mut q0 = q.clone();
    robot.left.chain.forward(&q[..nl], &mut st[0]).unwrap();
    robot.right.chain.forward(&q[nl..], &mut st[1]).unwrap();
    let start = [st[0].tip_pose(), st[1].tip_pose()];
    let elbows = problem.elbow_positions([&st[0], &st[1]]).map(|e| e.unwrap());
    let mut pairs: Vec<ArmPair> = Vec::with_capacity(64);
    let mut closed_form = 0;
    let count = allocations(|| {
        for k in 0..500 {
            let dz = 0.03 * (k as f64 * 0.02).sin();
            let mut targets = start;
            for t in &mut targets {
                t.translation.vector.z += dz;
            }
            robot
                .left
                .chain
                .forward_with_jacobian(&q[..nl], &mut st[0])
                .unwrap();
            robot
                .right
                .chain
                .forward_with_jacobian(&q[nl..], &mut st[1])
                .unwrap();
            shapes.arm_pairs(&st[0], &st[1], settings.influence_distance, &mut pairs);
            pairs.sort_unstable_by(|a, b| a.distance.total_cmp(&b.distance));
            q0.copy_from_slice(&q);
            let input = StepInput {
                elbows: Some(elbows),
                pairs: &pairs,
                ..StepInput::tips(&q0, &q, [&st[0], &st[1]], [&targets[0], &targets[1]])
            };
            problem.fill(&robot, &input, &settings);
            if solver.solve(&problem.qp) == StepStatus::Solved(StepPath::ClosedForm) {
                closed_form += 1;
            }
            for (qi, d) in q.iter_mut().zip(solver.solution().iter()) {
                *qi += d;
            }
        }
    });
    // The loop must have stayed on the fast path for the claim to mean anything.
    assert!(closed_form == 500, "closed-form steps {closed_form}/500");
    assert_eq!(count, 0, "allocations in 500 steps");
}
