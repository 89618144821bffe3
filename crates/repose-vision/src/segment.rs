//! Which pixels are heap: the air is what is connected to the image border above and beside the
//! heap; the heap is what the air cannot reach.
//!
//! 1. A smooth model of the backdrop (`background`) turns every pixel into a "heapness"
//!    f = (B − g)/(B − H) (dark heap; mirrored for a light one): 0 on the backdrop wherever it
//!    is, 1 at the heap's level H, whatever the light gradient or the vignetting.
//! 2. A pixel is air-like below a threshold on f taken from the heap itself. For a dark heap on
//!    a light wall: as close to the heap's level as the spread of the heap's own pixels allows
//!    (between 0.5 and 0.85), so that a shadow of the heap on the wall, darker than the wall but
//!    lighter than the grains, stays air. For a light heap on a dark backdrop a shadow is darker
//!    than the backdrop and cannot look like heap, while the grains' shaded undersides darken
//!    towards it: the threshold sits at or below the middle (0.3 … 0.5).
//! 3. The air is the air-like pixels connected to the top, left or right image border. Glints,
//!    light faces and gaps inside the heap are air-like too, but enclosed: the air cannot reach
//!    them. So that it cannot creep in through chains of glints and gaps either, the flood runs
//!    on the air-like pixels eroded by a radius taken from the grain texture (half its
//!    correlation length, 1–6 px) and is grown back by the same radius (an opening by
//!    reconstruction): channels narrower than that are not air.
//! 4. What the air does not reach is heap, plate, pedestal or table; small islands (stray
//!    grains, specks, dust in the air) are dropped.
use crate::background::Background;
use crate::binarize::{median, Levels};
use crate::image_io::Luma;
use image::{GrayImage, Luma as Px};
use imageproc::morphology::{grayscale_dilate, grayscale_erode, Mask};
use imageproc::region_labelling::{connected_components, Connectivity};

/// The heap mask of one view and how it was made.
#[derive(Clone, Debug)]
pub struct Segmentation {
    /// 255 where the air cannot reach (heap, plate, pedestal, table), 0 for air
    pub mask: GrayImage,
    /// the backdrop's grey level fitted as a smooth function of the pixel position
    pub background: Background,
    /// heapness below which a pixel is air-like
    pub air_below: f64,
    /// radius of the opening that keeps the air out of narrow gaps, px
    pub gap_radius: u8,
    /// correlation length of the heap's texture, px (None: no texture to speak of)
    pub texture_px: Option<f64>,
}

/// Side of the background blocks of the backdrop model, px.
fn block_size(w: usize, h: usize) -> usize {
    (w.min(h) / 48).clamp(4, 32)
}

/// The backdrop model: blocks clearly on the background side of the mid-level.
pub fn backdrop(v: &Luma, lv: &Levels) -> Background {
    let mid = 0.5 * (lv.background + lv.heap);
    let margin = 0.1 * lv.contrast();
    let dark = lv.dark_heap;
    Background::fit(v, block_size(v.width, v.height), |g| {
        let g = g as f64;
        if dark {
            g > mid + margin
        } else {
            g < mid - margin
        }
    })
    .unwrap_or_else(|| Background::flat(lv.background, v.width, v.height))
}

/// Heapness of every pixel (row-major), 0 on the backdrop model, 1 at the heap level.
pub fn heapness(v: &Luma, lv: &Levels, bg: &Background) -> Vec<f32> {
    let (w, h) = (v.width, v.height);
    let mut out = vec![0f32; w * h];
    let mut b = vec![0f32; w];
    let sign = if lv.dark_heap { -1.0f32 } else { 1.0 };
    let floor = (0.25 * lv.contrast()) as f32;
    for y in 0..h {
        bg.row(y, &mut b);
        let row = v.row(y);
        let o = &mut out[y * w..(y + 1) * w];
        for x in 0..w {
            let span = (sign * (lv.heap as f32 - b[x])).max(floor);
            o[x] = sign * (row[x] as f32 - b[x]) / span;
        }
    }
    out
}

