//! `rearrange` command line: parse, run, report. Errors are printed once here, with their
//! context chain, and the process exits non-zero; a panic means a bug.

mod cli;

use clap::Parser;

fn main() {
    let args = cli::Cli::parse();
    if let Err(err) = cli::run(args) {
        eprintln!("error: {err:#}");
        std::process::exit(1);
    }
}
