//! LAMMPS / LIGGGHTS `dump custom` text files: read any column order, write repose's heaps.
//!
//! Reading takes the LAST snapshot of the file. Coordinates may be given as `x y z`, unwrapped
//! `xu yu zu` or scaled `xs ys zs` (unscaled with the box bounds); sizes as `radius` or `diameter`.
//! Units are taken as they are (repose writes and expects SI, metres).
//! Writing produces `ITEM: ATOMS id type x y z vx vy vz radius` with shortest round-trip floats,
//! so a write followed by a read gives the same values bit for bit.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One atom (grain) of a dump snapshot.
#[derive(Clone, Debug, PartialEq)]
pub struct DumpAtom {
    /// atom id (the `id` column; without one, the atom's 1-based position in the snapshot)
    pub id: u64,
    /// LAMMPS atom type (1-based); repose writes material + 1
    pub kind: u32,
    /// centre, file units (SI for repose)
    pub x: [f64; 3],
    /// velocity when the file has vx vy vz
    pub v: Option<[f64; 3]>,
    /// radius, file units (m for repose); half the `diameter` column when the file has that
    pub radius: f64,
}

/// The last snapshot of a dump file.
#[derive(Clone, Debug, PartialEq)]
pub struct DumpData {
    /// the snapshot's `ITEM: TIMESTEP` (step number)
    pub timestep: u64,
    /// [[xlo, xhi], [ylo, yhi], [zlo, zhi]]
    pub box_bounds: [[f64; 2]; 3],
    /// the column names of the `ITEM: ATOMS` header, in file order
    pub columns: Vec<String>,
    /// the snapshot's atoms, in file order
    pub atoms: Vec<DumpAtom>,
}

