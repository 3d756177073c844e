//! `pkcal`: kinematic calibration of parallel mechanisms from the command line.
//!
//! Exit codes: 0 success (also when the reader of standard output closes it early, as in
//! `pkcal workspace --grid 300 | head -1`), 1 bad input, a refused result or a failed write,
//! 2 usage error.

#[macro_use]
mod output;
mod cli;
mod commands;
mod progress;
mod solve;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    output::guard_stdout_panics();
    let args = cli::Cli::parse();
    progress::set_quiet(args.quiet);
    match commands::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            let line = pkcal_io::error_line(err.chain().map(ToString::to_string));
            // Values echoed from files and arguments cannot drive the terminal.
            errln!("error: {}", pkcal_io::escape_controls(&line));
            // A command line that does not fit the machine's kind is a usage error.
            let usage = err.chain().any(|e| e.is::<solve::UsageError>());
            ExitCode::from(if usage { 2 } else { 1 })
        }
    }
}
