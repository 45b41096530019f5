//! `bimanual obstacle`: the paper's obstacle experiments (Exp. A static, Exp. B moving).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use bimanual::obstacle::{moving_scenario, static_scenario, ObstacleRun};
use bimanual::output::{plot_moving, plot_static, write_atomic, write_json};
use serde_json::json;

use super::CliError;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Scenario {
    /// Exp. A: an added triangular block, a preferred arc around its corner, margin 0.5 cm.
    Static,
    /// Exp. B: a static and a moving convex obstacle, the route planned ahead, margin 0.8 cm.
    Moving,
}

#[derive(Debug, clap::Args)]
pub(crate) struct ObstacleArgs {
    /// Which experiment.
    #[arg(long, value_enum)]
    scenario: Scenario,
    /// Output folder (default: out/obstacle_<scenario>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Seed of the synthetic demonstrations.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

fn path_csv(run: &ObstacleRun) -> String {
    let mut s =
        String::from("time_s,x_cm,y_cm,constrained,reference_x_cm,reference_y_cm,plain_x_cm,plain_y_cm\n");
    let offset = run.constrained.xy.len() - run.reference.xy.len();
    for (k, p) in run.constrained.xy.iter().enumerate() {
        let (rx, ry) = if k >= offset {
            let r = run.reference.xy[k - offset];
            (r[0].to_string(), r[1].to_string())
        } else {
            (String::new(), String::new())
        };
        let (px, py) = run.plain.xy.get(k).map_or((String::new(), String::new()), |q| {
            (q[0].to_string(), q[1].to_string())
        });
        let _ = writeln!(
            s,
            "{},{},{},{},{rx},{ry},{px},{py}",
            run.constrained.t[k],
            p[0],
            p[1],
            u8::from(run.active[k])
        );
    }
    s
}

pub(crate) fn run(a: ObstacleArgs) -> Result<ExitCode, CliError> {
    let name = match a.scenario {
        Scenario::Static => "static",
        Scenario::Moving => "moving",
    };
    let out = a
        .out
        .unwrap_or_else(|| PathBuf::from("out").join(format!("obstacle_{name}")));
    std::fs::create_dir_all(&out).map_err(|e| CliError::Output(out.clone(), e))?;
    let run = match a.scenario {
        Scenario::Static => static_scenario(a.seed),
        Scenario::Moving => moving_scenario(a.seed),
    }
    .map_err(|e| CliError::Internal(format!("obstacle experiment failed: {e}")))?;
    let report = json!({
        "scenario": run.figures.scenario,
        "units": run.figures.units,
        "margin": run.figures.margin,
        "max_deviation": run.figures.max_deviation,
        "min_obstacle_distance": run.figures.min_obstacle_distance,
        "nearest_obstacle": run.figures.nearest_obstacle,
        "goal_error": run.figures.goal_error,
        "samples": run.figures.samples,
        "constrained_samples": run.figures.constrained_samples,
        "violations": run.figures.violations,
        "plain_min_obstacle_distance": run.figures.plain_min_obstacle_distance,
        "gamma": run.figures.gamma,
        "smoothness": run.figures.smoothness,
        "seed": a.seed,
        "demonstrations": "synthetic (seeded): the paper's recordings are not public",
        "obstacles": run.obstacles.iter().map(|(n, v, vel)| json!({"name": n, "vertices": v, "velocity_cm_s": vel})).collect::<Vec<_>>(),
    });
    write_json(&out.join("report.json"), &report)?;
    write_atomic(&out.join("path.csv"), path_csv(&run).as_bytes())?;
    let figure = match a.scenario {
        Scenario::Static => {
            let p = out.join("fig3_static.png");
            plot_static(&run, &p)?;
            p
        }
        Scenario::Moving => {
            let p = out.join("fig4_moving.png");
            plot_moving(&run, &p)?;
            p
        }
    };
    let f = &run.figures;
    println!(
        "{name}: {} samples ({} constrained), margin {} cm, max deviation {:.4} cm, violations {}, \
         min obstacle distance {:.4} cm (plain DMP {:.4}), goal error {:.4} cm",
        f.samples,
        f.constrained_samples,
        f.margin,
        f.max_deviation,
        f.violations,
        f.min_obstacle_distance,
        f.plain_min_obstacle_distance,
        f.goal_error
    );
    println!(
        "wrote {}, {}, {}",
        out.join("report.json").display(),
        out.join("path.csv").display(),
        figure.display()
    );
    Ok(ExitCode::SUCCESS)
}