/// What went wrong reading or writing a dump; always names the file (and the line when known).
#[derive(thiserror::Error, Debug)]
pub enum DumpError {
    /// The file could not be read or written.
    #[error("{}: {error}", path.display())]
    Io {
        /// The dump file.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// A line that does not parse as a dump (a bad header, a missing column, a bad number).
    #[error("{}: line {line}: {msg}", path.display())]
    Format {
        /// The dump file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        msg: String,
    },
    /// The file as a whole is not usable (not a text file, no snapshot, atoms that cannot be
    /// written).
    #[error("{}: {msg}", path.display())]
    Invalid {
        /// The dump file.
        path: PathBuf,
        /// What is wrong.
        msg: String,
    },
}

/// Where each quantity sits in an atom line.
#[derive(Debug)]
struct ColumnMap {
    id: Option<usize>,
    kind: Option<usize>,
    pos: [usize; 3],
    scaled: bool,
    vel: Option<[usize; 3]>,
    size: usize,
    size_is_diameter: bool,
}

/// Finds the columns repose needs in an `ITEM: ATOMS` header; `Err(message)` when one is missing.
fn map_columns(cols: &[String]) -> Result<ColumnMap, String> {
    let find = |name: &str| cols.iter().position(|c| c == name);
    let triple = |a: &str, b: &str, c: &str| match (find(a), find(b), find(c)) {
        (Some(i), Some(j), Some(k)) => Some([i, j, k]),
        _ => None,
    };
    let (pos, scaled) = if let Some(p) = triple("x", "y", "z") {
        (p, false)
    } else if let Some(p) = triple("xu", "yu", "zu") {
        (p, false)
    } else if let Some(p) = triple("xs", "ys", "zs") {
        (p, true)
    } else if let Some(p) = triple("xsu", "ysu", "zsu") {
        (p, true)
    } else {
        return Err(format!(
            "the ITEM: ATOMS header has no position columns (x y z, xu yu zu or xs ys zs); columns are: {}",
            cols.join(" ")
        ));
    };
    let (size, size_is_diameter) = match (find("radius"), find("diameter")) {
        (Some(i), _) => (i, false),
        (None, Some(i)) => (i, true),
        (None, None) => {
            return Err(format!(
                "the ITEM: ATOMS header has no radius (or diameter) column, so the grains have no size; \
                 write the dump with e.g. `dump d all custom 1000 heap.dump id type x y z vx vy vz radius`; \
                 columns are: {}",
                cols.join(" ")
            ))
        }
    };
    Ok(ColumnMap {
        id: find("id"),
        kind: find("type"),
        pos,
        scaled,
        vel: triple("vx", "vy", "vz"),
        size,
        size_is_diameter,
    })
}

/// Reads the last snapshot of a LAMMPS/LIGGGHTS `dump custom` file (a regular file or a pipe,
/// e.g. `<(zcat heap.dump.gz)`; devices are refused, so `/dev/zero` is an error, not a hang).
pub fn read_dump(path: &Path) -> Result<DumpData, DumpError> {
    let invalid = |msg: String| DumpError::Invalid {
        path: path.to_path_buf(),
        msg,
    };
    let io = |error| DumpError::Io {
        path: path.to_path_buf(),
        error,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if let Some(kind) = not_readable_kind(&meta) {
        return Err(invalid(format!(
            "is {kind}, not a dump file (a LAMMPS `dump custom` text file was expected)"
        )));
    }
    let bytes = read_text_bytes(path).map_err(|e| match e {
        TextRead::Io(error) => io(error),
        TextRead::Binary(msg) => invalid(msg),
    })?;
    let text = String::from_utf8(bytes).map_err(|_| {
        invalid("not a text file (a LAMMPS `dump custom` text file was expected)".into())
    })?;
    parse_dump(&text).map_err(|(line, msg)| match line {
        0 => invalid(msg),
        line => DumpError::Format {
            path: path.to_path_buf(),
            line,
            msg,
        },
    })
}

/// What a path is when it cannot be read as a file: a folder or a device (`None` for regular
/// files and pipes).
pub fn not_readable_kind(meta: &std::fs::Metadata) -> Option<&'static str> {
    use std::os::unix::fs::FileTypeExt;
    let t = meta.file_type();
    if t.is_dir() {
        Some("a folder")
    } else if t.is_char_device() || t.is_block_device() {
        Some("a device")
    } else if t.is_socket() {
        Some("a socket")
    } else {
        None
    }
}

/// Why a text file could not be read.
enum TextRead {
    Io(std::io::Error),
    Binary(String),
}

/// Reads the whole file, refusing it after the first 64 KiB when those are not text (so a
/// binary stream is refused before it is read to the end).
fn read_text_bytes(path: &Path) -> Result<Vec<u8>, TextRead> {
    use std::io::Read;
    let mut f = std::fs::File::open(path).map_err(TextRead::Io)?;
    let mut bytes = Vec::new();
    (&mut f)
        .take(64 * 1024)
        .read_to_end(&mut bytes)
        .map_err(TextRead::Io)?;
    if bytes.starts_with(&[0x1f, 0x8b]) {
        return Err(TextRead::Binary(
            "this is a gzip-compressed dump; decompress it first (gunzip)".into(),
        ));
    }
    if bytes.contains(&0) {
        return Err(TextRead::Binary(
            "not a text file (it holds NUL bytes; a LAMMPS `dump custom` text file was expected)"
                .into(),
        ));
    }
    f.read_to_end(&mut bytes).map_err(TextRead::Io)?;
    Ok(bytes)
}

/// Parses dump text; errors are (1-based line, message), line 0 meaning "the whole file".
pub fn parse_dump(text: &str) -> Result<DumpData, (usize, String)> {
    let lines: Vec<&str> = text.lines().collect();
    let start = lines
        .iter()
        .rposition(|l| l.trim() == "ITEM: TIMESTEP")
        .ok_or((
            0,
            "no `ITEM: TIMESTEP` line: not a LAMMPS dump file".to_string(),
        ))?;
    let mut cur = Cursor {
        lines: &lines,
        i: start + 1,
    };
    let timestep = cur.next_line("the timestep")?;
    let timestep: u64 = timestep.1.trim().parse().map_err(|_| {
        (
            timestep.0,
            format!("timestep `{}` is not a whole number", timestep.1.trim()),
        )
    })?;
    cur.expect_item("ITEM: NUMBER OF ATOMS")?;
    let (n_line, n_text) = cur.next_line("the number of atoms")?;
    let n: usize = n_text.trim().parse().map_err(|_| {
        (
            n_line,
            format!("number of atoms `{}` is not a whole number", n_text.trim()),
        )
    })?;
    let (box_line, box_header) = cur.next_line("ITEM: BOX BOUNDS")?;
    if !box_header.trim_start().starts_with("ITEM: BOX BOUNDS") {
        return Err((
            box_line,
            format!("expected `ITEM: BOX BOUNDS`, found `{}`", box_header.trim()),
        ));
    }
    let triclinic = box_header.contains("xy");
    let mut box_bounds = [[0.0; 2]; 3];
    for b in box_bounds.iter_mut() {
        let (ln, l) = cur.next_line("a box bounds line")?;
        let v = parse_floats(l, ln)?;
        if v.len() < 2 {
            return Err((
                ln,
                format!("box bounds line needs `lo hi`, found `{}`", l.trim()),
            ));
        }
        *b = [v[0], v[1]];
    }
    let (atoms_line, atoms_header) = cur.next_line("ITEM: ATOMS")?;
    let cols: Vec<String> = atoms_header
        .trim()
        .strip_prefix("ITEM: ATOMS")
        .ok_or((
            atoms_line,
            format!(
                "expected `ITEM: ATOMS ...`, found `{}`",
                atoms_header.trim()
            ),
        ))?
        .split_whitespace()
        .map(str::to_string)
        .collect();
    let map = map_columns(&cols).map_err(|m| (atoms_line, m))?;
    if map.scaled && triclinic {
        return Err((
            atoms_line,
            "scaled coordinates (xs ys zs) in a triclinic box are not supported; dump x y z instead".into(),
        ));
    }
    // The count is the file's claim, not a fact: reserve no more than the lines present.
    let mut atoms = Vec::with_capacity(n.min(lines.len() - cur.i));
    for k in 0..n {
        let (ln, l) = cur.next_line("an atom line").map_err(|(ln, _)| {
            (
                ln,
                format!(
                    "the snapshot announces {n} atoms but the file ends after {k} (truncated?)"
                ),
            )
        })?;
        if l.trim().is_empty() && lines[cur.i..].iter().all(|r| r.trim().is_empty()) {
            return Err((
                ln,
                format!(
                    "the snapshot announces {n} atoms but the file ends after {k} (truncated?)"
                ),
            ));
        }
        if l.trim_start().starts_with("ITEM:") {
            return Err((
                ln,
                format!("the snapshot announces {n} atoms but only {k} atom lines follow"),
            ));
        }
        let v = parse_floats(l, ln)?;
        if v.len() != cols.len() {
            return Err((
                ln,
                format!(
                    "{} fields, but the ITEM: ATOMS header has {} columns",
                    v.len(),
                    cols.len()
                ),
            ));
        }
        atoms.push(atom_from_fields(&v, &map, &box_bounds, k).map_err(|m| (ln, m))?);
    }
    if let Some(extra) = (cur.i..lines.len()).find(|&i| !lines[i].trim().is_empty()) {
        let atom_lines = (extra..lines.len())
            .filter(|&i| !lines[i].trim().is_empty())
            .count();
        return Err((
            extra + 1,
            format!(
                "the snapshot announces {n} atoms (line {n_line}) but {} more line(s) follow its {n} atom lines; \
                 the count is wrong or lines were appended, so the heap would be incomplete",
                atom_lines
            ),
        ));
    }
    Ok(DumpData {
        timestep,
        box_bounds,
        columns: cols,
        atoms,
    })
}

/// Builds one atom from the numbers of its line (k: 0-based index in the snapshot, the id when the
/// file has no id column).
fn atom_from_fields(
    v: &[f64],
    map: &ColumnMap,
    bounds: &[[f64; 2]; 3],
    k: usize,
) -> Result<DumpAtom, String> {
    let whole = |i: usize, what: &str| -> Result<u64, String> {
        let x = v[i];
        if x < 0.0 || x.fract() != 0.0 || x > 9.0e15 {
            Err(format!("{what} `{x}` is not a non-negative whole number"))
        } else {
            Ok(x as u64)
        }
    };
    let id = match map.id {
        Some(i) => whole(i, "id")?,
        None => k as u64 + 1,
    };
    let kind = match map.kind {
        Some(i) => u32::try_from(whole(i, "type")?).map_err(|_| "type out of range".to_string())?,
        None => 1,
    };
    let mut x = [v[map.pos[0]], v[map.pos[1]], v[map.pos[2]]];
    if map.scaled {
        for a in 0..3 {
            x[a] = bounds[a][0] + x[a] * (bounds[a][1] - bounds[a][0]);
        }
    }
    let vel = map.vel.map(|c| [v[c[0]], v[c[1]], v[c[2]]]);
    let size = v[map.size];
    let radius = if map.size_is_diameter {
        size / 2.0
    } else {
        size
    };
    if !(radius > 0.0) {
        return Err(format!("atom {id}: radius {radius} is not positive"));
    }
    Ok(DumpAtom {
        id,
        kind,
        x,
        v: vel,
        radius,
    })
}

/// Parses whitespace-separated numbers, refusing non-numbers and NaN/infinity.
fn parse_floats(l: &str, ln: usize) -> Result<Vec<f64>, (usize, String)> {
    l.split_whitespace()
        .map(|t| match t.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            Ok(_) => Err((
                ln,
                format!("`{t}` is not a finite number (NaN or infinity)"),
            )),
            Err(_) => Err((ln, format!("`{t}` is not a number"))),
        })
        .collect()
}

