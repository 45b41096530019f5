//! The IK's hot loop allocates nothing: `ik::Tracker::step`, the code `ik::track` runs per time
//! step (FK + Jacobians of both arms, the arm–arm pair search, the dual-arm QP filled in place
//! and solved on the closed-form path, the parry check of each increment). Counted by a global
//! allocator that counts only while this thread has armed it.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use bimanual::ik::{StepClock, Tracker};
use bimanual::pipeline::{run, Job};
use bimanual::robot::CollisionModel;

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

/// Sample `k`'s clock on `times` (the approach's, without a time step, at `k = 0`).
fn clock_at(k: usize, times: &[f64]) -> StepClock {
    StepClock::new(k, times.len(), times[k], k.checked_sub(1).map(|j| times[j]))
}

#[test]
fn the_tracker_step_allocates_nothing() {
    // The real per-step path: the default job's targets, tracked by `Tracker::step` with the
    // job's own settings (pose tasks, elbows, posture, the box's relative pose held, up to 4
    // arm–arm rows, the parry check of every increment); without the damped pass, so that
    // the job's written path is its first pass, the one compared below.
    let mut job = Job::default();
    job.ik.motion_weight = 0.0;
    let r = run(&job).unwrap();
    let shapes = CollisionModel::new(&r.robot);
    let settings = r.report.robot.settings;
    let times = &r.paths.left.shoulder.times;
    let count = r.targets.len();
    // The first pass's settings, then the damped pass's (the step's motion damped too).
    let mut damped = settings;
    damped.step.motion_weight = bimanual::pipeline::MOTION_WEIGHT;
    for (pass, settings) in [("first", settings), ("damped", damped)] {
        let mut tracker = Tracker::new(&r.robot, Some(&shapes), &settings).unwrap();
        let (mut checked, mut q_trace) = (0, Vec::new());
        for (k, target) in r.targets.iter().enumerate() {
            let clock = clock_at(k, times);
            let clarabel_before = tracker.clarabel_calls();
            let mut record = None;
            let n = allocations(|| record = Some(tracker.step(&clock, target.as_ref()).unwrap()));
            // Clarabel's own solve may allocate inside the crate; every step that stayed on
            // the closed-form path must allocate nothing.
            if tracker.clarabel_calls() == clarabel_before {
                assert_eq!(
                    n,
                    0,
                    "{pass} pass: allocations at step {k} ({:?})",
                    record.map(|s| s.status)
                );
                checked += 1;
            }
            q_trace.extend_from_slice(tracker.q());
        }
        assert!(
            checked >= 90,
            "{pass} pass: only {checked} of {count} steps stayed on the closed-form path"
        );
        if pass == "first" {
            // And it is the same path the job took: the same joint values at every step.
            let worst = q_trace
                .iter()
                .zip(&r.tracked.positions)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(worst == 0.0, "tracker and job differ by {worst}");
        }
    }
}

#[test]
fn the_tracker_step_with_obstacle_rows_allocates_nothing() {
    // As above, with a sphere 9 cm in front of the carried object (0.2 m deep) at the middle
    // of the job: the body–obstacle rows (links and the object placed at every iteration, the
    // parry check of every increment against the obstacle) on every step that stays on the
    // closed-form path, and on at least half of the steps the object is within the rows'
    // reach of the sphere (so the rows are built, not skipped).
    let r = run(&Job::default()).unwrap();
    let count = r.targets.len();
    let mid = r.targets[count / 2].as_ref().unwrap();
    let c = (mid.left.position + mid.right.position) * 0.5 + bimanual::Vector3::new(0.22, 0.0, 0.0);
    let scene = bimanual::scene::Scene::from_toml(
        &format!(
            "[[sphere]]\ncenter = [{}, {}, {}]\nradius = 0.03\n",
            c.x, c.y, c.z
        ),
        "scene",
    )
    .unwrap();
    let object = bimanual::scene::CarriedObject { size: [0.2, 0.2] };
    let shapes = CollisionModel::new(&r.robot).with_scene(scene, Some(object.clone()));
    let mut settings = r.report.robot.settings;
    settings.step.obstacle_rows = 16;
    settings.step.obstacle_distance = 0.035;
    let mut tracker = Tracker::new(&r.robot, Some(&shapes), &settings).unwrap();
    let times = &r.paths.left.shoulder.times;
    let (mut checked, mut near) = (0, 0);
    let mut st = [r.robot.left.chain.state(), r.robot.right.chain.state()];
    let nl = r.robot.left.chain.dof();
    for (k, target) in r.targets.iter().enumerate() {
        let clock = clock_at(k, times);
        let clarabel_before = tracker.clarabel_calls();
        let n = allocations(|| {
            tracker.step(&clock, target.as_ref()).unwrap();
        });
        if tracker.clarabel_calls() == clarabel_before {
            assert_eq!(n, 0, "allocations at step {k}");
            checked += 1;
        }
        let q = tracker.q();
        r.robot.left.chain.forward(&q[..nl], &mut st[0]).unwrap();
        r.robot.right.chain.forward(&q[nl..], &mut st[1]).unwrap();
        let d = shapes.clearances(&st[0], &st[1], 0.0)[0].object.unwrap();
        near += usize::from(d < 0.035 + 0.08);
    }
    assert!(
        checked >= 90,
        "only {checked} of {count} steps stayed on the closed-form path"
    );
    assert!(
        2 * near >= count,
        "the object came near the sphere at {near} of {count} steps"
    );
}