/// The air-like threshold on heapness: the heap's median less four robust deviations, within
/// 0.5 … 0.85 for a dark heap, 0.3 … 0.5 for a light one. Shadow and shading only ever darken:
/// on a light wall a shadow of a dark heap lies between the wall and the heap, so the threshold
/// must sit close to the heap; on a dark backdrop a shadow is darker than the backdrop (never
/// heap-like), while the shaded undersides of light grains darken towards the backdrop, so the
/// threshold must sit below the middle.
fn air_threshold(f: &[f32], dark_heap: bool) -> f64 {
    let mut heap: Vec<f64> = f
        .iter()
        .step_by(3)
        .filter(|&&x| x > 0.5)
        .map(|&x| x as f64)
        .collect();
    if heap.len() < 50 {
        return 0.5;
    }
    let m = median(&mut heap);
    let mut dev: Vec<f64> = heap.iter().map(|x| (x - m).abs()).collect();
    let mad = 1.4826 * median(&mut dev);
    if dark_heap {
        (m - 4.0 * mad).clamp(0.5, 0.85)
    } else {
        (m - 4.0 * mad).clamp(0.3, 0.5)
    }
}

/// For every column, the first row that starts a run of `need` non-air-like pixels (h if none).
fn long_run_tops(air: &GrayImage, need: usize) -> Vec<usize> {
    let (w, h) = (air.width() as usize, air.height() as usize);
    let raw = air.as_raw();
    let mut first = vec![h; w];
    let mut run = vec![0usize; w];
    for y in 0..h {
        for x in 0..w {
            if first[x] < h {
                continue;
            }
            if raw[y * w + x] == 0 {
                run[x] += 1;
                if run[x] == need {
                    first[x] = y + 1 - need;
                }
            } else {
                run[x] = 0;
            }
        }
    }
    first
}

/// Correlation length (px) of the grey texture along rows just below the apex, where the heap
/// fills whole row segments; None when the heap is nearly uniform there.
pub fn texture_length(v: &Luma, lv: &Levels, air: &GrayImage) -> Option<f64> {
    let (w, h) = (v.width, v.height);
    let tops = long_run_tops(air, (h / 25).max(3));
    let (apex_col, &apex_row) = tops.iter().enumerate().min_by_key(|t| *t.1)?;
    if apex_row + 20 >= h {
        return None;
    }
    let y0 = apex_row + 8;
    let y1 = (y0 + 64).min(h);
    // the columns around the apex that are heap from y0 down
    let (mut x0, mut x1) = (apex_col, apex_col + 1);
    while x0 > 0 && tops[x0 - 1] <= y0 {
        x0 -= 1;
    }
    while x1 < w && tops[x1] <= y0 {
        x1 += 1;
    }
    let len = x1 - x0;
    if len < 24 {
        return None;
    }
    let max_lag = (len / 3).min(48);
    let mut r = vec![0.0f64; max_lag + 1];
    let mut cnt = vec![0.0f64; max_lag + 1];
    let mut var = 0.0;
    let mut n = 0.0;
    for y in y0..y1 {
        let seg: Vec<f64> = v.row(y)[x0..x1].iter().map(|&g| g as f64).collect();
        let mean = seg.iter().sum::<f64>() / seg.len() as f64;
        let d: Vec<f64> = seg.iter().map(|g| g - mean).collect();
        for lag in 0..=max_lag {
            for i in 0..d.len() - lag {
                r[lag] += d[i] * d[i + lag];
            }
            cnt[lag] += (d.len() - lag) as f64;
        }
        var += d.iter().map(|x| x * x).sum::<f64>();
        n += d.len() as f64;
    }
    let sd = (var / n).sqrt();
    if sd < (3.0 * lv.noise).max(0.04 * lv.contrast()) || r[0] <= 0.0 {
        return None;
    }
    let rho: Vec<f64> = (0..=max_lag)
        .map(|k| r[k] / cnt[k] / (r[0] / cnt[0]))
        .collect();
    let k = (1..=max_lag).find(|&k| rho[k] <= 0.5)?;
    Some(k as f64 - 1.0 + (rho[k - 1] - 0.5) / (rho[k - 1] - rho[k]))
}