/// Line iterator with 1-based line numbers for error messages.
struct Cursor<'a> {
    lines: &'a [&'a str],
    i: usize,
}

impl<'a> Cursor<'a> {
    fn next_line(&mut self, what: &str) -> Result<(usize, &'a str), (usize, String)> {
        let l = self.lines.get(self.i).ok_or((
            self.i + 1,
            format!("the file ends where {what} was expected (truncated?)"),
        ))?;
        self.i += 1;
        Ok((self.i, l))
    }

    fn expect_item(&mut self, item: &str) -> Result<(), (usize, String)> {
        let (ln, l) = self.next_line(item)?;
        if l.trim() != item {
            return Err((ln, format!("expected `{item}`, found `{}`", l.trim())));
        }
        Ok(())
    }
}

/// Formats one snapshot with columns `id type x y z vx vy vz radius` (atoms sorted by id; atoms
/// without velocity get 0). Box bounds: the atoms' bounding box including their radii.
pub fn format_atoms(timestep: u64, atoms: &[DumpAtom]) -> String {
    let mut sorted: Vec<&DumpAtom> = atoms.iter().collect();
    sorted.sort_by_key(|a| a.id);
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for a in &sorted {
        for k in 0..3 {
            lo[k] = lo[k].min(a.x[k] - a.radius);
            hi[k] = hi[k].max(a.x[k] + a.radius);
        }
    }
    if sorted.is_empty() {
        lo = [0.0; 3];
        hi = [0.0; 3];
    }
    let mut s = String::with_capacity(64 + sorted.len() * 200);
    let _ = write!(
        s,
        "ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ATOMS\n{}\nITEM: BOX BOUNDS ff ff ff\n",
        sorted.len()
    );
    for k in 0..3 {
        let _ = writeln!(s, "{:e} {:e}", lo[k], hi[k]);
    }
    s.push_str("ITEM: ATOMS id type x y z vx vy vz radius\n");
    for a in sorted {
        let v = a.v.unwrap_or([0.0; 3]);
        let _ = writeln!(
            s,
            "{} {} {:e} {:e} {:e} {:e} {:e} {:e} {:e}",
            a.id, a.kind, a.x[0], a.x[1], a.x[2], v[0], v[1], v[2], a.radius
        );
    }
    s
}

