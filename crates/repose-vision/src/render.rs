//! Render a set of spheres (a simulated heap) into the views of SPEC.md §5: an orthographic
//! projection onto the vertical plane of each view, the plate drawn as a slab below z = 0,
//! anti-aliased, as ordinary grey images that then go through the unchanged photo pipeline.
//!
//! Geometry. View k looks at the heap from azimuth φ = k·180°/n; its horizontal axis is
//! e = (cos φ, sin φ, 0), so a point p lands at column `center_col + (p·e)·px_per_mm` and row
//! `base_row − z·px_per_mm` (mm; rows grow downwards, pixel (c, r) covers [c, c+1) × [r, r+1)).
//! A sphere projects to a disc of the same radius.
//!
//! Anti-aliasing. Each pixel's value is the fraction of its area covered by the grains (the
//! UNION of their discs), drawn in front of the plate slab (whose coverage is exact) in front
//! of the background. The union is exact along each of `subsamples` vertical sample lines per
//! pixel column (the vertical chords of all discs crossing the line are merged row by row, see
//! `LineUnion`), and averaged over the lines across the pixel: for a pixel crossed by a straight
//! edge that is the exact area, so the boundary the pipeline interpolates is sub-pixel exact.
//!
//! Speed. Only the silhouette matters, so discs hidden inside it are culled first: on a coarse
//! grid, the cells lying wholly inside some disc are marked "full", and a disc is dropped when
//! every cell it touches is already full (discs are visited largest first; by induction every
//! dropped disc lies inside the union of the discs kept). The union is therefore unchanged, and
//! of a heap of 262,560 grains only the surface grains (and the first, largest ones) are drawn.
use image::{DynamicImage, GrayImage, Luma};
use rayon::prelude::*;

/// One grain: centre and radius in metres (SI, as the DEM and dump files use).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    /// centre (x, y, z), m; the plate top is z = 0, the axis x = y = 0
    pub center: [f64; 3],
    /// radius, m
    pub radius: f64,
}

/// How to draw the views.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    /// number of views over 180° (default 8: 0°, 22.5°, …, 157.5°)
    pub views: usize,
    /// scale, pixels per millimetre (default 10)
    pub px_per_mm: f64,
    /// plate diameter, mm (default 120); the plate is centred on the axis x = y = 0
    pub plate_diameter_mm: f64,
    /// thickness of the plate slab drawn below z = 0, mm (default 8)
    pub plate_thickness_mm: f64,
    /// free space left and right of the plate, below the slab and above the heap, mm (default 10)
    pub margin_mm: f64,
    /// the image shows at least this height above the plate, mm (default 20), so that an empty or
    /// flat heap still gets a sky above it
    pub min_sky_mm: f64,
    /// fixed image size (width, height) in px; None (default): from plate, margins and heap top.
    /// With a fixed size the plate is centred horizontally and its slab ends `margin_mm` above
    /// the bottom edge.
    pub image_size: Option<(u32, u32)>,
    /// grey level of the grains (default 30: dark heap on a light background, like a backlit
    /// photo)
    pub foreground_grey: u8,
    /// grey level of the plate slab (default 140): the pipeline finds the plate as a band that
    /// is neither heap nor background, as in photos
    pub plate_grey: u8,
    /// grey level of the background (default 225)
    pub background_grey: u8,
    /// vertical sample lines per pixel column for horizontal anti-aliasing (default 4; the
    /// coverage of a pixel crossed by a straight edge is exact with any number)
    pub subsamples: usize,
    /// drop discs hidden inside the silhouette before drawing (default true; the result is the
    /// same either way, this only exists to test that)
    pub cull: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            views: 8,
            px_per_mm: 10.0,
            plate_diameter_mm: 120.0,
            plate_thickness_mm: 8.0,
            margin_mm: 10.0,
            min_sky_mm: 20.0,
            image_size: None,
            foreground_grey: 30,
            plate_grey: 140,
            background_grey: 225,
            subsamples: 4,
            cull: true,
        }
    }
}

/// Where things land in the image: the same for all views of one heap.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layout {
    /// image width, px
    pub width: u32,
    /// image height, px
    pub height: u32,
    /// image row of the plate top (z = 0)
    pub base_row: f64,
    /// image column of the axis (plate centre)
    pub center_col: f64,
    /// scale, px/mm
    pub px_per_mm: f64,
    /// image column of the plate's left edge
    pub plate_left: f64,
    /// image column of the plate's right edge
    pub plate_right: f64,
}

