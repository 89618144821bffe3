//! The exact silhouette area of a set of spheres, computed independently of repose's renderer
//! and measurement: for the expected triangle angle (SPEC §5: tan α = 4A/D²) of a simulated heap.
//!
//! The orthographic projection of a sphere is a disc. Along each horizontal line of the view
//! plane the union of the discs' chords is an exact set of intervals, clipped to the plate width;
//! the area is their length integrated over the height (midpoint rule on a fine step). The upper
//! boundary h(u) is the highest disc point over each column, and the regression angle follows
//! SPEC §5 on it. No pixels, no thresholds, no boundary tracing: nothing the pipeline under test
//! shares. On simulated 4 mm heaps this gives the pipeline's triangle angle within 0.01° and its
//! regression angle within 0.1° (views rendered at 10 px/mm).

/// Area (m²) of the union of the projected discs above z = 0 and within |u| ≤ `half_width`, seen
/// along the horizontal direction at `azimuth_deg` (u is the horizontal coordinate across the
/// view). `dz` is the integration step in height (m); 1e-5 m gives areas to ~1e-6 relative.
pub fn projected_area(
    spheres: &[([f64; 3], f64)],
    azimuth_deg: f64,
    half_width: f64,
    dz: f64,
) -> f64 {
    let (s, c) = azimuth_deg.to_radians().sin_cos();
    // (u, z, r) of each disc, sorted by the bottom of the disc
    let mut discs: Vec<(f64, f64, f64)> = spheres
        .iter()
        .map(|&(x, r)| (-x[0] * s + x[1] * c, x[2], r))
        .collect();
    discs.sort_by(|a, b| (a.1 - a.2).total_cmp(&(b.1 - b.2)));
    let top = discs.iter().map(|d| d.1 + d.2).fold(0.0, f64::max);
    let rows = (top / dz).ceil() as usize;
    let mut area = 0.0;
    let mut chords: Vec<(f64, f64)> = Vec::new();
    for k in 0..rows {
        let z = (k as f64 + 0.5) * dz;
        chords.clear();
        for &(u, zc, r) in &discs {
            if zc - r > z {
                break; // sorted by bottom: no later disc reaches this row
            }
            let h = r * r - (z - zc) * (z - zc);
            if h > 0.0 {
                let w = h.sqrt();
                let (a, b) = ((u - w).max(-half_width), (u + w).min(half_width));
                if b > a {
                    chords.push((a, b));
                }
            }
        }
        area += union_length(&mut chords) * dz;
    }
    area
}

/// Total length of the union of intervals (sorts them in place).
fn union_length(iv: &mut [(f64, f64)]) -> f64 {
    iv.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut total = 0.0;
    let mut cur: Option<(f64, f64)> = None;
    for &(a, b) in iv.iter() {
        match cur {
            Some((ca, cb)) if a <= cb => cur = Some((ca, cb.max(b))),
            Some((ca, cb)) => {
                total += cb - ca;
                cur = Some((a, b));
            }
            None => cur = Some((a, b)),
        }
    }
    if let Some((a, b)) = cur {
        total += b - a;
    }
    total
}

/// The expected triangle angle (degrees) of the spheres, SPEC §5: the mean over `views` views
/// at k·180°/views of atan(4A/D²), D = `plate_diameter` (m).
pub fn triangle_angle_deg(spheres: &[([f64; 3], f64)], plate_diameter: f64, views: usize) -> f64 {
    let d = plate_diameter;
    (0..views)
        .map(|k| {
            let a = projected_area(spheres, 180.0 * k as f64 / views as f64, 0.5 * d, 1e-5);
            (4.0 * a / (d * d)).atan().to_degrees()
        })
        .sum::<f64>()
        / views as f64
}

/// The upper boundary of the silhouette seen at `azimuth_deg`: for columns u spaced `du` across
/// |u| ≤ `half_width`, the height (m) of the highest point of any disc above the column (0 where
/// none reaches it). This is the exact h(u) of SPEC §5 step 4.
pub fn envelope(
    spheres: &[([f64; 3], f64)],
    azimuth_deg: f64,
    half_width: f64,
    du: f64,
) -> (Vec<f64>, Vec<f64>) {
    let (s, c) = azimuth_deg.to_radians().sin_cos();
    let n = (2.0 * half_width / du).round() as usize;
    let u: Vec<f64> = (0..n)
        .map(|k| -half_width + (k as f64 + 0.5) * du)
        .collect();
    let mut h = vec![0.0f64; n];
    for &(x, r) in spheres {
        let uc = -x[0] * s + x[1] * c;
        let k0 = (((uc - r + half_width) / du).floor().max(0.0)) as usize;
        let k1 = ((((uc + r + half_width) / du).ceil()) as usize).min(n);
        for k in k0..k1 {
            let d = u[k] - uc;
            let q = r * r - d * d;
            if q > 0.0 {
                h[k] = h[k].max(x[2] + q.sqrt());
            }
        }
    }
    (u, h)
}