/// Writes one snapshot of `atoms` (see [`format_atoms`]) to `path`, replacing it atomically and
/// durably (see [`crate::atomic`]: a failed or interrupted write never destroys an earlier file).
pub fn write_atoms(path: &Path, timestep: u64, atoms: &[DumpAtom]) -> Result<(), DumpError> {
    for a in atoms {
        let finite =
            a.x.iter()
                .chain(a.v.iter().flatten())
                .all(|c| c.is_finite())
                && a.radius.is_finite();
        if !finite || !(a.radius > 0.0) {
            return Err(DumpError::Invalid {
                path: path.to_path_buf(),
                msg: format!(
                    "atom {} has a non-finite position/velocity or a non-positive radius",
                    a.id
                ),
            });
        }
    }
    let text = format_atoms(timestep, atoms);
    crate::atomic::write_atomic(path, text.as_bytes()).map_err(|error| DumpError::Io {
        path: path.to_path_buf(),
        error,
    })
}

/// The atoms of the particles `p` for which `keep(i)` holds (type = material + 1), sorted by
/// id: the one conversion from the engine's particles to dump atoms.
pub fn atoms_of(p: &crate::particles::Particles, keep: impl Fn(usize) -> bool) -> Vec<DumpAtom> {
    let mut atoms: Vec<DumpAtom> = (0..p.id.len())
        .filter(|&i| keep(i))
        .map(|i| DumpAtom {
            id: p.id[i],
            kind: p.material[i] as u32 + 1,
            x: p.x[i].to_array(),
            v: Some(p.v[i].to_array()),
            radius: p.radius[i],
        })
        .collect();
    atoms.sort_by_key(|a| a.id);
    atoms
}