/// What is wrong with a render request.
#[derive(thiserror::Error, Debug, PartialEq)]
pub enum RenderError {
    /// An option is out of range (the message names it).
    #[error("render options: {0}")]
    Options(String),
    /// A sphere cannot be drawn.
    #[error("sphere {index}: {problem}")]
    Sphere {
        /// its index in the slice given
        index: usize,
        /// what is wrong with it
        problem: String,
    },
}

/// Checks the options and the spheres (finite centres, positive finite radii).
pub fn validate(spheres: &[Sphere], opts: &RenderOptions) -> Result<(), RenderError> {
    let bad = |m: &str| Err(RenderError::Options(m.to_string()));
    if opts.views == 0 {
        return bad("views must be at least 1");
    }
    if !(opts.px_per_mm.is_finite() && opts.px_per_mm > 0.0 && opts.px_per_mm <= 200.0) {
        return bad("px_per_mm must be a number in (0, 200]");
    }
    if !(opts.plate_diameter_mm.is_finite() && opts.plate_diameter_mm > 0.0) {
        return bad("plate_diameter_mm must be positive");
    }
    for (v, name) in [
        (opts.plate_thickness_mm, "plate_thickness_mm"),
        (opts.margin_mm, "margin_mm"),
        (opts.min_sky_mm, "min_sky_mm"),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(RenderError::Options(format!(
                "{name} must be a non-negative number"
            )));
        }
    }
    if opts.subsamples == 0 || opts.subsamples > 64 {
        return bad("subsamples must be in 1..=64");
    }
    if let Some((w, h)) = opts.image_size {
        if w == 0 || h == 0 || (w as u64) * (h as u64) > 200_000_000 {
            return bad("image_size must be positive and at most 200 Mpx");
        }
    }
    let (w, h) = auto_size(spheres, opts);
    if (w as u64) * (h as u64) > 200_000_000 {
        return bad("the image would exceed 200 Mpx; lower px_per_mm");
    }
    for (index, s) in spheres.iter().enumerate() {
        if !s.center.iter().all(|c| c.is_finite()) {
            return Err(RenderError::Sphere {
                index,
                problem: "centre is not finite".into(),
            });
        }
        if !(s.radius.is_finite() && s.radius > 0.0) {
            return Err(RenderError::Sphere {
                index,
                problem: format!("radius {} is not positive", s.radius),
            });
        }
    }
    Ok(())
}

/// Height of the heap top above the plate (mm) as seen in any view: the highest point of the
/// spheres that can appear within the image width, capped at 1.5 plate diameters.
fn heap_top_mm(spheres: &[Sphere], opts: &RenderOptions) -> f64 {
    let half_w = opts.plate_diameter_mm / 2.0 + opts.margin_mm;
    let top = spheres
        .iter()
        .filter(|s| {
            let rho = (s.center[0].hypot(s.center[1]) - s.radius) * 1e3;
            rho < half_w
        })
        .map(|s| (s.center[2] + s.radius) * 1e3)
        .fold(0.0f64, f64::max);
    top.max(opts.min_sky_mm).min(1.5 * opts.plate_diameter_mm)
}

fn auto_size(spheres: &[Sphere], opts: &RenderOptions) -> (u32, u32) {
    let s = opts.px_per_mm;
    let w = ((opts.plate_diameter_mm + 2.0 * opts.margin_mm) * s).ceil();
    let base = ((opts.margin_mm + heap_top_mm(spheres, opts)) * s).ceil();
    let h = (base + (opts.plate_thickness_mm + opts.margin_mm) * s).ceil();
    (w.min(1e6) as u32, h.min(1e6) as u32)
}

/// The image layout for these spheres (call [`validate`] first for untrusted input).
pub fn layout(spheres: &[Sphere], opts: &RenderOptions) -> Layout {
    let s = opts.px_per_mm;
    let (width, height, base_row) = match opts.image_size {
        Some((w, h)) => (
            w,
            h,
            h as f64 - (opts.plate_thickness_mm + opts.margin_mm) * s,
        ),
        None => {
            let (w, h) = auto_size(spheres, opts);
            let base = ((opts.margin_mm + heap_top_mm(spheres, opts)) * s).ceil();
            (w, h, base)
        }
    };
    let center_col = width as f64 / 2.0;
    let half = opts.plate_diameter_mm / 2.0 * s;
    Layout {
        width,
        height,
        base_row,
        center_col,
        px_per_mm: s,
        plate_left: center_col - half,
        plate_right: center_col + half,
    }
}