/// Least-squares line h = a u + b through the points; None for fewer than 3 or no spread.
fn line(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    let n = points.len() as f64;
    if points.len() < 3 {
        return None;
    }
    let mu = points.iter().map(|p| p.0).sum::<f64>() / n;
    let mh = points.iter().map(|p| p.1).sum::<f64>() / n;
    let suu: f64 = points.iter().map(|p| (p.0 - mu) * (p.0 - mu)).sum();
    let suh: f64 = points.iter().map(|p| (p.0 - mu) * (p.1 - mh)).sum();
    (suu > 0.0).then(|| (suh / suu, mh - suh / suu * mu))
}

/// The expected regression angle (degrees) of the spheres by SPEC §5 step 5 on the exact upper
/// boundary: per view, the heap height is the highest point of the boundary averaged over
/// ±D/200 (as a sub-millimetre smoothing, so one grain does not set it); each flank (left and
/// right of that apex) is fitted first over the points whose height lies in the band
/// (`band` = (0.2, 0.8) of the height by default), then again over the u range where that first
/// line lies in the band; the view's angle is the mean of the two flank angles, and the result
/// the mean over `views` views at k·180°/views. `None` when a flank cannot be fitted.
pub fn regression_angle_deg(
    spheres: &[([f64; 3], f64)],
    plate_diameter: f64,
    views: usize,
    band: (f64, f64),
) -> Option<f64> {
    let du = plate_diameter / 12_000.0;
    let mut sum = 0.0;
    for k in 0..views {
        let (u, h) = envelope(
            spheres,
            180.0 * k as f64 / views as f64,
            0.5 * plate_diameter,
            du,
        );
        // apex: the highest point of the boundary smoothed over ±D/200
        let w = (u.len() / 200).max(2);
        let mut prefix = vec![0.0; h.len() + 1];
        for i in 0..h.len() {
            prefix[i + 1] = prefix[i] + h[i];
        }
        let (mut height, mut apex) = (f64::NEG_INFINITY, 0);
        for i in 0..h.len() {
            let (lo, hi) = (i.saturating_sub(w), (i + w + 1).min(h.len()));
            let m = (prefix[hi] - prefix[lo]) / (hi - lo) as f64;
            if m > height {
                (height, apex) = (m, i);
            }
        }
        let (lo, hi) = (band.0 * height, band.1 * height);
        let mut angle = 0.0;
        for side in [0..apex, apex + 1..h.len()] {
            let pts: Vec<(f64, f64)> = side.clone().map(|i| (u[i], h[i])).collect();
            let first: Vec<(f64, f64)> = pts
                .iter()
                .copied()
                .filter(|p| p.1 >= lo && p.1 <= hi)
                .collect();
            let (a, b) = line(&first)?;
            let (ua, ub) = ((lo - b) / a, (hi - b) / a);
            let (ua, ub) = (ua.min(ub), ua.max(ub));
            let second: Vec<(f64, f64)> = pts
                .iter()
                .copied()
                .filter(|p| p.0 >= ua && p.0 <= ub)
                .collect();
            let (a, _) = line(&second).unwrap_or((a, b));
            angle += 0.5 * a.abs().atan().to_degrees();
        }
        sum += angle;
    }
    Some(sum / views as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cone_of_fine_discs_gives_its_angle_by_both_methods() {
        // spheres packed densely along the surface of a 30° cone on a 0.12 m plate
        let (d, t) = (0.12, 30f64.to_radians().tan());
        let r = 0.001;
        let mut spheres = vec![];
        let mut x: f64 = -0.06;
        while x <= 0.06 {
            let mut y: f64 = -0.06;
            while y <= 0.06 {
                let rho = (x * x + y * y).sqrt();
                let top = t * (0.06 - rho);
                if top > r {
                    spheres.push(([x, y, top - r], r));
                }
                y += 0.001;
            }
            x += 0.001;
        }
        let reg = regression_angle_deg(&spheres, d, 4, (0.2, 0.8)).unwrap();
        assert!((reg - 30.0).abs() < 0.2, "{reg}");
        let tri = triangle_angle_deg(&spheres, d, 4);
        assert!((tri - 30.0).abs() < 0.5, "{tri}");
    }

    #[test]
    fn one_sphere_above_the_plate_is_a_disc() {
        let r = 0.01;
        let a = projected_area(&[([0.0, 0.0, 0.02], r)], 30.0, 1.0, 1e-6);
        assert!(
            (a / (std::f64::consts::PI * r * r) - 1.0).abs() < 1e-6,
            "{a}"
        );
    }

    #[test]
    fn overlaps_are_counted_once_and_the_plate_width_and_top_clip() {
        let r = 0.01;
        // two coincident spheres: one disc
        let one = projected_area(&[([0.0, 0.0, 0.02], r)], 0.0, 1.0, 1e-6);
        let two = projected_area(
            &[([0.0, 0.0, 0.02], r), ([0.0, 0.0, 0.02], r)],
            0.0,
            1.0,
            1e-6,
        );
        assert!((one - two).abs() < 1e-12);
        // a sphere on the plate line: only its upper half counts
        let half = projected_area(&[([0.0, 0.0, 0.0], r)], 0.0, 1.0, 1e-6);
        assert!((half / one - 0.5).abs() < 1e-5, "{half} {one}");
        // half of it beyond the plate edge (at azimuth 0 the view's u is y)
        let clipped = projected_area(&[([0.0, 0.5, 0.02], r)], 0.0, 0.5, 1e-6);
        assert!((clipped / one - 0.5).abs() < 1e-5, "{clipped} {one}");
    }
}
