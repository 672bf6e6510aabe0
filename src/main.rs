//! The `gimbal-bench` binary: with no subcommand it opens the live console on the built-in
//! simulator (feature `gui`; without it, prints help); otherwise it runs the CLI subcommand.

use clap::CommandFactory;
use gimbal_bench::cli;

fn main() {
    let parsed = cli::parse_or_exit();
    match parsed.command {
        Some(command) => {
            if let Err(e) = cli::run(command) {
                cli::exit_on_error(e);
            }
        }
        None => {
            let _ = cli::Cli::command().print_help();
            println!();
        }
    }
}
