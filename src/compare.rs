//! `repose compare A B`: two heaps measured by the same pipeline, compared per method (Welch
//! 95 % interval of the difference) and as whole silhouettes (the mean binary map over the views).
use crate::render::{options, views_from_dump_unit, Unit};
use anyhow::{bail, Context, Result};
use image::DynamicImage;
use repose_vision::compare::{compare_measurements, format_table, HeapComparison};
use repose_vision::result::HeapMeasurement;
use repose_vision::silhouette_map::{
    common_grid, compare_maps, comparison_image, heap_map, map_height_mm,
};
use repose_vision::{load_image, measure_views, MeasureOptions};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// First heap (A): a folder of photos (views in name order), a run folder (views/ is
    /// measured; without views/, its heap.dump is rendered; without either, measurement.json
    /// is read), a LAMMPS/LIGGGHTS dump (rendered, then measured) or a measurement JSON (as
    /// written by `repose measure --json`; angles only, no map)
    #[arg(value_name = "A")]
    pub a: PathBuf,
    /// Second heap (B), the same kinds as A; differences are B − A
    #[arg(value_name = "B")]
    pub b: PathBuf,
    /// Print one JSON object (the whole comparison) instead of the table
    #[arg(long)]
    pub json: bool,
    /// Folder to write the map picture (compare_map.png) and compare.json into; without it no
    /// file is written
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Plate diameter, mm (measurement scale and map width)
    #[arg(long, default_value_t = 120.0)]
    pub plate_diameter_mm: f64,
    /// Map cell size, mm
    #[arg(long, default_value_t = repose_vision::silhouette_map::DEFAULT_CELL_MM)]
    pub cell_mm: f64,
    /// Scale for rendering dumps, px/mm
    #[arg(long, default_value_t = 10.0)]
    pub px_per_mm: f64,
    /// Number of views for rendering dumps
    #[arg(long, default_value_t = 8)]
    pub views: usize,
    /// Length unit of dump files
    #[arg(long, value_enum, default_value_t = Unit::M)]
    pub unit: Unit,
}

/// One side of the comparison, measured.
pub struct Side {
    pub label: String,
    /// the images measured (empty for a measurement JSON)
    pub views: Vec<(String, DynamicImage)>,
    pub measurement: HeapMeasurement,
    pub note: Option<String>,
}

/// Images of a folder, in name order (overlays and summary plots skipped); a folder without
/// any is an error that says what was looked for.
fn folder_images(dir: &Path) -> Result<Vec<PathBuf>> {
    let (images, _skipped) = crate::measure::list_images(dir)?;
    if images.is_empty() {
        bail!(
            "{}: no images in this folder (looked for {}), and it is not a run folder (no views/, heap.dump or measurement.json)",
            dir.display(),
            crate::measure::IMAGE_EXTENSIONS.join(", ")
        );
    }
    Ok(images)
}

fn load_all(paths: &[PathBuf]) -> Result<Vec<(String, DynamicImage)>> {
    paths
        .iter()
        .map(|p| {
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            load_image(p)
                .map(|img| (name, img))
                .with_context(|| format!("{}", p.display()))
        })
        .collect()
}

fn read_measurement(path: &Path) -> Result<HeapMeasurement> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| {
        format!(
            "{}: not a measurement JSON (as written by `repose measure --json`)",
            path.display()
        )
    })
}

fn starts_with_brace(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 64];
    let n = std::fs::File::open(path)
        .and_then(|mut f| f.read(&mut head))
        .unwrap_or(0);
    String::from_utf8_lossy(&head[..n])
        .trim_start()
        .starts_with('{')
}

/// Reads one side: photos, run folder, dump or measurement JSON.
pub fn load_side(path: &Path, args: &Args, mopts: &MeasureOptions) -> Result<Side> {
    let label = path.display().to_string();
    let render = |p: &Path| -> Result<Vec<(String, DynamicImage)>> {
        let ropts = options(args.views, args.px_per_mm, args.plate_diameter_mm, false);
        Ok(views_from_dump_unit(p, args.unit, &ropts)?.0)
    };
    let measured = |views: Vec<(String, DynamicImage)>, note: Option<String>| -> Result<Side> {
        let measurement = measure_views(&views, mopts);
        if measurement.views.is_empty() {
            let why: Vec<String> = measurement
                .failures
                .iter()
                .map(|f| format!("{}: {}", f.image, f.error))
                .collect();
            bail!(
                "{label}: no view could be measured:\n  {}",
                why.join("\n  ")
            );
        }
        Ok(Side {
            label: label.clone(),
            views,
            measurement,
            note,
        })
    };
    if path.is_dir() {
        let views_dir = path.join("views");
        if views_dir.is_dir() {
            let imgs = folder_images(&views_dir)?;
            return measured(
                load_all(&imgs)?,
                Some(format!("{label}: measured the images in views/ now")),
            );
        }
        if path.join("heap.dump").is_file() {
            return measured(render(path)?, Some(format!("{label}: rendered heap.dump")));
        }
        let json = path.join("measurement.json");
        if json.is_file() {
            return Ok(Side {
                label,
                views: Vec::new(),
                measurement: read_measurement(&json)?,
                note: Some(format!(
                    "{}: angles from measurement.json (no images: no map)",
                    path.display()
                )),
            });
        }
        let imgs = folder_images(path)?;
        return measured(load_all(&imgs)?, None);
    }
    if !path.exists() {
        bail!("{label}: no such file or folder");
    }
    if matches!(
        crate::measure::classify_file(path),
        crate::measure::Input::Dump(_)
    ) {
        return measured(render(path)?, Some(format!("{label}: rendered the dump")));
    }
    if starts_with_brace(path) {
        return Ok(Side {
            label,
            views: Vec::new(),
            measurement: read_measurement(path)?,
            note: None,
        });
    }
    bail!("{label}: not a folder, a LAMMPS/LIGGGHTS dump or a measurement JSON")
}

