//! `repose`: the command-line tool. One module per subcommand, thin glue over the crates.
use clap::{Parser, Subcommand};

mod angle_history;
mod calibrate;
mod compare;
mod demo;
mod export_liggghts;
mod heatmap;
mod measure;
mod povray;
mod render;
mod sim_measure;
mod simulate;
mod sweep;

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
    /// Friction parameters consistent with a measured angle, from a sweep
    Calibrate(calibrate::Args),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Measure(a) => measure::run(a),
        Command::Simulate(a) => simulate::run(a),
        Command::Render(a) => render::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Demo(a) => demo::run(a),
        Command::ExportLiggghts(a) => export_liggghts::run(a),
        Command::Sweep(a) => sweep::run(a),
        Command::Calibrate(a) => calibrate::run(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}
