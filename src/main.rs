//! `rearrange` command line: parse, run, report. Errors are printed once here, with their
//! context chain, and the process exits non-zero; a panic means a bug.

mod cli;

use clap::Parser;

fn main() {
    quiet_on_closed_stdout();
    let args = cli::Cli::parse();
    if let Err(err) = cli::run(args) {
        eprintln!("error: {}", error_chain(&err));
        std::process::exit(1);
    }
}

/// The error and its causes, `: `-separated, skipping a cause whose text its parent already
/// shows (library errors often print their I/O cause and also report it as their source).
fn error_chain(err: &anyhow::Error) -> String {
    let mut msg = err.to_string();
    for cause in err.chain().skip(1) {
        let c = cause.to_string();
        if !msg.contains(&c) {
            msg.push_str(": ");
            msg.push_str(&c);
        }
    }
    msg
}

/// `rearrange eval … | head` closes stdout early; `println!` then panics with "failed printing
/// to stdout: Broken pipe". Exit quietly instead, as a Unix filter does; other panics keep the
/// default report.
fn quiet_on_closed_stdout() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let text = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if text.contains("failed printing to stdout") && text.contains("Broken pipe") {
            std::process::exit(0);
        }
        default(info);
    }));
}
