//! LAMMPS/LIGGGHTS dump reading and writing (the import of LIGGGHTS results).
use repose_dem::dump::{read_dump, write_atoms, DumpAtom, DumpError};
use std::path::Path;

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn header(n: usize, cols: &str) -> String {
    format!(
        "ITEM: TIMESTEP\n500\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS ff ff ff\n-0.1 0.1\n-0.2 0.2\n0 0.4\nITEM: ATOMS {cols}\n"
    )
}

/// Pseudo-random but reproducible atoms with awkward values.
fn atoms(n: usize) -> Vec<DumpAtom> {
    let mut s = 0x9e3779b97f4a7c15u64;
    let mut next = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    (0..n)
        .map(|i| DumpAtom {
            id: (n - i) as u64 * 3,
            kind: 1 + (i % 3) as u32,
            x: [next() * 0.12, next() / 7.0, next().abs() * 1e-3],
            v: Some([next() * 1e-9, next(), -next()]),
            radius: 0.001 + next().abs() * 0.006,
        })
        .collect()
}

#[test]
fn write_then_read_is_bit_identical_and_sorted() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("heap.dump");
    let a = atoms(500);
    write_atoms(&p, 123456, &a).unwrap();
    let d = read_dump(&p).unwrap();
    assert_eq!(d.timestep, 123456);
    assert_eq!(
        d.columns,
        ["id", "type", "x", "y", "z", "vx", "vy", "vz", "radius"]
    );
    let mut want = a.clone();
    want.sort_by_key(|x| x.id);
    assert_eq!(d.atoms.len(), want.len());
    for (got, w) in d.atoms.iter().zip(&want) {
        assert_eq!(got.id, w.id);
        assert_eq!(got.kind, w.kind);
        assert_eq!(got.radius.to_bits(), w.radius.to_bits());
        for k in 0..3 {
            assert_eq!(got.x[k].to_bits(), w.x[k].to_bits());
            assert_eq!(got.v.unwrap()[k].to_bits(), w.v.unwrap()[k].to_bits());
        }
    }
    // the box encloses every grain
    for g in &d.atoms {
        for k in 0..3 {
            assert!(
                d.box_bounds[k][0] <= g.x[k] - g.radius && g.x[k] + g.radius <= d.box_bounds[k][1]
            );
        }
    }
}

#[test]
fn column_order_does_not_matter() {
    let dir = tempfile::tempdir().unwrap();
    let a =
        header(2, "id type x y z radius") + "1 1 0.01 0.02 0.03 0.002\n2 2 -0.01 0.0 0.05 0.0015\n";
    let b = header(2, "radius z c_force[1] type y x id")
        + "0.002 0.03 17.5 1 0.02 0.01 1\n0.0015 0.05 -3 2 0.0 -0.01 2\n";
    let da = read_dump(&write(dir.path(), "a.dump", &a)).unwrap();
    let db = read_dump(&write(dir.path(), "b.dump", &b)).unwrap();
    assert_eq!(da.atoms, db.atoms);
    assert_eq!(da.atoms[1].x, [-0.01, 0.0, 0.05]);
    assert_eq!(da.atoms[1].kind, 2);
    assert_eq!(da.atoms[0].v, None);
}

#[test]
fn scaled_coordinates_are_unscaled_with_the_box() {
    let dir = tempfile::tempdir().unwrap();
    // box x: -0.1..0.1, y: -0.2..0.2, z: 0..0.4
    let t = header(1, "id type xs ys zs radius") + "5 1 0.75 0.25 0.5 0.002\n";
    let d = read_dump(&write(dir.path(), "s.dump", &t)).unwrap();
    let x = d.atoms[0].x;
    assert!(
        (x[0] - 0.05).abs() < 1e-15 && (x[1] + 0.1).abs() < 1e-15 && (x[2] - 0.2).abs() < 1e-15,
        "{x:?}"
    );
    let t = header(1, "id xu yu zu radius") + "5 0.3 0.1 0.2 0.002\n";
    let d = read_dump(&write(dir.path(), "u.dump", &t)).unwrap();
    assert_eq!(d.atoms[0].x, [0.3, 0.1, 0.2]);
    assert_eq!(d.atoms[0].kind, 1);
}

#[test]
fn diameter_column_is_halved() {
    let dir = tempfile::tempdir().unwrap();
    let t = header(1, "id type x y z diameter") + "1 1 0 0 0.01 0.004\n";
    let d = read_dump(&write(dir.path(), "d.dump", &t)).unwrap();
    assert_eq!(d.atoms[0].radius, 0.002);
}

