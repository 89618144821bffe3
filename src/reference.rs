//! `repose sweep --reference PHOTOS`: every grid point's heap compared with a reference photo
//! set as whole silhouettes (the Lethe GranuHeap workflow): the mean binary map over the views of
//! each, on the same millimetre grid aligned by the plate, gives a pixel RMSE and an IoU per point
//! (sweep.csv columns `silhouette_rmse`, `silhouette_iou`, and an RMSE heat map).
//!
//! The grid is fixed by the reference so that every point is scored on the same cells: the plate
//! width, and twice the reference heap's height plus 2 mm (a point's heap taller than that is cut
//! at the top of the grid; it is far from the reference anyway).
use anyhow::{bail, Context, Result};
use image::DynamicImage;
use repose_vision::result::HeapMeasurement;
use repose_vision::silhouette_map::{compare_maps, heap_map, SilhouetteMap, DEFAULT_CELL_MM};
use repose_vision::{load_image, measure_views, MeasureOptions};
use std::path::{Path, PathBuf};

/// The reference heap's map and how it was made.
#[derive(Clone, Debug)]
pub struct Reference {
    /// The photo folder.
    pub dir: PathBuf,
    /// Its mean binary map.
    pub map: SilhouetteMap,
    /// The options both maps are made with (the plate diameter of the case).
    pub opts: MeasureOptions,
    /// Height of the map grid, mm.
    pub height_mm: f64,
    /// The measurement of the photos.
    pub measured: HeapMeasurement,
    /// Per measured view, the RMSE of that view's own binary map against the mean map: how far
    /// one look at the heap is from the heap's mean silhouette.
    pub view_rmse: Vec<f64>,
}

/// The images of a folder (name order) with their file names.
fn load_folder(dir: &Path) -> Result<Vec<(String, DynamicImage)>> {
    let (paths, _) = crate::measure::list_images(dir)?;
    if paths.is_empty() {
        bail!("{}: no images", dir.display());
    }
    paths
        .iter()
        .map(|p| {
            let name = p
                .file_name()
                .map_or(String::new(), |n| n.to_string_lossy().into_owned());
            load_image(p)
                .map(|img| (name, img))
                .with_context(|| p.display().to_string())
        })
        .collect()
}

impl Reference {
    /// Measures the photos in `dir` (a plate of `plate_diameter_mm`) and makes their map.
    pub fn load(dir: &Path, plate_diameter_mm: f64) -> Result<Reference> {
        let opts = MeasureOptions {
            plate_diameter_mm,
            keep_boundary: false,
            ..MeasureOptions::default()
        };
        let views = load_folder(dir).context("--reference")?;
        let m = measure_views(&views, &opts);
        let Some(tallest) = m.views.iter().map(|v| v.height_mm).reduce(f64::max) else {
            bail!(
                "--reference {}: no view of the reference heap could be measured ({})",
                dir.display(),
                m.failures
                    .first()
                    .map_or(String::new(), |f| format!("{}: {}", f.image, f.error))
            );
        };
        let height_mm = 2.0 * tallest + 2.0;
        let map = heap_map(&views, &m, &opts, DEFAULT_CELL_MM, height_mm)
            .with_context(|| format!("--reference {}: map", dir.display()))?;
        let view_rmse = m
            .views
            .iter()
            .map(|v| {
                let one = HeapMeasurement {
                    views: vec![v.clone()],
                    failures: Vec::new(),
                    summary: None,
                };
                let own = heap_map(&views, &one, &opts, DEFAULT_CELL_MM, height_mm)?;
                Ok(compare_maps(&map, &own)?.rmse)
            })
            .collect::<Result<Vec<f64>, repose_vision::silhouette_map::MapError>>()
            .with_context(|| format!("--reference {}: map of one view", dir.display()))?;
        Ok(Reference {
            dir: dir.to_path_buf(),
            map,
            opts,
            height_mm,
            measured: m,
            view_rmse,
        })
    }

    /// The mean map of a finished run folder (its views/ and measurement.json) on the
    /// reference's grid.
    pub fn map_of(&self, run: &Path) -> Result<SilhouetteMap> {
        let views = load_folder(&run.join(crate::sim_measure::VIEWS_DIR))?;
        let path = run.join(crate::sim_measure::MEASUREMENT_JSON);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        let m: HeapMeasurement = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a repose measurement", path.display()))?;
        heap_map(&views, &m, &self.opts, self.map.cell_mm, self.height_mm)
            .with_context(|| format!("{}: map", run.display()))
    }

    /// The silhouette RMSE and IoU of a finished run folder (its views/ and measurement.json)
    /// against the reference.
    pub fn score(&self, run: &Path) -> Result<(f64, f64)> {
        let map = self.map_of(run)?;
        let c = compare_maps(&self.map, &map)
            .with_context(|| format!("{} against {}", run.display(), self.dir.display()))?;
        Ok((c.rmse, c.iou))
    }
}
