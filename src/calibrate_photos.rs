//! `repose calibrate --photos DIR --config case.toml --vary KEY=LO:HI ... --budget N --out CAL/`:
//! the case parameters whose simulated heap looks like the photographed one, found adaptively
//! in tens of runs.
//!
//! The photos are measured once (both angles, mean ± sd over the views, and the mean silhouette
//! map). Each run's misfit is
//!   w_reg·((reg − reg*)/σ_reg)² + w_tri·((tri − tri*)/σ_tri)² + w_map·(RMSE/σ_map)²,
//! σ_reg and σ_tri being the photos' sd over the views (floored by `--angle-sd-floor`, so that a
//! few lucky views cannot make the target sharper than a heap is reproducible), and σ_map the
//! photos' own mean view-to-mean-map RMSE (floored by `--map-sd-floor`). `--target-only` keeps
//! the angle terms or the map term only.
//!
//! The runs: a seeded maximin Latin hypercube of 2·d + 2 points over the box of `--vary`, then
//! batches of `--jobs` points, each maximising the expected improvement of a Gaussian process
//! (`crate::gp`) fitted to ln(1 + misfit) over a seeded candidate set, until `--budget` runs.
//! Every run is a sweep point (`crate::sweep`): a child `repose simulate` in CAL/points/<k>/
//! (by repose, or by LIGGGHTS with `--engine liggghts`), tied to its case by the case key and to
//! its engine by the folder (`crate::engine`). Every proposal is recorded in CAL/proposals.json before it
//! runs, so rerunning the command resumes: finished runs are reused, interrupted ones continue
//! from their checkpoint, and since the proposals are a deterministic function of the finished
//! runs, the seed and the batch size, a calibration stopped and resumed proposes what an
//! uninterrupted one would.
//!
//! The set consistent with the photos is where the process predicts a misfit below the 95 %
//! quantile of χ² with as many degrees of freedom as misfit terms.
mod output;
mod plots;

use crate::children::{self, Children};
use crate::grid::{resolve_alias, short_name, Point, Row, Shard};
use crate::run_dir;
use crate::sweep::{PointStatus, Sweep};
use anyhow::{anyhow, bail, Context, Result};
use ndarray::Array2;
use repose_dem::case::Case;
use repose_vision::{ByMethod, Method};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::{mpsc, Mutex};
use std::time::{Duration, Instant};

/// Which terms the misfit keeps.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Terms {
    /// Both angles (regression and triangle)
    Angles,
    /// The silhouette map RMSE
    Map,
    /// Angles and map
    Both,
}

/// The default `--weights`: 1 for every method and for the map ("1,1,1").
const DEFAULT_WEIGHTS: &str = {
    const N: usize = Method::COUNT + 1;
    const B: [u8; 2 * N - 1] = {
        let mut b = [b','; 2 * N - 1];
        let mut i = 0;
        while i < N {
            b[2 * i] = b'1';
            i += 1;
        }
        b
    };
    match std::str::from_utf8(&B) {
        Ok(s) => s,
        Err(_) => panic!("ASCII"),
    }
};

