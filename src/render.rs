//! `repose render`: draw a simulated heap (a LAMMPS/LIGGGHTS `dump custom` file, or a run folder
//! holding `heap.dump`) into the views of SPEC.md §5, as images the photo pipeline measures:
//! clean silhouettes (the default), ray-traced lab photographs (`--style photo --preset NAME`),
//! or POV-Ray scenes of the same set-ups (`--style pov`, rendered too with `--povray`).
use anyhow::{bail, Context, Result};
use image::DynamicImage;
use repose_vision::photo::{self, camera::Projection, PhotoOptions, PhotoView};
use repose_vision::render::{try_render_images, view_name, Layout, RenderOptions, Sphere};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Length unit of the coordinates and radii in a dump file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Unit {
    /// metres (SI: repose, LIGGGHTS granular examples)
    M,
    /// millimetres
    Mm,
}

impl Unit {
    /// Metres per unit.
    pub fn metres(self) -> f64 {
        match self {
            Unit::M => 1.0,
            Unit::Mm => 1e-3,
        }
    }
}

/// What `repose render` draws.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Style {
    /// the clean orthographic silhouettes the measurement of a simulation uses
    Silhouette,
    /// ray-traced lab photographs (see --preset)
    Photo,
    /// POV-Ray scene files of the photo set-up (rendered as well with --povray)
    Pov,
    /// the photo set-up's camera (--preset, --elevation-deg, --camera-distance-mm) drawn flat:
    /// grains dark, plate light grey, no light, noise or JPEG; what its geometry alone shows
    CameraSilhouette,
}

#[derive(clap::Args)]
pub struct Args {
    /// A LAMMPS/LIGGGHTS `dump custom` file with x y z (or xs ys zs / xu yu zu) and radius (or
    /// diameter) columns, any order; the last snapshot is drawn. Or a run folder holding
    /// heap.dump.
    #[arg(value_name = "HEAP.DUMP | RUN_DIR")]
    pub input: PathBuf,
    /// Folder to write view_00.png … into (created if missing; existing views are replaced)
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Number of views over 180° (view k at azimuth k·180°/n)
    #[arg(long, default_value_t = 8)]
    pub views: usize,
    /// Scale of the images, pixels per millimetre
    #[arg(long, default_value_t = 10.0)]
    pub px_per_mm: f64,
    /// Plate diameter, mm (the plate is centred on x = y = 0, its top at z = 0)
    #[arg(long, default_value_t = 120.0)]
    pub plate_diameter_mm: f64,
    /// Length unit of the dump
    #[arg(long, value_enum, default_value_t = Unit::M)]
    pub unit: Unit,
    /// Draw a light heap on a dark background instead of a dark heap on a light one
    /// (silhouette style)
    #[arg(long)]
    pub light_heap: bool,
    /// Picture style
    #[arg(long, value_enum, default_value_t = Style::Silhouette)]
    pub style: Style,
    /// Photo set-up (photo, pov and camera-silhouette styles): coke-front, backlit, sand-dark or
    /// phone
    #[arg(long, default_value = "coke-front", value_name = "NAME")]
    pub preset: String,
    /// Camera elevation above the plate top, degrees (photo, pov and camera-silhouette styles;
    /// default: the preset's)
    #[arg(long, value_name = "DEG")]
    pub elevation_deg: Option<f64>,
    /// A pinhole camera at this distance from the heap, mm (default: the preset's camera)
    #[arg(long, value_name = "MM", conflicts_with = "orthographic")]
    pub camera_distance_mm: Option<f64>,
    /// An orthographic camera, whatever the preset's
    #[arg(long)]
    pub orthographic: bool,
    /// Save JPEG files at this quality (1-100) instead of the preset's format
    #[arg(long, value_name = "Q", value_parser = clap::value_parser!(u8).range(1..=100), conflicts_with = "lossless")]
    pub jpeg_quality: Option<u8>,
    /// Save lossless PNG files, whatever the preset's format
    #[arg(long)]
    pub lossless: bool,
    /// Seed of the grain textures, soft-shadow sampling and sensor noise
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// With --style pov: also render the scenes with POV-Ray (`povray` on PATH) and develop
    /// them through the preset's camera (vignetting, noise, JPEG) into view_NN.png/.jpg
    #[arg(long)]
    pub povray: bool,
}

