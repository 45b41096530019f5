//! `bimanual retarget`: the main job — demonstrations in, robot joint trajectory and report out.
//! Arguments become a [`bimanual::pipeline::Job`]; [`bimanual::pipeline::run_with`] does the
//! work; this file prints.

use std::path::PathBuf;
use std::process::ExitCode;

use bimanual::pipeline::{run_with, write_outputs, Job, Placement, RobotSource, WriteOptions};

use super::common::{print_robot, progress_printer, verdict_status};
use super::human::{print_human, HumanArgs};
use super::track_args::TrackArgs;
use super::CliError;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum PlacementArg {
    /// Searched around the mapping (module docs of `pipeline::placement`).
    Auto,
    /// Not searched.
    Off,
}

#[derive(Debug, clap::Args)]
pub(crate) struct RetargetArgs {
    #[command(flatten)]
    human: HumanArgs,
    /// The robot's arm configuration (default: the bundled anthropomorphic dual arm, onto which
    /// a human demonstration maps most directly).
    #[arg(long)]
    robot: Option<PathBuf>,
    #[command(flatten)]
    track: TrackArgs,
    /// Search where the human motion goes on the robot (scale, offset) and the palm axes,
    /// unless the robot TOML's `[retarget]` / `tool_axis` give them; `off`: the plain scale at
    /// the robot's shoulders.
    #[arg(long, value_enum, default_value = "auto")]
    placement: PlacementArg,
    /// How the human motion is mapped onto the robot: `body-relative` (the hands relative to
    /// the shoulders in arm lengths, on the robot in its arm lengths) or `metric` (the human's
    /// metres, placed at the robot's shoulders; the fidelity figures then in metres too).
    #[arg(long, default_value = "body-relative")]
    mapping: bimanual::pipeline::Mapping,
    /// Output folder.
    #[arg(long, default_value = "out")]
    out: PathBuf,
}

impl RetargetArgs {
    /// The job these arguments describe.
    pub(crate) fn job(&self) -> Result<Job, CliError> {
        let mut job = self.human.job()?;
        job.robot = self
            .robot
            .clone()
            .map_or_else(RobotSource::default, RobotSource::File);
        job.ik = self.track.ik();
        job.timing = self.track.timing();
        job.placement = match self.placement {
            PlacementArg::Auto => Placement::Auto,
            PlacementArg::Off => Placement::Off,
        };
        job.mapping = self.mapping;
        Ok(job)
    }
}

pub(crate) fn run(a: RetargetArgs) -> Result<ExitCode, CliError> {
    let job = a.job()?;
    let r = run_with(&job, &mut progress_printer())?;
    write_outputs(&a.out, &r, &WriteOptions::default())?;
    print_human(&r.human.report);
    print_robot(&r.report.robot, &r.tracked);
    println!(
        "wrote {}/trajectory.csv, trajectory.json, report.json, ...",
        a.out.display()
    );
    Ok(verdict_status(&r.report.robot))
}