/// Azimuth of view k of n, degrees (k·180°/n).
pub fn azimuth_deg(k: usize, n: usize) -> f64 {
    k as f64 * 180.0 / n as f64
}

/// File name of view k: `view_00.png`, `view_01.png`, …
pub fn view_name(k: usize) -> String {
    format!("view_{k:02}.png")
}

/// A projected sphere in pixel coordinates.
#[derive(Clone, Copy, Debug)]
struct Disc {
    cx: f64,
    cy: f64,
    r: f64,
}

/// Projects the spheres onto view plane at `azimuth_deg`, dropping discs wholly off the image.
fn project(spheres: &[Sphere], azimuth_deg: f64, lay: &Layout) -> Vec<Disc> {
    let (sn, cs) = azimuth_deg.to_radians().sin_cos();
    let k = lay.px_per_mm * 1e3; // px per metre
    let (w, h) = (lay.width as f64, lay.height as f64);
    spheres
        .iter()
        .map(|s| Disc {
            cx: lay.center_col + (s.center[0] * cs + s.center[1] * sn) * k,
            cy: lay.base_row - s.center[2] * k,
            r: s.radius * k,
        })
        .filter(|d| d.cx + d.r > 0.0 && d.cx - d.r < w && d.cy + d.r > 0.0 && d.cy - d.r < h)
        .collect()
}

/// Coarse occupancy grid used for culling hidden discs. Each row keeps, for every cell, a link
/// towards the next cell that is not yet full (union–find with path halving), so that "is this
/// run of cells all full?" and "mark this run full" cost about one step per row.
struct CullGrid {
    g: f64,
    inv_g: f64,
    nx: usize,
    ny: usize,
    /// per row, nx + 1 entries; `next[j][i] == i` means cell i is not full; entry nx is a sentinel
    next: Vec<u32>,
}

impl CullGrid {
    fn new(lay: &Layout, g: f64) -> Self {
        let nx = (lay.width as f64 / g).ceil() as usize;
        let ny = (lay.height as f64 / g).ceil() as usize;
        let next = (0..ny).flat_map(|_| 0..=nx as u32).collect();
        CullGrid {
            g,
            inv_g: 1.0 / g,
            nx,
            ny,
            next,
        }
    }

    /// The first cell ≥ i of row j that is not full (nx if none).
    fn first_open(&mut self, j: usize, i: usize) -> usize {
        let row = &mut self.next[j * (self.nx + 1)..(j + 1) * (self.nx + 1)];
        let mut i = i;
        while row[i] as usize != i {
            let up = row[row[i] as usize];
            row[i] = up;
            i = up as usize;
        }
        i
    }

    /// Cell index range [lo, hi] (inclusive) touched by the coordinate interval [a, b], clipped.
    /// (Casts instead of floor/ceil: those are library calls on baseline x86-64.)
    #[inline]
    fn span(&self, a: f64, b: f64, n: usize) -> Option<(usize, usize)> {
        if b <= 0.0 || n == 0 {
            return None;
        }
        let lo = if a <= 0.0 {
            0
        } else {
            (a * self.inv_g) as usize
        };
        let q = b * self.inv_g;
        let hi = q as usize;
        let hi = if hi as f64 == q { hi - 1 } else { hi }.min(n - 1);
        (lo <= hi).then_some((lo, hi))
    }

    /// Marks the cells lying wholly inside the disc.
    fn mark_disc(&mut self, d: &Disc) {
        let g = self.g;
        let Some((j0, j1)) = self.span(d.cy - d.r, d.cy + d.r, self.ny) else {
            return;
        };
        for j in j0..=j1 {
            let (y0, y1) = (j as f64 * g, (j + 1) as f64 * g);
            let dy = (y0 - d.cy).abs().max((y1 - d.cy).abs());
            let hw2 = d.r * d.r - dy * dy;
            if hw2 <= 0.0 {
                continue;
            }
            let hw = hw2.sqrt();
            let (a, b) = ((d.cx - hw) * self.inv_g, (d.cx + hw) * self.inv_g);
            if b <= 0.0 {
                continue;
            }
            // first cell starting at or after a, cells ending at or before b
            let i0 = if a <= 0.0 {
                0
            } else {
                let t = a as usize;
                if t as f64 == a {
                    t
                } else {
                    t + 1
                }
            };
            let i1 = (b as usize).min(self.nx);
            let base = j * (self.nx + 1);
            let mut i = if i0 < i1 { self.first_open(j, i0) } else { i1 };
            while i < i1 {
                self.next[base + i] = (i + 1) as u32;
                i = self.first_open(j, i + 1);
            }
        }
    }

