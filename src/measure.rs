//! `repose measure <DIR | FILE...>`: the angle of repose of one heap from its views.
//!
//! Thin glue over `repose_vision::pipeline`: collect and classify the inputs, load and
//! measure every view in parallel (view k of n at azimuth k·180°/n), draw overlays, then
//! print a table or one JSON object. Exit code 0: all views measured; 1: some failed;
//! 2: none could be measured, or no input.
use crate::run_dir::{self, RunDir};
use anyhow::{bail, Context, Result};
use image::DynamicImage;
use rayon::prelude::*;
use repose_vision::borrowed_plate::PlateHint;
use repose_vision::overlay::draw_overlay;
use repose_vision::overlay_failure::draw_failure_overlay;
use repose_vision::pipeline::{self, FitMethod, MeasureError, MeasureOptions, Polarity};
use repose_vision::plot::summary_plot;
use repose_vision::result::{HeapMeasurement, ViewFailure, ViewMeasurement};
use repose_vision::Method;
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Options of `repose measure`.
#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// A folder of views (all its .png/.jpg/.jpeg/.tif/.tiff/.bmp images, in name order) or
    /// the view images in azimuth order; view k of n is at azimuth k·180°/n
    #[arg(
        required_unless_present = "batch",
        conflicts_with = "batch",
        value_name = "DIR | FILE"
    )]
    pub inputs: Vec<PathBuf>,
    /// Diameter of the plate under the heap, mm: sets the scale and the triangle's base
    #[arg(long, value_name = "MM", default_value_t = 120.0, value_parser = parse_positive)]
    pub plate_diameter_mm: f64,
    /// Scale in mm per pixel; overrides the scale taken from the plate width in the image
    #[arg(long, value_name = "MM", value_parser = parse_scale)]
    pub mm_per_px: Option<f64>,
    /// Height band of the flank fits: fractions (0.2,0.8) or percent (20,80) of the heap height
    #[arg(long, value_name = "LOW,HIGH", default_value = "0.2,0.8", value_parser = parse_band, allow_hyphen_values = true)]
    pub band: (f64, f64),
    /// Which is darker: auto (detect), dark (dark heap on light background) or light
    #[arg(long, value_name = "auto|dark|light", default_value = "auto", value_parser = parse_polarity)]
    pub polarity: Polarity,
    /// Fixed grey threshold 0-255 (of the 8-bit grey image) instead of Otsu's
    #[arg(long, value_name = "N")]
    pub threshold: Option<u8>,
    /// Image row of the plate top (pixels from the top, sub-pixel allowed), for images
    /// where it cannot be found
    #[arg(long, value_name = "ROW", value_parser = parse_non_negative)]
    pub base_row: Option<f64>,
    /// Write <stem>_overlay.png for every view and summary.png into this folder
    #[arg(long, value_name = "DIR")]
    pub overlay: Option<PathBuf>,
    /// Print exactly one JSON object (views, failures, summary) on stdout instead of the table
    #[arg(long)]
    pub json: bool,
    /// With --json: include each view's boundary points (column, row) in the output
    #[arg(long, requires = "json")]
    pub boundary: bool,
    /// How the flank lines are fitted: two-pass (SPEC.md §5: points by height, then refitted
    /// over the x range where that line lies in the band) or height-band (the first pass
    /// alone, as tools that select points by height; reads 1-2° lower on real heaps)
    #[arg(long, value_name = "two-pass|height-band", default_value = "two-pass", value_parser = parse_fit)]
    pub fit: FitMethod,
    /// Distance from the camera's lens to the plate centre, mm, for a camera close to the heap
    /// (a phone): its perspective is then corrected too. Without it the camera is taken to be
    /// far away (a telephoto lens)
    #[arg(long, value_name = "MM", value_parser = parse_positive)]
    pub camera_distance_mm: Option<f64>,
    /// Measure the angles as seen, not corrected for a camera above the plate top (found from
    /// the plate's elliptical top face) or close to the heap; the camera's estimated effect is
    /// still reported
    #[arg(long)]
    pub no_camera_correction: bool,
    /// Write every view's heap mask (white: what the air cannot reach) as <stem>_mask.png into
    /// this folder (created if needed)
    #[arg(long, value_name = "DIR")]
    pub debug_masks: Option<PathBuf>,
    /// Measure every subfolder of ROOT as one heap; write ROOT/heaps.csv (one row per heap)
    /// and ROOT/views.csv (one row per view)
    #[arg(long, value_name = "ROOT")]
    pub batch: Option<PathBuf>,
    /// Also write one self-contained HTML report (numbers, table, overlays, summary plot)
    #[arg(long, value_name = "FILE")]
    pub report: Option<PathBuf>,
}

/// File name extensions (lower case) of the images a folder is searched for.
pub const IMAGE_EXTENSIONS: &[&str] = &["png", "jpg", "jpeg", "tif", "tiff", "bmp"];

/// One command-line input after classification by [`collect_inputs`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Input {
    /// A photo (or rendered view) of the heap: one view.
    Image(PathBuf),
    /// A LAMMPS/LIGGGHTS `dump` file (starts with `ITEM: TIMESTEP`): a simulated heap, to be
    /// rendered into views. Hook for the dump reader: [`expand_input`] handles it.
    Dump(PathBuf),
}

/// The result of collecting the inputs: the inputs in order, and notes and warnings for the
/// user.
#[derive(Debug, Default)]
pub struct Collected {
    pub inputs: Vec<Input>,
    pub notes: Vec<String>,
    pub warnings: Vec<String>,
}