/// Options of `repose calibrate --photos` (flattened into `repose calibrate`).
#[derive(clap::Args, Debug)]
pub struct PhotoArgs {
    /// The case file every run starts from
    #[arg(long, value_name = "FILE", requires = "photos")]
    pub config: Option<PathBuf>,
    /// A parameter to calibrate and its range: KEY=LO:HI (repeatable; dotted case keys; mu_s,
    /// mu_r, e, eta_r are short for friction.mu_s, friction.mu_r, contact.restitution,
    /// contact.eta_r; KEY1,KEY2=LO:HI sets both to one value)
    #[arg(long, value_name = "KEY=LO:HI", requires = "photos")]
    pub vary: Vec<String>,
    /// Total number of simulations (the initial design takes 2·d + 2 of them)
    #[arg(long, value_name = "N", default_value_t = 30, value_parser = clap::value_parser!(u32).range(2..=1000))]
    pub budget: u32,
    /// The calibration folder (created; the same calibration there is resumed)
    #[arg(long, value_name = "DIR", requires = "photos")]
    pub out: Option<PathBuf>,
    /// Override a case value in every run (repeatable)
    #[arg(long = "set", value_name = "KEY=VALUE", requires = "photos")]
    pub set: Vec<String>,
    /// Runs at a time, and the size of each batch of proposals (default: the number of cores)
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=64))]
    pub jobs: Option<u32>,
    /// Seed of the initial design and of the candidate sets
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// Which terms the misfit keeps
    #[arg(long, value_enum, default_value_t = Terms::Both)]
    pub target_only: Terms,
    /// Weights of the regression, triangle and map terms
    #[arg(long, value_name = "W_REG,W_TRI,W_MAP", default_value = DEFAULT_WEIGHTS)]
    pub weights: String,
    /// Smallest angle uncertainty, degrees (the photos' sd over the views is used when larger)
    #[arg(long, value_name = "DEG", default_value_t = 1.0)]
    pub angle_sd_floor: f64,
    /// Smallest map uncertainty (RMSE units, 0…1)
    #[arg(long, value_name = "RMSE", default_value_t = 0.02)]
    pub map_sd_floor: f64,
    /// Accept a time step above 0.5 T_R (passed to every run)
    #[arg(long)]
    pub force: bool,
    /// The engine of every run: `--engine liggghts` runs each point as an exported LIGGGHTS deck
    /// (on cores/jobs MPI ranks)
    #[command(flatten)]
    pub engine: crate::engine::EngineArgs,
    /// Run only shard I of N of every batch (the runs whose index is I modulo N) and wait for
    /// the other shards' runs in the same folder: every shard proposes the same next batch, as
    /// the proposals depend on the finished runs only
    #[arg(long, value_name = "I/N", requires = "photos")]
    pub shard: Option<Shard>,
}

/// One calibrated parameter: the case keys it sets and its range.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Param {
    pub keys: Vec<String>,
    pub lo: f64,
    pub hi: f64,
}

impl Param {
    /// Parses `KEY=LO:HI`.
    pub fn parse(arg: &str) -> Result<Param> {
        let err = |m: &str| anyhow!("--vary {arg}: {m}");
        let (keys, range) = arg
            .split_once('=')
            .ok_or_else(|| err("expected KEY=LO:HI (e.g. mu_s=0.2:1.0)"))?;
        let keys: Vec<String> = keys.split(',').map(|k| resolve_alias(k.trim())).collect();
        if keys
            .iter()
            .any(|k| k.is_empty() || k.split('.').any(str::is_empty))
        {
            return Err(err("empty key"));
        }
        let (lo, hi) = range
            .split_once(':')
            .ok_or_else(|| err("the range is LO:HI (two numbers)"))?;
        let num = |s: &str| -> Result<f64> {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| err(&format!("`{}` is not a finite number", s.trim())))
        };
        let (lo, hi) = (num(lo)?, num(hi)?);
        if !(hi > lo) {
            return Err(err(&format!("HI {hi} must be above LO {lo}")));
        }
        Ok(Param { keys, lo, hi })
    }

    /// The label in tables and file names (short names joined by `=`).
    pub fn label(&self) -> String {
        let names: Vec<&str> = self.keys.iter().map(|k| short_name(k)).collect();
        names.join("=")
    }

    /// The value at unit coordinate u, rounded to 1/10⁴ of the range (short folder names; a
    /// resumed run finds the very same case).
    pub fn value(&self, u: f64) -> f64 {
        let v = self.lo + u.clamp(0.0, 1.0) * (self.hi - self.lo);
        let decimals = (4.0 - (self.hi - self.lo).log10().ceil()).max(0.0) as usize;
        format!("{v:.decimals$}").parse().unwrap_or(v)
    }

    /// The unit coordinate of a value.
    pub fn unit(&self, v: f64) -> f64 {
        (v - self.lo) / (self.hi - self.lo)
    }
}

/// What the photos say and how a run is scored against them.
#[derive(Serialize, Clone, Debug)]
pub struct Target {
    /// Views measured.
    pub views: usize,
    /// Per method (JSON fields by method name, "regression", "triangle"): its angle's mean and
    /// sd over the views, and σ of the misfit (degrees).
    #[serde(flatten)]
    pub angles: ByMethod<Angle>,
    /// Mean RMSE of one view's map against the photos' mean map, and σ_map.
    pub map_view_rmse: f64,
    pub map_sigma: f64,
    /// Weights of the methods' terms (in `Method::ALL` order) and the map term (0 for a term
    /// left out).
    pub weights: Vec<f64>,
    /// Terms kept.
    pub terms: Terms,
    /// χ² 95 % threshold for that many terms.
    pub threshold: f64,
}

