//! `bimanual bench`: the speed figures, measured on the user's machine.
//!
//! Each figure is the median over batches of the per-call time (a batch amortises the clock
//! read), so one slow batch (a context switch) does not move it.

use std::hint::black_box;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use bimanual::robot::{random_joint_value, DualArm, Side};
use rand::SeedableRng;
use serde_json::{Map, Value};

use super::CliError;

#[derive(Debug, clap::Args)]
pub(crate) struct BenchArgs {
    /// Print one JSON object of medians in microseconds.
    #[arg(long)]
    json: bool,
    /// The robot whose arms are timed (default: the bundled Panda pair).
    #[arg(long)]
    robot: Option<PathBuf>,
}

/// Median time per call in microseconds of `f`, over `batches` batches of `per_batch` calls.
pub(crate) fn median_us(batches: usize, per_batch: usize, mut f: impl FnMut()) -> f64 {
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

pub(crate) fn run(a: BenchArgs) -> Result<ExitCode, CliError> {
    let robot_path = a.robot.clone().unwrap_or_else(super::default_robot);
    let robot = DualArm::from_config_file(&robot_path)?;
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

    let mut out = std::io::stdout().lock();
    if a.json {
        serde_json::to_writer(&mut out, &Value::Object(figures)).map_err(std::io::Error::other)?;
        writeln!(out)?;
    } else {
        writeln!(out, "robot: {}", robot_path.display())?;
        for (name, v) in &figures {
            writeln!(out, "  {name:<24} {v}")?;
        }
    }
    Ok(ExitCode::SUCCESS)
}
