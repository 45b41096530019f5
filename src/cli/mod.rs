//! Subcommands. Each lives in its own file and returns an exit code or a [`CliError`].

mod batch;
mod bench;
mod check;
mod check_trajectory;
mod common;
mod correct;
mod demo;
mod fk;
mod generate;
mod human;
mod learn;
mod obstacle;
mod retarget;
mod track_args;
mod view;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// What went wrong, as the user is told it.
#[derive(Debug, thiserror::Error)]
pub(crate) enum CliError {
    #[error(transparent)]
    Pipeline(#[from] bimanual::pipeline::PipelineError),
    #[error(transparent)]
    Robot(#[from] bimanual::robot::RobotError),
    #[error("cannot read {path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{path}: {message}")]
    Input { path: PathBuf, message: String },
    #[error("{0}")]
    Usage(String),
    #[error(transparent)]
    Setting(#[from] bimanual::settings::InvalidSetting),
    /// A failure that is not the user's input (exit status 1).
    #[error("{0}")]
    Internal(String),
    #[error("cannot write output: {0}")]
    Write(#[from] std::io::Error),
    #[error("cannot create output folder {0}: {1}")]
    Output(PathBuf, std::io::Error),
    #[error(transparent)]
    Report(#[from] bimanual::output::OutputError),
}

/// Constrained DMPs for two-arm Kinect demonstrations, retargeted to dual-arm URDF robots.
#[derive(Debug, Parser)]
#[command(name = "bimanual", version, about, long_about = None)]
pub(crate) struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Pose (and Jacobian) of a link for each joint map of a JSON file.
    Fk(fk::FkArgs),
    /// Kinematic consistency of a robot model.
    Check(check::CheckArgs),
    /// Speed figures on this machine, as medians in microseconds.
    Bench(bench::BenchArgs),
    /// The main job: demonstrations in, robot joint trajectory and report out.
    Retarget(retarget::RetargetArgs),
    /// Writes the bundled synthetic demonstrations (seeded).
    Demo(demo::DemoArgs),
    /// The human side: readers, alignment and the two-loop correction (paper Figs. 8–10).
    Correct(correct::CorrectArgs),
    /// A carrying skill learned from demonstrations, written as JSON.
    Learn(learn::LearnArgs),
    /// A learned skill carried by the robot to a new start, goal and duration.
    Generate(generate::GenerateArgs),
    /// The paper's obstacle experiments (static: Exp. A, moving: Exp. B) with plots.
    Obstacle(obstacle::ObstacleArgs),
    /// Many jobs (a manifest, or recordings × robots) on all cores, sharded, resumable.
    Batch(batch::BatchArgs),
    /// Writes the 3-D replay page (replay.html) of a finished run again.
    View(view::ViewArgs),
}

impl CliError {
    /// The exit status: 2 for bad input or usage, 3 for a request the robot cannot carry out,
    /// 1 for an internal failure.
    pub(crate) fn exit_code(&self) -> ExitCode {
        if matches!(self, CliError::Pipeline(e) if e.is_miss()) {
            return ExitCode::from(3);
        }
        let bad_input = match self {
            CliError::Pipeline(e) => e.is_bad_input(),
            CliError::Internal(_) => false,
            _ => true,
        };
        ExitCode::from(if bad_input { 2 } else { 1 })
    }
}

pub(crate) fn run(cli: Cli) -> Result<ExitCode, CliError> {
    match cli.command {
        Command::Fk(a) => fk::run(a),
        Command::Check(a) => check::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Obstacle(a) => obstacle::run(a),
        Command::Demo(a) => demo::run(a),
        Command::Retarget(a) => retarget::run(a),
        Command::Correct(a) => correct::run(a),
        Command::Learn(a) => learn::run(a),
        Command::Generate(a) => generate::run(a),
        Command::Batch(a) => batch::run(a),
        Command::View(a) => view::run(a),
    }
}