/// Classifies every command-line argument, in order: a folder becomes its images in name
/// order (our own `*_overlay.png` and `summary.png` are skipped, with a note; so are entries
/// that are not files, such as broken symbolic links or FIFOs, with a warning, since they
/// change the number of views and so the azimuths); a run folder of `repose simulate` becomes
/// the images of its `views/` (or its `heap.dump` when it has no images at all); a file with an image
/// extension is an image; a `.dump` file, or another file that starts like a LAMMPS dump, is a
/// dump; anything else is tried as an image (the loader then says what is wrong with it).
/// Errors: a path that does not exist, a device, or a folder without images.
pub fn collect_inputs(args: &[PathBuf]) -> Result<Collected> {
    let mut out = Collected::default();
    for arg in args {
        let meta = std::fs::metadata(arg).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound if arg.is_symlink() => anyhow::anyhow!(
                "{}: a broken symbolic link (its target does not exist)",
                arg.display()
            ),
            std::io::ErrorKind::NotFound => {
                anyhow::anyhow!("{}: no such file or folder", arg.display())
            }
            _ => anyhow::anyhow!("{}: {e}", arg.display()),
        })?;
        if meta.is_dir() {
            let run = RunDir::new(arg);
            let is_run =
                run.path(run_dir::RUN_JSON).is_file() || run.path(run_dir::HEAP_DUMP).is_file();
            let views = run.path(run_dir::VIEWS);
            let dump_only = is_run
                && !views.is_dir()
                && run.path(run_dir::HEAP_DUMP).is_file()
                && list_folder(arg)?.images.is_empty();
            if dump_only {
                out.notes.push(format!(
                    "{} is a run folder without views/: measuring its {}",
                    arg.display(),
                    run_dir::HEAP_DUMP
                ));
                out.inputs.push(Input::Dump(run.path(run_dir::HEAP_DUMP)));
                continue;
            }
            let dir = if is_run && views.is_dir() {
                out.notes.push(format!(
                    "{} is a run folder: measuring its views ({})",
                    arg.display(),
                    views.display()
                ));
                views
            } else {
                arg.clone()
            };
            let listing = list_folder(&dir)?;
            for s in listing.own_outputs {
                out.notes.push(format!(
                    "skipping {}: it looks like an output of `repose measure --overlay`",
                    s.display()
                ));
            }
            for (p, what) in listing.not_files {
                out.warnings.push(format!(
                    "skipping {}: {what}, not an image file (the views are numbered without it)",
                    p.display()
                ));
            }
            if listing.images.is_empty() {
                bail!(
                    "no images in {} (looked for {})",
                    dir.display(),
                    IMAGE_EXTENSIONS.join(", ")
                );
            }
            out.inputs
                .extend(listing.images.into_iter().map(Input::Image));
        } else if let Some(kind) = repose_dem::dump::not_readable_kind(&meta) {
            bail!("{}: is {kind}, not an image or dump file", arg.display());
        } else {
            out.inputs.push(classify_file(arg));
        }
    }
    Ok(out)
}

/// Whether the file name ends in one of [`IMAGE_EXTENSIONS`] (any case).
pub fn has_image_extension(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
        .unwrap_or(false)
}

/// Whether a file name is one `repose measure --overlay` writes.
pub fn is_own_output(path: &Path) -> bool {
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
    let lower = name.to_ascii_lowercase();
    name == SUMMARY_NAME || lower.ends_with("_overlay.png") || lower.ends_with("_mask.png")
}

/// The images of a folder in name order, and the skipped own outputs.
pub fn list_images(dir: &Path) -> Result<(Vec<PathBuf>, Vec<PathBuf>)> {
    let l = list_folder(dir)?;
    Ok((l.images, l.own_outputs))
}

/// What a folder holds under image names.
#[derive(Debug, Default)]
pub struct Listing {
    /// The image files, in name order.
    pub images: Vec<PathBuf>,
    /// Our own `--overlay` outputs (skipped).
    pub own_outputs: Vec<PathBuf>,
    /// Entries with an image name that are not files (broken links, FIFOs, devices), with
    /// what they are.
    pub not_files: Vec<(PathBuf, &'static str)>,
}

/// Lists the entries of `dir` with an image extension (see [`Listing`]). Sub-folders are
/// ignored; nothing is opened, so a FIFO cannot block the listing.
pub fn list_folder(dir: &Path) -> Result<Listing> {
    let entries = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read the folder {}", dir.display()))?;
    let mut l = Listing::default();
    for e in entries {
        let e = e.with_context(|| format!("cannot read the folder {}", dir.display()))?;
        let path = e.path();
        if !has_image_extension(&path) {
            continue;
        }
        match std::fs::metadata(&path) {
            Err(_) if path.is_symlink() => l.not_files.push((path, "a broken symbolic link")),
            Err(_) => l.not_files.push((path, "unreadable")),
            Ok(m) if m.is_dir() => {}
            Ok(m) if !m.is_file() => l.not_files.push((path, special_kind(&m))),
            Ok(_) if is_own_output(&path) => l.own_outputs.push(path),
            Ok(_) => l.images.push(path),
        }
    }
    l.images.sort_by(|a, b| a.file_name().cmp(&b.file_name()));
    l.own_outputs.sort();
    l.not_files.sort();
    Ok(l)
}

/// What a path that is neither a file nor a folder is.
fn special_kind(m: &std::fs::Metadata) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    let t = m.file_type();
    if t.is_fifo() {
        "a FIFO (named pipe)"
    } else if t.is_socket() {
        "a socket"
    } else {
        "a device"
    }
}

/// Classifies one file argument (see [`collect_inputs`]).
pub fn classify_file(path: &Path) -> Input {
    let dump_name = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("dump"));
    if !has_image_extension(path) && (dump_name || looks_like_dump(path)) {
        Input::Dump(path.to_path_buf())
    } else {
        Input::Image(path.to_path_buf())
    }
}

