//! `bimanual correct`: readers, alignment and the two-loop correction, with the paper's
//! Figs. 8–10 as numbers and plots ([`bimanual::pipeline::human`]).

use std::path::PathBuf;
use std::process::ExitCode;

use bimanual::pipeline::{human, write_human, WriteOptions};

use super::common::progress_printer;
use super::human::{print_human, HumanArgs};
use super::CliError;

#[derive(Debug, clap::Args)]
pub(crate) struct CorrectArgs {
    #[command(flatten)]
    pub(crate) human: HumanArgs,
    /// Output folder.
    #[arg(long, default_value = "out/correct")]
    out: PathBuf,
}

pub(crate) fn run(a: CorrectArgs) -> Result<ExitCode, CliError> {
    let job = a.human.job()?;
    let h = human(&job, &mut progress_printer())?;
    write_human(&a.out, &h, &WriteOptions::default())?;
    print_human(&h.report);
    println!(
        "wrote {}/skeleton_corrected.csv, report.json, links.png, paths.png",
        a.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
