//! `bimanual bench`: the speed figures of [`bimanual::bench::figures`], printed.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use bimanual::robot::DualArm;
use serde_json::Value;

use super::CliError;

#[derive(Debug, clap::Args)]
pub(crate) struct BenchArgs {
    /// Print one JSON object of medians in microseconds.
    #[arg(long)]
    json: bool,
    /// The robot whose arms are timed (default: the bundled anthropomorphic dual arm).
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Instead: the batch figures (parallel efficiency, the batch's overhead per job, peak
    /// memory) on 50 generated jobs and a manifest of `--batch-size` jobs. Takes minutes.
    #[arg(long)]
    batch: bool,
    /// Jobs of the large manifest of `--batch`.
    #[arg(long, default_value_t = 1000, requires = "batch")]
    batch_size: usize,
}

pub(crate) fn run(a: BenchArgs) -> Result<ExitCode, CliError> {
    let robot = match &a.robot {
        Some(p) => DualArm::from_config_file(p)?,
        None => bimanual::robot::BundledRobot::default().load()?,
    };
    let figures = if a.batch {
        bimanual::bench::batch_figures(a.batch_size)
    } else {
        bimanual::bench::figures(&robot)
    }
    .map_err(|e| CliError::Internal(e.to_string()))?;
    let mut out = std::io::stdout().lock();
    if a.json {
        serde_json::to_writer(&mut out, &Value::Object(figures)).map_err(std::io::Error::other)?;
        writeln!(out)?;
    } else {
        if !a.batch {
            writeln!(out, "robot: {}", robot.model.path.display())?;
        }
        for (name, v) in &figures {
            writeln!(out, "  {name:<24} {v}")?;
        }
    }
    Ok(ExitCode::SUCCESS)
}