/// Whether the file starts (after white space) with `ITEM: TIMESTEP`, as LAMMPS and
/// LIGGGHTS dump files do.
pub fn looks_like_dump(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 256];
    let n = std::fs::File::open(path)
        .and_then(|mut f| f.read(&mut head))
        .unwrap_or(0);
    String::from_utf8_lossy(&head[..n])
        .trim_start()
        .starts_with("ITEM: TIMESTEP")
}

/// One view to measure: its name (as shown to the user) and where its image comes from.
pub struct ViewSource {
    pub name: String,
    pub image: ViewImage,
}

/// Where a view's image comes from. Files are loaded only when the view is measured, so at
/// most one image per thread is in memory.
pub enum ViewImage {
    /// an image file, loaded by the pipeline's loader
    File(PathBuf),
    /// an image already in memory (e.g. a view rendered from a dump)
    Ready(DynamicImage),
    /// no image: why
    Failed(String),
}

impl ViewImage {
    /// The image, or what is wrong with it.
    pub fn load(self) -> Result<DynamicImage, String> {
        match self {
            ViewImage::File(p) => pipeline::load_image(&p).map_err(|e| e.to_string()),
            ViewImage::Ready(img) => Ok(img),
            ViewImage::Failed(e) => Err(e),
        }
    }
}

/// Turns one input into its view(s). An image is one view; a dump is rendered into views
/// (`ViewImage::Ready`, default render options), or, when it cannot be read or rendered, becomes
/// one failed view saying why.
pub fn expand_input(input: &Input) -> Vec<ViewSource> {
    match input {
        Input::Image(p) => vec![ViewSource {
            name: p.display().to_string(),
            image: ViewImage::File(p.clone()),
        }],
        Input::Dump(p) => match crate::render::views_from_dump(
            p,
            &repose_vision::render::RenderOptions::default(),
        ) {
            Ok(v) => v
                .into_iter()
                .map(|(n, img)| ViewSource {
                    name: format!("{}:{n}", p.display()),
                    image: ViewImage::Ready(img),
                })
                .collect(),
            Err(e) => {
                // The view is named after the file: the message need not repeat it.
                let name = p.display().to_string();
                let msg = format!("{e:#}");
                let msg = msg.strip_prefix(&format!("{name}: ")).unwrap_or(&msg);
                vec![ViewSource {
                    image: ViewImage::Failed(format!("cannot render the dump: {msg}")),
                    name,
                }]
            }
        },
    }
}

/// Name of the summary picture written into the overlay folder.
pub const SUMMARY_NAME: &str = "summary.png";

/// Overlay file names, one per view: `<stem>_overlay.png`; when two views share a stem
/// (a.png and a.jpg, or the same name in two folders) the view number is prefixed.
pub fn overlay_names(view_names: &[String]) -> Vec<String> {
    let stem = |n: &String| {
        Path::new(n)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "view".into())
    };
    let mut count: HashMap<String, usize> = HashMap::new();
    for n in view_names {
        *count.entry(stem(n)).or_default() += 1;
    }
    view_names
        .iter()
        .enumerate()
        .map(|(k, n)| {
            let s = stem(n);
            if count[&s] > 1 {
                format!("{:02}_{s}_overlay.png", k + 1)
            } else {
                format!("{s}_overlay.png")
            }
        })
        .collect()
}

/// Parses `--band LOW,HIGH`: fractions of the heap height, or percent when a number exceeds 1.
pub fn parse_band(s: &str) -> Result<(f64, f64), String> {
    let bad = || {
        format!(
            "'{s}' is not a height band: give LOW,HIGH with 0 <= LOW < HIGH <= 1 \
             as fractions (0.2,0.8) or percent (20,80)"
        )
    };
    let (a, b) = s.split_once(',').ok_or_else(bad)?;
    let a: f64 = a.trim().parse().map_err(|_| bad())?;
    let b: f64 = b.trim().parse().map_err(|_| bad())?;
    if !(a.is_finite() && b.is_finite()) {
        return Err(bad());
    }
    let (a, b) = if a > 1.0 || b > 1.0 {
        (a / 100.0, b / 100.0)
    } else {
        (a, b)
    };
    if 0.0 <= a && a < b && b <= 1.0 {
        Ok((a, b))
    } else {
        Err(bad())
    }
}

/// Parses `--polarity`.
pub fn parse_polarity(s: &str) -> Result<Polarity, String> {
    s.parse::<Polarity>().map_err(|e| e.to_string())
}

/// Parses `--fit`.
pub fn parse_fit(s: &str) -> Result<FitMethod, String> {
    s.parse::<FitMethod>()
}

/// Parses a finite number > 0.
pub fn parse_positive(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("'{s}' is not a number greater than 0")),
    }
}

/// The plausible scales of a heap photo, mm per pixel: from a microscope's 0.1 µm to a 100-px
/// picture of a 10 m stockpile.
pub const SCALE_RANGE_MM_PER_PX: (f64, f64) = (1e-4, 100.0);

/// Parses `--mm-per-px`: a number in [`SCALE_RANGE_MM_PER_PX`].
pub fn parse_scale(s: &str) -> Result<f64, String> {
    let (lo, hi) = SCALE_RANGE_MM_PER_PX;
    match s.trim().parse::<f64>() {
        Ok(v) if (lo..=hi).contains(&v) => Ok(v),
        _ => Err(format!(
            "'{s}' is not a plausible scale: give the millimetres per pixel, between {lo} and {hi} \
             (e.g. 0.1 for 10 px/mm)"
        )),
    }
}

/// Parses a finite number >= 0.
pub fn parse_non_negative(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("'{s}' is not a number >= 0")),
    }
}

