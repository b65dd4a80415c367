//! `argus`: evaluate CMUOMMT policies and run the paper's sweeps (spec §7, §9).
//!
//! ```text
//! argus eval  --policy pamts --episodes 50 [--scenario FILE] [--set key=value ...] [--seed S] [--json]
//! argus sweep --figure 7|8|9|10 [--policies a,b] [--episodes 50] [--out DIR] [scenario options]
//! ```

mod eval;
mod plot;
mod scenario;
mod sweep;

use clap::{Parser, Subcommand};

/// Multi-UAV search and tracking (CMUOMMT): evaluation and sweeps.
#[derive(Parser, Debug)]
#[command(name = "argus", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Evaluate one policy over seeded episodes and print eta, sigma, beta.
    Eval(eval::EvalArgs),
    /// Run one of the paper's sweeps (Figs. 7-10) and write a CSV and plots.
    Sweep(sweep::SweepArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Eval(args) => eval::run(&args),
        Command::Sweep(args) => sweep::run(&args),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
