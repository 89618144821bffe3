//! The whole-silhouette comparison (the GranuHeap / Lethe "map"): the mean binary map over the
//! views of one heap, on a common millimetre grid aligned by the plate (base line = height 0,
//! plate centre = x 0), and the comparison of two maps (pixel RMSE, IoU at 0.5) with a picture.
//!
//! Each view is binarised the pipeline's way (`binarize::detect_levels`: polarity, background
//! and heap levels; threshold = the user's `MeasureOptions::threshold` or the mid-level between
//! background and heap), using the base row, plate edges and scale the pipeline measured on that
//! view. The grey level is interpolated bilinearly at each cell centre before thresholding, so
//! the map boundary is sub-pixel.
use crate::binarize::detect_levels;
use crate::error::MeasureError;
use crate::image_io::{to_luma8, Luma};
use crate::pipeline::MeasureOptions;
use crate::result::{HeapMeasurement, ViewMeasurement};
use image::{DynamicImage, Rgb, RgbImage};
use ndarray::{s, Array2};
use serde::{Deserialize, Serialize};

/// Mean binary map of a heap: `values[[r, c]]` is the fraction of views in which the cell is
/// heap. Column c covers x ∈ [−D/2 + c·cell, −D/2 + (c+1)·cell] (mm, plate centre 0); row r
/// covers heights [(rows−1−r)·cell, (rows−r)·cell] above the plate top (row 0 at the top, as in
/// an image).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SilhouetteMap {
    /// side of a (square) cell, mm
    pub cell_mm: f64,
    /// plate diameter D, mm: the map's width
    pub plate_diameter_mm: f64,
    /// number of views averaged
    pub views: usize,
    /// rows × columns
    pub values: Array2<f32>,
}

/// Pixel RMSE and IoU between two maps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct MapComparison {
    /// root mean square of the cell differences over the common grid (plate width × the taller
    /// map's height), 0…1
    pub rmse: f64,
    /// intersection over union of the cells ≥ 0.5 in each map
    pub iou: f64,
    /// side of a cell of both maps, mm
    pub cell_mm: f64,
    /// columns of the common grid
    pub cols: usize,
    /// rows of the common grid (the taller map's)
    pub rows: usize,
}

/// Default map resolution, mm per cell.
pub const DEFAULT_CELL_MM: f64 = 0.25;

/// A map height (mm) that holds every measured view of the heaps given: 10 % above the tallest
/// heap plus 2 mm.
pub fn map_height_mm(measurements: &[&HeapMeasurement]) -> f64 {
    let h = measurements
        .iter()
        .flat_map(|m| m.views.iter().map(|v| v.height_mm))
        .filter(|h| h.is_finite())
        .fold(0.0, f64::max);
    1.1 * h + 2.0
}

/// Bilinear grey level at image position (x, y) in pixel-edge coordinates (pixel centres at
/// i + 0.5); None outside the image.
fn sample(v: &Luma, x: f64, y: f64) -> Option<f64> {
    let (fx, fy) = (x - 0.5, y - 0.5);
    if fx < 0.0 || fy < 0.0 || fx > (v.width - 1) as f64 || fy > (v.height - 1) as f64 {
        return None;
    }
    let (x0, y0) = (fx as usize, fy as usize);
    let (x1, y1) = ((x0 + 1).min(v.width - 1), (y0 + 1).min(v.height - 1));
    let (tx, ty) = (fx - x0 as f64, fy - y0 as f64);
    let g = |x: usize, y: usize| v.get(x, y) as f64;
    let top = g(x0, y0) * (1.0 - tx) + g(x1, y0) * tx;
    let bot = g(x0, y1) * (1.0 - tx) + g(x1, y1) * tx;
    Some(top * (1.0 - ty) + bot * ty)
}

