//! `repose`: the command-line tool: the subcommands and their dispatch. Each subcommand's
//! options and work live in the library (`src/lib.rs`), one module per subcommand.
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use repose::{
    calibrate, compare, demo, export_liggghts, measure, render, report, schema, simulate, sweep,
};

#[derive(Parser)]
#[command(
    name = "repose",
    version,
    about = "Angle of repose of bulk solids: measure heap photographs, simulate the cylinder-lift test with DEM, compare and calibrate"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Measure the angle of repose from the views (photos) of one heap
    Measure(measure::Args),
    /// Simulate the cylinder-lift heap test with DEM
    Simulate(simulate::Args),
    /// Render a heap (dump file or run folder) into views
    Render(render::Args),
    /// Compare two heaps (photos, run folders, dumps or measurement JSON)
    Compare(compare::Args),
    /// The built-in default case end to end
    Demo(demo::Args),
    /// Write the case as a LIGGGHTS 3.8 input deck (run it with `mpirun -np N liggghts -in in.heap`)
    ExportLiggghts(export_liggghts::Args),
    /// Run a case over a parameter grid
    Sweep(sweep::Args),
    /// Friction parameters consistent with a measured angle (from a sweep) or with photos (adaptive runs)
    Calibrate(calibrate::Args),
    /// One self-contained HTML report of a photo folder, run, comparison or sweep
    Report(report::Args),
    /// Write the JSON Schemas of repose's outputs (measurement, run, compare, tables)
    Schema(schema::Args),
}

/// The command line, with negative numbers accepted as option values everywhere, so that
/// `--plate-diameter-mm -5` reaches the option's own check ("not a number greater than 0")
/// instead of clap's advice to write `-- -5`.
fn command() -> clap::Command {
    Cli::command().mut_subcommands(|sub| {
        sub.mut_args(|a| {
            if a.get_action().takes_values() && !a.is_positional() {
                a.allow_negative_numbers(true)
            } else {
                a
            }
        })
    })
}

/// The error and its causes, each cause only when it adds to what was said (a message that
/// already quotes its cause is not followed by it again).
fn error_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let c = cause.to_string();
        if !text.contains(&c) {
            if !text.is_empty() {
                text.push_str(": ");
            }
            text.push_str(&c);
        }
    }
    text
}

fn main() -> std::process::ExitCode {
    let cli = Cli::from_arg_matches(&command().get_matches()).unwrap_or_else(|e| e.exit());
    let result = match cli.command {
        Command::Measure(a) => measure::run(a),
        Command::Simulate(a) => simulate::run(a),
        Command::Render(a) => render::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Demo(a) => demo::run(a),
        Command::ExportLiggghts(a) => export_liggghts::run(a),
        Command::Sweep(a) => sweep::run(a),
        Command::Calibrate(a) => calibrate::run(a),
        Command::Report(a) => report::run(a),
        Command::Schema(a) => schema::run(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", error_text(&e));
            std::process::ExitCode::from(2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn causes_already_quoted_are_not_repeated() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "gone (os error 2)");
        let e = anyhow::Error::new(io).context("a.toml: cannot read: gone (os error 2)");
        assert_eq!(error_text(&e), "a.toml: cannot read: gone (os error 2)");
        let e = anyhow::anyhow!("inner").context("outer");
        assert_eq!(error_text(&e), "outer: inner");
    }

    #[test]
    fn the_command_line_is_valid() {
        command().debug_assert();
    }
}