/// One target angle.
#[derive(Serialize, Clone, Copy, Debug)]
pub struct Angle {
    pub mean: f64,
    pub sd: f64,
    pub sigma: f64,
}

/// The 95 % quantile of χ² with k degrees of freedom.
fn chi2_95(k: usize) -> f64 {
    const Q: [f64; 7] = [0.0, 3.841, 5.991, 7.815, 9.488, 11.070, 12.592];
    Q[k.min(Q.len() - 1)]
}

impl Target {
    /// The target of the measured photos.
    pub fn new(r: &crate::reference::Reference, args: &PhotoArgs) -> Result<Target> {
        let s = r
            .measured
            .summary
            .as_ref()
            .ok_or_else(|| anyhow!("{}: no view could be measured", r.dir.display()))?;
        let w = parse_weights(&args.weights)?;
        let (keep_angles, keep_map) = match args.target_only {
            Terms::Angles => (1.0, 0.0),
            Terms::Map => (0.0, 1.0),
            Terms::Both => (1.0, 1.0),
        };
        let weights: Vec<f64> = w
            .iter()
            .enumerate()
            .map(|(k, w)| {
                w * if k < Method::COUNT {
                    keep_angles
                } else {
                    keep_map
                }
            })
            .collect();
        let dof = weights.iter().filter(|w| **w > 0.0).count();
        if dof == 0 {
            bail!(
                "--weights {}: every term kept by --target-only has weight 0",
                args.weights
            );
        }
        for (name, v) in [
            ("--angle-sd-floor", args.angle_sd_floor),
            ("--map-sd-floor", args.map_sd_floor),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                bail!("{name} {v}: must be a number greater than 0");
            }
        }
        let angle = |m: &repose_vision::result::MeanStd| Angle {
            mean: m.mean,
            sd: m.std,
            sigma: m.std.max(args.angle_sd_floor),
        };
        let stats = r
            .measured
            .all_stats()
            .expect("a summary means measured views");
        let view_rmse = r.view_rmse.iter().sum::<f64>() / r.view_rmse.len().max(1) as f64;
        Ok(Target {
            views: s.views,
            angles: stats.map(|_, m| angle(m)),
            map_view_rmse: view_rmse,
            map_sigma: view_rmse.max(args.map_sd_floor),
            weights,
            terms: args.target_only,
            threshold: chi2_95(dof),
        })
    }

    /// The misfit terms of a run (each already weighted) and their sum.
    pub fn misfit(&self, row: &Row) -> Result<(Vec<f64>, f64)> {
        let mut raw: Vec<f64> = Method::ALL
            .iter()
            .map(|&m| {
                let a = &self.angles[m];
                ((row.angles[m].0 - a.mean) / a.sigma).powi(2)
            })
            .collect();
        raw.push(match row.silhouette {
            Some((rmse, _)) => (rmse / self.map_sigma).powi(2),
            None if self.weights[Method::COUNT] == 0.0 => 0.0,
            None => bail!("no silhouette map of the heap, so no map term"),
        });
        let t: Vec<f64> = self.weights.iter().zip(&raw).map(|(w, x)| w * x).collect();
        let sum = t.iter().sum();
        Ok((t, sum))
    }
}

/// Parses `--weights W_REG,W_TRI,W_MAP`: one weight per method, then the map's.
fn parse_weights(s: &str) -> Result<Vec<f64>> {
    let n = Method::COUNT + 1;
    let count = ["one", "two", "three", "four", "five", "six"]
        .get(n - 1)
        .map_or(n.to_string(), |w| w.to_string());
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| {
            anyhow!(
                "--weights {s}: expected {count} numbers, e.g. {}",
                vec!["1"; n].join(",")
            )
        })?;
    if v.len() == n && v.iter().all(|w| w.is_finite() && *w >= 0.0) {
        Ok(v)
    } else {
        bail!(
            "--weights {s}: expected {count} finite numbers ≥ 0 ({}, map)",
            Method::names()
        )
    }
}