/// Compares two measured sides; the map when both have images (picture into `out`).
pub fn compare_sides(
    a: &Side,
    b: &Side,
    mopts: &MeasureOptions,
    cell_mm: f64,
    out: Option<&Path>,
) -> Result<HeapComparison> {
    let mut c = HeapComparison {
        a: a.label.clone(),
        b: b.label.clone(),
        methods: compare_measurements(&a.measurement, &b.measurement, 0.95),
        map: None,
        map_image: None,
        notes: a.note.iter().chain(b.note.iter()).cloned().collect(),
    };
    for (s, name) in [(a, "A"), (b, "B")] {
        for f in &s.measurement.failures {
            c.notes.push(format!(
                "{name}: view {} not measured: {}",
                f.image, f.error
            ));
        }
    }
    if !a.views.is_empty() && !b.views.is_empty() {
        let h = map_height_mm(&[&a.measurement, &b.measurement]);
        let ma = heap_map(&a.views, &a.measurement, mopts, cell_mm, h)
            .with_context(|| format!("map of {}", a.label))?;
        let mb = heap_map(&b.views, &b.measurement, mopts, cell_mm, h)
            .with_context(|| format!("map of {}", b.label))?;
        let mc = compare_maps(&ma, &mb)?;
        if let Some(dir) = out {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
            let pic = comparison_image(
                &ma,
                &mb,
                &format!("A: {}", a.label),
                &format!("B: {}", b.label),
                &mc,
            );
            let path = dir.join("compare_map.png");
            let tmp = dir.join(".compare_map.png.partial");
            pic.save_with_format(&tmp, image::ImageFormat::Png)
                .with_context(|| format!("cannot write {}", tmp.display()))?;
            std::fs::rename(&tmp, &path)
                .with_context(|| format!("cannot write {}", path.display()))?;
            c.map_image = Some(path.display().to_string());
            let (pa, pb, diff) = common_grid(&ma, &mb)?;
            for (name, m) in [
                ("map_a.npy", &pa),
                ("map_b.npy", &pb),
                ("map_diff.npy", &diff),
            ] {
                crate::npy::write(&dir.join(name), m)?;
            }
        } else {
            c.notes
                .push("give --out DIR to write the map picture".into());
        }
        c.map = Some(mc);
    }
    if let Some(dir) = out {
        for (s, name) in [(a, "a"), (b, "b")] {
            write_side(dir, s, name)?;
        }
    }
    Ok(c)
}

/// Writes one side's measurement (`measurement_<name>.json`, boundaries left out) and, when it
/// has images, its overlays (`overlays_<name>/`), for the report of the comparison.
fn write_side(dir: &Path, side: &Side, name: &str) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut m = side.measurement.clone();
    for v in &mut m.views {
        v.boundary.clear();
    }
    let path = dir.join(format!("measurement_{name}.json"));
    crate::run_dir::write_atomic(&path, serde_json::to_string_pretty(&m)?.as_bytes())?;
    if side.views.is_empty() {
        return Ok(());
    }
    let overlays = dir.join(format!("overlays_{name}"));
    std::fs::create_dir_all(&overlays)
        .with_context(|| format!("cannot create {}", overlays.display()))?;
    let names: Vec<String> = side.views.iter().map(|(n, _)| n.clone()).collect();
    for ((view, img), file) in side.views.iter().zip(crate::measure::overlay_names(&names)) {
        if let Some(vm) = side.measurement.views.iter().find(|v| &v.image == view) {
            let path = overlays.join(file);
            repose_vision::overlay::draw_overlay(img, vm)
                .save_with_format(&path, image::ImageFormat::Png)
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
    }
    repose_vision::plot::summary_plot(
        &side.measurement,
        &overlays.join(crate::measure::SUMMARY_NAME),
    )
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}

pub fn run(args: Args) -> Result<ExitCode> {
    if !(args.cell_mm > 0.0 && args.cell_mm.is_finite()) {
        bail!("--cell-mm must be a positive number (got {})", args.cell_mm);
    }
    if !(args.plate_diameter_mm > 0.0 && args.plate_diameter_mm.is_finite()) {
        bail!(
            "--plate-diameter-mm must be a positive number (got {})",
            args.plate_diameter_mm
        );
    }
    let mopts = MeasureOptions {
        plate_diameter_mm: args.plate_diameter_mm,
        ..MeasureOptions::default()
    };
    let a = load_side(&args.a, &args, &mopts)?;
    let b = load_side(&args.b, &args, &mopts)?;
    let c = compare_sides(&a, &b, &mopts, args.cell_mm, args.out.as_deref())?;
    let json = serde_json::to_string_pretty(&c)?;
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let path = dir.join("compare.json");
        std::fs::write(&path, &json).with_context(|| format!("cannot write {}", path.display()))?;
    }
    if args.json {
        crate::stdout::line(&json)?;
    } else {
        crate::stdout::print(&format_table(&c))?;
    }
    Ok(ExitCode::SUCCESS)
}