/// The binary map (1 = heap) of one view on the grid `cols × rows` of `cell_mm`, aligned by the
/// view's measured base row and plate centre and rescaled with its measured scale. Cells
/// outside the image count as background.
pub fn view_mask(
    img: &DynamicImage,
    m: &ViewMeasurement,
    opts: &MeasureOptions,
    cell_mm: f64,
    cols: usize,
    rows: usize,
) -> Result<Array2<f32>, MeasureError> {
    let luma = to_luma8(img);
    let v = Luma::new(&luma);
    let lv = detect_levels(&v, opts.polarity)?;
    let t = opts
        .threshold
        .map(|t| t as f64)
        .unwrap_or(0.5 * (lv.background + lv.heap));
    let centre = 0.5 * (m.plate_left + m.plate_right);
    let half = opts.plate_diameter_mm / 2.0;
    let px = 1.0 / m.mm_per_px;
    let mut out = Array2::<f32>::zeros((rows, cols));
    for r in 0..rows {
        let z = (rows - r) as f64 * cell_mm - 0.5 * cell_mm;
        let y = m.base_row - z * px;
        for c in 0..cols {
            let xmm = -half + (c as f64 + 0.5) * cell_mm;
            let x = centre + xmm * px;
            if let Some(g) = sample(&v, x, y) {
                if lv.heap_side(g, t) {
                    out[[r, c]] = 1.0;
                }
            }
        }
    }
    Ok(out)
}

/// What stops a map from being made.
#[derive(thiserror::Error, Debug)]
pub enum MapError {
    /// The heap has no measured view.
    #[error("no view of this heap was measured, so there is no plate to align its map to")]
    NoViews,
    /// A measured view could not be turned into a mask.
    #[error("{image}: {source}")]
    View {
        /// the view's image name
        image: String,
        /// why
        #[source]
        source: MeasureError,
    },
    /// Two maps of different grids were compared (names what differs).
    #[error("maps differ in {0}; make both with the same cell size and plate diameter")]
    Mismatch(&'static str),
    /// The cell size or map height is not usable (the message says why).
    #[error("map: {0}")]
    Grid(String),
}

/// The mean binary map over the measured views of one heap (views that failed to measure are
/// left out; `measured` must come from these `views`, matched by image name).
pub fn heap_map(
    views: &[(String, DynamicImage)],
    measured: &HeapMeasurement,
    opts: &MeasureOptions,
    cell_mm: f64,
    height_mm: f64,
) -> Result<SilhouetteMap, MapError> {
    if !(cell_mm > 0.0 && height_mm > 0.0 && cell_mm.is_finite() && height_mm.is_finite()) {
        return Err(MapError::Grid(format!(
            "cell {cell_mm} mm and height {height_mm} mm must be positive"
        )));
    }
    let cols = (opts.plate_diameter_mm / cell_mm).round() as usize;
    let rows = (height_mm / cell_mm).ceil() as usize;
    if cols == 0 || rows == 0 || cols * rows > 50_000_000 {
        return Err(MapError::Grid(format!(
            "a {cols} × {rows} cell map is not reasonable"
        )));
    }
    let mut sum = Array2::<f32>::zeros((rows, cols));
    let mut n = 0usize;
    for m in &measured.views {
        let Some((_, img)) = views.iter().find(|(name, _)| *name == m.image) else {
            continue;
        };
        let mask =
            view_mask(img, m, opts, cell_mm, cols, rows).map_err(|source| MapError::View {
                image: m.image.clone(),
                source,
            })?;
        sum += &mask;
        n += 1;
    }
    if n == 0 {
        return Err(MapError::NoViews);
    }
    sum /= n as f32;
    Ok(SilhouetteMap {
        cell_mm,
        plate_diameter_mm: opts.plate_diameter_mm,
        views: n,
        values: sum,
    })
}

impl SilhouetteMap {
    /// Rows of the map (heights).
    pub fn rows(&self) -> usize {
        self.values.nrows()
    }

    /// Columns of the map (across the plate).
    pub fn cols(&self) -> usize {
        self.values.ncols()
    }