/// One proposed run, as recorded in proposals.json.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Proposal {
    pub index: usize,
    /// 0 for the initial design, then 1, 2, … per batch of the optimisation.
    pub batch: usize,
    pub values: Vec<f64>,
}

/// What identifies a calibration folder (calibration.toml).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
struct CalFile {
    photos: String,
    config: String,
    set: Vec<String>,
    /// The engine of the runs (repose in files older than the option).
    #[serde(default)]
    engine: crate::engine::Engine,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    discretise: Option<u32>,
    param: Vec<Param>,
    seed: u64,
    terms: Terms,
    weights: String,
    angle_sd_floor: f64,
    map_sd_floor: f64,
    base: Case,
}

pub(crate) const CAL_TOML: &str = "calibration.toml";
const PROPOSALS_JSON: &str = "proposals.json";

/// A run's outcome: its row and misfit, or why it has none.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub proposal: Proposal,
    pub result: Result<(Row, Vec<f64>, f64), String>,
}

/// Everything of one calibration in progress.
struct Cal {
    sweep: Sweep,
    params: Vec<Param>,
    target: Target,
    seed: u64,
}

impl Cal {
    fn point(&self, p: &Proposal) -> Point {
        Point {
            index: p.index,
            values: p.values.clone(),
        }
    }

    fn unit(&self, values: &[f64]) -> Vec<f64> {
        self.params
            .iter()
            .zip(values)
            .map(|(p, v)| p.unit(*v))
            .collect()
    }

    fn values(&self, unit: &[f64]) -> Vec<f64> {
        self.params
            .iter()
            .zip(unit)
            .map(|(p, u)| p.value(*u))
            .collect()
    }

    fn score(&self, p: &Proposal, row: Result<Row>) -> Outcome {
        let result = row
            .and_then(|r| self.target.misfit(&r).map(|(t, m)| (r, t, m)))
            .map_err(|e| format!("{e:#}"));
        Outcome {
            proposal: p.clone(),
            result,
        }
    }
}

/// Runs `repose calibrate --photos`. Signals stop the running simulations (they keep their
/// checkpoints) and end with 128 + the signal number.
pub fn run(photos: &Path, args: &PhotoArgs, json: bool) -> Result<ExitCode> {
    let children = Children::default();
    children::with_forwarded_signals(&children, || calibrate(photos, args, json, &children))
}

