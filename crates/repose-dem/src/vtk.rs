//! ParaView output: per snapshot, one `.vtu` of the grains (vertex cells with point arrays
//! `radius` (m), `velocity` (m/s), `angular_velocity` (rad/s) and `id`) and one `.vtu` of the
//! apparatus (the plate and, while it stands, the cylinder at its current position, as surface
//! meshes with the cell array `wall`), and a `.pvd` collection indexing both by simulated time
//! (part 0 the grains, part 1 the walls). Open the `.pvd` in ParaView and show the grains with
//! the Point Gaussian representation, `radius` as the scale array.
//!
//! The files are VTK XML (`UnstructuredGrid`, version 1.0, little endian, `UInt64` headers),
//! written by hand: the data arrays are inline, either `ascii` or `binary` (base64, the byte
//! count header and the data each encoded on their own, as VTK's own writer does).
use crate::wall::{Wall, WallShape};
use base64::Engine as _;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A failure writing ParaView output, naming the file.
#[derive(thiserror::Error, Debug)]
#[error("{path}: cannot write ParaView output: {message}")]
pub struct VtkError {
    /// The file being written.
    pub path: PathBuf,
    /// What went wrong.
    pub message: String,
}

/// The per-grain data of one snapshot, and the walls at that time.
pub struct Snapshot<'a> {
    /// Centres, m.
    pub x: &'a [DVec3],
    /// Velocities, m/s.
    pub v: &'a [DVec3],
    /// Angular velocities, rad/s.
    pub omega: &'a [DVec3],
    /// Radii, m.
    pub radius: &'a [f64],
    /// Particle ids.
    pub id: &'a [u64],
    /// The walls; the active discs and cylinders are written (planes are infinite and skipped).
    pub walls: &'a [Wall],
}

/// How the data arrays are stored in the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// Decimal text (readable, about 3× larger).
    Ascii,
    /// Base64 of the little-endian bytes.
    Binary,
}