    /// The value of cell (c, row counted from the bottom), 0 above the map's top.
    pub fn from_bottom(&self, c: usize, rb: usize) -> f32 {
        if rb >= self.rows() {
            0.0
        } else {
            self.values[[self.rows() - 1 - rb, c]]
        }
    }

    /// The map on `rows` rows (≥ its own), aligned at the plate top: empty rows added on top.
    pub fn padded(&self, rows: usize) -> Array2<f32> {
        let mut out = Array2::<f32>::zeros((rows.max(self.rows()), self.cols()));
        let top = out.nrows() - self.rows();
        out.slice_mut(s![top.., ..]).assign(&self.values);
        out
    }
}

/// Maps A and B on one grid, and B − A.
pub type CommonGrid = (Array2<f32>, Array2<f32>, Array2<f32>);

/// Maps A and B on their common grid (the taller one's rows, aligned at the plate top) and
/// their difference B − A, rows × columns with row 0 at the top.
pub fn common_grid(a: &SilhouetteMap, b: &SilhouetteMap) -> Result<CommonGrid, MapError> {
    if a.cell_mm != b.cell_mm {
        return Err(MapError::Mismatch("cell size"));
    }
    if a.cols() != b.cols() {
        return Err(MapError::Mismatch("plate diameter (width)"));
    }
    let rows = a.rows().max(b.rows());
    let (pa, pb) = (a.padded(rows), b.padded(rows));
    let diff = &pb - &pa;
    Ok((pa, pb, diff))
}

/// Compares two maps on their common grid (aligned at the plate top; the shorter map is empty
/// above its top).
pub fn compare_maps(a: &SilhouetteMap, b: &SilhouetteMap) -> Result<MapComparison, MapError> {
    let (pa, pb, diff) = common_grid(a, b)?;
    let se: f64 = diff.iter().map(|&d| (d as f64).powi(2)).sum();
    let (mut inter, mut union) = (0usize, 0usize);
    ndarray::Zip::from(&pa).and(&pb).for_each(|&p, &q| {
        let (ip, iq) = (p >= 0.5, q >= 0.5);
        inter += (ip && iq) as usize;
        union += (ip || iq) as usize;
    });
    let (rows, cols) = diff.dim();
    Ok(MapComparison {
        rmse: (se / diff.len() as f64).sqrt(),
        iou: if union == 0 {
            1.0
        } else {
            inter as f64 / union as f64
        },
        cell_mm: a.cell_mm,
        cols,
        rows,
    })
}

/// Diverging colour for d ∈ [−1, 1]: blue (−1) – white (0) – red (+1).
pub fn diverging(d: f32) -> Rgb<u8> {
    let d = d.clamp(-1.0, 1.0);
    let (r, g, b) = if d >= 0.0 {
        (1.0, 1.0 - d, 1.0 - d)
    } else {
        (1.0 + d, 1.0 + d, 1.0)
    };
    Rgb([
        (r * 255.0).round() as u8,
        (g * 255.0).round() as u8,
        (b * 255.0).round() as u8,
    ])
}

/// A picture of map A, map B and their difference B − A (red: only in B, blue: only in A), with
/// titles and the figures of `cmp`.
pub fn comparison_image(
    a: &SilhouetteMap,
    b: &SilhouetteMap,
    label_a: &str,
    label_b: &str,
    cmp: &MapComparison,
) -> RgbImage {
    use imageproc::drawing::draw_text_mut;
    let (cols, rows) = (cmp.cols, cmp.rows);
    let scale = if cols < 400 { 2 } else { 1 };
    let (pw, ph) = ((cols * scale) as u32, (rows * scale) as u32);
    let (pad, title) = (12u32, 44u32);
    let w = 3 * pw + 4 * pad;
    let h = ph + title + 2 * pad + 26;
    let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    let panels: [(&str, Box<CellColour>); 3] = [
        (label_a, Box::new(|c, rb| grey(a.from_bottom(c, rb)))),
        (label_b, Box::new(|c, rb| grey(b.from_bottom(c, rb)))),
        (
            "difference B − A",
            Box::new(|c, rb| diverging(b.from_bottom(c, rb) - a.from_bottom(c, rb))),
        ),
    ];
    let font = crate::plot::font();
    for (k, (name, colour)) in panels.iter().enumerate() {
        let x0 = pad + k as u32 * (pw + pad);
        let y0 = title + pad;
        for py in 0..ph {
            let rb = rows - 1 - (py as usize / scale);
            for px in 0..pw {
                img.put_pixel(x0 + px, y0 + py, colour(px as usize / scale, rb));
            }
        }
        // frame and plate line
        for px in 0..pw {
            img.put_pixel(x0 + px, y0 + ph - 1, Rgb([120, 120, 120]));
        }
        draw_text_mut(
            &mut img,
            Rgb([0, 0, 0]),
            x0 as i32,
            10,
            18.0,
            &font,
            &shorten(name, 40),
        );
    }
    let line = format!(
        "RMSE {:.4}   IoU {:.4}   ({} × {} cells of {} mm; plate width, heights from the plate top)",
        cmp.rmse, cmp.iou, cmp.cols, cmp.rows, cmp.cell_mm
    );
    draw_text_mut(
        &mut img,
        Rgb([0, 0, 0]),
        pad as i32,
        (h - 24) as i32,
        16.0,
        &font,
        &line,
    );
    img
}

/// Colour of the map cell (column, row from the bottom) in one panel.
type CellColour<'a> = dyn Fn(usize, usize) -> Rgb<u8> + 'a;

fn grey(v: f32) -> Rgb<u8> {
    let g = (255.0 * (1.0 - v.clamp(0.0, 1.0))).round() as u8;
    Rgb([g, g, g])
}

fn shorten(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        let tail: String = s
            .chars()
            .rev()
            .take(n - 1)
            .collect::<Vec<_>>()
            .into_iter()
            .rev()
            .collect();
        format!("…{tail}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(rows: usize, cols: usize, f: impl Fn(usize, usize) -> f32) -> SilhouetteMap {
        SilhouetteMap {
            cell_mm: 1.0,
            plate_diameter_mm: cols as f64,
            views: 1,
            values: Array2::from_shape_fn((rows, cols), |(r, c)| f(c, rows - 1 - r)),
        }
    }

    #[test]
    fn identical_maps_have_zero_rmse_and_unit_iou() {
        let a = map(10, 20, |c, rb| (rb < c.min(20 - c) / 2) as u8 as f32);
        let cmp = compare_maps(&a, &a).unwrap();
        assert_eq!((cmp.rmse, cmp.iou), (0.0, 1.0));
    }

    #[test]
    fn rmse_and_iou_by_hand() {
        // A: bottom 2 rows full (of 4 × 4); B: bottom 3 rows full, 5 rows tall
        let a = map(4, 4, |_, rb| (rb < 2) as u8 as f32);
        let b = map(5, 4, |_, rb| (rb < 3) as u8 as f32);
        let cmp = compare_maps(&a, &b).unwrap();
        assert_eq!(cmp.rows, 5);
        // on the common grid A gets an empty top row and B − A is 1 on B's third row only
        let (pa, _, diff) = common_grid(&a, &b).unwrap();
        assert_eq!(pa.dim(), (5, 4));
        assert_eq!(pa.row(0).sum(), 0.0);
        assert_eq!(diff.row(2).sum(), 4.0);
        assert_eq!(diff.sum(), 4.0);
        // 4 differing cells of 20
        assert!((cmp.rmse - (4.0f64 / 20.0).sqrt()).abs() < 1e-12);
        assert!((cmp.iou - 8.0 / 12.0).abs() < 1e-12);
        let c = map(4, 5, |_, _| 0.0);
        assert!(compare_maps(&a, &c).is_err());
    }

    #[test]
    fn diverging_colours() {
        assert_eq!(diverging(0.0), Rgb([255, 255, 255]));
        assert_eq!(diverging(1.0), Rgb([255, 0, 0]));
        assert_eq!(diverging(-1.0), Rgb([0, 0, 255]));
    }
}
