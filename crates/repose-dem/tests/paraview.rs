//! The hand-written VTU/PVD files read by ParaView's own readers (`pvpython`, from Debian's
//! paraview package): every array arrives with the values written, in both encodings, and the
//! .pvd series holds the grains and the walls at each time.
use glam::DVec3;
use repose_dem::vtk::{write_vtu, Encoding, Snapshot, VtkSeries};
use repose_dem::wall::{Wall, WallShape};
use std::path::Path;
use std::process::Command;

fn walls(z_min: f64) -> Vec<Wall> {
    let wall = |shape| Wall {
        shape,
        material: 1,
        velocity: DVec3::ZERO,
        active: true,
    };
    vec![
        wall(WallShape::Disc {
            center: DVec3::ZERO,
            radius: 0.06,
        }),
        wall(WallShape::Cylinder {
            center_xy: [0.0, 0.0],
            radius: 0.05,
            z_min,
            z_max: z_min + 0.1,
        }),
    ]
}

/// Centres, velocities, angular velocities, radii and ids of some grains.
type Grains = (Vec<DVec3>, Vec<DVec3>, Vec<DVec3>, Vec<f64>, Vec<u64>);

/// Awkward values: tiny, negative, many digits.
fn grains(n: usize) -> Grains {
    let f = |i: usize, k: f64| ((i as f64 + 1.0) * k).sin() * 0.0123456789012345;
    let x = (0..n)
        .map(|i| DVec3::new(f(i, 1.1), f(i, 2.3), f(i, 3.7).abs()))
        .collect();
    let v = (0..n)
        .map(|i| DVec3::new(f(i, 5.0) * 100.0, -1e-9 * i as f64, 0.5))
        .collect();
    let w = (0..n)
        .map(|i| DVec3::new(-3.0 * i as f64, f(i, 7.0) * 1e4, 1e-300))
        .collect();
    let r = (0..n).map(|i| 0.001 + 1e-5 * i as f64).collect();
    let id = (0..n).map(|i| 1_000_000_007 * (i as u64 + 1)).collect();
    (x, v, w, r, id)
}

/// Runs a pvpython script, returning its stdout.
fn pvpython(script: &str) -> String {
    let out = Command::new("pvpython")
        .args(["--force-offscreen-rendering", "-c", script])
        .output()
        .expect("pvpython runs");
    assert!(
        out.status.success(),
        "pvpython failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn have_paraview(test: &str) -> bool {
    repose_testkit::require_program(test, &["pvpython"], "apt-get install -y paraview")
}

/// The script that prints every point array of a .vtu as `name comps v0 v1 ...` lines (repr of
/// the floats, so that they compare exactly), then `cells N` and `types ...`.
fn dump_script(path: &Path) -> String {
    format!(
        r#"
from paraview.simple import XMLUnstructuredGridReader
from paraview import servermanager as sm
r = XMLUnstructuredGridReader(FileName=[{path:?}])
r.UpdatePipeline()
d = sm.Fetch(r)
pts = d.GetPoints().GetData()
print("Points", pts.GetNumberOfComponents(), " ".join(repr(pts.GetComponent(i, c)) for i in range(pts.GetNumberOfTuples()) for c in range(3)))
pd = d.GetPointData()
for k in range(pd.GetNumberOfArrays()):
    a = pd.GetArray(k)
    vals = [a.GetComponent(i, c) for i in range(a.GetNumberOfTuples()) for c in range(a.GetNumberOfComponents())]
    print(a.GetName(), a.GetNumberOfComponents(), " ".join(repr(v) if isinstance(v, float) and a.GetDataType() in (10, 11) else str(int(v)) for v in vals))
print("cells", d.GetNumberOfCells())
print("types", " ".join(str(d.GetCellType(i)) for i in range(d.GetNumberOfCells())))
"#,
        path = path.display().to_string()
    )
}

fn field<'a>(out: &'a str, name: &str) -> Vec<&'a str> {
    let line = out
        .lines()
        .find(|l| l.split(' ').next() == Some(name))
        .unwrap_or_else(|| panic!("no {name} in\n{out}"));
    line.split(' ').skip(1).collect()
}

fn check_floats(out: &str, name: &str, comps: usize, want: &[f64]) {
    let f = field(out, name);
    assert_eq!(f[0], comps.to_string(), "{name} components");
    let got: Vec<f64> = f[1..].iter().map(|s| s.parse().unwrap()).collect();
    assert_eq!(got, want, "{name}");
}

