//! `bimanual learn`: a carrying skill from demonstrations ([`bimanual::skill`]), as JSON.

use std::path::PathBuf;
use std::process::ExitCode;

use bimanual::pipeline::human;
use bimanual::skill::Skill;

use super::common::progress_printer;
use super::human::{print_human, HumanArgs};
use super::CliError;

#[derive(Debug, clap::Args)]
pub(crate) struct LearnArgs {
    #[command(flatten)]
    human: HumanArgs,
    /// The skill file to write.
    #[arg(long, default_value = "skill.json")]
    out: PathBuf,
}

pub(crate) fn run(a: LearnArgs) -> Result<ExitCode, CliError> {
    let job = a.human.job()?;
    let h = human(&job, &mut progress_printer())?;
    let inputs = h.inputs.iter().map(|i| i.file.clone()).collect();
    let skill = Skill::learn(&h.demonstrations, &h.corrected.settings, inputs)
        .map_err(|e| CliError::Internal(e.to_string()))?;
    let text = skill.to_json().map_err(|e| CliError::Internal(e.to_string()))?;
    bimanual::output::write_atomic(&a.out, text.as_bytes())?;
    print_human(&h.report);
    let d = &skill.demonstrated;
    println!(
        "skill of {} demonstrations, {:.2} s: the object from [{:.3}, {:.3}, {:.3}] m, heading {:.3} rad, to [{:.3}, {:.3}, {:.3}] m, {:.3} rad (body frame: x forward, y left, z up)",
        d.demonstrations, d.duration, d.start[0], d.start[1], d.start[2], d.start[3], d.goal[0], d.goal[1], d.goal[2], d.goal[3]
    );
    println!("wrote {}", a.out.display());
    Ok(ExitCode::SUCCESS)
}