fn calibrate(photos: &Path, args: &PhotoArgs, json: bool, children: &Children) -> Result<ExitCode> {
    let (Some(config), Some(out)) = (&args.config, &args.out) else {
        bail!("--photos needs --config FILE and --out DIR");
    };
    if args.vary.is_empty() {
        bail!("--photos needs at least one --vary KEY=LO:HI");
    }
    let params = args
        .vary
        .iter()
        .map(|a| Param::parse(a))
        .collect::<Result<Vec<_>>>()?;
    let grid: Vec<String> = params
        .iter()
        .map(|p| format!("{}={},{}", p.keys.join(","), p.lo, p.hi))
        .collect();
    // The corners of the box are resolved here, so a bad key or range fails before anything runs.
    args.engine.check()?;
    let mut sweep = Sweep::new(config, &grid, &args.set, args.force, out)?;
    sweep.engine = args.engine.clone();
    let reference = crate::reference::Reference::load(photos, sweep.plate_diameter_mm())
        .with_context(|| format!("--photos {}", photos.display()))?;
    let target = Target::new(&reference, args)?;
    sweep.reference = Some(std::sync::Arc::new(reference));
    let cal = Cal {
        params,
        target,
        seed: args.seed,
        sweep,
    };
    prepare(&cal, photos, args)?;
    let exe = std::env::current_exe().context("cannot find the repose executable to run")?;
    let budget = args.budget as usize;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let jobs = args.jobs.map_or(cores, |j| j as usize).max(1);
    let d = cal.params.len();
    let shard = args.shard.unwrap_or(Shard { i: 0, n: 1 });
    let mut ledger = read_proposals(out)?;
    if ledger.is_empty() {
        let n0 = (2 * d + 2).min(budget);
        ledger = crate::design::latin_hypercube(n0, d, cal.seed)
            .iter()
            .enumerate()
            .map(|(index, u)| Proposal {
                index,
                batch: 0,
                values: cal.values(u),
            })
            .collect();
        write_proposals(out, &ledger)?;
    }
    let targets: Vec<String> = cal
        .target
        .angles
        .iter()
        .map(|(m, a)| format!("{m} {:.2} ± {:.2}°", a.mean, a.sigma))
        .collect();
    eprintln!(
        "repose calibrate: {} parameter(s), budget {budget} run(s), {jobs} at a time; target {}, map σ {:.3} ({} views)",
        d,
        targets.join(", "),
        cal.target.map_sigma,
        cal.target.views
    );
    let mut outcomes: Vec<Outcome> = Vec::new();
    loop {
        let (todo, others): (Vec<Proposal>, Vec<Proposal>) = ledger[outcomes.len()..]
            .iter()
            .cloned()
            .partition(|p| shard.owns(&cal.point(p)));
        let threads = (cores / jobs.min(todo.len()).max(1)).max(1);
        let mut batch = run_batch(&cal, &exe, &todo, jobs, threads, children, budget);
        batch.extend(wait_for_others(&cal, &others, children));
        batch.sort_by_key(|o| o.proposal.index);
        outcomes.extend(batch);
        if let Some(signal) = children.stopped_by() {
            eprintln!(
                "repose calibrate: stopped by {}; rerun the same command to continue",
                children::signal_name(signal)
            );
            return Ok(ExitCode::from(128 + signal as u8));
        }
        if ledger.len() >= budget {
            break;
        }
        let k = jobs.min(budget - ledger.len());
        let batch = ledger.last().map_or(0, |p| p.batch) + 1;
        let next = propose(&cal, &outcomes, k, batch)?;
        for (j, values) in next.into_iter().enumerate() {
            ledger.push(Proposal {
                index: outcomes.len() + j,
                batch,
                values,
            });
        }
        write_proposals(out, &ledger)?;
    }
    output::finish(&cal, &outcomes, out, json)
}

/// The GP data of the finished runs: unit coordinates and ln(1 + misfit), failed runs counted
/// at the worst misfit seen (so the search moves away from them).
fn gp_data(cal: &Cal, outcomes: &[Outcome]) -> Result<(Array2<f64>, Vec<f64>)> {
    let worst = outcomes
        .iter()
        .filter_map(|o| o.result.as_ref().ok().map(|r| r.2))
        .fold(f64::NEG_INFINITY, f64::max);
    let ok = outcomes.iter().filter(|o| o.result.is_ok()).count();
    if ok < 2 {
        bail!(
            "only {ok} of {} runs could be scored, too few to model the misfit; see the logs in points/ \
             (narrow the --vary ranges to heaps that form?)",
            outcomes.len()
        );
    }
    let d = cal.params.len();
    let mut flat = Vec::with_capacity(outcomes.len() * d);
    let mut y = Vec::with_capacity(outcomes.len());
    for o in outcomes {
        flat.extend(cal.unit(&o.proposal.values));
        y.push(o.result.as_ref().map_or(worst, |r| r.2).ln_1p());
    }
    Ok((Array2::from_shape_vec((outcomes.len(), d), flat)?, y))
}

/// The candidate set of batch `batch` (its own stream of the seed).
fn candidates(cal: &Cal, batch: usize) -> Vec<Vec<f64>> {
    let d = cal.params.len();
    crate::design::uniform((1000 * d).min(6000), d, cal.seed, batch as u64 + 1)
}

/// The next `k` runs' parameter values.
fn propose(cal: &Cal, outcomes: &[Outcome], k: usize, batch: usize) -> Result<Vec<Vec<f64>>> {
    let (x, y) = gp_data(cal, outcomes)?;
    let cands = candidates(cal, batch);
    let (chosen, _) = crate::gp::propose(&x, &y, &cands, k)?;
    Ok(chosen.iter().map(|&i| cal.values(&cands[i])).collect())
}

