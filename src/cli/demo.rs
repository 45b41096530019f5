//! `bimanual demo`: writes the bundled synthetic demonstrations (seeded).

use std::path::PathBuf;
use std::process::ExitCode;

use bimanual::output::write_atomic;
use bimanual::skeleton::synth::{box_lift_demos, demo_name, to_ntu};

use super::CliError;

#[derive(Debug, clap::Args)]
pub(crate) struct DemoArgs {
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Seed of the random draws (the same seed writes the same files).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Number of demonstrations.
    #[arg(long, default_value_t = 10)]
    count: usize,
}

pub(crate) fn run(a: DemoArgs) -> Result<ExitCode, CliError> {
    std::fs::create_dir_all(&a.out).map_err(|e| CliError::Output(a.out.clone(), e))?;
    for (i, frames) in box_lift_demos(a.count, a.seed).iter().enumerate() {
        let path = a.out.join(demo_name(i));
        write_atomic(&path, to_ntu(frames, a.seed, i + 1).as_bytes())?;
        println!("wrote {} ({} frames, synthetic)", path.display(), frames.len());
    }
    Ok(ExitCode::SUCCESS)
}
