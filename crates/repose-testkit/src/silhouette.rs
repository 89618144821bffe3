//! The exact silhouette area of a set of spheres, computed independently of repose's renderer
//! and measurement: for the expected triangle angle (SPEC §5: tan α = 4A/D²) of a simulated heap.
//!
//! The orthographic projection of a sphere is a disc. Along each horizontal line of the view
//! plane the union of the discs' chords is an exact set of intervals, clipped to the plate width;
//! the area is their length integrated over the height (midpoint rule on a fine step). No
//! pixels, no thresholds, no boundary tracing: nothing the pipeline under test shares.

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

#[cfg(test)]
mod tests {
    use super::*;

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