/// The pipeline options of these arguments.
#[allow(clippy::needless_update)] // robust to options added to the pipeline later
pub fn options(args: &Args) -> MeasureOptions {
    MeasureOptions {
        plate_diameter_mm: args.plate_diameter_mm,
        mm_per_px: args.mm_per_px,
        band: args.band,
        polarity: args.polarity,
        threshold: args.threshold,
        base_row: args.base_row,
        keep_boundary: args.overlay.is_some() || args.boundary,
        fit: args.fit,
        camera_distance_mm: args.camera_distance_mm,
        camera_correction: !args.no_camera_correction,
        ..MeasureOptions::default()
    }
}

/// What happened to one view.
struct Outcome {
    name: String,
    size: Option<(u32, u32)>,
    result: Result<ViewMeasurement, String>,
    /// problems writing the overlay (the measurement itself stands)
    write_error: Option<String>,
    /// the view failed because its plate was not found (the other views' may be lent to it)
    plate_not_found: bool,
    /// an image made in memory (a view rendered from a dump), kept to measure it again with the
    /// other views' plate; files are read again instead
    kept: Option<DynamicImage>,
}

/// Where the pictures of one view go.
struct Pictures<'a> {
    overlay: Option<&'a Path>,
    mask: Option<&'a Path>,
    forbidden: &'a HashSet<PathBuf>,
}

/// Measures one view and, if asked, writes its overlay (also for a view that could not be
/// measured: what was found, and why it stopped) and its mask; an image file is dropped
/// afterwards (read again if needed), an image made in memory is kept in the outcome.
/// `hint`: measure with the plate lent by the other views (see `repose_vision::borrowed_plate`).
fn process(
    src: ViewSource,
    azimuth_deg: f64,
    opts: &MeasureOptions,
    out: &Pictures,
    hint: Option<&PlateHint>,
) -> Outcome {
    let name = src.name;
    let in_memory = matches!(src.image, ViewImage::Ready(_));
    let img = match src.image.load() {
        Ok(img) => img,
        Err(e) => {
            return Outcome {
                name,
                size: None,
                result: Err(e),
                write_error: None,
                plate_not_found: false,
                kept: None,
            }
        }
    };
    let size = Some((img.width(), img.height()));
    let (result, diag) = match hint {
        None => pipeline::measure_view_diagnosed(&img, &name, azimuth_deg, opts),
        Some(h) => pipeline::measure_view_with_plate(&img, &name, azimuth_deg, opts, h),
    };
    let plate_not_found = matches!(result, Err(MeasureError::NoPlate(_)));
    let result = result.map_err(|e| e.to_string());
    let mut errors = Vec::new();
    if let Some(path) = out.overlay {
        let picture = match &result {
            Ok(m) => draw_overlay(&img, m),
            Err(e) => draw_failure_overlay(&img, &name, azimuth_deg, &diag, e),
        };
        errors.extend(write_png(&picture, path, out.forbidden).err());
    }
    if let (Some(path), Some(mask)) = (out.mask, &diag.mask) {
        let rgb = image::DynamicImage::ImageLuma8(mask.clone()).to_rgb8();
        errors.extend(write_png(&rgb, path, out.forbidden).err());
    }
    Outcome {
        name,
        size,
        result,
        write_error: (!errors.is_empty()).then(|| errors.join("; ")),
        plate_not_found,
        kept: in_memory.then_some(img),
    }
}

/// Writes a PNG unless `path` is one of the inputs.
fn write_png(
    img: &image::RgbImage,
    path: &Path,
    forbidden: &HashSet<PathBuf>,
) -> Result<(), String> {
    if forbidden.contains(&absolute(path)) {
        return Err(format!(
            "not writing {}: it is one of the input images",
            path.display()
        ));
    }
    img.save_with_format(path, image::ImageFormat::Png)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// An absolute, symlink-resolved form of `p` where possible (for comparing paths).
fn absolute(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| std::path::absolute(p).unwrap_or(p.to_path_buf()))
}

/// The most common image size (the first one seen wins ties).
fn usual_size(sizes: &[Option<(u32, u32)>]) -> Option<(u32, u32)> {
    let mut count: Vec<((u32, u32), usize)> = Vec::new();
    for s in sizes.iter().flatten() {
        match count.iter_mut().find(|(k, _)| k == s) {
            Some((_, c)) => *c += 1,
            None => count.push((*s, 1)),
        }
    }
    let best = count.iter().map(|(_, c)| *c).max()?;
    count.iter().find(|(_, c)| *c == best).map(|(k, _)| *k)
}

/// Everything measured, plus the messages for stderr, in view order.
pub struct Report {
    pub heap: HeapMeasurement,
    pub messages: Vec<String>,
    pub write_errors: usize,
    pub total: usize,
    /// every view's name, in view order (measured and failed)
    pub names: Vec<String>,
}

/// One view's messages for stderr, its result (a failure with its reason), and whether its
/// pictures could not be written. `usual`: the usual image size of the views.
fn view_outcome(
    o: Outcome,
    usual: Option<(u32, u32)>,
    keep_boundary: bool,
) -> (Vec<String>, Result<ViewMeasurement, ViewFailure>, bool) {
    let mut messages = Vec::new();
    let result = match o.result {
        Ok(mut m) => {
            if let (Some(s), Some(u)) = (o.size, usual) {
                if s != u {
                    m.warnings.push(format!(
                        "image size {}×{} differs from the other views' {}×{}",
                        s.0, s.1, u.0, u.1
                    ));
                }
            }
            for w in &m.warnings {
                messages.push(format!("warning: {}: {w}", o.name));
            }
            if !keep_boundary {
                m.boundary.clear();
            }
            Ok(m)
        }
        Err(error) => {
            messages.push(format!("error: {}: {error}", o.name));
            Err(ViewFailure {
                image: o.name,
                error,
            })
        }
    };
    let failed_write = o.write_error.is_some();
    if let Some(e) = o.write_error {
        messages.push(format!("error: {e}"));
    }
    (messages, result, failed_write)
}