/// The air (255) from air-like pixels (255): connected (4-neighbours) to the top, left or right
/// border. A flood from those border pixels: the same set as the labels of
/// `connected_components` that touch those borders, without labelling every island.
fn flood_from_border(airlike: &GrayImage) -> GrayImage {
    let (w, h) = (airlike.width() as usize, airlike.height() as usize);
    let a = airlike.as_raw();
    let mut air = vec![0u8; w * h];
    let mut stack: Vec<usize> = Vec::new();
    let seed = |p: usize, air: &mut [u8], stack: &mut Vec<usize>| {
        if a[p] != 0 && air[p] == 0 {
            air[p] = 255;
            stack.push(p);
        }
    };
    for x in 0..w {
        seed(x, &mut air, &mut stack);
    }
    for y in 0..h {
        seed(y * w, &mut air, &mut stack);
        seed(y * w + w - 1, &mut air, &mut stack);
    }
    while let Some(p) = stack.pop() {
        let (x, y) = (p % w, p / w);
        if x > 0 {
            seed(p - 1, &mut air, &mut stack);
        }
        if x + 1 < w {
            seed(p + 1, &mut air, &mut stack);
        }
        if y > 0 {
            seed(p - w, &mut air, &mut stack);
        }
        if y + 1 < h {
            seed(p + w, &mut air, &mut stack);
        }
    }
    GrayImage::from_raw(w as u32, h as u32, air).expect("size")
}

/// Erosion of a 0/255 mask by the disc of `radius` px (x² + y² ≤ r²): 0 within that distance
/// of a 0 pixel. The same pixels as `imageproc::morphology::erode_mut` with `Norm::L2` (whose
/// distance transform gives ⌈√d²⌉ ≤ r, i.e. d² ≤ r²), as a running minimum over the disc's
/// offsets instead of a distance transform in f64 (on 1400×1000 px: 0.4 ms at r = 1, 5.7 ms at
/// r = 6, against 31–35 ms for the transform).
fn erode_disc(mask: &GrayImage, radius: u8) -> GrayImage {
    grayscale_erode(mask, &Mask::disk(radius))
}

/// Dilation of a 0/255 mask by the disc of `radius` px: 255 within that distance of a 255
/// pixel (`imageproc::morphology::dilate_mut` with `Norm::L2`, the same pixels).
fn dilate_disc(mask: &GrayImage, radius: u8) -> GrayImage {
    grayscale_dilate(mask, &Mask::disk(radius))
}

/// Drops the islands of `mask` (255) smaller than `min_frac` of the largest one.
fn drop_islands(mask: &mut GrayImage, min_frac: f64) {
    if mask.width() as u64 * mask.height() as u64 <= 1 {
        // one pixel is its own largest island (and imageproc 0.25.1's labelling panics there)
        return;
    }
    let labels = connected_components(&*mask, Connectivity::Eight, Px([0u8]));
    let lab = labels.as_raw();
    let mut area = vec![0usize; lab.iter().copied().max().unwrap_or(0) as usize + 1];
    for &l in lab {
        area[l as usize] += 1;
    }
    area[0] = 0;
    let largest = area.iter().copied().max().unwrap_or(0) as f64;
    let keep: Vec<bool> = area
        .iter()
        .map(|&a| a as f64 >= min_frac * largest && a > 0)
        .collect();
    for (p, &l) in mask.iter_mut().zip(lab) {
        if !keep[l as usize] {
            *p = 0;
        }
    }
}

