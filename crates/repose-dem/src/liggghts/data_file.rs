//! A packing as a LIGGGHTS `read_data` file, so that a deck can start from a given bed.
use super::{num, GRAIN_TYPE};
use crate::dump::DumpAtom;
use std::fmt::Write as _;

/// The simulation box: [[xlo, xhi], [ylo, yhi], [zlo, zhi]].
pub type SimBox = [[f64; 2]; 3];

/// A LIGGGHTS `read_data` file (atom_style granular: id type diameter density x y z; velocities
/// when the dump has them, angular velocities zero) for the grains of `atoms`.
pub fn data_file(atoms: &[DumpAtom], density: f64, sim_box: &SimBox, title: &str) -> String {
    let mut s = format!("LIGGGHTS data file written by repose: {title}\n\n");
    let _ = writeln!(s, "{} atoms\n2 atom types\n", atoms.len());
    for (b, ax) in sim_box.iter().zip(["x", "y", "z"]) {
        let _ = writeln!(s, "{} {} {ax}lo {ax}hi", num(b[0]), num(b[1]));
    }
    s.push_str("\nAtoms\n\n");
    for a in atoms {
        let _ = writeln!(
            s,
            "{} {GRAIN_TYPE} {} {} {} {} {}",
            a.id,
            num(2.0 * a.radius),
            num(density),
            num(a.x[0]),
            num(a.x[1]),
            num(a.x[2])
        );
    }
    if atoms.iter().any(|a| a.v.is_some()) {
        s.push_str("\nVelocities\n\n");
        for a in atoms {
            let v = a.v.unwrap_or([0.0; 3]);
            let _ = writeln!(
                s,
                "{} {} {} {} 0 0 0",
                a.id,
                num(v[0]),
                num(v[1]),
                num(v[2])
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::super::tests::case;
    use super::super::{export_deck, ExportOptions, Packing};
    use crate::dump::{DumpAtom, DumpData};

    #[test]
    fn packing_becomes_a_data_file() {
        let c = case("");
        let atoms = vec![
            DumpAtom {
                id: 4,
                kind: 1,
                x: [0.01, -0.02, 0.002],
                v: Some([0.0, 0.0, -0.1]),
                radius: 0.002,
            },
            DumpAtom {
                id: 9,
                kind: 1,
                x: [-0.013, 0.0, 0.006],
                v: None,
                radius: 0.002,
            },
        ];
        let dump = DumpData {
            timestep: 0,
            box_bounds: [[0.0; 2]; 3],
            columns: vec![],
            atoms,
        };
        let opts = ExportOptions {
            discretise: None,
            packing: Some(Packing {
                dump,
                source: "bed.dump".into(),
            }),
        };
        let deck = export_deck(&c, &opts).unwrap();
        let d = deck.file("in.heap").unwrap();
        assert!(d.contains("read_data       packing.data") && !d.contains("insert/pack"));
        let data = deck.file("packing.data").unwrap();
        assert!(data.contains("2 atoms\n2 atom types"));
        assert!(
            data.contains("\n4 1 4e-3 2.12e3 1e-2 -2e-2 2e-3\n"),
            "{data}"
        );
        assert!(
            data.contains("Velocities\n\n4 0e0 0e0 -1e-1 0 0 0\n9 0e0 0e0 0e0 0 0 0\n"),
            "{data}"
        );
    }
}