/// The photo set-up of the command line: the preset, with the given overrides.
pub fn photo_options(args: &Args) -> Result<PhotoOptions> {
    let Some(mut o) = photo::preset::preset(&args.preset) else {
        bail!(
            "unknown preset '{}' (choose one of {})",
            args.preset,
            photo::preset::preset_names()
        );
    };
    o.views = args.views;
    o.px_per_mm = args.px_per_mm;
    o.plate_diameter_mm = args.plate_diameter_mm;
    o.seed = args.seed;
    if let Some(e) = args.elevation_deg {
        o.elevation_deg = e;
    }
    if let Some(d) = args.camera_distance_mm {
        o.projection = Projection::Perspective { distance_mm: d };
    }
    if args.orthographic {
        o.projection = Projection::Orthographic;
    }
    if let Some(q) = args.jpeg_quality {
        o.sensor.jpeg_quality = Some(q);
    }
    if args.lossless {
        o.sensor.jpeg_quality = None;
    }
    Ok(o)
}

/// Writes photographs (JPEG files as encoded, others as PNG) into `dir`, each through a
/// temporary file.
pub fn write_photo_views(dir: &Path, views: &[PhotoView]) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create the folder {}", dir.display()))?;
    for v in views {
        let path = dir.join(&v.name);
        let tmp = dir.join(format!(".{}.partial", v.name));
        match &v.photo.jpeg {
            Some(bytes) => std::fs::write(&tmp, bytes).map_err(anyhow::Error::from),
            None => v
                .photo
                .image
                .save_with_format(&tmp, image::ImageFormat::Png)
                .map_err(anyhow::Error::from),
        }
        .with_context(|| format!("cannot write {}", tmp.display()))?;
        std::fs::rename(&tmp, &path).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// The dump file of an input: the file itself, or `heap.dump` in a folder.
pub fn dump_path(input: &Path) -> Result<PathBuf> {
    if input.is_dir() {
        let p = input.join("heap.dump");
        if !p.is_file() {
            bail!(
                "{}: this folder has no heap.dump (give a dump file or a run folder)",
                input.display()
            );
        }
        Ok(p)
    } else if input.exists() {
        // Files and pipes; the dump reader refuses devices (`/dev/zero`) with what they are.
        Ok(input.to_path_buf())
    } else {
        bail!("{}: no such file or folder", input.display())
    }
}

/// The spheres (metres) of the last snapshot of a dump; refuses radii that look like the wrong
/// unit.
pub fn spheres_from_dump(path: &Path, unit: Unit) -> Result<Vec<Sphere>> {
    let d = repose_dem::dump::read_dump(path)?;
    let spheres = crate::sim_measure::atom_spheres(&d.atoms, unit.metres());
    if spheres.is_empty() {
        bail!("{}: the last snapshot has no atoms", path.display());
    }
    let rmax = spheres.iter().map(|s| s.radius).fold(0.0, f64::max);
    if rmax > 0.1 {
        bail!(
            "{}: the largest radius is {rmax} m; if the dump is in millimetres, give --unit mm",
            path.display()
        );
    }
    Ok(spheres)
}

/// Renders the heap of a dump (or run folder) into views named view_00.png …, ready for
/// `repose_vision::measure_views`. For `repose measure` and `repose compare`.
pub fn views_from_dump(path: &Path, opts: &RenderOptions) -> Result<Vec<(String, DynamicImage)>> {
    views_from_dump_unit(path, Unit::M, opts).map(|(v, _)| v)
}

/// [`views_from_dump`] with a length unit, also returning the layout.
pub fn views_from_dump_unit(
    path: &Path,
    unit: Unit,
    opts: &RenderOptions,
) -> Result<(Vec<(String, DynamicImage)>, Layout)> {
    let dump = dump_path(path)?;
    let spheres = spheres_from_dump(&dump, unit)?;
    let (lay, views) =
        try_render_images(&spheres, opts).with_context(|| format!("{}", dump.display()))?;
    Ok((views, lay))
}

/// The render options of the command line.
pub fn options(
    views: usize,
    px_per_mm: f64,
    plate_diameter_mm: f64,
    light_heap: bool,
) -> RenderOptions {
    let mut o = RenderOptions {
        views,
        px_per_mm,
        plate_diameter_mm,
        ..RenderOptions::default()
    };
    if light_heap {
        (o.foreground_grey, o.background_grey) = (o.background_grey, o.foreground_grey);
    }
    o
}

/// Writes the views as PNG files into `dir` (each through a temporary file, so an interrupted
/// run never leaves a truncated image).
pub fn write_views(dir: &Path, views: &[(String, DynamicImage)]) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create the folder {}", dir.display()))?;
    for (name, img) in views {
        let path = dir.join(name);
        let tmp = dir.join(format!(".{name}.partial"));
        img.save_with_format(&tmp, image::ImageFormat::Png)
            .with_context(|| format!("cannot write {}", tmp.display()))?;
        std::fs::rename(&tmp, &path).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

pub fn run(args: Args) -> Result<ExitCode> {
    if args.views == 0 || args.views > 360 {
        bail!("--views must be between 1 and 360 (got {})", args.views);
    }
    let opts = options(
        args.views,
        args.px_per_mm,
        args.plate_diameter_mm,
        args.light_heap,
    );
    let dump = dump_path(&args.input)?;
    let spheres = spheres_from_dump(&dump, args.unit)?;
    match args.style {
        Style::Silhouette => {}
        Style::Photo => return run_photo(&args, &dump, &spheres),
        Style::Pov => return crate::povray::run(&args, &dump, &spheres),
        Style::CameraSilhouette => return run_camera_silhouette(&args, &dump, &spheres),
    }
    let (lay, views) =
        try_render_images(&spheres, &opts).with_context(|| format!("{}", dump.display()))?;
    write_views(&args.out, &views)?;
    crate::stdout::line(format_args!(
        "rendered {} spheres of {} into {} views of {}×{} px at {} px/mm (plate top at row {}, plate {} mm) in {}",
        spheres.len(),
        dump.display(),
        views.len(),
        lay.width,
        lay.height,
        opts.px_per_mm,
        lay.base_row,
        opts.plate_diameter_mm,
        args.out.display()
    ))?;
    crate::stdout::line(format_args!(
        "measure them with: repose measure {}",
        args.out.display()
    ))?;
    Ok(ExitCode::SUCCESS)
}

/// `repose render --style photo`.
fn run_photo(args: &Args, dump: &Path, spheres: &[Sphere]) -> Result<ExitCode> {
    let o = photo_options(args)?;
    let t0 = std::time::Instant::now();
    let (lay, views) =
        photo::render_photos(spheres, &o).with_context(|| format!("{}", dump.display()))?;
    write_photo_views(&args.out, &views)?;
    println!(
        "rendered {} spheres of {} as {} '{}' photographs of {}×{} px at {} px/mm ({}, elevation {}°) in {} ({:.1} s)",
        spheres.len(),
        dump.display(),
        views.len(),
        args.preset,
        lay.width,
        lay.height,
        o.px_per_mm,
        describe_projection(o.projection),
        o.elevation_deg,
        args.out.display(),
        t0.elapsed().as_secs_f64()
    );
    println!("measure them with: repose measure {}", args.out.display());
    Ok(ExitCode::SUCCESS)
}

/// `repose render --style camera-silhouette`: the photo camera's views, drawn flat.
fn run_camera_silhouette(args: &Args, dump: &Path, spheres: &[Sphere]) -> Result<ExitCode> {
    let o = photo_options(args)?;
    let (lay, views) = photo::outline::camera_silhouettes(spheres, &o)
        .with_context(|| format!("{}", dump.display()))?;
    let views: Vec<(String, DynamicImage)> = views
        .into_iter()
        .enumerate()
        .map(|(k, img)| (view_name(k), DynamicImage::ImageLuma8(img)))
        .collect();
    write_views(&args.out, &views)?;
    println!(
        "rendered {} spheres of {} as {} silhouettes of {}×{} px through the '{}' camera at {} px/mm ({}, elevation {}°) in {}",
        spheres.len(),
        dump.display(),
        views.len(),
        lay.width,
        lay.height,
        args.preset,
        o.px_per_mm,
        describe_projection(o.projection),
        o.elevation_deg,
        args.out.display(),
    );
    println!("measure them with: repose measure {}", args.out.display());
    Ok(ExitCode::SUCCESS)
}

/// "orthographic" or "pinhole at 450 mm".
pub fn describe_projection(p: Projection) -> String {
    match p {
        Projection::Orthographic => "orthographic".into(),
        Projection::Perspective { distance_mm } => format!("pinhole at {distance_mm} mm"),
    }
}
