//! ParaView output: one `.vtu` (unstructured grid of vertex cells) per snapshot, with point
//! arrays `radius` (m), `velocity` (m/s) and `id`, and a `.pvd` collection indexing the series
//! by simulated time. Open the `.pvd` in ParaView and use the Point Gaussian representation
//! with `radius` as scale array.
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataArray, DataSet, ElementType, IOBuffer,
    UnstructuredGridPiece, Version, VertexNumbers, Vtk,
};

/// A failure writing ParaView output, naming the file.
#[derive(thiserror::Error, Debug)]
#[error("{path}: cannot write ParaView output: {message}")]
pub struct VtkError {
    /// The file being written.
    pub path: PathBuf,
    /// What went wrong.
    pub message: String,
}

/// The per-grain data of one snapshot.
pub struct Snapshot<'a> {
    /// Centres, m.
    pub x: &'a [DVec3],
    /// Velocities, m/s.
    pub v: &'a [DVec3],
    /// Radii, m.
    pub radius: &'a [f64],
    /// Particle ids.
    pub id: &'a [u64],
}

/// Writes one snapshot as an XML `.vtu` file (written to a temporary name, then renamed).
pub fn write_vtu(path: &Path, s: &Snapshot) -> Result<(), VtkError> {
    let err = |message: String| VtkError {
        path: path.to_path_buf(),
        message,
    };
    let n = s.x.len();
    if s.v.len() != n || s.radius.len() != n || s.id.len() != n {
        return Err(err("arrays of different lengths".into()));
    }
    let points: Vec<f64> = s.x.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    let vel: Vec<f64> = s.v.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    let piece = UnstructuredGridPiece {
        points: IOBuffer::F64(points),
        cells: Cells {
            cell_verts: VertexNumbers::XML {
                connectivity: (0..n as u64).collect(),
                offsets: (1..=n as u64).collect(),
            },
            types: vec![CellType::Vertex; n],
        },
        data: Attributes {
            point: vec![
                Attribute::DataArray(DataArray {
                    name: "radius".into(),
                    elem: ElementType::Scalars {
                        num_comp: 1,
                        lookup_table: None,
                    },
                    data: IOBuffer::F64(s.radius.to_vec()),
                }),
                Attribute::DataArray(DataArray {
                    name: "velocity".into(),
                    elem: ElementType::Vectors,
                    data: IOBuffer::F64(vel),
                }),
                Attribute::DataArray(DataArray {
                    name: "id".into(),
                    elem: ElementType::Scalars {
                        num_comp: 1,
                        lookup_table: None,
                    },
                    data: IOBuffer::U64(s.id.to_vec()),
                }),
            ],
            cell: vec![],
        },
    };
    let vtk = Vtk {
        version: Version::new((1, 0)),
        title: "repose heap".into(),
        byte_order: ByteOrder::LittleEndian,
        data: DataSet::inline(piece),
        file_path: None,
    };
    let tmp = path.with_extension("tmp.vtu");
    vtk.export(&tmp).map_err(|e| err(e.to_string()))?;
    std::fs::rename(&tmp, path).map_err(|e| err(e.to_string()))
}

/// A time series of `.vtu` snapshots in one folder, with its `.pvd` index. Serialisable so that a
/// resumed run continues the same series.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
pub struct VtkSeries {
    /// File stem, e.g. "heap" gives heap_000000.vtu … and heap.pvd.
    pub stem: String,
    /// (simulated time s, file name relative to the folder) of every snapshot so far.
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

    /// Writes snapshot number `entries.len()` at `time` into `dir` and rewrites the `.pvd`.
    pub fn add(&mut self, dir: &Path, time: f64, s: &Snapshot) -> Result<PathBuf, VtkError> {
        std::fs::create_dir_all(dir).map_err(|e| VtkError {
            path: dir.into(),
            message: e.to_string(),
        })?;
        let name = format!("{}_{:06}.vtu", self.stem, self.entries.len());
        let path = dir.join(&name);
        write_vtu(&path, s)?;
        self.entries.push((time, name));
        self.write_pvd(dir)?;
        Ok(path)
    }

    /// The `.pvd` collection text.
    pub fn pvd_text(&self) -> String {
        let mut out = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
        );
        for (t, name) in &self.entries {
            out.push_str(&format!(
                "    <DataSet timestep=\"{t:e}\" group=\"\" part=\"0\" file=\"{name}\"/>\n"
            ));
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

    #[test]
    fn vtu_reads_back_with_points_and_arrays() {
        let dir = tempfile::tempdir().unwrap();
        let x = vec![DVec3::new(0.0, 0.0, 0.01), DVec3::new(0.01, 0.0, 0.02)];
        let v = vec![DVec3::ZERO, DVec3::new(0.0, 0.0, -1.0)];
        let r = vec![0.002, 0.003];
        let id = vec![7u64, 9];
        let mut series = VtkSeries::new("heap");
        let p = series
            .add(
                dir.path(),
                0.5,
                &Snapshot {
                    x: &x,
                    v: &v,
                    radius: &r,
                    id: &id,
                },
            )
            .unwrap();
        assert!(p.ends_with("heap_000000.vtu"));
        let vtk = vtkio::Vtk::import(&p).unwrap();
        let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
            panic!("not a grid")
        };
        let vtkio::model::Piece::Inline(piece) = &pieces[0] else {
            panic!("not inline")
        };
        assert_eq!(piece.num_points(), 2);
        let names: Vec<&str> = piece.data.point.iter().map(|a| a.name()).collect();
        assert_eq!(names, ["radius", "velocity", "id"]);
        let pvd = std::fs::read_to_string(series.pvd_path(dir.path())).unwrap();
        assert!(pvd.contains("file=\"heap_000000.vtu\"") && pvd.contains("timestep=\"5e-1\""));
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
                radius: &[1.0],
                id: &[1],
            },
        )
        .unwrap_err();
        assert!(e.to_string().contains("a.vtu"));
    }
}