    /// True when every cell the disc touches is full (row by row: the cells of row j met by
    /// the disc are those within its widest chord over the row's height).
    fn hides(&mut self, d: &Disc) -> bool {
        let Some((j0, j1)) = self.span(d.cy - d.r, d.cy + d.r, self.ny) else {
            return true; // nothing of it inside the image
        };
        let g = self.g;
        (j0..=j1).all(|j| {
            let (y0, y1) = (j as f64 * g, (j + 1) as f64 * g);
            let dy = if d.cy < y0 {
                y0 - d.cy
            } else if d.cy > y1 {
                d.cy - y1
            } else {
                0.0
            };
            let hw = (d.r * d.r - dy * dy).max(0.0).sqrt();
            match self.span(d.cx - hw, d.cx + hw, self.nx) {
                Some((i0, i1)) => self.first_open(j, i0) > i1,
                None => true,
            }
        })
    }
}

/// Indices of the discs that can show in the silhouette (in original order). Discs are visited
/// largest first (already sorted input is detected and not sorted again).
fn visible_discs(discs: &[Disc], lay: &Layout) -> Vec<u32> {
    if discs.is_empty() {
        return Vec::new();
    }
    let mean_r = discs.iter().map(|d| d.r).sum::<f64>() / discs.len() as f64;
    let g = (mean_r / 3.0).clamp(1.0, 4.0);
    let mut grid = CullGrid::new(lay, g);
    let mut order: Vec<u32> = (0..discs.len() as u32).collect();
    if !discs.windows(2).all(|w| w[0].r >= w[1].r) {
        order.sort_by(|&a, &b| {
            discs[b as usize]
                .r
                .total_cmp(&discs[a as usize].r)
                .then(a.cmp(&b))
        });
    }
    let mut keep = vec![false; discs.len()];
    for &i in &order {
        let d = &discs[i as usize];
        if !grid.hides(d) {
            keep[i as usize] = true;
            grid.mark_disc(d);
        }
    }
    (0..discs.len() as u32)
        .filter(|&i| keep[i as usize])
        .collect()
}

/// The plate slab in pixel coordinates.
#[derive(Clone, Copy, Debug)]
struct PlateRect {
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
}

fn plate_rect(lay: &Layout, opts: &RenderOptions) -> PlateRect {
    PlateRect {
        x0: lay.plate_left,
        x1: lay.plate_right,
        y0: lay.base_row,
        y1: lay.base_row + opts.plate_thickness_mm * lay.px_per_mm,
    }
}

/// Union of vertical intervals along one sample line, row by row, without sorting: rows lying
/// wholly inside an interval are counted through a difference array; in the two end rows of an
/// interval, the covered part touches the row's top edge ([0, hi]) or its bottom edge ([lo, 1]);
/// a piece inside one row (the tip of a disc narrower than a pixel) is kept as [in_lo, in_hi]
/// (several such pieces in one row are merged into their hull).
struct LineUnion {
    full: Vec<i32>,
    hi: Vec<f32>,
    lo: Vec<f32>,
    inner: Vec<(f32, f32)>,
    rmin: usize,
    rmax: usize,
}

impl LineUnion {
    fn new(h: usize) -> Self {
        LineUnion {
            full: vec![0; h + 1],
            hi: vec![0.0; h],
            lo: vec![1.0; h],
            inner: vec![(1.0, 0.0); h],
            rmin: usize::MAX,
            rmax: 0,
        }
    }

