//! `repose export-liggghts`: write a case as a LIGGGHTS 3.8 deck, optionally run it, and
//! optionally cross-check it against repose from the same settled packing.
//!
//! The deck (`in.heap`, `plate.stl`, `cylinder.stl` for a lift at speed, `packing.data` when it
//! starts from a packing) runs with `cd DIR && mpirun -np N liggghts -in in.heap` and leaves the
//! heap in `DIR/heap.dump`, which `repose render`/`measure`/`compare` read like repose's own dumps.
//!
//! `--cross-check NP`: repose fills and settles the case (or takes `--from-packing`), writes that bed
//! to `DIR/packing.dump`, exports the deck from it and runs LIGGGHTS on NP ranks; repose collapses
//! the same bed up to the simulated time at which LIGGGHTS ended its run to rest (so both heaps have
//! the same age); both heaps are rendered into the same views and measured by the same pipeline.
//! The comparison is printed and written to `DIR/crosscheck.json` (repose's heap to
//! `DIR/repose_heap.dump`).
use anyhow::{bail, Context};
use repose_dem::case::Case;
use repose_dem::dump::{read_dump, write_atoms, DumpAtom, DumpData};
use repose_dem::liggghts::{self, ExportOptions, LogSummary, Packing};
use repose_dem::scenario::{Control, Phase, Scenario};
use repose_vision::render::{try_render_images, RenderOptions};
use repose_vision::result::MeanStd;
use repose_vision::{measure_views, ByMethod, MeasureOptions, Method};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    /// Case file (TOML)
    #[arg(long, value_name = "FILE")]
    pub config: PathBuf,
    /// Override a case value, e.g. `--set friction.mu_s=0.5` (repeatable)
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Folder to write the deck into (created)
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Start from this packing instead of LIGGGHTS' own fill: a dump file, or a folder holding
    /// `settled.dump` or `packing.dump`
    #[arg(long, value_name = "DUMP_OR_RUN_DIR")]
    pub from_packing: Option<PathBuf>,
    /// Represent each size class of a uniform or sieve distribution by K discrete sizes (LIGGGHTS
    /// templates have one radius each); without it such distributions are refused
    #[arg(long, value_name = "K")]
    pub discretise: Option<usize>,
    /// Accept a time step above 0.5 T_R
    #[arg(long)]
    pub force: bool,
    /// Replace a deck already in --out
    #[arg(long)]
    pub overwrite: bool,
    /// Run the deck with LIGGGHTS on N MPI ranks after writing it
    #[arg(long, value_name = "N")]
    pub run: Option<usize>,
    /// Settle with repose, collapse that bed with both repose and LIGGGHTS (NP ranks; repose runs
    /// to the same simulated time as LIGGGHTS), measure both heaps with the same pipeline; writes
    /// crosscheck.json
    #[arg(long, value_name = "NP")]
    pub cross_check: Option<usize>,
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let case = Case::load(&a.config, &a.set, a.force)?;
    let mut packing = match &a.from_packing {
        Some(p) => Some(load_packing(p)?),
        None => None,
    };
    if let Some(np) = a.cross_check {
        return cross_check(&case, packing, &a, np);
    }
    let opts = ExportOptions {
        discretise: a.discretise,
        packing: packing.take(),
    };
    let deck = liggghts::export_deck(&case, &opts)?;
    liggghts::write_deck(&deck, &a.out, a.overwrite)?;
    for f in &deck.files {
        crate::stdout::line(a.out.join(&f.name).display())?;
    }
    if let Some(np) = a.run {
        let log = liggghts::run_deck(&a.out, np)?;
        print_run(&a.out, &log)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Reads the packing: the file itself, or `settled.dump` / `packing.dump` in a folder.
pub(crate) fn load_packing(path: &Path) -> anyhow::Result<Packing> {
    let file = if path.is_dir() {
        let names = ["settled.dump", "packing.dump"];
        match names.iter().map(|n| path.join(n)).find(|p| p.is_file()) {
            Some(f) => f,
            None => bail!(
                "{}: a folder without a packing (looked for {})",
                path.display(),
                names.join(", ")
            ),
        }
    } else {
        path.to_path_buf()
    };
    let dump = read_dump(&file)?;
    Ok(Packing { dump, source: file })
}

fn print_run(dir: &Path, log: &LogSummary) -> anyhow::Result<()> {
    crate::stdout::line(format_args!(
        "LIGGGHTS: {} grains on the plate ({}), {} steps, {:.1} s, {:.2} M particle-steps/s on {} rank(s)",
        log.get("final", "on_plate").unwrap_or("?"),
        dir.join("heap.dump").display(),
        log.steps,
        log.loop_seconds,
        log.throughput() / 1e6,
        log.procs
    ))
}

/// One heap as measured for the cross-check.
#[derive(Serialize, Debug)]
pub struct HeapFigures {
    pub on_plate: usize,
    /// Each method's mean and std over the views (fields `regression_deg`,
    /// `regression_std_deg`, `triangle_deg`, …), °.
    #[serde(flatten, serialize_with = "mean_std_fields")]
    pub angles: ByMethod<MeanStd>,
    pub height_mm: f64,
    pub views_measured: usize,
    /// simulated duration of the collapse (cylinder removal to rest), s
    pub simulated_s: f64,
    /// wall-clock time of the collapse, s
    pub wall_s: f64,
    /// particle-steps per second of the collapse
    pub particle_steps_per_s: f64,
}

#[derive(Serialize, Debug)]
struct CrossCheck {
    case: String,
    rolling: String,
    grains: usize,
    liggghts_ranks: usize,
    repose: HeapFigures,
    liggghts: HeapFigures,
    /// repose − LIGGGHTS per method (fields `diff_regression_deg`, `diff_triangle_deg`), °.
    #[serde(flatten, serialize_with = "diff_fields")]
    diff: ByMethod<f64>,
    diff_on_plate_rel: f64,
}

/// A method's angle as the fields `<name>_deg` (mean) and `<name>_std_deg`.
fn mean_std_fields<S: serde::Serializer>(a: &ByMethod<MeanStd>, s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut map = s.serialize_map(Some(2 * Method::COUNT))?;
    for (m, v) in a.iter() {
        map.serialize_entry(m.json_key(), &v.mean)?;
        map.serialize_entry(&format!("{}_std_deg", m.name()), &v.std)?;
    }
    map.end()
}

/// A method's difference as the field `diff_<name>_deg`.
fn diff_fields<S: serde::Serializer>(d: &ByMethod<f64>, s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut map = s.serialize_map(Some(Method::COUNT))?;
    for (m, v) in d.iter() {
        map.serialize_entry(&format!("diff_{}", m.json_key()), v)?;
    }
    map.end()
}

/// Renders and measures a heap (metres) on the case's plate.
fn measure(
    atoms: &[DumpAtom],
    plate_diameter_m: f64,
) -> anyhow::Result<(ByMethod<MeanStd>, f64, usize)> {
    let spheres = crate::sim_measure::atom_spheres(atoms, 1.0);
    let ropts = RenderOptions {
        plate_diameter_mm: plate_diameter_m * 1e3,
        ..RenderOptions::default()
    };
    let (_, views) = try_render_images(&spheres, &ropts).context("cannot render the heap")?;
    let m = measure_views(
        &views,
        &MeasureOptions {
            plate_diameter_mm: plate_diameter_m * 1e3,
            ..MeasureOptions::default()
        },
    );
    let s = m.summary.as_ref().with_context(|| {
        format!(
            "no view of the heap could be measured: {}",
            m.failures
                .iter()
                .map(|f| format!("{}: {}", f.image, f.error))
                .collect::<Vec<_>>()
                .join("; ")
        )
    })?;
    let angles = m.all_stats().expect("a summary means measured views");
    Ok((angles, s.height_mm.mean, s.views))
}

fn figures(
    atoms: &[DumpAtom],
    plate: f64,
    simulated_s: f64,
    wall_s: f64,
    psteps: f64,
) -> anyhow::Result<HeapFigures> {
    let (angles, h, v) = measure(atoms, plate)?;
    Ok(HeapFigures {
        on_plate: atoms.len(),
        angles,
        height_mm: h,
        views_measured: v,
        simulated_s,
        wall_s,
        particle_steps_per_s: if wall_s > 0.0 { psteps / wall_s } else { 0.0 },
    })
}

fn cross_check(
    case: &Case,
    packing: Option<Packing>,
    a: &Args,
    np: usize,
) -> anyhow::Result<ExitCode> {
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("{}: cannot create the folder", a.out.display()))?;
    if a.out.join("crosscheck.json").exists() && !a.overwrite {
        bail!(
            "{}: a cross-check is already there; choose another folder or pass --overwrite",
            a.out.display()
        );
    }
    // 1. the settled bed
    let packing = match packing {
        Some(p) => p,
        None => {
            let t0 = Instant::now();
            let mut s = Scenario::new(case.clone())?;
            s.advance(|s| {
                if s.phase == Phase::Settle {
                    Control::Continue
                } else {
                    Control::Stop
                }
            })?;
            let atoms = repose_dem::dump::atoms_of(&s.sim.particles, |_| true);
            let path = a.out.join("packing.dump");
            write_atoms(&path, s.sim.step_count, &atoms)?;
            eprintln!(
                "repose settled {} grains in {:.1} s -> {}",
                atoms.len(),
                t0.elapsed().as_secs_f64(),
                path.display()
            );
            let dump = DumpData {
                timestep: s.sim.step_count,
                box_bounds: [[0.0; 2]; 3],
                columns: vec![],
                atoms,
            };
            Packing { dump, source: path }
        }
    };
    let grains = packing.dump.atoms.len();
    // 2. LIGGGHTS from that bed
    let opts = ExportOptions {
        discretise: a.discretise,
        packing: Some(packing.clone()),
    };
    let deck = liggghts::export_deck(case, &opts)?;
    liggghts::write_deck(&deck, &a.out, true)?;
    let log = liggghts::run_deck(&a.out, np)?;
    print_run(&a.out, &log)?;
    let lg_heap = read_dump(&a.out.join("heap.dump"))?;
    let lg_t: f64 = log
        .get("rest", "t")
        .and_then(|t| t.parse().ok())
        .unwrap_or(f64::NAN);
    // 3. repose from the same bed, to the same simulated time: the heaps are compared at the moment
    // LIGGGHTS stopped (at rest, or at rest.max_s). A heap that creeps (cdt never holds a grain
    // perfectly still) would otherwise be compared at two different ages.
    let mut rp_case = case.clone();
    if lg_t.is_finite() && lg_t > 0.0 {
        rp_case.rest.min_s = lg_t;
        rp_case.rest.max_s = lg_t;
        eprintln!("repose runs to LIGGGHTS' end of the run to rest, t = {lg_t:.3} s");
    }
    let mut s = liggghts::scenario_from_packing(rp_case, &packing.dump)
        .map_err(|e| anyhow::anyhow!("{}: {e}", packing.source.display()))?;
    let t0 = Instant::now();
    s.advance(|_| Control::Continue)?;
    let repose_wall = t0.elapsed().as_secs_f64();
    let steps = s.sim.step_count as f64;
    let rp_heap = s.heap_atoms();
    write_atoms(&a.out.join("repose_heap.dump"), s.sim.step_count, &rp_heap)?;
    // 4. the same pipeline for both
    let plate = case.geometry.plate_diameter;
    // particle-steps of repose: steps × grains at the start (an upper bound as grains fall off)
    let rp = figures(
        &rp_heap,
        plate,
        s.sim.time,
        repose_wall,
        steps * grains as f64,
    )?;
    let lg = figures(
        &lg_heap.atoms,
        plate,
        lg_t,
        log.loop_seconds,
        log.particle_steps,
    )?;
    let cc = CrossCheck {
        case: a.config.display().to_string(),
        rolling: format!("{:?}", case.contact.rolling).to_lowercase(),
        grains,
        liggghts_ranks: np,
        diff: ByMethod::from_fn(|m| rp.angles[m].mean - lg.angles[m].mean),
        diff_on_plate_rel: (rp.on_plate as f64 - lg.on_plate as f64) / (lg.on_plate.max(1) as f64),
        repose: rp,
        liggghts: lg,
    };
    let json = a.out.join("crosscheck.json");
    std::fs::write(&json, serde_json::to_string_pretty(&cc)?)
        .with_context(|| format!("{}: cannot write", json.display()))?;
    // one column per method, its name + 4 wide
    let head: String = Method::ALL
        .map(|m| format!(" {:>w$}", format!("{m} °"), w = m.name().len() + 4))
        .concat();
    let row = |name: &str, f: &HeapFigures| {
        let angles: String = Method::ALL
            .map(|m| format!(" {:>w$.2}", f.angles[m].mean, w = m.name().len() + 4))
            .concat();
        format!(
            "  {:<9} {:>9}{angles} {:>10.1} {:>8.3} {:>14.2}",
            name,
            f.on_plate,
            f.height_mm,
            f.simulated_s,
            f.particle_steps_per_s / 1e6
        )
    };
    let diffs: Vec<String> = cc
        .diff
        .iter()
        .map(|(m, d)| format!("{m} {d:+.2}°"))
        .collect();
    crate::stdout::line(format_args!(
        "cross-check ({} grains, rolling {}):\n  {:<9} {:>9}{head} {:>10} {:>8} {:>14}\n{}\n{}\n  difference: {}, on plate {:+.2} %",
        cc.grains,
        cc.rolling,
        "",
        "on plate",
        "height mm",
        "t rest s",
        "M p-steps/s",
        row("repose", &cc.repose),
        row("LIGGGHTS", &cc.liggghts),
        diffs.join(", "),
        100.0 * cc.diff_on_plate_rel
    ))?;
    crate::stdout::line(json.display())?;
    Ok(ExitCode::SUCCESS)
}
