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

#[cfg(test)]
mod tests {
    use super::{Cli, Command};
    use clap::Parser;

    /// What a reader copies to run `argus`: this prefix in a code span or a fenced block.
    const PREFIX: &str = "cargo run --release -p argus -- ";

    /// Every `argus` command line in `text` (Markdown): the rest of a fenced block's line after
    /// [`PREFIX`] (less a trailing `# comment`), or of an inline code span, which may wrap.
    fn commands(text: &str) -> Vec<String> {
        let mut found = Vec::new();
        let mut prose = String::new();
        let mut fenced = false;
        for line in text.lines() {
            if line.trim_start().starts_with("```") {
                fenced = !fenced;
                prose.push('\n');
                continue;
            }
            if fenced {
                if let Some(at) = line.find(PREFIX) {
                    let rest = &line[at + PREFIX.len()..];
                    found.push(rest.split(" #").next().unwrap_or(rest).trim().to_owned());
                }
                prose.push('\n');
            } else {
                prose.push_str(line);
                prose.push('\n');
            }
        }
        for (i, span) in prose.split('`').enumerate() {
            if i % 2 == 1 {
                if let Some(at) = span.find(PREFIX) {
                    found.push(
                        span[at + PREFIX.len()..]
                            .replace('\n', " ")
                            .trim()
                            .to_owned(),
                    );
                }
            }
        }
        // `argus -- <command>` names the grammar, not a command to run.
        found.retain(|c| !c.starts_with('<'));
        found
    }

    /// The words of a command as a shell would pass them, a `$(...)` substitution standing
    /// for one word.
    fn words(command: &str) -> Vec<String> {
        let mut out = vec!["argus".to_owned()];
        let mut rest = command;
        while let Some(at) = rest.find("$(") {
            let end = rest[at..].find(')').map_or(rest.len(), |e| at + e + 1);
            out.extend(rest[..at].split_whitespace().map(str::to_owned));
            out.push("substituted".to_owned());
            rest = &rest[end..];
        }
        out.extend(rest.split_whitespace().map(str::to_owned));
        out
    }

    #[test]
    fn the_extraction_finds_fenced_and_wrapped_inline_commands() {
        let text = "a `cargo run --release -p argus -- eval --policy\npamts` b\n```sh\n\
                    cargo run --release -p argus -- sweep --figure 7  # the sweep\n```\n";
        assert_eq!(
            commands(text),
            ["sweep --figure 7", "eval --policy pamts"].map(String::from)
        );
        assert_eq!(
            words("average --checkpoints $(echo a b | tr ' ' ',') --out f"),
            [
                "argus",
                "average",
                "--checkpoints",
                "substituted",
                "--out",
                "f"
            ]
            .map(String::from)
        );
    }

    /// The documents' commands parse, and `argus train`'s pass its checks of the flags against
    /// each other (a README command once set --checkpoint-every 50 under the default
    /// --log-every 100, which `argus train` refuses).
    #[test]
    fn every_documented_command_is_accepted() {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
        let mut checked = 0;
        for doc in [
            "README.md",
            "BENCHMARKS.md",
            "docs/model.md",
            "docs/training-log.md",
        ] {
            let text = std::fs::read_to_string(format!("{root}/{doc}")).expect("the document");
            for command in commands(&text) {
                let cli = Cli::try_parse_from(words(&command))
                    .unwrap_or_else(|e| panic!("{doc}: `argus {command}`: {e}"));
                if let Command::Train(args) = &cli.command {
                    if let Err(e) = super::train::check_flags(args) {
                        panic!("{doc}: `argus {command}`: {e:#}");
                    }
                }
                checked += 1;
            }
        }
        assert!(checked >= 10, "only {checked} documented commands found");
    }
}