    /// Adds the interval [a, b) (rows, y down).
    #[inline]
    fn add(&mut self, a: f64, b: f64) {
        let h = self.hi.len();
        let (a, b) = (a.max(0.0), b.min(h as f64));
        if b <= a {
            return;
        }
        let (ia, ib) = (a as usize, (b as usize).min(h));
        self.rmin = self.rmin.min(ia);
        self.rmax = self.rmax.max(ib.min(h - 1));
        if ia == ib {
            let (p, q) = ((a - ia as f64) as f32, (b - ia as f64) as f32);
            let e = &mut self.inner[ia];
            *e = (e.0.min(p), e.1.max(q));
            return;
        }
        let l = &mut self.lo[ia];
        *l = l.min((a - ia as f64) as f32);
        self.full[ia + 1] += 1;
        self.full[ib] -= 1;
        if ib < h {
            let t = &mut self.hi[ib];
            *t = t.max((b - ib as f64) as f32);
        }
    }

    /// Adds `w` × the covered fraction of each row to `col`, and clears itself.
    fn drain_into(&mut self, col: &mut [f32], w: f32) {
        if self.rmin > self.rmax {
            return;
        }
        let mut run = 0i32;
        for r in self.rmin..=self.rmax {
            run += self.full[r];
            let c = if run > 0 {
                1.0
            } else {
                let (hi, lo) = (self.hi[r], self.lo[r]);
                let mut c = if hi >= lo { 1.0 } else { hi + (1.0 - lo) };
                let (p, q) = self.inner[r];
                if q > p && c < 1.0 {
                    // add the part of [p, q] outside [0, hi] ∪ [lo, 1]
                    let (p2, q2) = (p.max(hi), q.min(lo));
                    c += (q2 - p2).max(0.0);
                }
                c.min(1.0)
            };
            col[r] += c * w;
            self.full[r] = 0;
            self.hi[r] = 0.0;
            self.lo[r] = 1.0;
            self.inner[r] = (1.0, 0.0);
        }
        self.full[self.rmax + 1] = 0;
        self.rmin = usize::MAX;
        self.rmax = 0;
    }
}

/// Coverage (0…1) of one pixel column by the union of the listed discs.
fn column_coverage(
    c: usize,
    list: &[u32],
    discs: &[Disc],
    u: &mut LineUnion,
    sub: usize,
) -> Vec<f32> {
    let mut col = vec![0f32; u.hi.len()];
    let w = 1.0 / sub as f64;
    for s in 0..sub {
        let x = c as f64 + (s as f64 + 0.5) * w;
        for &i in list {
            let d = &discs[i as usize];
            let dx = x - d.cx;
            let h2 = d.r * d.r - dx * dx;
            if h2 > 0.0 {
                let h = h2.sqrt();
                u.add(d.cy - h, d.cy + h);
            }
        }
        u.drain_into(&mut col, w as f32);
    }
    for v in &mut col {
        *v = v.min(1.0);
    }
    col
}

/// Coverage map of the grains (row-major, width × height, values 0…1) in one view.
pub fn coverage_view(
    spheres: &[Sphere],
    azimuth_deg: f64,
    lay: &Layout,
    opts: &RenderOptions,
) -> Vec<f32> {
    let discs = project(spheres, azimuth_deg, lay);
    let kept: Vec<u32> = if opts.cull {
        visible_discs(&discs, lay)
    } else {
        (0..discs.len() as u32).collect()
    };
    // discs per pixel column (CSR), in kept order
    let (w, h) = (lay.width as usize, lay.height as usize);
    let col_range = |d: &Disc| {
        let c0 = (d.cx - d.r).max(0.0) as usize;
        let c1 = (((d.cx + d.r).max(0.0) as usize) + 1).min(w);
        (c0, c1)
    };
    let mut start = vec![0usize; w + 1];
    for &i in &kept {
        let (c0, c1) = col_range(&discs[i as usize]);
        for c in c0..c1 {
            start[c + 1] += 1;
        }
    }
    for c in 0..w {
        start[c + 1] += start[c];
    }
    let mut fill = start.clone();
    let mut items = vec![0u32; start[w]];
    for &i in &kept {
        let (c0, c1) = col_range(&discs[i as usize]);
        for c in c0..c1 {
            items[fill[c]] = i;
            fill[c] += 1;
        }
    }
    let cols: Vec<Vec<f32>> = (0..w)
        .into_par_iter()
        .map_init(
            || LineUnion::new(h),
            |u, c| {
                column_coverage(
                    c,
                    &items[start[c]..start[c + 1]],
                    &discs,
                    u,
                    opts.subsamples,
                )
            },
        )
        .collect();
    let mut out = vec![0f32; w * h];
    for (c, col) in cols.iter().enumerate() {
        for (r, &v) in col.iter().enumerate() {
            out[r * w + c] = v;
        }
    }
    out
}