#[test]
fn the_last_of_several_snapshots_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let first = header(2, "id type x y z radius") + "1 1 0 0 0.5 0.002\n2 1 0 0 0.6 0.002\n";
    let last =
        header(1, "id type x y z radius").replace("\n500\n", "\n900\n") + "1 1 0 0 0.002 0.002\n";
    let d = read_dump(&write(dir.path(), "m.dump", &(first + &last))).unwrap();
    assert_eq!(d.timestep, 900);
    assert_eq!(d.atoms.len(), 1);
    assert_eq!(d.atoms[0].x[2], 0.002);
}

fn err_text(dir: &Path, name: &str, text: &str) -> String {
    let p = write(dir, name, text);
    let e: DumpError = read_dump(&p).unwrap_err();
    let s = e.to_string();
    assert!(s.contains(name), "error must name the file: {s}");
    s
}

#[test]
fn bad_files_give_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = err_text(
        d,
        "norad.dump",
        &(header(1, "id type x y z vx vy vz") + "1 1 0 0 0 0 0 0\n"),
    );
    assert!(
        s.contains("line 9") && s.contains("no radius") && s.contains("custom"),
        "{s}"
    );
    let s = err_text(
        d,
        "fields.dump",
        &(header(1, "id type x y z radius") + "1 1 0 0 0\n"),
    );
    assert!(
        s.contains("line 10") && s.contains("5 fields") && s.contains("6 columns"),
        "{s}"
    );
    let s = err_text(
        d,
        "nonnum.dump",
        &(header(1, "id type x y z radius") + "1 1 0 abc 0 0.001\n"),
    );
    assert!(
        s.contains("line 10") && s.contains("`abc` is not a number"),
        "{s}"
    );
    let s = err_text(
        d,
        "nan.dump",
        &(header(1, "id type x y z radius") + "1 1 0 0 nan 0.001\n"),
    );
    assert!(s.contains("line 10") && s.contains("NaN"), "{s}");
    let s = err_text(
        d,
        "short.dump",
        &(header(3, "id type x y z radius") + "1 1 0 0 0 0.001\n"),
    );
    assert!(s.contains("3 atoms") && s.contains("truncated"), "{s}");
    let s = err_text(
        d,
        "nopos.dump",
        &(header(1, "id type radius") + "1 1 0.001\n"),
    );
    assert!(s.contains("no position columns"), "{s}");
    let s = err_text(
        d,
        "zero.dump",
        &(header(1, "id type x y z radius") + "1 1 0 0 0 0\n"),
    );
    assert!(s.contains("not positive"), "{s}");
    let s = err_text(d, "notdump.txt", "hello\nworld\n");
    assert!(s.contains("not a LAMMPS dump"), "{s}");
    let e = read_dump(&d.join("missing.dump")).unwrap_err().to_string();
    assert!(e.contains("missing.dump"), "{e}");
}

#[test]
fn a_failed_write_keeps_the_earlier_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("heap.dump");
    write_atoms(&p, 1, &atoms(3)).unwrap();
    let before = std::fs::read(&p).unwrap();
    let mut bad = atoms(3);
    bad[1].x[0] = f64::NAN;
    assert!(write_atoms(&p, 2, &bad).is_err());
    assert_eq!(std::fs::read(&p).unwrap(), before);
}

#[test]
fn particles_are_written_with_type_material_plus_one() {
    use glam::DVec3;
    use repose_dem::particles::Particles;
    let mut p = Particles::default();
    p.push(
        9,
        0,
        0.002,
        2120.0,
        DVec3::new(0.01, 0.0, 0.002),
        DVec3::new(0.0, 0.0, -0.1),
        DVec3::ZERO,
    );
    p.push(
        4,
        1,
        0.0015,
        2120.0,
        DVec3::new(-1.0 / 3.0, 0.1, 0.0015),
        DVec3::ZERO,
        DVec3::ZERO,
    );
    p.push(
        5,
        0,
        0.002,
        2120.0,
        DVec3::new(0.0, 0.0, -0.2),
        DVec3::ZERO,
        DVec3::ZERO,
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("heap.dump");
    repose_dem::dump::write_dump(&path, 77, &p, |i| p.x[i].z > -0.05).unwrap();
    let d = read_dump(&path).unwrap();
    assert_eq!(d.atoms.len(), 2);
    assert_eq!((d.atoms[0].id, d.atoms[0].kind), (4, 2));
    assert_eq!(d.atoms[0].x[0].to_bits(), (-1.0f64 / 3.0).to_bits());
    assert_eq!(
        (d.atoms[1].id, d.atoms[1].kind, d.atoms[1].v),
        (9, 1, Some([0.0, 0.0, -0.1]))
    );
}