/// Runs the proposals not yet scored, `jobs` at a time, in index order of the results.
fn run_batch(
    cal: &Cal,
    exe: &Path,
    todo: &[Proposal],
    jobs: usize,
    threads: usize,
    children: &Children,
    budget: usize,
) -> Vec<Outcome> {
    let queue = Mutex::new(todo.iter());
    let (tx, rx) = mpsc::channel::<Outcome>();
    let mut done: Vec<Outcome> = Vec::new();
    std::thread::scope(|scope| {
        for _ in 0..jobs.min(todo.len()) {
            let tx = tx.clone();
            let queue = &queue;
            scope.spawn(move || loop {
                if children.stopped_by().is_some() {
                    break;
                }
                let next = queue.lock().map(|mut q| q.next().cloned()).unwrap_or(None);
                let Some(p) = next else { break };
                let point = cal.point(&p);
                let reused = cal.sweep.status(&point) == PointStatus::Finished;
                let row = cal.sweep.run_point(exe, &point, threads, children);
                let o = cal.score(&p, row);
                if reused {
                    eprintln!("[{}/{budget}] reused (finished earlier)", p.index + 1);
                }
                if tx.send(o).is_err() {
                    break;
                }
            });
        }
        drop(tx);
        for o in rx {
            let name = cal.point(&o.proposal).dir_name(&cal.sweep.axes);
            match &o.result {
                Ok((r, _, m)) => eprintln!(
                    "[{}/{budget}] {name}: {}, RMSE {}, misfit {m:.2}",
                    o.proposal.index + 1,
                    r.angles
                        .iter()
                        .map(|(k, a)| format!("{k} {:.2}°", a.0))
                        .collect::<Vec<_>>()
                        .join(", "),
                    r.silhouette.map_or("—".into(), |s| format!("{:.3}", s.0)),
                ),
                Err(_) if children.stopped_by().is_some() => {}
                Err(e) => eprintln!("[{}/{budget}] {name}: FAILED: {e}", o.proposal.index + 1),
            }
            done.push(o);
        }
    });
    done.sort_by_key(|o| o.proposal.index);
    done
}

/// The outcomes of runs that other shards run in the same folder, once they are finished
/// (polled; a note every minute says what is awaited). Returns early when stopped.
fn wait_for_others(cal: &Cal, others: &[Proposal], children: &Children) -> Vec<Outcome> {
    let mut done = Vec::new();
    let mut waiting = others.to_vec();
    let mut last_note: Option<Instant> = None;
    while !waiting.is_empty() && children.stopped_by().is_none() {
        waiting.retain(|p| {
            let point = cal.point(p);
            let result = match cal.sweep.status(&point) {
                PointStatus::Finished => cal.sweep.row(&cal.sweep.point_dir(&point), &point),
                PointStatus::Unusable(why) => Err(anyhow!(why)),
                _ => return true,
            };
            done.push(cal.score(p, result));
            false
        });
        if let Some(p) = waiting.first() {
            if last_note.is_none_or(|t| t.elapsed() > Duration::from_secs(60)) {
                last_note = Some(Instant::now());
                eprintln!(
                    "repose calibrate: waiting for {} run(s) of other shards (e.g. {})",
                    waiting.len(),
                    cal.sweep.point_dir(&cal.point(p)).display()
                );
            }
            std::thread::sleep(Duration::from_millis(500));
        }
    }
    done
}

