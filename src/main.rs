//! The `gimbal-bench` binary: with no subcommand it opens the live console on the built-in
//! simulator (feature `gui`; without it, prints help); otherwise it runs the CLI subcommand.

#[cfg(not(feature = "gui"))]
use clap::CommandFactory;
use gimbal_bench::cli;

fn main() {
    let mut parsed = cli::parse_or_exit();
    match parsed.command.take() {
        Some(command) => {
            // A subcommand whose output goes into a pipe closed early (`| head`) ends quietly,
            // as Unix tools do, instead of panicking on the failed print.
            // SAFETY: at start, before any thread exists; SIG_DFL is async-signal-safe.
            unsafe {
                let _ = nix::sys::signal::signal(
                    nix::sys::signal::Signal::SIGPIPE,
                    nix::sys::signal::SigHandler::SigDfl,
                );
            }
            if let Err(e) = cli::run(command) {
                cli::exit_on_error(e);
            }
        }
        None => run_console(&parsed),
    }
}

/// No subcommand: the live console (feature `gui`) on the simulator, a port or a session, or
/// the review of a session (`--review`).
#[cfg(feature = "gui")]
fn run_console(parsed: &cli::Cli) {
    use gimbal_bench::gui::{BackendChoice, LaunchOptions};
    let backend = match (&parsed.port, &parsed.session) {
        (Some(port), _) => Some(BackendChoice::Serial {
            port: port.clone(),
            baud: parsed.baud,
        }),
        (None, Some(path)) => Some(BackendChoice::Session {
            path: path.clone(),
            from_s: parsed.from,
            speed: parsed.speed,
        }),
        (None, None) => Some(BackendChoice::Simulator),
    };
    let options = LaunchOptions {
        backend,
        // A review is of a recording: nothing to connect to.
        autoconnect: parsed.review.is_none(),
        ..Default::default()
    };
    let run = match &parsed.review {
        Some(dir) => gimbal_bench::gui::run_review(options, dir.clone()),
        None => gimbal_bench::gui::run(options),
    };
    if let Err(e) = run {
        cli::exit_on_error(e);
    }
}

/// No subcommand and no GUI in this build: print the help.
#[cfg(not(feature = "gui"))]
fn run_console(_parsed: &cli::Cli) {
    let _ = cli::Cli::command().print_help();
    println!();
}