/// Measures all views of `inputs` in parallel; deterministic whatever the thread count.
pub(crate) fn measure_all(inputs: &[Input], args: &Args) -> Result<Report> {
    let opts = options(args);
    let sources: Vec<ViewSource> = inputs.iter().flat_map(expand_input).collect();
    let n = sources.len();
    let names: Vec<String> = sources.iter().map(|s| s.name.clone()).collect();
    let overlay_paths: Option<Vec<PathBuf>> = args.overlay.as_ref().map(|dir| {
        overlay_names(&names)
            .into_iter()
            .map(|f| dir.join(f))
            .collect()
    });
    let forbidden: HashSet<PathBuf> = inputs
        .iter()
        .map(|i| match i {
            Input::Image(p) | Input::Dump(p) => absolute(p),
        })
        .collect();
    let mask_paths: Option<Vec<PathBuf>> = args.debug_masks.as_ref().map(|dir| {
        overlay_names(&names)
            .into_iter()
            .map(|f| dir.join(f.replace("_overlay.png", "_mask.png")))
            .collect()
    });
    // image files can be read again, for a view measured again with the other views' plate (an
    // image in memory is kept for it)
    let files: Vec<Option<PathBuf>> = sources
        .iter()
        .map(|s| match &s.image {
            ViewImage::File(p) => Some(p.clone()),
            _ => None,
        })
        .collect();
    let pictures = |k: usize| Pictures {
        overlay: overlay_paths.as_ref().map(|v| v[k].as_path()),
        mask: mask_paths.as_ref().map(|v| v[k].as_path()),
        forbidden: &forbidden,
    };
    let azimuth = |k: usize| k as f64 * 180.0 / n as f64;
    let outcomes: Vec<Outcome> = sources
        .into_par_iter()
        .enumerate()
        .map(|(k, src)| process(src, azimuth(k), &opts, &pictures(k), None))
        .collect();

    let usual = usual_size(&outcomes.iter().map(|o| o.size).collect::<Vec<_>>());
    let comparable: Vec<bool> = outcomes
        .iter()
        .map(|o| o.size.is_some() && o.size == usual)
        .collect();
    let plate_not_found: Vec<bool> = outcomes.iter().map(|o| o.plate_not_found).collect();
    let mut kept: Vec<Option<DynamicImage>> = Vec::new();
    // each view's messages, in view order
    let mut view_messages: Vec<Vec<String>> = Vec::new();
    let mut ordered = Vec::new();
    let mut write_errors = 0;
    for mut o in outcomes {
        kept.push(o.kept.take());
        let (messages, result, failed_write) = view_outcome(o, usual, args.boundary);
        view_messages.push(messages);
        ordered.push(result);
        write_errors += failed_write as usize;
    }
    // the views refused for their plate, and those whose plate was not found: measured again
    // with the plate of the others
    let refused = repose_vision::consensus::refuse_disagreeing(&mut ordered, &comparable);
    let retry = repose_vision::borrowed_plate::views_to_retry(
        refused.into_iter().map(|r| r.0),
        &plate_not_found,
        &comparable,
    );
    let mut again: HashMap<usize, Outcome> = HashMap::new();
    repose_vision::borrowed_plate::retry_refused(&mut ordered, &comparable, &retry, |k, h| {
        let src = ViewSource {
            name: names[k].clone(),
            image: match (&files[k], kept[k].take()) {
                (Some(p), _) => ViewImage::File(p.clone()),
                (None, Some(img)) => ViewImage::Ready(img),
                (None, None) => return None,
            },
        };
        let o = process(src, azimuth(k), &opts, &pictures(k), Some(h));
        let result = o.result.clone().map_err(|e| e.to_string());
        again.insert(k, o);
        Some(result)
    });
    for &k in &retry {
        match (again.remove(&k), &ordered[k]) {
            (Some(o), Ok(_)) => {
                let (messages, result, failed_write) = view_outcome(o, usual, args.boundary);
                view_messages[k] = messages;
                ordered[k] = result;
                write_errors += failed_write as usize;
            }
            (_, Err(f)) => {
                // the first measurement's warnings and error give way to the final reason
                let own = format!("error: {}: ", names[k]);
                let line = format!("{own}{}", f.error);
                if !view_messages[k].contains(&line) {
                    view_messages[k]
                        .retain(|m| !m.starts_with("warning: ") && !m.starts_with(&own));
                    view_messages[k].push(line);
                }
            }
            (None, Ok(_)) => {}
        }
    }
    let mut messages: Vec<String> = view_messages.into_iter().flatten().collect();
    let (mut views, mut failures) = (Vec::new(), Vec::new());
    for r in ordered {
        match r {
            Ok(m) => views.push(m),
            Err(f) => failures.push(f),
        }
    }
    let summary = pipeline::summarize(&views);
    let heap = HeapMeasurement {
        views,
        failures,
        summary,
    };
    if let Some(dir) = &args.overlay {
        if !heap.views.is_empty() {
            let path = dir.join(SUMMARY_NAME);
            let res = if forbidden.contains(&absolute(&path)) {
                Err(format!(
                    "not writing {}: it is one of the input images",
                    path.display()
                ))
            } else {
                summary_plot(&heap, &path).map_err(|e| e.to_string())
            };
            if let Err(e) = res {
                messages.push(format!("error: {e}"));
                write_errors += 1;
            }
        }
    }
    Ok(Report {
        heap,
        messages,
        write_errors,
        total: n,
        names,
    })
}