/// Length of the overlap of [a0, a1] and [b0, b1].
fn overlap(a0: f64, a1: f64, b0: f64, b1: f64) -> f64 {
    (a1.min(b1) - a0.max(b0)).max(0.0)
}

/// Exact coverage (0…1) of pixel (c, r) by the plate slab.
fn plate_coverage(p: &PlateRect, c: usize, r: usize) -> f64 {
    let (x, y) = (c as f64, r as f64);
    overlap(x, x + 1.0, p.x0, p.x1) * overlap(y, y + 1.0, p.y0, p.y1)
}

/// Turns a grain coverage map into a grey image: grains in front of the plate slab in front of
/// the background, each blended by its coverage.
pub fn shade(coverage: &[f32], lay: &Layout, opts: &RenderOptions) -> GrayImage {
    let (fg, pg, bg) = (
        opts.foreground_grey as f64,
        opts.plate_grey as f64,
        opts.background_grey as f64,
    );
    let plate = plate_rect(lay, opts);
    let w = lay.width as usize;
    let mut img = GrayImage::new(lay.width, lay.height);
    for (i, (p, &c)) in img.pixels_mut().zip(coverage).enumerate() {
        let (col, row) = (i % w, i / w);
        let cp = if (row as f64 + 1.0) > plate.y0 && (row as f64) < plate.y1 {
            plate_coverage(&plate, col, row)
        } else {
            0.0
        };
        let back = bg + (pg - bg) * cp;
        let c = c as f64;
        *p = Luma([(back + (fg - back) * c).round().clamp(0.0, 255.0) as u8]);
    }
    img
}

/// Renders one view at `azimuth_deg`.
pub fn render_view(
    spheres: &[Sphere],
    azimuth_deg: f64,
    lay: &Layout,
    opts: &RenderOptions,
) -> GrayImage {
    shade(&coverage_view(spheres, azimuth_deg, lay, opts), lay, opts)
}

/// Renders the `opts.views` views (view k at azimuth k·180°/n) as (`view_kk.png`, image), in order.
/// The spheres are in metres. Invalid input: see [`validate`] / [`try_render_views`].
///
/// ```
/// use repose_vision::render::{cone_of_spheres, layout, render_views, RenderOptions};
///
/// // a 35° cone of 1 mm grains on a 60 mm plate, drawn at 5 px/mm
/// let spheres = cone_of_spheres(35.0, 60.0, (0.001, 0.001), 2000, 1);
/// let opts = RenderOptions {
///     views: 2,
///     px_per_mm: 5.0,
///     plate_diameter_mm: 60.0,
///     ..RenderOptions::default()
/// };
/// let views = render_views(&spheres, &opts);
/// let names: Vec<&str> = views.iter().map(|(n, _)| n.as_str()).collect();
/// assert_eq!(names, ["view_00.png", "view_01.png"]);
///
/// let lay = layout(&spheres, &opts);
/// let img = &views[0].1;
/// // plate and 10 mm margins either side: (60 + 2·10) mm · 5 px/mm
/// assert_eq!((img.width(), img.height()), (400, lay.height));
/// let (mid, top) = (lay.center_col as u32, lay.base_row as u32);
/// assert_eq!(img.get_pixel(0, 0)[0], opts.background_grey); // sky
/// assert_eq!(img.get_pixel(mid, top - 10)[0], opts.foreground_grey); // grains 2 mm up
/// assert_eq!(img.get_pixel(mid, top + 20)[0], opts.plate_grey); // the slab 4 mm down
/// ```
pub fn render_views(spheres: &[Sphere], opts: &RenderOptions) -> Vec<(String, GrayImage)> {
    let lay = layout(spheres, opts);
    // largest first once for all views (culling visits them in that order; the picture does
    // not depend on the order)
    let mut sorted = spheres.to_vec();
    sorted.sort_by(|a, b| b.radius.total_cmp(&a.radius));
    let spheres = &sorted[..];
    (0..opts.views)
        .into_par_iter()
        .map(|k| {
            (
                view_name(k),
                render_view(spheres, azimuth_deg(k, opts.views), &lay, opts),
            )
        })
        .collect()
}

