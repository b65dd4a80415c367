//! `argus`: evaluate CMUOMMT policies and run the paper's sweeps (docs/model.md §7, §9).
//!
//! ```text
//! argus eval  --policy pamts|onnx:PATH [--exec sample|greedy] --episodes 50 [--scenario FILE] [--set key=value ...] [--seed S] [--json]
//! argus sweep --figure 7|8|9|10 [--policies a,b] [--episodes 50] [--out DIR] [scenario options]
//! argus compare [--results results] [--policy onnx:models/policy.onnx] [--against pamts,a-cmommt]
//! argus train [--episodes 3000] [PPO flags] [--out runs/train] [--resume]
//! argus select [--run runs/train] [--episodes 20]
//! argus average --checkpoints A,B,... --out FILE
//! argus export [--run runs/train] [--out models/policy.onnx]
//! argus render [--policy P] [--uav K] [--out DIR] [scenario options]
//! argus replay --report FILE --policy P [--exec sample|greedy]
//! ```

mod average;
mod compare;
mod eval;
mod export;
mod render;
mod replay;
mod select;
mod sweep;
mod train;
mod validation;

use clap::{Parser, Subcommand};

/// Multi-UAV search and tracking (CMUOMMT): evaluation and sweeps.
#[derive(Parser, Debug)]
#[command(name = "argus", version, about, args_override_self = true)]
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
    /// Compare a policy with the best baselines at every sweep point, from the sweeps' CSVs.
    Compare(compare::CompareArgs),
    /// Train the policy with PPO (Algorithm 1) and write logs, curve and checkpoints.
    Train(Box<train::TrainArgs>),
    /// Choose a training run's checkpoint on validation seeds at the 20 sweep points.
    Select(select::SelectArgs),
    /// Average the weights of several checkpoints of one run into a new checkpoint.
    Average(average::AverageArgs),
    /// Export a training run's policy as ONNX, evaluate it through ONNX Runtime, write metadata.
    Export(export::ExportArgs),
    /// Draw one episode as an animated GIF and PNG frames.
    Render(Box<render::RenderArgs>),
    /// Hold a distributed mission's report to its in-process replay without the messages it
    /// missed: the same tracks and metrics, or the first step at which they part.
    Replay(replay::ReplayArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Eval(args) => eval::run(&args),
        Command::Sweep(args) => sweep::run(&args),
        Command::Compare(args) => compare::run(&args),
        Command::Train(args) => train::run(&args),
        Command::Select(args) => select::run(&args),
        Command::Average(args) => average::run(&args),
        Command::Export(args) => export::run(&args),
        Command::Render(args) => render::run(&args),
        Command::Replay(args) => replay::run(&args),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