/// The aligned table of the views and the summary, as printed without `--json`.
pub fn format_table(heap: &HeapMeasurement, view_names: &[String]) -> String {
    use std::fmt::Write;
    let short = |n: &str| {
        Path::new(n)
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| n.to_string())
    };
    let iw = view_names
        .iter()
        .map(|n| short(n).chars().count())
        .max()
        .unwrap_or(0)
        .max(5);
    let n = view_names.len();
    let mut s = String::new();
    // one column per method, as wide as its name (at least 8)
    let mw: Vec<usize> = Method::ALL.map(|m| m.name().len().max(8)).to_vec();
    let methods = |cell: &dyn Fn(Method) -> String| -> String {
        Method::ALL
            .iter()
            .zip(&mw)
            .map(|(&m, &w)| format!("  {:>w$}", cell(m)))
            .collect()
    };
    let _ = writeln!(
        s,
        "{:>4}  {:<iw$}  {:>8}  {:>7}  {:>7}{}  {:>9}",
        "view",
        "image",
        "azimuth",
        "left",
        "right",
        methods(&|m| m.name().to_string()),
        "height mm"
    );
    // views keep the input order, so walk them alongside the names
    let mut measured = heap.views.iter().peekable();
    let mut failed = heap.failures.iter().peekable();
    for (k, name) in view_names.iter().enumerate() {
        let az = format!("{:.1}°", k as f64 * 180.0 / n as f64);
        let img = short(name);
        let view = measured.next_if(|v| &v.image == name);
        match view {
            Some(v) => {
                let _ = writeln!(
                    s,
                    "{:>4}  {:<iw$}  {:>8}  {:>7}  {:>7}{}  {:>9.2}",
                    k + 1,
                    img,
                    format!("{:.1}°", v.azimuth_deg),
                    format!("{:.2}°", v.regression_deg.left),
                    format!("{:.2}°", v.regression_deg.right),
                    methods(&|m| format!("{:.2}°", m.of_view(v))),
                    v.height_mm
                );
            }
            None => {
                let _ = writeln!(
                    s,
                    "{:>4}  {:<iw$}  {:>8}  not measured: {}",
                    k + 1,
                    img,
                    az,
                    failed
                        .next_if(|f| &f.image == name)
                        .map(|f| f.error.as_str())
                        .unwrap_or("see the errors")
                );
            }
        }
    }
    match &heap.summary {
        Some(sm) => {
            let _ = writeln!(
                s,
                "\nsummary over {} of {} views (mean ± sample std):",
                sm.views, n
            );
            for m in Method::ALL {
                let a = heap.stats(m).expect("a summary means measured views");
                let _ = writeln!(s, "  {:<11} {:.2}° ± {:.2}°", m.name(), a.mean, a.std);
            }
            let _ = writeln!(
                s,
                "  height      {:.1} ± {:.1} mm",
                sm.height_mm.mean, sm.height_mm.std
            );
        }
        None => {
            let _ = writeln!(s, "\nno view could be measured");
        }
    }
    let notes: Vec<String> = heap
        .views
        .iter()
        .filter_map(|v| {
            let k = view_names.iter().position(|n| n == &v.image)?;
            Some(
                v.warnings
                    .iter()
                    .map(move |w| format!("  view {} ({}): {w}", k + 1, short(&v.image))),
            )
        })
        .flatten()
        .collect();
    if !notes.is_empty() {
        let _ = writeln!(s, "\nnotes:\n{}", notes.join("\n"));
    }
    s
}

/// The exit code for `measured` of `total` views and `write_errors` failed picture writes.
pub fn exit_code(measured: usize, total: usize, write_errors: usize) -> u8 {
    if measured == 0 {
        2
    } else if measured < total || write_errors > 0 {
        1
    } else {
        0
    }
}

/// Writes `s` to stdout; a closed pipe (`repose measure … | head`) is not an error.
fn print_stdout(s: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(s.as_bytes()).and_then(|_| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(e).context("cannot write to stdout")
        }
        _ => Ok(()),
    }
}

/// Prints an input error: on stderr, and with `--json` also as the one JSON object.
fn input_error(e: &anyhow::Error, args: &Args) -> Result<ExitCode> {
    eprintln!("error: {e:#}");
    if args.json {
        let heap = HeapMeasurement {
            views: vec![],
            failures: vec![ViewFailure {
                image: args
                    .inputs
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(" "),
                error: format!("{e:#}"),
            }],
            summary: None,
        };
        print_stdout(&format!("{}\n", serde_json::to_string_pretty(&heap)?))?;
    }
    Ok(ExitCode::from(2))
}

/// `repose measure`.
pub fn run(args: Args) -> Result<ExitCode> {
    if let Some(root) = &args.batch {
        return crate::batch::run(&args, root);
    }
    // A report needs the overlays: drawn into a temporary folder unless --overlay gives one.
    let (args, _report_overlays) = crate::report::with_overlays(args)?;
    let collected = match collect_inputs(&args.inputs) {
        Ok(c) => c,
        Err(e) => return input_error(&e, &args),
    };
    for note in &collected.notes {
        eprintln!("note: {note}");
    }
    for w in &collected.warnings {
        eprintln!("warning: {w}");
    }
    for (dir, what) in [(&args.overlay, "overlay"), (&args.debug_masks, "mask")] {
        if let Some(dir) = dir {
            if let Err(e) = std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create the {what} folder {}", dir.display()))
            {
                return input_error(&e, &args);
            }
        }
    }
    let report = measure_all(&collected.inputs, &args)?;
    for m in &report.messages {
        eprintln!("{m}");
    }
    let heap = &report.heap;
    if args.json {
        print_stdout(&format!("{}\n", serde_json::to_string_pretty(heap)?))?;
    } else {
        print_stdout(&format_table(heap, &report.names))?;
    }
    let measured = heap.views.len();
    if measured == 0 {
        eprintln!(
            "error: none of the {} views could be measured",
            report.total
        );
    } else if measured < report.total {
        eprintln!(
            "warning: {} of {} views could not be measured; the summary is over the {measured} that were",
            report.total - measured,
            report.total
        );
    }
    if let Some(dir) = &args.overlay {
        if _report_overlays.is_none() {
            eprintln!("overlays written to {}", dir.display());
        }
    }
    if let Some(dir) = &args.debug_masks {
        eprintln!("heap masks written to {}", dir.display());
    }
    if let Some(file) = &args.report {
        let dir = args.overlay.as_deref().expect("with_overlays sets it");
        crate::report::write_measure_report(file, &args.inputs, heap, &report.names, dir)?;
        eprintln!("report written to {}", file.display());
    }
    Ok(ExitCode::from(exit_code(
        measured,
        report.total,
        report.write_errors,
    )))
}

