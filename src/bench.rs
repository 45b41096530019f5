//! The speed figures of `bimanual bench`, measured on the user's machine: FK + Jacobians, the
//! per-step QP, DMP learning and rollout (3-D and 27-D), a BLF-constrained rollout and the whole
//! default job.
//!
//! Each figure is the median over batches of the per-call time (a batch amortises the clock
//! read), so one slow batch (a context switch) does not move it. Speed goals are checked here,
//! never by a timed test.

use std::hint::black_box;
use std::time::Instant;

use rand::SeedableRng;
use serde_json::{Map, Value};

use crate::arms::Side;
use crate::blf::{
    constrained_rollout_into, BlfError, BlfGains, BlfWorkspace, ConstrainedTrajectory, Constraint,
    CubicSpline, PathReference, SplineEnds, SplineError,
};
use crate::dmp::{Demo, Dmp, DmpError, DmpSettings, RolloutWorkspace, Trajectory};
use crate::pipeline::PipelineError;
use crate::robot::{random_joint_value, DualArm, RobotError};

/// Why a benchmark could not run (each a bug: the benchmark's inputs are fixed).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BenchError {
    /// FK failed.
    #[error("bench FK: {0}")]
    Robot(#[from] RobotError),
    /// A DMP could not be learned or rolled out.
    #[error("bench DMP: {0}")]
    Dmp(#[from] DmpError),
    /// The referring path could not be built.
    #[error("bench spline: {0}")]
    Spline(#[from] SplineError),
    /// The constrained rollout failed.
    #[error("bench BLF: {0}")]
    Blf(#[from] BlfError),
    /// The default job failed.
    #[error("bench job: {0}")]
    Pipeline(#[from] PipelineError),
    /// The timing of the path failed.
    #[error("bench timing: {0}")]
    Timing(#[from] crate::trajectory::TrajectoryError),
    /// The batch bench's files or batch failed.
    #[error("bench batch: {0}")]
    Output(String),
}

/// Every figure on `robot`'s arms (and the default job), by name: medians in µs (`_us`) or ms
/// (`_ms`), and the arms' `dof`.
///
/// # Errors
/// [`BenchError`].
pub fn figures(robot: &DualArm) -> Result<Map<String, Value>, BenchError> {
    let mut figures = Map::new();
    // FK of both tips plus both Jacobians, at random configurations inside the limits.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let configs: Vec<[Vec<f64>; 2]> = (0..64)
        .map(|_| {
            Side::BOTH.map(|s| {
                robot
                    .arm(s)
                    .chain
                    .joints()
                    .iter()
                    .map(|j| random_joint_value(j.kind, j.limits.lower, j.limits.upper, &mut rng))
                    .collect()
            })
        })
        .collect();
    let (mut ls, mut rs) = (robot.left.chain.state(), robot.right.chain.state());
    let mut k = 0;
    let mut failed = None;
    let fk = median_us(300, 200, || {
        let [ql, qr] = &configs[k % configs.len()];
        k += 1;
        if let Err(e) = robot.left.chain.forward_with_jacobian(black_box(ql), &mut ls) {
            failed = Some(e);
        }
        if let Err(e) = robot.right.chain.forward_with_jacobian(black_box(qr), &mut rs) {
            failed = Some(e);
        }
        black_box((&ls.jacobian, &rs.jacobian));
    });
    if let Some(e) = failed {
        return Err(e.into());
    }
    figures.insert("fk_jacobian_us".into(), Value::from(fk));
    figures.insert(
        "dof".into(),
        Value::from(format!("{}+{}", robot.left.chain.dof(), robot.right.chain.dof())),
    );

    ik_figures(robot, &mut figures)?;
    dmp_figures(&mut figures)?;
    retarget_figure(&mut figures)?;
    generate_figures(&mut figures)?;
    placement_figure(&mut figures)?;
    timing_figure(&mut figures)?;
    check_tree_figure(&mut figures)?;
    Ok(figures)
}

/// Median time per call in microseconds of `f`, over `batches` batches of `per_batch` calls.
pub fn median_us(batches: usize, per_batch: usize, mut f: impl FnMut()) -> f64 {
    for _ in 0..per_batch {
        f(); // warm-up
    }
    let mut times: Vec<f64> = (0..batches)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..per_batch {
                f();
            }
            t.elapsed().as_secs_f64() * 1e6 / per_batch as f64
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

/// A smooth demonstration of `dim` dimensions, 200 samples at dt = 0.01 (the figures quoted for
/// movement_primitives are for this size).
fn bench_demo(dim: usize) -> (Vec<f64>, Vec<f64>) {
    let n = 200;
    let times: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
    let big_t = times[n - 1];
    let mut pos = Vec::with_capacity(n * dim);
    for &t in &times {
        let u = t / big_t;
        let s = 10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5);
        for q in 0..dim {
            pos.push(0.1 * q as f64 + 0.4 * s + 0.05 * (2.0 * std::f64::consts::PI * u + q as f64).sin());
        }
    }
    (times, pos)
}

fn dmp_figures(figures: &mut Map<String, Value>) -> Result<(), BenchError> {
    let settings = DmpSettings {
        n_basis: 50,
        ..DmpSettings::default()
    };
    for (dim, suffix) in [(3, ""), (27, "_27d")] {
        let (times, pos) = bench_demo(dim);
        let demo = [Demo {
            times: &times,
            positions: &pos,
            weights: None,
        }];
        let mut failed = None;
        let learn = median_us(200, 20, || {
            if let Err(e) = Dmp::learn(black_box(&demo), dim, settings) {
                failed = Some(e);
            }
        });
        let dmp = Dmp::learn(&demo, dim, settings)?;
        let plan = dmp.plan(0.01);
        let mut ws = RolloutWorkspace::new(&dmp);
        let mut out = Trajectory::default();
        let rollout = median_us(200, 20, || {
            if let Err(e) = dmp.rollout_into(black_box(&plan), &mut ws, &mut out) {
                failed = Some(e);
            }
            black_box(&out);
        });
        if let Some(e) = failed {
            return Err(e.into());
        }
        figures.insert(format!("dmp_learn{suffix}_us"), Value::from(learn));
        figures.insert(format!("dmp_rollout{suffix}_us"), Value::from(rollout));
        if dim == 3 {
            // The BLF-constrained rollout: the plain rollout shifted by 5 mm as the referring
            // path, margin 1 cm, active on the middle half.
            let plain = dmp.rollout(&plan)?;
            let shifted: Vec<f64> = plain.positions.iter().map(|v| v + 0.005).collect();
            let path = CubicSpline::new(&plain.times, &shifted, dim, &SplineEnds::Natural)
                .map_err(BenchError::Spline)?;
            let mut reference = PathReference {
                path,
                active: vec![(0.5, 1.5)],
            };
            let mut bws = BlfWorkspace::new(&dmp);
            let constraint = Constraint::within(0.01);
            let gains = BlfGains::default();
            let mut blf_failed = None;
            let mut traj = ConstrainedTrajectory::default();
            let blf = median_us(200, 10, || {
                if let Err(e) = constrained_rollout_into(
                    &dmp,
                    &plan,
                    &constraint,
                    &mut reference,
                    &gains,
                    &mut bws,
                    &mut traj,
                ) {
                    blf_failed = Some(e);
                }
                black_box(&traj);
            });
            if let Some(e) = blf_failed {
                return Err(e.into());
            }
            figures.insert("blf_rollout_us".into(), Value::from(blf));
        }
    }
    Ok(())
}

/// One QP step per call (FK + Jacobians + QP) tracking both tips moving together on a 5 cm
/// sinusoid in z from the rest pose: position and orientation tasks, posture weight 1e-3, joint
/// position and velocity limits, dt = 0.005; with and without the tips' relative position held
/// as an equality.
fn ik_figures(robot: &DualArm, figures: &mut Map<String, Value>) -> Result<(), BenchError> {
    use crate::ik::{DualArmProblem, StepInput, StepSettings, StepSolver};
    let nl = robot.left.chain.dof();
    let (mut sl, mut sr) = (robot.left.chain.state(), robot.right.chain.state());
    robot.left.chain.forward(&robot.left.rest, &mut sl)?;
    robot.right.chain.forward(&robot.right.rest, &mut sr)?;
    let start = [sl.tip_pose(), sr.tip_pose()];
    for (name, hold) in [("ik_step_us", false), ("ik_step_closed_chain_us", true)] {
        let settings = StepSettings {
            dt: 0.005,
            orientation_weight: 1.0,
            posture_weight: 1e-3,
            hold_relative: hold,
            ..StepSettings::default()
        };
        let mut problem = DualArmProblem::new(robot, &settings)?;
        let (n, m_eq, m_in) = problem.qp.shape();
        let mut solver = StepSolver::new(n, m_eq, m_in);
        let mut q: Vec<f64> = robot.left.rest.iter().chain(&robot.right.rest).copied().collect();
        let mut q0 = q.clone();
        let mut k = 0usize;
        let mut failed = None;
        let t = median_us(100, 20, || {
            let dz = 0.05 * (2.0 * std::f64::consts::PI * k as f64 * 0.005).sin();
            k += 1;
            let mut targets = start;
            for tg in &mut targets {
                tg.translation.vector.z += dz;
            }
            let (ql, qr) = q.split_at(nl);
            if let Err(e) = robot.left.chain.forward_with_jacobian(ql, &mut sl) {
                failed = Some(e);
                return;
            }
            if let Err(e) = robot.right.chain.forward_with_jacobian(qr, &mut sr) {
                failed = Some(e);
                return;
            }
            q0.copy_from_slice(&q);
            let input = StepInput::tips(&q0, &q, [&sl, &sr], [&targets[0], &targets[1]]);
            problem.fill(robot, &input, &settings);
            solver.solve(&problem.qp);
            for (qi, d) in q.iter_mut().zip(solver.solution().iter()) {
                *qi += d;
            }
            black_box(&q);
        });
        if let Some(e) = failed {
            return Err(e.into());
        }
        figures.insert(name.into(), Value::from(t));
    }
    Ok(())
}

/// The default main job (bundled demonstrations, bundled robot) without plots or files, and
/// the same job out of reach, in milliseconds: medians of 9 runs each, the two jobs run in
/// turn so that a change of the machine's load between them does not bias their ratio (run
/// one after the other, five of each, the same build's ratio read 2.3 to 3.1).
fn retarget_figure(figures: &mut Map<String, Value>) -> Result<(), BenchError> {
    let job = crate::pipeline::Job::default();
    // The same job with the motion placed 25 cm forward and 15 cm up of the shoulders, out of
    // reach at every step (issue 22's reproducer): a miss should cost no more than 2× the
    // job that reaches. The robot's files written to a temporary folder, as a user's TOML.
    let dir = Scratch::new("miss-bench")?;
    let (toml, urdf, name) = crate::robot::BundledRobot::DualAnthro.files();
    dir.write(&format!("{name}.urdf"), urdf)?;
    let far = dir.write(
        "far.toml",
        format!("{toml}\n[retarget]\noffset = [0.25, 0.0, 0.15]\n"),
    )?;
    let miss = crate::pipeline::Job {
        robot: crate::pipeline::RobotSource::File(far),
        ..crate::pipeline::Job::default()
    };
    let time = |job: &crate::pipeline::Job| -> Result<f64, BenchError> {
        let t = Instant::now();
        black_box(crate::pipeline::run(job)?);
        Ok(t.elapsed().as_secs_f64() * 1e3)
    };
    let (mut reaching, mut missing) = (Vec::new(), Vec::new());
    for _ in 0..9 {
        reaching.push(time(&job)?);
        missing.push(time(&miss)?);
    }
    let (reaching, missing) = (median(reaching), median(missing));
    figures.insert("retarget_ms".into(), Value::from(reaching));
    figures.insert("retarget_miss_ms".into(), Value::from(missing));
    figures.insert("miss_ratio".into(), Value::from(missing / reaching));
    Ok(())
}

/// The figure: `job`'s skill carried 4 s at 100 Hz on the bundled Panda pair to a new
/// goal with one sphere in the lifted object's way (the README's worked example).
///
/// # Errors
/// None with this scene (its text is fixed); a scene the reader refused, as a skill error.
pub(crate) fn sphere_carry(
    job: crate::pipeline::GenerateJob,
) -> Result<crate::pipeline::GenerateJob, BenchError> {
    let pose = |c: [f64; 3]| crate::pipeline::ObjectPose { centre: c, yaw: 0.0 };
    Ok(crate::pipeline::GenerateJob {
        robot: crate::pipeline::RobotSource::Bundled(crate::robot::BundledRobot::DualPanda),
        start: Some(pose([0.46, 0.0, 0.86])),
        goal: Some(pose([0.47, -0.22, 0.86])),
        scene: Some(
            crate::scene::Scene::from_toml(
                "[[sphere]]\ncenter = [0.40, -0.10, 1.15]\nradius = 0.04\n",
                "bench",
            )
            .map_err(|e| {
                BenchError::Pipeline(PipelineError::Skill(crate::skill::SkillError::Inconsistent(
                    e.to_string(),
                )))
            })?,
        ),
        ..job
    })
}

/// Skills: learning the bundled demonstrations' skill (after their correction), and a
/// generated carry of it on the bundled robot (the demonstrated start and goal at its body,
/// no files), and one around a sphere on the bundled Panda pair, in milliseconds: medians of 5
/// runs.
fn generate_figures(figures: &mut Map<String, Value>) -> Result<(), BenchError> {
    let h = crate::pipeline::human(&crate::pipeline::Job::default(), &mut |_| {})?;
    let mut learn = Vec::new();
    let mut skill = None;
    for _ in 0..5 {
        let t = Instant::now();
        let s = crate::skill::Skill::learn(&h.demonstrations, &h.corrected.settings, Vec::new())
            .map_err(|e| BenchError::Pipeline(PipelineError::Skill(e)))?;
        learn.push(t.elapsed().as_secs_f64() * 1e3);
        skill = Some(black_box(s));
    }
    let Some(skill) = skill else {
        return Ok(());
    };
    let job = crate::pipeline::GenerateJob::new(skill, "bundled", crate::pipeline::RobotSource::default());
    let mut generate = Vec::new();
    for _ in 0..5 {
        let t = Instant::now();
        black_box(crate::pipeline::generate(&job)?);
        generate.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let around = sphere_carry(job)?;
    let mut sphere = Vec::new();
    for _ in 0..5 {
        let t = Instant::now();
        black_box(crate::pipeline::generate(&around)?);
        sphere.push(t.elapsed().as_secs_f64() * 1e3);
    }
    figures.insert("skill_learn_ms".into(), Value::from(median(learn)));
    figures.insert("generate_ms".into(), Value::from(median(generate)));
    figures.insert("generate_sphere_ms".into(), Value::from(median(sphere)));
    Ok(())
}

/// The median of `v` (the upper of the middle two; NaN when empty).
fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// A folder of the system's temporary directory for one figure's files, named by `tag` and the
/// process, removed when dropped (best effort: a folder left behind is not worth failing the
/// bench for).
#[derive(Debug)]
struct Scratch(std::path::PathBuf);

impl Scratch {
    fn new(tag: &str) -> Result<Self, BenchError> {
        let dir = std::env::temp_dir().join(format!("bimanual-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).map_err(|e| Self::io(&dir, &e))?;
        Ok(Self(dir))
    }

    /// `name` inside the folder.
    fn path(&self, name: &str) -> std::path::PathBuf {
        self.0.join(name)
    }

    /// Writes `bytes` to `name` inside the folder (its parent folders made); returns its path.
    fn write(&self, name: &str, bytes: impl AsRef<[u8]>) -> Result<std::path::PathBuf, BenchError> {
        let path = self.path(name);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| Self::io(parent, &e))?;
        }
        std::fs::write(&path, bytes).map_err(|e| Self::io(&path, &e))?;
        Ok(path)
    }

    fn io(path: &std::path::Path, e: &std::io::Error) -> BenchError {
        BenchError::Output(format!("{}: {e}", path.display()))
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The placement search (scale × offset grid, palm axes) on the bundled demonstrations and the
/// bundled Panda pair (7+7; its TOML gives no `[retarget]` table, so the job searches), in
/// milliseconds as the job reports it: median of 3 runs. `placement_ms` is the search without
/// its check as run of the chosen placement, which is the tracking run's first pass (the
/// job's `timing.stages.placement_s`; before the search did that check, the tracking ran after
/// it); `placement_with_run_ms` the search's whole wall time, that check included. The
/// robot's files are written to a temporary folder for the job to read, and removed.
fn placement_figure(figures: &mut Map<String, Value>) -> Result<(), BenchError> {
    use crate::pipeline::{Job, RobotSource};
    let dir = Scratch::new("bench")?;
    let toml = dir.write("dual_panda.toml", include_str!("../robots/dual_panda.toml"))?;
    dir.write("dual_panda.urdf", include_str!("../robots/dual_panda.urdf"))?;
    let job = Job {
        robot: RobotSource::File(toml),
        ..Job::default()
    };
    let (mut times, mut with_run) = (Vec::new(), Vec::new());
    for _ in 0..3 {
        let r = crate::pipeline::run(&job)?;
        let (all, first) = r
            .report
            .robot
            .placement_search
            .map_or((0.0, 0.0), |p| (p.seconds, p.first_pass_seconds));
        times.push((all - first) * 1e3);
        with_run.push(all * 1e3);
    }
    figures.insert("placement_ms".into(), Value::from(median(times)));
    figures.insert("placement_with_run_ms".into(), Value::from(median(with_run)));
    Ok(())
}

/// `check --urdf` of a star tree of 1,500 leaves (root `l0`, links `l1`…`l1500` on revolute
/// joints from it, origin `0 0 0.01`, a sphere of radius 0.01 each: every pair of leaves in
/// contact), with the command's default 200 configurations per chain, in milliseconds: the goal
/// is ≤ 2 s, linear in the links.
fn check_tree_figure(figures: &mut Map<String, Value>) -> Result<(), BenchError> {
    use std::fmt::Write as _;
    const LEAVES: usize = 1500;
    let mut urdf = String::from("<robot name='star'><link name='l0'/>");
    for i in 1..=LEAVES {
        let _ = write!(
            urdf,
            "<link name='l{i}'><collision><geometry><sphere radius='0.01'/></geometry></collision></link>\
             <joint name='j{i}' type='revolute'><parent link='l0'/><child link='l{i}'/>\
             <origin xyz='0 0 0.01'/><axis xyz='0 0 1'/>\
             <limit lower='-1' upper='1' effort='1' velocity='1'/></joint>"
        );
    }
    urdf.push_str("</robot>");
    let dir = Scratch::new("bench-star")?;
    let path = dir.write("star.urdf", &urdf)?;
    let start = std::time::Instant::now();
    crate::robot::RobotModel::from_file(&path).and_then(|model| crate::robot::check_model(&model, 200, 1))?;
    let ms = start.elapsed().as_secs_f64() * 1e3;
    figures.insert("check_tree_1500_ms".into(), Value::from(ms));
    Ok(())
}

/// Timing a 14-joint path of 1,000 samples (4 s of demonstration at 250 Hz: each joint a sine
/// of its own frequency, 0.5 rad amplitude) along itself under Franka's published velocity,
/// acceleration and jerk limits, never faster than the demonstration, sampled at 250 Hz, in
/// milliseconds (spline, TOPP-RA passes, filter, sampling and the differenced checks with the
/// local slow-downs they ask for): median of 5 runs.
fn timing_figure(figures: &mut Map<String, Value>) -> Result<(), BenchError> {
    use crate::trajectory::param::{parameterize, JointPath, TimingOptions};
    use crate::trajectory::Limits;
    use crate::Real;
    let (n, m) = (1000, 14);
    let s: Vec<Real> = (0..n).map(|k| k as Real * 4.0 / (n - 1) as Real).collect();
    let mut q = Vec::with_capacity(n * m);
    for &t in &s {
        for j in 0..m {
            let f = 0.25 * (1.0 + j as Real / m as Real);
            q.push(0.5 * (std::f64::consts::TAU * f * t + j as Real).sin());
        }
    }
    let franka = [
        (15.0, 7500.0),
        (7.5, 3750.0),
        (10.0, 5000.0),
        (12.5, 6250.0),
        (15.0, 7500.0),
        (20.0, 10000.0),
        (20.0, 10000.0),
    ];
    let limits: Vec<Limits> = (0..m)
        .map(|j| Limits {
            lower: None,
            upper: None,
            velocity: 2.175,
            acceleration: franka[j % 7].0,
            jerk: franka[j % 7].1,
        })
        .collect();
    let names: Vec<String> = (0..m).map(|j| format!("j{j}")).collect();
    let options = TimingOptions {
        rate: 250.0,
        speed_cap: Some(1.0),
        max_duration: None,
    };
    let mut times = Vec::new();
    for _ in 0..5 {
        let t = Instant::now();
        let path = JointPath::within_limits(&s, &q, m, &limits)?;
        black_box(parameterize(&path, names.clone(), &limits, &options)?);
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    figures.insert("timing_ms".into(), Value::from(times[times.len() / 2]));
    Ok(())
}

/// Peak resident memory of this process so far (MB), from `/proc/self/status` (`VmHWM`);
/// `None` where there is no `/proc` (not Linux).
pub fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// The batch figures (`bimanual bench --batch`, not part of [`figures`]: it runs for minutes):
/// 50 jobs (25 synthetic box lifts × the two bundled robots) one after the other as
/// `retarget` would (run and write, on one thread like a batch worker), then as a batch with
/// one worker and with one per core;
/// then a manifest of `big` jobs (the 50 under new names, repeated) with one worker per core.
/// Gives the wall times (s), `batch_efficiency` (one worker's time / (cores × all cores'
/// time)), `batch_overhead` (one worker's time over the plain loop's, less 1: what the batch
/// machinery adds per job) and the process's peak resident memory after the 50 and after the
/// `big` jobs (MB).
///
/// # Errors
/// A job or the batch could not run, or the temporary files could not be written.
pub fn batch_figures(big: usize) -> Result<Map<String, Value>, BenchError> {
    use crate::batch::{cross_product, run_batch, BatchJob, BatchOptions, ManifestRow, Shard};
    use crate::skeleton::synth::{box_lift_demos, demo_name, to_ntu};
    let scratch = Scratch::new("batch-bench")?;
    let dir = scratch.0.as_path();
    for (i, frames) in box_lift_demos(25, 1).iter().enumerate() {
        scratch.write(&format!("demos/{}", demo_name(i)), to_ntu(frames, 1, i + 1))?;
    }
    let pattern = dir
        .join("demos")
        .join("*.skeleton")
        .to_string_lossy()
        .into_owned();
    let robots = [
        "bundled:dual_panda".to_string(),
        "bundled:dual_anthro".to_string(),
    ];
    let jobs = cross_product(&[pattern], &robots, &ManifestRow::default())
        .map_err(|e| BenchError::Output(e.to_string()))?;
    let mut figures = Map::new();
    figures.insert("batch_jobs".into(), Value::from(jobs.len()));
    // The plain loop: what 50 `retarget` calls do, in one process, on one thread as a
    // batch worker runs them (the placement search uses one thread inside a worker).
    let single = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| BenchError::Output(e.to_string()))?;
    let plain_loop = |out: &str| -> Result<f64, BenchError> {
        let t = Instant::now();
        single.install(|| -> Result<(), BenchError> {
            for j in &jobs {
                if let Ok(crate::batch::Work::Retarget(job)) = &j.job {
                    let r = crate::pipeline::run(job)?;
                    crate::pipeline::write_outputs(
                        &dir.join(out).join(&j.name),
                        &r,
                        &crate::pipeline::WriteOptions { plots: false },
                    )?;
                }
            }
            Ok(())
        })?;
        Ok(t.elapsed().as_secs_f64())
    };
    let cores = std::thread::available_parallelism().map_or(1, |p| p.get());
    let batch = |jobs: &[BatchJob], workers: usize, out: &str| -> Result<f64, BenchError> {
        let t = Instant::now();
        run_batch(
            jobs,
            &BatchOptions {
                out: dir.join(out),
                jobs: Some(workers),
                shard: Shard::ALL,
                plots: false,
            },
            &|_| {},
        )
        .map_err(|e| BenchError::Output(e.to_string()))?;
        Ok(t.elapsed().as_secs_f64())
    };
    // Alternated, the shorter of two runs each: the machine's drift (page cache, clock)
    // does not go into the comparison.
    let mut plain = f64::INFINITY;
    let mut one = f64::INFINITY;
    for round in 0..2 {
        plain = plain.min(plain_loop(&format!("plain{round}"))?);
        one = one.min(batch(&jobs, 1, &format!("one{round}"))?);
    }
    let all = batch(&jobs, cores, "all")?;
    figures.insert("batch_plain_s".into(), Value::from(plain));
    figures.insert("batch_one_worker_s".into(), Value::from(one));
    figures.insert("batch_workers".into(), Value::from(cores));
    figures.insert("batch_all_workers_s".into(), Value::from(all));
    figures.insert("batch_efficiency".into(), Value::from(one / (cores as f64 * all)));
    figures.insert("batch_overhead".into(), Value::from(one / plain - 1.0));
    figures.insert("batch_jobs_per_s".into(), Value::from(jobs.len() as f64 / all));
    if let Some(mb) = peak_rss_mb() {
        figures.insert("batch_peak_rss_mb_50".into(), Value::from(mb));
    }
    // `big` jobs: the same inputs under new names, so that every one runs.
    let many: Vec<BatchJob> = (0..big)
        .map(|i| {
            let j = &jobs[i % jobs.len()];
            BatchJob {
                index: i,
                name: format!("{}-{i:05}", j.name),
                ..j.clone()
            }
        })
        .collect();
    let t = batch(&many, cores, "big")?;
    figures.insert("batch_big_jobs".into(), Value::from(big));
    figures.insert("batch_big_s".into(), Value::from(t));
    if let Some(mb) = peak_rss_mb() {
        figures.insert("batch_peak_rss_mb_big".into(), Value::from(mb));
    }
    Ok(figures)
}
