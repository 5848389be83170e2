//! Argument parsing and wiring for the offline tool; the work is done by the library.

mod align;
mod compare;
mod errors;
mod plot;
mod scenario_overrides;
mod simulate;

use clap::{Parser, Subcommand};

/// SINS inertial-frame coarse alignment on a swaying base.
#[derive(Parser)]
#[command(name = "sins-align", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a scenario: writes DIR/imu.csv, DIR/truth.csv and DIR/scenario.toml.
    Simulate(simulate::Args),
    /// Align an IMU file (CSV, PSINS matrix or compact log, or recording; see README, "File formats") and write the attitude CSV.
    Align(align::Args),
    /// Print the available method names, one a line.
    Methods,
    /// Monte-Carlo comparison of every method against simulated truth and the theoretical limit.
    Compare(compare::Args),
    /// Attitude error of attitude CSVs against a simulated truth CSV, per angle.
    Errors(errors::Args),
}

/// Parses the command line and runs it.
pub fn run() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Simulate(a) => simulate::run(a),
        Command::Align(a) => align::run(a),
        Command::Methods => {
            for m in sins_align::METHODS {
                println!("{m}");
            }
            Ok(())
        }
        Command::Compare(a) => compare::run(a),
        Command::Errors(a) => errors::run(a),
    }
}