#[cfg(test)]
mod tests {
    use super::*;
    use repose_vision::result::{FlankAngles, Line, MeanStd, Summary};

    #[test]
    fn band_accepts_fractions_and_percent_and_refuses_the_rest() {
        assert_eq!(parse_band("0.2,0.8"), Ok((0.2, 0.8)));
        assert_eq!(parse_band("20,80"), Ok((0.2, 0.8)));
        assert_eq!(parse_band(" 0 , 100 "), Ok((0.0, 1.0)));
        assert_eq!(parse_band("0,1"), Ok((0.0, 1.0)));
        assert_eq!(parse_band("0.5,60"), Ok((0.005, 0.6)));
        for bad in [
            "0.8,0.2",
            "0.5,0.5",
            "-0.1,0.5",
            "20,180",
            "0.2",
            "a,b",
            "nan,1",
            "0.2,0.8,0.9",
        ] {
            let e = parse_band(bad).unwrap_err();
            assert!(e.contains(bad) && e.contains("LOW,HIGH"), "{bad}: {e}");
        }
    }

    #[test]
    fn numbers_must_be_positive_and_finite() {
        assert_eq!(parse_positive("120"), Ok(120.0));
        for bad in ["0", "-3", "inf", "NaN", "x"] {
            assert!(parse_positive(bad).is_err(), "{bad}");
        }
        assert_eq!(parse_non_negative("0"), Ok(0.0));
        assert!(parse_non_negative("-0.5").is_err());
        assert!(parse_polarity("dark").is_ok());
        assert!(parse_polarity("grey").unwrap_err().contains("grey"));
    }

    #[test]
    fn folders_give_their_images_in_name_order_and_skip_own_outputs() {
        let dir = tempfile::tempdir().unwrap();
        for n in [
            "b.PNG",
            "a.jpg",
            "c.tiff",
            "notes.txt",
            "a_overlay.png",
            "summary.png",
            "d.Bmp",
        ] {
            std::fs::write(dir.path().join(n), b"x").unwrap();
        }
        std::fs::create_dir(dir.path().join("sub.png")).unwrap();
        let c = collect_inputs(&[dir.path().to_path_buf()]).unwrap();
        let names: Vec<String> = c
            .inputs
            .iter()
            .map(|i| match i {
                Input::Image(p) => p.file_name().unwrap().to_string_lossy().into_owned(),
                Input::Dump(_) => panic!("no dumps here"),
            })
            .collect();
        assert_eq!(names, ["a.jpg", "b.PNG", "c.tiff", "d.Bmp"]);
        assert_eq!(c.notes.len(), 2);
        assert!(c.notes[0].contains("a_overlay.png"));
    }

    #[test]
    fn run_folders_give_their_views_or_their_heap() {
        let dir = tempfile::tempdir().unwrap();
        let run = dir.path();
        std::fs::write(run.join("heap.dump"), "ITEM: TIMESTEP\n").unwrap();
        std::fs::write(run.join("angle_history.png"), b"x").unwrap();
        // Without views/ but with an image: a folder of photos that holds a dump too.
        let c = collect_inputs(&[run.to_path_buf()]).unwrap();
        assert_eq!(c.inputs, [Input::Image(run.join("angle_history.png"))]);
        std::fs::remove_file(run.join("angle_history.png")).unwrap();
        let c = collect_inputs(&[run.to_path_buf()]).unwrap();
        assert_eq!(c.inputs, [Input::Dump(run.join("heap.dump"))]);
        std::fs::create_dir(run.join("views")).unwrap();
        std::fs::write(run.join("views/view_00.png"), b"x").unwrap();
        std::fs::write(run.join("angle_history.png"), b"x").unwrap();
        let c = collect_inputs(&[run.to_path_buf()]).unwrap();
        assert_eq!(c.inputs, [Input::Image(run.join("views/view_00.png"))]);
        assert!(c.notes[0].contains("is a run folder"));
    }