/// Writes the particles for which `keep(i)` holds as one snapshot (see [`write_atoms`]).
pub fn write_dump(
    path: &Path,
    timestep: u64,
    p: &crate::particles::Particles,
    keep: impl Fn(usize) -> bool,
) -> Result<(), DumpError> {
    write_atoms(path, timestep, &atoms_of(p, keep))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn atom(id: u64, x: [f64; 3], r: f64) -> DumpAtom {
        DumpAtom {
            id,
            kind: 1,
            x,
            v: Some([0.1, -0.2, 1e-300]),
            radius: r,
        }
    }

    #[test]
    fn format_then_parse_is_exact() {
        let atoms = vec![
            atom(7, [0.1, 0.2 / 3.0, -1.0e-17], 0.002),
            atom(2, [std::f64::consts::PI, -0.0, 5e-324], 1.0 / 3.0),
        ];
        let d = parse_dump(&format_atoms(42, &atoms)).unwrap();
        assert_eq!(d.timestep, 42);
        assert_eq!(d.atoms.len(), 2);
        assert_eq!(d.atoms[0], atoms[1]); // sorted by id
        assert_eq!(d.atoms[1], atoms[0]);
        for (a, b) in d.atoms.iter().zip([&atoms[1], &atoms[0]]) {
            for k in 0..3 {
                assert_eq!(a.x[k].to_bits(), b.x[k].to_bits());
            }
        }
    }

    #[test]
    fn a_count_that_disagrees_with_the_atom_lines_is_refused() {
        let atoms = vec![atom(1, [0.0; 3], 0.001), atom(2, [0.01, 0.0, 0.0], 0.001)];
        let text = format_atoms(0, &atoms);
        let with = |n: &str| {
            let mut l: Vec<&str> = text.lines().collect();
            l[3] = n;
            l.join("\n") + "\n\n"
        };
        let (line, msg) = parse_dump(&with("1")).unwrap_err();
        assert_eq!(line, 11);
        assert!(
            msg.contains("announces 1 atoms (line 4) but 1 more line(s)"),
            "{msg}"
        );
        let (line, msg) = parse_dump(&with("3")).unwrap_err();
        assert_eq!(line, 12);
        assert!(
            msg.contains("announces 3 atoms but the file ends after 2"),
            "{msg}"
        );
        // A header count far beyond the file is refused, not allocated.
        let (_, msg) = parse_dump(&with(&usize::MAX.to_string())).unwrap_err();
        assert!(msg.contains("the file ends after 2"), "{msg}");
        // Trailing blank lines are fine.
        assert_eq!(parse_dump(&with("2")).unwrap().atoms.len(), 2);
    }

    #[test]
    fn devices_and_binary_streams_are_refused_unread() {
        let e = read_dump(Path::new("/dev/zero")).unwrap_err().to_string();
        assert!(e.contains("/dev/zero: is a device"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bin.dump");
        std::fs::write(&p, [b'I', 0, 1, 2]).unwrap();
        let e = read_dump(&p).unwrap_err().to_string();
        assert!(e.contains("bin.dump: not a text file"), "{e}");
    }

    #[test]
    fn missing_radius_is_explained() {
        let t = "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\nITEM: ATOMS id type x y z\n1 1 0 0 0\n";
        let (line, msg) = parse_dump(t).unwrap_err();
        assert_eq!(line, 9);
        assert!(msg.contains("no radius"), "{msg}");
        assert!(msg.contains("custom"), "{msg}");
    }
}
