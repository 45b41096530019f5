//! `bimanual batch`: many jobs in parallel, sharded, resumable ([`bimanual::batch`]).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use bimanual::batch::{self, BatchOptions, BatchProgress, Demos, ManifestRow, Shard, Status};
use bimanual::pipeline::{BoxWidth, LinkLengths, Orientation};

use super::CliError;

#[derive(Debug, clap::Args)]
pub(crate) struct BatchArgs {
    /// A manifest: CSV with a header (columns `demos`, `robot`, `box_width`, `links`,
    /// `orientation`, `rate`, `name`; only `demos` needed) or JSON Lines with the same keys.
    /// Paths are relative to the manifest.
    manifest: Option<PathBuf>,
    /// Instead of a manifest: recordings (files or glob patterns), one job per file and robot.
    #[arg(long, num_args = 1..)]
    demos: Vec<String>,
    /// With `--demos`: robot TOMLs or `bundled:dual_panda` / `bundled:dual_anthro` (default:
    /// the bundled anthropomorphic pair).
    #[arg(long)]
    robot: Vec<String>,
    /// With `--demos`: object width (m) or `none`.
    #[arg(long)]
    box_width: Option<BoxWidth>,
    /// With `--demos`: `auto` or UPPER,FOREARM (m).
    #[arg(long)]
    links: Option<LinkLengths>,
    /// With `--demos`: `auto`, `facing` or `free`.
    #[arg(long)]
    orientation: Option<Orientation>,
    /// With `--demos`: rate of the written trajectories (Hz).
    #[arg(long)]
    rate: Option<f64>,
    /// Output folder: one folder per job, and the summary.
    #[arg(long)]
    out: PathBuf,
    /// Jobs at once (default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// This run's part, K/N (job i runs in shard i mod N). Default: from SLURM_ARRAY_TASK_ID /
    /// SLURM_ARRAY_TASK_COUNT, or JOB_COMPLETION_INDEX with `--shards`; else the whole batch.
    #[arg(long)]
    shard: Option<String>,
    /// The number of shards when the scheduler does not tell it (Kubernetes Indexed Jobs).
    #[arg(long)]
    shards: Option<usize>,
    /// Write every job's plots too (off by default).
    #[arg(long)]
    plots: bool,
    /// Merge the shard summaries found in these folders into `--out`'s summary, and stop.
    #[arg(long, num_args = 1..)]
    merge: Vec<PathBuf>,
}

fn batch_error(e: batch::BatchError) -> CliError {
    match e {
        batch::BatchError::Pool(m) => CliError::Internal(m),
        e => CliError::Usage(e.to_string()),
    }
}

pub(crate) fn run(a: BatchArgs) -> Result<ExitCode, CliError> {
    if !a.merge.is_empty() {
        let rows = batch::merge(&a.merge, &a.out).map_err(batch_error)?;
        println!(
            "merged {} jobs into {}/summary.csv and summary.jsonl",
            rows.len(),
            a.out.display()
        );
        return Ok(ExitCode::from(batch::merged_exit_code(&rows)));
    }
    let jobs = match (&a.manifest, a.demos.is_empty()) {
        (Some(m), true) => batch::read_manifest(m).map_err(batch_error)?,
        (None, false) => {
            let base = ManifestRow {
                demos: Demos::default(),
                // Read by the same parsers as a manifest's cells, from what they wrote.
                box_width: a.box_width.map(|b| b.to_string()),
                links: a.links.map(|l| l.to_string()),
                orientation: a.orientation.map(|o| o.to_string()),
                rate: a.rate,
                ..ManifestRow::default()
            };
            batch::cross_product(&a.demos, &a.robot, &base).map_err(batch_error)?
        }
        _ => {
            return Err(CliError::Usage(
                "give a manifest or --demos (with --robot), not both and not neither".into(),
            ))
        }
    };
    let shard = match &a.shard {
        Some(s) => Shard::parse(s).map_err(batch_error)?,
        None => Shard::from_env(|k| std::env::var(k).ok(), a.shards)
            .map_err(batch_error)?
            .unwrap_or(Shard::ALL),
    };
    if a.jobs == Some(0) {
        return Err(CliError::Usage("--jobs must be at least 1".into()));
    }
    let options = BatchOptions {
        out: a.out.clone(),
        jobs: a.jobs,
        shard,
        plots: a.plots,
    };
    let mine = jobs.iter().filter(|j| shard.takes(j.index)).count();
    // indicatif draws nothing when stderr is not a terminal.
    let bar = indicatif::ProgressBar::new(mine as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} jobs, {elapsed} elapsed, ETA {eta} {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let start = Instant::now();
    let outcome = batch::run_batch(&jobs, &options, &|p| match p {
        BatchProgress::Done { row, .. } => {
            if row.status == Status::Failed {
                bar.println(format!("job {} failed: {}", row.name, row.message));
            }
            bar.inc(1);
        }
    })
    .map_err(batch_error)?;
    bar.finish_and_clear();
    let count = |s: Status| outcome.rows.iter().filter(|r| r.status == s).count();
    let suffix = if shard.count > 1 {
        format!(".shard-{}-of-{}", shard.index, shard.count)
    } else {
        String::new()
    };
    println!(
        "{} jobs{}: {} ok, {} missed their tolerances, {} failed ({} already complete) in {:.1} s; summary in {}/summary{suffix}.csv",
        outcome.rows.len(),
        if shard.count > 1 {
            format!(" (shard {}/{})", shard.index, shard.count)
        } else {
            String::new()
        },
        count(Status::Ok),
        count(Status::Missed),
        count(Status::Failed),
        outcome.resumed,
        start.elapsed().as_secs_f64(),
        a.out.display()
    );
    Ok(ExitCode::from(outcome.exit_code()))
}