    #[test]
    fn empty_folders_and_missing_paths_are_errors_naming_them() {
        let dir = tempfile::tempdir().unwrap();
        let e = collect_inputs(&[dir.path().to_path_buf()])
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("no images in ") && e.contains(&dir.path().display().to_string()));
        let missing = dir.path().join("gone.png");
        let e = format!(
            "{:#}",
            collect_inputs(std::slice::from_ref(&missing)).unwrap_err()
        );
        assert!(e.contains("gone.png") && e.contains("no such file"), "{e}");
    }

    #[test]
    fn files_are_classified_by_extension_then_content() {
        let dir = tempfile::tempdir().unwrap();
        let dump = dir.path().join("heap.dump");
        std::fs::write(&dump, "ITEM: TIMESTEP\n100\nITEM: NUMBER OF ATOMS\n0\n").unwrap();
        let other = dir.path().join("photo.raw");
        std::fs::write(&other, [0u8, 1, 2]).unwrap();
        // an image extension wins even if the content looks like a dump
        let named_png = dir.path().join("x.png");
        std::fs::write(&named_png, "ITEM: TIMESTEP\n").unwrap();
        let c = collect_inputs(&[dump.clone(), other.clone(), named_png.clone()]).unwrap();
        assert_eq!(
            c.inputs,
            [
                Input::Dump(dump.clone()),
                Input::Image(other),
                Input::Image(named_png)
            ]
        );
        let v = expand_input(&Input::Dump(dump)).pop().unwrap();
        assert!(v.image.load().unwrap_err().contains("dump"));
    }

    #[test]
    fn a_view_in_memory_is_measured_and_its_overlay_written() {
        let (img, truth) = repose_vision::synth::generate(&repose_vision::synth::SynthParams {
            width: 700,
            height: 500,
            px_per_mm: 5.0,
            plate_center_x: 350.2,
            base_row: 360.3,
            ..Default::default()
        });
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("v_overlay.png");
        let input = dir.path().join("input.png");
        img.save(&input).unwrap();
        let src = ViewSource {
            name: "rendered_0".into(),
            image: ViewImage::Ready(img),
        };
        let opts = MeasureOptions::default();
        let none = HashSet::new();
        let out = Pictures {
            overlay: Some(&path),
            mask: None,
            forbidden: &none,
        };
        let o = process(src, 0.0, &opts, &out, None);
        let m = o.result.unwrap();
        assert!((m.regression_deg.mean - truth.regression_mean_deg).abs() < 1.0);
        assert_eq!(o.size, Some((700, 500)));
        assert!(o.write_error.is_none());
        assert_eq!(image::open(&path).unwrap().width(), 700);
        // an input path is never written over, even when asked to
        let forbidden: HashSet<PathBuf> = [absolute(&input)].into();
        let src = ViewSource {
            name: "input.png".into(),
            image: ViewImage::File(input.clone()),
        };
        let before = std::fs::read(&input).unwrap();
        let out = Pictures {
            overlay: Some(&input),
            mask: None,
            forbidden: &forbidden,
        };
        let o = process(src, 0.0, &opts, &out, None);
        assert!(o.result.is_ok());
        assert!(o.write_error.unwrap().contains("one of the input images"));
        let path = input;
        assert_eq!(std::fs::read(&path).unwrap(), before);
    }

    #[test]
    fn overlay_names_are_unique() {
        let names: Vec<String> = ["d/v0.png", "d/v1.jpg", "e/v1.png", "x"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(
            overlay_names(&names),
            [
                "v0_overlay.png",
                "02_v1_overlay.png",
                "03_v1_overlay.png",
                "x_overlay.png"
            ]
        );
    }

    #[test]
    fn exit_codes() {
        assert_eq!(exit_code(8, 8, 0), 0);
        assert_eq!(exit_code(7, 8, 0), 1);
        assert_eq!(exit_code(8, 8, 1), 1);
        assert_eq!(exit_code(0, 8, 0), 2);
        assert_eq!(exit_code(0, 0, 0), 2);
    }

    #[test]
    fn usual_size_is_the_most_common_one() {
        let s = [Some((10, 5)), None, Some((12, 5)), Some((12, 5))];
        assert_eq!(usual_size(&s), Some((12, 5)));
        assert_eq!(usual_size(&[Some((1, 1)), Some((2, 2))]), Some((1, 1)));
        assert_eq!(usual_size(&[None]), None);
    }

    fn view(name: &str, az: f64) -> ViewMeasurement {
        let line = Line {
            slope: 0.7,
            intercept: 0.0,
            x_min: 0.0,
            x_max: 1.0,
            n_points: 2,
            rms_px: 0.0,
        };
        ViewMeasurement {
            image: name.into(),
            azimuth_deg: az,
            regression_deg: FlankAngles {
                left: 36.123,
                right: 34.0,
                mean: 35.0615,
            },
            triangle_deg: 33.5,
            height_mm: 40.25,
            base_mm: 120.0,
            mm_per_px: 0.1,
            base_row: 1.0,
            plate_left: 0.0,
            plate_right: 1.0,
            area_mm2: 1.0,
            left_fit: line.clone(),
            right_fit: line,
            boundary: vec![],
            warnings: vec![],
            camera: None,
            uncertainty: None,
            face: None,
        }
    }

    #[test]
    fn table_rows_follow_the_views_including_failed_ones() {
        let ms = |m| MeanStd { mean: m, std: 0.5 };
        let heap = HeapMeasurement {
            views: vec![view("d/a.png", 0.0), view("d/c.png", 120.0)],
            failures: vec![ViewFailure {
                image: "d/b.png".into(),
                error: "broken".into(),
            }],
            summary: Some(Summary {
                views: 2,
                regression_deg: ms(35.0615),
                triangle_deg: ms(33.5),
                height_mm: ms(40.25),
                intervals: None,
            }),
        };
        let names: Vec<String> = ["d/a.png", "d/b.png", "d/c.png"].map(String::from).to_vec();
        let t = format_table(&heap, &names);
        let lines: Vec<&str> = t.lines().collect();
        assert!(lines[0].starts_with("view  image"));
        assert!(
            lines[1].contains("a.png") && lines[1].contains("36.12°") && lines[1].contains("40.25")
        );
        assert!(
            lines[2].contains("b.png")
                && lines[2].contains("60.0°")
                && lines[2].contains("not measured")
        );
        assert!(lines[3].contains("c.png") && lines[3].contains("120.0°"));
        assert_eq!(lines[1].chars().count(), lines[0].chars().count());
        assert!(t.contains("summary over 2 of 3 views"));
        assert!(t.contains("regression  35.06° ± 0.50°"));
    }
}