/// [`render_views`] after [`validate`], also returning the layout.
pub fn try_render_views(
    spheres: &[Sphere],
    opts: &RenderOptions,
) -> Result<(Layout, Vec<(String, GrayImage)>), RenderError> {
    validate(spheres, opts)?;
    Ok((layout(spheres, opts), render_views(spheres, opts)))
}

/// [`try_render_views`] with the views as the images [`crate::measure_views`] takes: the one
/// render step of every render-then-measure path (simulated runs, dumps, the LIGGGHTS
/// cross-check).
pub fn try_render_images(
    spheres: &[Sphere],
    opts: &RenderOptions,
) -> Result<(Layout, Vec<(String, DynamicImage)>), RenderError> {
    let (lay, views) = try_render_views(spheres, opts)?;
    let images = views
        .into_iter()
        .map(|(name, img)| (name, DynamicImage::ImageLuma8(img)))
        .collect();
    Ok((lay, images))
}

/// A synthetic heap: `n` spheres with radii uniform in `radius_m` (min, max), centres uniformly
/// random (seeded) inside the cone of base angle `angle_deg` on a base of `base_diameter_mm`,
/// shrunk so that every sphere lies inside the cone: the outer surface of the packing is the
/// cone (touched by the outermost spheres), apart from the gaps between grains. The spheres
/// drawn with centres below 2r are put down on the plate (centre at z = r), so that, as in a
/// real heap, a layer of grains touches the plate. For tests and benchmarks of render + measure.
pub fn cone_of_spheres(
    angle_deg: f64,
    base_diameter_mm: f64,
    radius_m: (f64, f64),
    n: usize,
    seed: u64,
) -> Vec<Sphere> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (sn, cs) = angle_deg.to_radians().sin_cos();
    let big_r = base_diameter_mm / 2.0 * 1e-3;
    let h = big_r * sn / cs;
    let mut out = Vec::with_capacity(n);
    let mut tries = 0usize;
    while out.len() < n && tries < 1000 * n.max(1) {
        tries += 1;
        let r = if radius_m.1 > radius_m.0 {
            rng.gen_range(radius_m.0..radius_m.1)
        } else {
            radius_m.0
        };
        let (x, y, z) = (
            rng.gen_range(-big_r..big_r),
            rng.gen_range(-big_r..big_r),
            rng.gen_range(0.0..h),
        );
        let rho = x.hypot(y);
        // distance inside the cone surface, and above the plate
        if (big_r - rho) * sn - z * cs >= r && z >= r {
            let z = if z < 2.0 * r { r } else { z };
            out.push(Sphere {
                center: [x, y, z],
                radius: r,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts() -> RenderOptions {
        RenderOptions::default()
    }

    fn total(cov: &[f32]) -> f64 {
        cov.iter().map(|&c| c as f64).sum()
    }

    #[test]
    fn line_union_is_exact() {
        let mut u = LineUnion::new(10);
        let mut col = vec![0f32; 10];
        // [1.25, 3.5) ∪ [3.0, 4.1) ∪ [6.2, 6.4) ∪ [6.7, 7.9) ∪ [0.0, 0.5): overlapping, nested, in-row
        for (a, b) in [
            (3.0, 4.1),
            (1.25, 3.5),
            (6.7, 7.9),
            (6.2, 6.4),
            (0.0, 0.5),
            (1.5, 2.0),
            (-3.0, 0.25),
        ] {
            u.add(a, b);
        }
        u.drain_into(&mut col, 1.0);
        let want = [0.5, 0.75, 1.0, 1.0, 0.1, 0.0, 0.5, 0.9, 0.0, 0.0];
        for (g, w) in col.iter().zip(want) {
            assert!((g - w).abs() < 1e-6, "{col:?}");
        }
        // drained: a second use starts clean
        let mut col2 = vec![0f32; 10];
        u.add(8.5, 12.0);
        u.drain_into(&mut col2, 0.5);
        assert_eq!(col2, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.25, 0.5]);
    }

    #[test]
    fn plate_slab_is_drawn_exactly() {
        let o = RenderOptions {
            plate_diameter_mm: 100.05,
            ..opts()
        };
        let lay = layout(&[], &o);
        let p = plate_rect(&lay, &o);
        let sum: f64 = (0..lay.height as usize)
            .flat_map(|r| (0..lay.width as usize).map(move |c| (c, r)))
            .map(|(c, r)| plate_coverage(&p, c, r))
            .sum();
        let want = 100.05 * 8.0 * 100.0; // mm² × px²/mm²
        assert!((sum - want).abs() < 1e-6, "{sum} vs {want}");
        // the slab's top is at base_row, its edges at the plate edges; no grains
        let img = shade(&coverage_view(&[], 0.0, &lay, &o), &lay, &o);
        let (w, r) = (lay.width / 2, lay.base_row as u32);
        assert_eq!(img.get_pixel(w, r - 1)[0], 225);
        assert_eq!(img.get_pixel(w, r)[0], 140);
        // width 1201 px (ceil of 1200.5), centre 600.5, left edge 600.5 - 500.25 = 100.25
        assert_eq!(lay.plate_left, 100.25);
        assert_eq!(
            img.get_pixel(100, r + 5)[0],
            (225.0 - 85.0 * 0.75f64).round() as u8
        );
        assert_eq!(img.get_pixel(101, r + 5)[0], 140);
    }

    #[test]
    fn one_disc_has_area_pi_r2_and_is_symmetric_in_views() {
        let s = [Sphere {
            center: [0.0123, -0.004, 0.02],
            radius: 0.00337,
        }];
        let o = RenderOptions {
            plate_thickness_mm: 0.0,
            ..opts()
        };
        let lay = layout(&s, &o);
        let r_px = 33.7;
        for az in [0.0, 22.5, 90.0, 157.5] {
            let a = total(&coverage_view(&s, az, &lay, &o));
            let want = std::f64::consts::PI * r_px * r_px;
            assert!((a - want).abs() / want < 2e-4, "az {az}: {a} vs {want}");
        }
    }

    #[test]
    fn culling_does_not_change_the_picture() {
        // a dense random blob of overlapping spheres on the plate
        let mut s = Vec::new();
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..4000 {
            let (x, y, z) = (rnd() * 0.08 - 0.04, rnd() * 0.08 - 0.04, rnd() * 0.03);
            s.push(Sphere {
                center: [x, y, z + 0.002],
                radius: 0.001 + 0.003 * rnd(),
            });
        }
        let on = opts();
        let off = RenderOptions {
            cull: false,
            ..opts()
        };
        let lay = layout(&s, &on);
        for az in [0.0, 67.5] {
            let a = coverage_view(&s, az, &lay, &on);
            let b = coverage_view(&s, az, &lay, &off);
            let maxdiff = a
                .iter()
                .zip(&b)
                .map(|(p, q)| (p - q).abs())
                .fold(0.0, f32::max);
            assert!(maxdiff < 1e-5, "max diff {maxdiff}");
            assert_eq!(shade(&a, &lay, &on), shade(&b, &lay, &off));
        }
        let discs = project(&s, 0.0, &lay);
        let kept = visible_discs(&discs, &lay);
        assert!(
            kept.len() < discs.len() / 2,
            "culling kept {} of {}",
            kept.len(),
            discs.len()
        );
    }

    #[test]
    fn same_result_with_any_thread_count() {
        let s: Vec<Sphere> = (0..500)
            .map(|i| {
                let t = i as f64 * 0.618;
                Sphere {
                    center: [
                        0.05 * t.sin() * (i as f64 / 500.0),
                        0.05 * t.cos() * 0.5,
                        0.001 * (i % 37) as f64,
                    ],
                    radius: 0.0015,
                }
            })
            .collect();
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let a = one.install(|| render_views(&s, &opts()));
        let b = two.install(|| render_views(&s, &opts()));
        assert_eq!(a, b);
        assert_eq!(a.len(), 8);
        assert_eq!(a[3].0, "view_03.png");
    }

    #[test]
    fn bad_input_is_refused() {
        let s = [Sphere {
            center: [0.0, f64::NAN, 0.0],
            radius: 0.001,
        }];
        assert!(matches!(
            validate(&s, &opts()),
            Err(RenderError::Sphere { index: 0, .. })
        ));
        let s = [Sphere {
            center: [0.0; 3],
            radius: -1.0,
        }];
        assert!(validate(&s, &opts()).is_err());
        let o = RenderOptions { views: 0, ..opts() };
        assert!(validate(&[], &o).is_err());
        let o = RenderOptions {
            px_per_mm: f64::NAN,
            ..opts()
        };
        assert!(validate(&[], &o).is_err());
    }
}