#[test]
fn paraview_reads_every_grain_array_exactly_in_both_encodings() {
    if !have_paraview("paraview_reads_every_grain_array_exactly_in_both_encodings") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (x, v, w, r, id) = grains(5);
    let walls = walls(0.0);
    let snap = Snapshot {
        x: &x,
        v: &v,
        omega: &w,
        radius: &r,
        id: &id,
        walls: &walls,
    };
    let flat = |a: &[DVec3]| a.iter().flat_map(|p| p.to_array()).collect::<Vec<_>>();
    for enc in [Encoding::Binary, Encoding::Ascii] {
        let path = dir.path().join(format!("g_{enc:?}.vtu"));
        write_vtu(&path, &snap, enc).unwrap();
        let out = pvpython(&dump_script(&path));
        check_floats(&out, "Points", 3, &flat(&x));
        check_floats(&out, "radius", 1, &r);
        check_floats(&out, "velocity", 3, &flat(&v));
        check_floats(&out, "angular_velocity", 3, &flat(&w));
        let ids: Vec<u64> = field(&out, "id")[1..]
            .iter()
            .map(|s| s.parse().unwrap())
            .collect();
        assert_eq!(ids, id, "{enc:?}");
        assert_eq!(field(&out, "cells"), ["5"]);
        assert_eq!(field(&out, "types"), ["1"; 5], "vertex cells");
    }
}

#[test]
fn paraview_reads_the_series_with_grains_and_walls_at_each_time() {
    if !have_paraview("paraview_reads_the_series_with_grains_and_walls_at_each_time") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (x, v, w, r, id) = grains(3);
    let mut series = VtkSeries::new("heap");
    for (t, z) in [(0.0, 0.0), (0.25, 0.03)] {
        let walls = walls(z);
        let snap = Snapshot {
            x: &x,
            v: &v,
            omega: &w,
            radius: &r,
            id: &id,
            walls: &walls,
        };
        series.add(dir.path(), t, &snap).unwrap();
    }
    let pvd = series.pvd_path(dir.path());
    // At each time: the blocks, their point/cell counts, and the lowest z of the walls (the
    // cylinder's bottom edge rises with the lift, the plate stays at 0, so the bounds show it).
    let script = format!(
        r#"
from paraview.simple import PVDReader
from paraview import servermanager as sm
r = PVDReader(FileName={path:?})
print("times", " ".join(repr(t) for t in r.TimestepValues))
for t in r.TimestepValues:
    r.UpdatePipeline(t)
    d = sm.Fetch(r)
    it = d.NewIterator()
    it.InitTraversal()
    while not it.IsDoneWithTraversal():
        b = it.GetCurrentDataObject()
        names = [b.GetPointData().GetArrayName(k) for k in range(b.GetPointData().GetNumberOfArrays())]
        cells = [b.GetCellData().GetArrayName(k) for k in range(b.GetCellData().GetNumberOfArrays())]
        zs = sorted(set(round(b.GetPoint(i)[2], 12) for i in range(b.GetNumberOfPoints())))
        print("block", repr(t), b.GetNumberOfPoints(), b.GetNumberOfCells(), ",".join(names) or "-", ",".join(cells) or "-", " ".join(repr(z) for z in zs[:3]))
        it.GoToNextItem()
"#,
        path = pvd.display().to_string()
    );
    let out = pvpython(&script);
    assert_eq!(field(&out, "times"), ["0.0", "0.25"], "{out}");
    let blocks: Vec<Vec<&str>> = out
        .lines()
        .filter(|l| l.starts_with("block "))
        .map(|l| l.split(' ').skip(1).collect())
        .collect();
    assert_eq!(blocks.len(), 4, "{out}");
    for (k, t) in ["0.0", "0.25"].iter().enumerate() {
        let grains = &blocks[2 * k];
        let walls = &blocks[2 * k + 1];
        assert_eq!(grains[0], *t);
        assert_eq!(
            &grains[1..5],
            ["3", "3", "radius,velocity,angular_velocity,id", "-"]
        );
        // plate: centre + 96 rim points, 96 triangles; cylinder: 2 × 96 points, 96 quads
        assert_eq!(&walls[1..5], ["289", "192", "-", "wall"], "{out}");
        let z: Vec<f64> = walls[5..].iter().map(|s| s.parse().unwrap()).collect();
        let cyl_bottom = if k == 0 { 0.0 } else { 0.03 };
        assert_eq!(z[0], 0.0);
        assert!(z.contains(&cyl_bottom), "{z:?} at {t}");
    }
}