/// One data array: its VTK type name, component count and values.
enum Values<'a> {
    F64(&'a [f64]),
    I64(&'a [i64]),
    U64(&'a [u64]),
    I32(&'a [i32]),
    U8(&'a [u8]),
}

impl Values<'_> {
    fn type_name(&self) -> &'static str {
        match self {
            Values::F64(_) => "Float64",
            Values::I64(_) => "Int64",
            Values::U64(_) => "UInt64",
            Values::I32(_) => "Int32",
            Values::U8(_) => "UInt8",
        }
    }

    fn le_bytes(&self) -> Vec<u8> {
        match self {
            Values::F64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Values::I64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Values::U64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Values::I32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Values::U8(v) => v.to_vec(),
        }
    }

    fn ascii(&self) -> String {
        // `{:?}` prints the shortest text that reads back to the same f64.
        let join = |it: &mut dyn Iterator<Item = String>| it.collect::<Vec<_>>().join(" ");
        match self {
            Values::F64(v) => join(&mut v.iter().map(|x| format!("{x:?}"))),
            Values::I64(v) => join(&mut v.iter().map(|x| x.to_string())),
            Values::U64(v) => join(&mut v.iter().map(|x| x.to_string())),
            Values::I32(v) => join(&mut v.iter().map(|x| x.to_string())),
            Values::U8(v) => join(&mut v.iter().map(|x| x.to_string())),
        }
    }
}

/// Appends one `<DataArray>` element.
fn data_array(out: &mut String, name: &str, components: usize, values: Values, enc: Encoding) {
    let _ = write!(
        out,
        "        <DataArray type=\"{}\" Name=\"{name}\" NumberOfComponents=\"{components}\" format=\"{}\">\n          ",
        values.type_name(),
        match enc {
            Encoding::Ascii => "ascii",
            Encoding::Binary => "binary",
        }
    );
    match enc {
        Encoding::Ascii => out.push_str(&values.ascii()),
        Encoding::Binary => {
            let bytes = values.le_bytes();
            let b64 = base64::engine::general_purpose::STANDARD;
            out.push_str(&b64.encode((bytes.len() as u64).to_le_bytes()));
            out.push_str(&b64.encode(&bytes));
        }
    }
    out.push_str("\n        </DataArray>\n");
}

/// Points and cells of an unstructured grid.
struct Mesh {
    points: Vec<f64>,
    connectivity: Vec<i64>,
    offsets: Vec<i64>,
    types: Vec<u8>,
}

/// VTK cell type numbers.
const VTK_VERTEX: u8 = 1;
const VTK_TRIANGLE: u8 = 5;
const VTK_QUAD: u8 = 9;
/// Segments of the plate's and cylinder's circles.
const SEGMENTS: usize = 96;

/// The whole `.vtu` text of `mesh` with the point and cell arrays given.
fn vtu_text(
    mesh: &Mesh,
    point_data: Vec<(&str, usize, Values)>,
    cell_data: Vec<(&str, usize, Values)>,
    enc: Encoding,
) -> String {
    let n_points = mesh.points.len() / 3;
    let n_cells = mesh.types.len();
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <UnstructuredGrid>\n",
    );
    let _ = writeln!(
        s,
        "    <Piece NumberOfPoints=\"{n_points}\" NumberOfCells=\"{n_cells}\">"
    );
    for (tag, arrays) in [("PointData", point_data), ("CellData", cell_data)] {
        let _ = writeln!(s, "      <{tag}>");
        for (name, comps, values) in arrays {
            data_array(&mut s, name, comps, values, enc);
        }
        let _ = writeln!(s, "      </{tag}>");
    }
    s.push_str("      <Points>\n");
    data_array(&mut s, "Points", 3, Values::F64(&mesh.points), enc);
    s.push_str("      </Points>\n      <Cells>\n");
    data_array(
        &mut s,
        "connectivity",
        1,
        Values::I64(&mesh.connectivity),
        enc,
    );
    data_array(&mut s, "offsets", 1, Values::I64(&mesh.offsets), enc);
    data_array(&mut s, "types", 1, Values::U8(&mesh.types), enc);
    s.push_str("      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n");
    s
}

fn flat(v: &[DVec3]) -> Vec<f64> {
    v.iter().flat_map(|p| [p.x, p.y, p.z]).collect()
}

/// Writes `text` to `path` through a temporary sibling and a rename.
fn write_file(path: &Path, text: &str) -> Result<(), VtkError> {
    let tmp = path.with_extension("vtu.tmp");
    std::fs::write(&tmp, text)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| VtkError {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
}

/// Writes the grains of one snapshot as an XML `.vtu` file (one vertex cell per grain).
pub fn write_vtu(path: &Path, s: &Snapshot, enc: Encoding) -> Result<(), VtkError> {
    let n = s.x.len();
    if s.v.len() != n || s.omega.len() != n || s.radius.len() != n || s.id.len() != n {
        return Err(VtkError {
            path: path.to_path_buf(),
            message: "per-grain arrays of different lengths".into(),
        });
    }
    let mesh = Mesh {
        points: flat(s.x),
        connectivity: (0..n as i64).collect(),
        offsets: (1..=n as i64).collect(),
        types: vec![VTK_VERTEX; n],
    };
    let (v, w) = (flat(s.v), flat(s.omega));
    let point_data = vec![
        ("radius", 1, Values::F64(s.radius)),
        ("velocity", 3, Values::F64(&v)),
        ("angular_velocity", 3, Values::F64(&w)),
        ("id", 1, Values::U64(s.id)),
    ];
    write_file(path, &vtu_text(&mesh, point_data, vec![], enc))
}

/// The surface mesh of the active discs and cylinders, and the wall index of every cell.
fn walls_mesh(walls: &[Wall]) -> (Mesh, Vec<i32>) {
    let mut m = Mesh {
        points: Vec::new(),
        connectivity: Vec::new(),
        offsets: Vec::new(),
        types: Vec::new(),
    };
    let mut wall_of_cell = Vec::new();
    let ring = |m: &mut Mesh, cx: f64, cy: f64, r: f64, z: f64| -> i64 {
        let first = (m.points.len() / 3) as i64;
        for k in 0..SEGMENTS {
            let a = std::f64::consts::TAU * k as f64 / SEGMENTS as f64;
            m.points.extend([cx + r * a.cos(), cy + r * a.sin(), z]);
        }
        first
    };
    let cell = |m: &mut Mesh, ids: &[i64], kind: u8| {
        m.connectivity.extend_from_slice(ids);
        m.offsets.push(m.connectivity.len() as i64);
        m.types.push(kind);
    };
    for (w, wall) in walls.iter().enumerate().filter(|(_, w)| w.active) {
        let before = m.types.len();
        match wall.shape {
            WallShape::Disc { center, radius } => {
                let c = (m.points.len() / 3) as i64;
                m.points.extend([center.x, center.y, center.z]);
                let rim = ring(&mut m, center.x, center.y, radius, center.z);
                for k in 0..SEGMENTS as i64 {
                    let next = (k + 1) % SEGMENTS as i64;
                    cell(&mut m, &[c, rim + k, rim + next], VTK_TRIANGLE);
                }
            }
            WallShape::Cylinder {
                center_xy: [cx, cy],
                radius,
                z_min,
                z_max,
            } => {
                let lo = ring(&mut m, cx, cy, radius, z_min);
                let hi = ring(&mut m, cx, cy, radius, z_max);
                for k in 0..SEGMENTS as i64 {
                    let next = (k + 1) % SEGMENTS as i64;
                    cell(&mut m, &[lo + k, lo + next, hi + next, hi + k], VTK_QUAD);
                }
            }
            WallShape::Plane { .. } => {}
        }
        wall_of_cell.resize(m.types.len().max(before), w as i32);
    }
    (m, wall_of_cell)
}

/// Writes the active discs and cylinders of `walls` as surface meshes into an XML `.vtu` file,
/// with the cell array `wall` (the wall's index: 0 the plate, 1 the cylinder in a repose case).
pub fn write_walls_vtu(path: &Path, walls: &[Wall], enc: Encoding) -> Result<(), VtkError> {
    let (mesh, wall) = walls_mesh(walls);
    let cell_data = vec![("wall", 1, Values::I32(&wall))];
    write_file(path, &vtu_text(&mesh, vec![], cell_data, enc))
}

/// A time series of `.vtu` snapshots in one folder, with its `.pvd` index. Serialisable so that a
/// resumed run continues the same series.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct VtkSeries {
    /// File stem, e.g. "heap" gives heap_000000.vtu (grains), heap_walls_000000.vtu (walls) …
    /// and heap.pvd.
    pub stem: String,
    /// (simulated time s, grains file name relative to the folder) of every snapshot so far.
    pub entries: Vec<(f64, String)>,
}

impl VtkSeries {
    /// An empty series named `stem`.
    pub fn new(stem: &str) -> Self {
        VtkSeries {
            stem: stem.into(),
            entries: Vec::new(),
        }
    }

    /// The walls file that goes with the grains file `name` of this series.
    pub fn walls_name(&self, name: &str) -> String {
        let number = name
            .strip_prefix(&format!("{}_", self.stem))
            .unwrap_or(name);
        format!("{}_walls_{number}", self.stem)
    }

    /// Writes snapshot number `entries.len()` at `time` into `dir` (grains and walls, binary)
    /// and rewrites the `.pvd`; returns the grains file.
    pub fn add(&mut self, dir: &Path, time: f64, s: &Snapshot) -> Result<PathBuf, VtkError> {
        std::fs::create_dir_all(dir).map_err(|e| VtkError {
            path: dir.into(),
            message: e.to_string(),
        })?;
        let name = format!("{}_{:06}.vtu", self.stem, self.entries.len());
        let path = dir.join(&name);
        write_vtu(&path, s, Encoding::Binary)?;
        write_walls_vtu(&dir.join(self.walls_name(&name)), s.walls, Encoding::Binary)?;
        self.entries.push((time, name));
        self.write_pvd(dir)?;
        Ok(path)
    }

    /// The `.pvd` collection text: per snapshot, part 0 the grains and part 1 the walls.
    pub fn pvd_text(&self) -> String {
        let mut out = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
        );
        for (t, name) in &self.entries {
            for (part, file) in [(0, name.clone()), (1, self.walls_name(name))] {
                let _ = writeln!(
                    out,
                    "    <DataSet timestep=\"{t:e}\" group=\"\" part=\"{part}\" file=\"{file}\"/>"
                );
            }
        }
        out.push_str("  </Collection>\n</VTKFile>\n");
        out
    }

    /// Path of the `.pvd` index in `dir`.
    pub fn pvd_path(&self, dir: &Path) -> PathBuf {
        dir.join(format!("{}.pvd", self.stem))
    }

    fn write_pvd(&self, dir: &Path) -> Result<(), VtkError> {
        let path = self.pvd_path(dir);
        let tmp = path.with_extension("pvd.tmp");
        std::fs::write(&tmp, self.pvd_text())
            .and_then(|_| std::fs::rename(&tmp, &path))
            .map_err(|e| VtkError {
                path,
                message: e.to_string(),
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn apparatus() -> Vec<Wall> {
        let wall = |shape, active| Wall {
            shape,
            material: 1,
            velocity: DVec3::ZERO,
            active,
        };
        vec![
            wall(
                WallShape::Disc {
                    center: DVec3::ZERO,
                    radius: 0.06,
                },
                true,
            ),
            wall(
                WallShape::Cylinder {
                    center_xy: [0.0, 0.0],
                    radius: 0.05,
                    z_min: 0.02,
                    z_max: 0.12,
                },
                true,
            ),
        ]
    }

    #[test]
    fn binary_arrays_are_a_base64_header_then_the_data() {
        let mut s = String::new();
        data_array(&mut s, "a", 1, Values::F64(&[1.5]), Encoding::Binary);
        let text = s.lines().nth(1).unwrap().trim();
        // 8 header bytes are 12 base64 characters (with padding), on their own
        let b64 = base64::engine::general_purpose::STANDARD;
        assert_eq!(b64.decode(&text[..12]).unwrap(), 8u64.to_le_bytes());
        assert_eq!(b64.decode(&text[12..]).unwrap(), 1.5f64.to_le_bytes());
        let mut s = String::new();
        data_array(&mut s, "a", 1, Values::F64(&[0.1, 2.0]), Encoding::Ascii);
        assert!(s.contains("format=\"ascii\"") && s.contains("0.1 2.0"));
    }

    #[test]
    fn walls_are_a_disc_of_triangles_and_a_tube_of_quads() {
        let walls = apparatus();
        let (m, wall) = walls_mesh(&walls);
        assert_eq!(m.types.len(), 2 * SEGMENTS);
        assert_eq!(wall.iter().filter(|&&w| w == 0).count(), SEGMENTS);
        assert!(m.types[..SEGMENTS].iter().all(|&t| t == VTK_TRIANGLE));
        assert!(m.types[SEGMENTS..].iter().all(|&t| t == VTK_QUAD));
        assert_eq!(*m.offsets.last().unwrap() as usize, m.connectivity.len());
        // the tube spans the cylinder's current z range at its radius
        let zs: Vec<f64> = m
            .points
            .chunks(3)
            .skip(1 + SEGMENTS)
            .map(|p| p[2])
            .collect();
        assert!(zs.iter().all(|&z| z == 0.02 || z == 0.12));
        let p = &m.points[3 * (1 + SEGMENTS)..3 * (2 + SEGMENTS)];
        assert!(((p[0] * p[0] + p[1] * p[1]).sqrt() - 0.05).abs() < 1e-15);
        // a removed cylinder is not drawn
        let mut lifted = walls.clone();
        lifted[1].active = false;
        assert_eq!(walls_mesh(&lifted).0.types.len(), SEGMENTS);
    }

    #[test]
    fn the_series_lists_grains_and_walls_per_snapshot() {
        let dir = tempfile::tempdir().unwrap();
        let x = vec![DVec3::new(0.0, 0.0, 0.01), DVec3::new(0.01, 0.0, 0.02)];
        let v = vec![DVec3::ZERO, DVec3::new(0.0, 0.0, -1.0)];
        let walls = apparatus();
        let snap = Snapshot {
            x: &x,
            v: &v,
            omega: &v,
            radius: &[0.002, 0.003],
            id: &[7, 9],
            walls: &walls,
        };
        let mut series = VtkSeries::new("heap");
        let p = series.add(dir.path(), 0.5, &snap).unwrap();
        series.add(dir.path(), 1.0, &snap).unwrap();
        assert!(p.ends_with("heap_000000.vtu"));
        assert!(dir.path().join("heap_walls_000001.vtu").is_file());
        let pvd = std::fs::read_to_string(series.pvd_path(dir.path())).unwrap();
        assert!(
            pvd.contains("timestep=\"5e-1\" group=\"\" part=\"1\" file=\"heap_walls_000000.vtu\"")
        );
        assert_eq!(pvd.matches("<DataSet").count(), 4);
        let vtu = std::fs::read_to_string(&p).unwrap();
        assert!(vtu.contains("NumberOfPoints=\"2\" NumberOfCells=\"2\""));
        for name in ["radius", "velocity", "angular_velocity", "id"] {
            assert!(vtu.contains(&format!("Name=\"{name}\"")), "{name}");
        }
    }

    #[test]
    fn mismatched_arrays_are_an_error_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.vtu");
        let e = write_vtu(
            &path,
            &Snapshot {
                x: &[DVec3::ZERO],
                v: &[],
                omega: &[],
                radius: &[1.0],
                id: &[1],
                walls: &[],
            },
            Encoding::Binary,
        )
        .unwrap_err();
        assert!(e.to_string().contains("a.vtu"));
    }
}
