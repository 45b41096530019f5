//! The `bimanual` command line: a thin shell over the library. It parses arguments, calls the
//! library, and does all the talking (stdout for results, stderr for messages and progress).

mod cli;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("BIMANUAL_LOG").unwrap_or_else(|_| "warn".into()),
        )
        .without_time()
        .init();
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            e.exit_code()
        }
    }
}