/// Segments one view. `fixed_threshold`: a grey level that decides air-like instead of the
/// heapness threshold.
pub fn segment(v: &Luma, lv: &Levels, fixed_threshold: Option<f64>) -> Segmentation {
    let (w, h) = (v.width, v.height);
    let background = backdrop(v, lv);
    let f = heapness(v, lv, &background);
    let air_below = air_threshold(&f, lv.dark_heap);
    let airlike: Vec<u8> = match fixed_threshold {
        Some(t) => {
            let lut = lv.heap_lut(t);
            v.data
                .iter()
                .map(|&g| if lut[g as usize] { 0 } else { 255 })
                .collect()
        }
        None => f
            .iter()
            .map(|&x| if (x as f64) < air_below { 255 } else { 0 })
            .collect(),
    };
    let airlike = GrayImage::from_raw(w as u32, h as u32, airlike).expect("size");
    let texture_px = texture_length(v, lv, &airlike);
    let gap_radius = texture_px
        .map_or(1.0, |l| (0.5 * l).round())
        .clamp(1.0, 6.0) as u8;
    let eroded = erode_disc(&airlike, gap_radius);
    let air = flood_from_border(&eroded);
    let mut mask = dilate_disc(&air, gap_radius);
    for (m, &a) in mask.iter_mut().zip(airlike.iter()) {
        *m = if *m > 0 && a > 0 { 0 } else { 255 };
    }
    drop_islands(&mut mask, 0.01);
    Segmentation {
        mask,
        background,
        air_below,
        gap_radius,
        texture_px,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use imageproc::distance_transform::Norm;
    use imageproc::morphology::{dilate_mut, erode_mut};
    use proptest::prelude::*;

    /// The labelling the flood replaced: the 4-connected components of the air-like pixels
    /// that touch the top, left or right border.
    fn flood_by_labels(airlike: &GrayImage) -> GrayImage {
        let (w, h) = (airlike.width() as usize, airlike.height() as usize);
        let labels = connected_components(airlike, Connectivity::Four, Px([0u8]));
        let lab = labels.as_raw();
        let mut is_air = vec![false; lab.iter().copied().max().unwrap_or(0) as usize + 1];
        let mut mark = |l: u32| is_air[l as usize] = l != 0;
        for x in 0..w {
            mark(lab[x]);
        }
        for y in 0..h {
            mark(lab[y * w]);
            mark(lab[y * w + w - 1]);
        }
        let data = lab
            .iter()
            .map(|&l| if is_air[l as usize] { 255 } else { 0 });
        GrayImage::from_raw(w as u32, h as u32, data.collect()).unwrap()
    }

    /// A random 0/255 image: up to 4 discs of radius 1–9 px (air or heap) and speckle. At
    /// least 2 px: imageproc 0.25.1's `connected_components` panics on a 1×1 foreground image
    /// (its union-find has one slot fewer than labels), so the reference cannot run there.
    fn mask_strategy() -> impl Strategy<Value = GrayImage> {
        (2u32..40, 1u32..40, any::<u64>(), any::<bool>(), 0usize..4).prop_map(
            |(w, h, seed, blobs_are_air, speckle)| {
                let mut s = seed | 1;
                let mut next = move || {
                    s ^= s << 13;
                    s ^= s >> 7;
                    s ^= s << 17;
                    (s >> 11) as f64 / (1u64 << 53) as f64
                };
                let blobs: Vec<(f64, f64, f64)> = (0..4)
                    .map(|_| (next() * w as f64, next() * h as f64, 1.0 + 8.0 * next()))
                    .collect();
                GrayImage::from_fn(w, h, |x, y| {
                    let inside = blobs.iter().any(|&(cx, cy, r)| {
                        (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2) <= r * r
                    });
                    // speckle at 0, 1, 5 or 10 %: clean cases test the disc's shape away from
                    // the borders (a dense speckle leaves little but the borders to test)
                    let flip = next() < [0.0, 0.01, 0.05, 0.1][speckle];
                    Px([if (inside ^ flip) == blobs_are_air {
                        255
                    } else {
                        0
                    }])
                })
            },
        )
    }

    proptest! {
        #[test]
        fn the_disc_erosion_and_dilation_are_imageprocs_l2_ones(img in mask_strategy(), r in 1u8..=6) {
            let mut want = img.clone();
            erode_mut(&mut want, Norm::L2, r);
            prop_assert_eq!(erode_disc(&img, r).into_raw(), want.into_raw());
            let mut want = img.clone();
            dilate_mut(&mut want, Norm::L2, r);
            prop_assert_eq!(dilate_disc(&img, r).into_raw(), want.into_raw());
        }

        #[test]
        fn the_border_flood_is_the_labelling_of_the_border_components(img in mask_strategy()) {
            prop_assert_eq!(flood_from_border(&img).into_raw(), flood_by_labels(&img).into_raw());
        }
    }

    #[test]
    fn air_enclosed_by_heap_is_not_reached_and_a_channel_to_the_border_opens_it() {
        // 255 = air-like, 0 = heap: a ring of heap around a pocket of air, on a heap floor;
        // with `open`, a channel cuts the ring to the right border
        let scene = |open: bool| {
            GrayImage::from_fn(12, 9, |x, y| {
                let ring = (2..=6).contains(&x) && (2..=6).contains(&y);
                let pocket = (3..=5).contains(&x) && (3..=5).contains(&y);
                let channel = open && y == 4 && x >= 6;
                Px([if (ring && !pocket && !channel) || y == 8 {
                    0
                } else {
                    255
                }])
            })
        };
        let air = flood_from_border(&scene(false));
        assert_eq!(air.get_pixel(4, 4)[0], 0, "the enclosed pocket is not air");
        assert_eq!(air.get_pixel(0, 0)[0], 255);
        assert_eq!(air.get_pixel(2, 2)[0], 0, "the ring is heap");
        assert_eq!(air.get_pixel(5, 8)[0], 0, "the floor is heap");
        let air = flood_from_border(&scene(true));
        assert_eq!(air.get_pixel(4, 4)[0], 255, "the channel lets the air in");
    }
}