/// Creates the folder and writes calibration.toml, or checks that it holds this calibration.
fn prepare(cal: &Cal, photos: &Path, args: &PhotoArgs) -> Result<()> {
    let out = &cal.sweep.out;
    let file = CalFile {
        photos: photos.display().to_string(),
        config: cal.sweep.config.display().to_string(),
        set: args.set.clone(),
        engine: args.engine.engine,
        discretise: args.engine.discretise,
        param: cal.params.clone(),
        seed: args.seed,
        terms: args.target_only,
        weights: args.weights.clone(),
        angle_sd_floor: args.angle_sd_floor,
        map_sd_floor: args.map_sd_floor,
        base: cal.sweep.base().clone(),
    };
    if out.exists() && !out.is_dir() {
        bail!("{}: exists and is not a folder", out.display());
    }
    let path = out.join(CAL_TOML);
    if path.exists() {
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        let old: CalFile = toml::from_str(&text).with_context(|| {
            format!(
                "{}: not a repose calibration description (use another --out)",
                path.display()
            )
        })?;
        let same_search = (
            &old.param,
            old.seed,
            old.terms,
            &old.weights,
            old.angle_sd_floor,
            old.map_sd_floor,
        ) == (
            &file.param,
            file.seed,
            file.terms,
            &file.weights,
            file.angle_sd_floor,
            file.map_sd_floor,
        );
        if (old.engine, old.discretise) != (file.engine, file.discretise) {
            bail!(
                "{}: holds a calibration run with --engine {}{}; use the same to resume it, or another --out",
                out.display(),
                old.engine,
                old.discretise.map_or(String::new(), |k| format!(" --discretise {k}"))
            );
        }
        if !same_search || old.base != file.base {
            bail!(
                "{}: holds a different calibration (of {} from {}); use another --out, or the same options to resume it",
                out.display(),
                old.photos,
                old.config
            );
        }
        return Ok(());
    }
    if out.join(PROPOSALS_JSON).exists() {
        bail!(
            "{}: has {PROPOSALS_JSON} but no {CAL_TOML}; use another --out",
            out.display()
        );
    }
    std::fs::create_dir_all(out.join("points"))
        .with_context(|| format!("{}: cannot create the calibration folder", out.display()))?;
    let text = format!(
        "# repose calibrate --photos: what this folder calibrates. Rerun the same command to resume.\n{}",
        toml::to_string(&file).context("cannot describe the calibration as TOML")?
    );
    run_dir::write_atomic(&path, text.as_bytes())
}

fn read_proposals(out: &Path) -> Result<Vec<Proposal>> {
    let path = out.join(PROPOSALS_JSON);
    if !path.exists() {
        return Ok(Vec::new());
    }
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let v: Vec<Proposal> = serde_json::from_str(&text).with_context(|| {
        format!(
            "{}: not a list of proposals (remove it to start over)",
            path.display()
        )
    })?;
    if v.iter().enumerate().any(|(i, p)| p.index != i) {
        bail!("{}: the runs are not numbered 0, 1, 2, …", path.display());
    }
    Ok(v)
}

fn write_proposals(out: &Path, v: &[Proposal]) -> Result<()> {
    run_dir::write_atomic(
        &out.join(PROPOSALS_JSON),
        serde_json::to_string_pretty(v)?.as_bytes(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_parse_and_values_round() {
        let p = Param::parse("mu_s=0.2:1.0").unwrap();
        assert_eq!(p.keys, vec!["friction.mu_s".to_string()]);
        assert_eq!(p.label(), "mu_s");
        assert_eq!(p.value(0.123456), 0.2988);
        assert_eq!(p.value(0.0), 0.2);
        assert!((p.unit(0.6) - 0.5).abs() < 1e-12);
        let big = Param::parse("particles.count=1000:5000").unwrap();
        assert_eq!(big.value(0.5), 3000.0);
        for bad in [
            "mu_s",
            "mu_s=0.2",
            "mu_s=1:0.2",
            "mu_s=a:1",
            "=0:1",
            "mu_s=0:inf",
        ] {
            assert!(Param::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn weights_parse() {
        assert_eq!(DEFAULT_WEIGHTS, "1,1,1");
        assert_eq!(parse_weights(DEFAULT_WEIGHTS).unwrap(), [1.0; 3]);
        assert_eq!(parse_weights("1,2,0").unwrap(), [1.0, 2.0, 0.0]);
        assert_eq!(
            parse_weights("1,2").unwrap_err().to_string(),
            "--weights 1,2: expected three finite numbers ≥ 0 (regression, triangle, map)"
        );
        assert_eq!(
            parse_weights("1,x,1").unwrap_err().to_string(),
            "--weights 1,x,1: expected three numbers, e.g. 1,1,1"
        );
        assert!(parse_weights("1,2").is_err());
        assert!(parse_weights("1,-1,1").is_err());
        assert!(parse_weights("1,x,1").is_err());
    }

    #[test]
    fn the_thresholds_are_chi_square_quantiles() {
        assert_eq!(chi2_95(1), 3.841);
        assert_eq!(chi2_95(3), 7.815);
    }
}
