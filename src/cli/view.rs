//! `bimanual view`: writes `replay.html` again from a finished run's folder.

use std::path::PathBuf;
use std::process::ExitCode;

use bimanual::output::write_atomic;
use bimanual::pipeline::{replay_of_run, RobotSource};

use super::CliError;

#[derive(Debug, clap::Args)]
pub(crate) struct ViewArgs {
    /// The folder of a finished `bimanual retarget` (or of one batch job).
    dir: PathBuf,
    /// The robot TOML (default: the one the run's report.json names).
    #[arg(long)]
    robot: Option<PathBuf>,
    /// Where to write the page (default: DIR/replay.html).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub(crate) fn run(a: ViewArgs) -> Result<ExitCode, CliError> {
    let robot = a.robot.map(RobotSource::File);
    let replay = replay_of_run(&a.dir, robot.as_ref())?;
    let page = replay.html();
    let out = a.out.unwrap_or_else(|| a.dir.join("replay.html"));
    write_atomic(&out, page.as_bytes())?;
    println!(
        "wrote {} ({:.1} MB): {} frames of {}, {} bodies, {} timeline marks; open it in a browser",
        out.display(),
        page.len() as f64 / 1e6,
        replay.frames(),
        replay.robot,
        replay.bodies.len(),
        replay.marks.len()
    );
    for note in &replay.notes {
        eprintln!("note: {note}");
    }
    Ok(ExitCode::SUCCESS)
}
