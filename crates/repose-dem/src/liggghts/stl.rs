//! The walls of a deck as ASCII STL meshes: the plate (a disc) and, for a lift at speed, the
//! cylinder (an open tube).
use super::num;
use std::fmt::Write as _;

/// ASCII STL of a horizontal disc of `radius` at height z = 0, normal +z: `rings` concentric rings,
/// ring k with 6k vertices, so the triangles are nearly equilateral.
pub fn plate_stl(radius: f64, rings: usize) -> String {
    let rings = rings.max(1);
    let ring = |k: usize| -> Vec<[f64; 2]> {
        if k == 0 {
            return vec![[0.0, 0.0]];
        }
        let n = 6 * k;
        let r = radius * k as f64 / rings as f64;
        (0..n)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / n as f64;
                [r * a.cos(), r * a.sin()]
            })
            .collect()
    };
    let mut tris: Vec<[[f64; 2]; 3]> = Vec::new();
    for k in 1..=rings {
        let (inner, outer) = (ring(k - 1), ring(k));
        let (ni, no) = (inner.len(), outer.len());
        if ni == 1 {
            for j in 0..no {
                tris.push([inner[0], outer[j], outer[(j + 1) % no]]);
            }
            continue;
        }
        // merge walk around the annulus by angle
        let (mut i, mut j) = (0, 0);
        while i < ni || j < no {
            let ai = (i + 1) as f64 / ni as f64;
            let aj = (j + 1) as f64 / no as f64;
            if j < no && (i >= ni || aj <= ai) {
                tris.push([inner[i % ni], outer[j % no], outer[(j + 1) % no]]);
                j += 1;
            } else {
                tris.push([inner[i % ni], outer[j % no], inner[(i + 1) % ni]]);
                i += 1;
            }
        }
    }
    let mut s = String::from("solid plate\n");
    for mut t in tris {
        let cross =
            (t[1][0] - t[0][0]) * (t[2][1] - t[0][1]) - (t[1][1] - t[0][1]) * (t[2][0] - t[0][0]);
        if cross < 0.0 {
            t.swap(1, 2);
        }
        let v: Vec<[f64; 3]> = t.iter().map(|p| [p[0], p[1], 0.0]).collect();
        facet(&mut s, [0.0, 0.0, 1.0], &v);
    }
    s.push_str("endsolid plate\n");
    s
}

/// ASCII STL of an open vertical tube (the cylinder) around the z axis from `z0` to `z1`:
/// `segments` flat faces whose centres lie at `radius` (the vertices slightly outside it), split
/// vertically into nearly square panels; normals point inwards.
pub fn tube_stl(radius: f64, z0: f64, z1: f64, segments: usize) -> String {
    let n = segments.max(3);
    let rv = radius / (std::f64::consts::PI / n as f64).cos();
    let width = 2.0 * rv * (std::f64::consts::PI / n as f64).sin();
    let nz = ((z1 - z0) / width).ceil().max(1.0) as usize;
    let p = |i: usize, k: usize| -> [f64; 3] {
        let a = std::f64::consts::TAU * (i % n) as f64 / n as f64;
        [
            rv * a.cos(),
            rv * a.sin(),
            z0 + (z1 - z0) * k as f64 / nz as f64,
        ]
    };
    let mut s = String::from("solid cylinder\n");
    for i in 0..n {
        let am = std::f64::consts::TAU * (i as f64 + 0.5) / n as f64;
        let normal = [-am.cos(), -am.sin(), 0.0];
        for k in 0..nz {
            // counter-clockwise seen from the axis (normal inwards)
            facet(&mut s, normal, &[p(i, k), p(i, k + 1), p(i + 1, k)]);
            facet(&mut s, normal, &[p(i + 1, k), p(i, k + 1), p(i + 1, k + 1)]);
        }
    }
    s.push_str("endsolid cylinder\n");
    s
}

/// Appends one STL facet.
fn facet(s: &mut String, normal: [f64; 3], v: &[[f64; 3]]) {
    let _ = writeln!(
        s,
        " facet normal {} {} {}\n  outer loop",
        num(normal[0]),
        num(normal[1]),
        num(normal[2])
    );
    for p in v {
        let _ = writeln!(s, "   vertex {} {} {}", num(p[0]), num(p[1]), num(p[2]));
    }
    s.push_str("  endloop\n endfacet\n");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plate_stl_covers_the_disc() {
        let stl = plate_stl(0.06, 12);
        let v: Vec<[f64; 3]> = stl
            .lines()
            .filter_map(|l| l.trim().strip_prefix("vertex "))
            .map(|l| {
                let c: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
                [c[0], c[1], c[2]]
            })
            .collect();
        assert_eq!(v.len() % 3, 0);
        // 6·K² triangles for K rings, all counter-clockwise seen from +z
        assert_eq!(v.len() / 3, 6 * 12 * 12);
        let mut area = 0.0;
        for t in v.chunks(3) {
            let a = 0.5
                * ((t[1][0] - t[0][0]) * (t[2][1] - t[0][1])
                    - (t[1][1] - t[0][1]) * (t[2][0] - t[0][0]));
            assert!(a > 0.0);
            area += a;
            assert!(t
                .iter()
                .all(|p| p[2] == 0.0 && (p[0].hypot(p[1]) <= 0.06 + 1e-12)));
        }
        // the 72-gon inscribed in the circle: area = ½ n r² sin(2π/n)
        let poly = 0.5 * 72.0 * 0.06f64.powi(2) * (std::f64::consts::TAU / 72.0).sin();
        assert!(
            (area - poly).abs() < 1e-12 * poly.max(1.0) + 1e-15,
            "{area} vs {poly}"
        );
    }

    #[test]
    fn tube_faces_are_tangent_to_the_radius() {
        let stl = tube_stl(0.05, 0.0, 0.1, 96);
        let normals: Vec<Vec<f64>> = stl
            .lines()
            .filter_map(|l| l.trim().strip_prefix("facet normal "))
            .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
            .collect();
        let verts: Vec<Vec<f64>> = stl
            .lines()
            .filter_map(|l| l.trim().strip_prefix("vertex "))
            .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
            .collect();
        assert_eq!(verts.len(), 3 * normals.len());
        for (n, t) in normals.iter().zip(verts.chunks(3)) {
            // distance of the face plane from the axis = radius (inward normal n: -n·p)
            let d = -(n[0] * t[0][0] + n[1] * t[0][1]);
            assert!((d - 0.05).abs() < 1e-12, "{d}");
            assert!(t.iter().all(|p| (0.0..=0.1 + 1e-12).contains(&p[2])));
        }
    }
}
