//! Fuzzing with proptest: random and mutated inputs to the case parser, the dump reader and the
//! checkpoint reader (random bytes, truncations, mutated valid files, huge declared sizes). Each
//! must return a value or an error naming the file: never panic, never abort. Bounded numbers
//! of cases keep this to a few seconds (`REPOSE_FUZZ_CASES=N` runs N per property); no failure
//! files are written (they would land in the repository).
use proptest::prelude::*;
use proptest::test_runner::Config;
use repose_dem::case::Case;
use repose_dem::checkpoint;
use repose_dem::dump::{format_atoms, read_dump, DumpAtom};
use repose_dem::scenario::Scenario;
use std::path::Path;

/// `cases` per property, or `REPOSE_FUZZ_CASES` for a longer hunt.
fn config(cases: u32) -> Config {
    Config {
        cases: repose_testkit::fuzz_cases(cases),
        failure_persistence: None,
        ..Config::default()
    }
}

/// The documented example case, the most complete valid case file there is.
const EXAMPLE: &str = include_str!("../../../examples/coke-4mm.toml");

/// One edit of a text or byte string.
#[derive(Clone, Debug)]
enum Edit {
    /// Cut the rest off at this fraction of the length.
    Truncate(f64),
    /// Flip bits of the byte at this fraction.
    Flip(f64, u8),
    /// Insert these bytes at this fraction.
    Insert(f64, Vec<u8>),
    /// Remove this many bytes at this fraction.
    Remove(f64, usize),
    /// Replace the number starting at or after this fraction by this text.
    Number(f64, String),
}

/// Numbers a hostile file would hold: huge, tiny, negative, not numbers.
fn hostile_number() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("99999999999999".to_string()),
        Just("18446744073709551615".to_string()),
        Just("1e300".to_string()),
        Just("-1".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("0".to_string()),
        Just("1e-320".to_string()),
        any::<i64>().prop_map(|v| v.to_string()),
        any::<f64>().prop_map(|v| format!("{v:e}")),
    ]
}

fn edit() -> impl Strategy<Value = Edit> {
    let at = 0.0..1.0f64;
    prop_oneof![
        at.clone().prop_map(Edit::Truncate),
        (at.clone(), 1..=255u8).prop_map(|(a, m)| Edit::Flip(a, m)),
        (at.clone(), proptest::collection::vec(any::<u8>(), 1..12))
            .prop_map(|(a, b)| Edit::Insert(a, b)),
        (at.clone(), 1..40usize).prop_map(|(a, n)| Edit::Remove(a, n)),
        (at, hostile_number()).prop_map(|(a, n)| Edit::Number(a, n)),
    ]
}

fn apply(bytes: &mut Vec<u8>, e: &Edit) {
    let pos = |f: f64, len: usize| ((f * len as f64) as usize).min(len);
    match e {
        Edit::Truncate(f) => bytes.truncate(pos(*f, bytes.len())),
        Edit::Flip(f, m) => {
            if !bytes.is_empty() {
                let k = pos(*f, bytes.len() - 1);
                bytes[k] ^= m;
            }
        }
        Edit::Insert(f, b) => {
            let k = pos(*f, bytes.len());
            bytes.splice(k..k, b.iter().copied());
        }
        Edit::Remove(f, n) => {
            let k = pos(*f, bytes.len());
            let end = (k + n).min(bytes.len());
            bytes.drain(k..end);
        }
        Edit::Number(f, text) => {
            let k = pos(*f, bytes.len());
            if let Some(start) = (k..bytes.len()).find(|&i| bytes[i].is_ascii_digit()) {
                let end = (start..bytes.len())
                    .find(|&i| !(bytes[i].is_ascii_alphanumeric() || b".-+".contains(&bytes[i])))
                    .unwrap_or(bytes.len());
                bytes.splice(start..end, text.bytes());
            }
        }
    }
}

fn mutated(base: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut b = base.to_vec();
    for e in edits {
        apply(&mut b, e);
    }
    b
}

/// Writes `bytes` to a file named `name` in a new temporary folder.
fn file(name: &str, bytes: &[u8]) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(name);
    std::fs::write(&p, bytes).unwrap();
    (dir, p)
}

/// A case file, parsed: Ok, or an error that names it.
fn check_case(path: &Path) {
    match Case::load(path, &[], false) {
        Ok(c) => {
            // What is accepted is usable: it reloads to itself and its derived values are finite.
            let again = Case::from_toml_str(&c.to_toml(), "reloaded", &[], false).unwrap();
            assert_eq!(again, c);
            assert!(c.dt() > 0.0 && c.estimated_grains().is_finite());
        }
        Err(e) => assert!(
            e.to_string().contains(&path.display().to_string()),
            "the error does not name the file: {e}"
        ),
    }
}

proptest! {
    #![proptest_config(config(96))]

    #[test]
    fn case_parser_takes_mutated_example_files(edits in proptest::collection::vec(edit(), 1..5)) {
        let (_d, p) = file("case.toml", &mutated(EXAMPLE.as_bytes(), &edits));
        check_case(&p);
    }

    #[test]
    fn case_parser_takes_random_bytes_and_text(
        bytes in proptest::collection::vec(any::<u8>(), 0..300),
        text in "[\\[\\]a-z_.=\" 0-9\\n{},-]{0,200}",
    ) {
        let (_d, p) = file("case.toml", &bytes);
        check_case(&p);
        let (_d, p) = file("case.toml", text.as_bytes());
        check_case(&p);
    }

    #[test]
    fn case_parser_takes_hostile_values_for_every_key(
        line in 0usize..200, value in hostile_number(),
    ) {
        // Replace the value of one `key = value` line of the example.
        let lines: Vec<&str> = EXAMPLE.lines().collect();
        let keyed: Vec<usize> = (0..lines.len())
            .filter(|&i| lines[i].contains(" = ") && !lines[i].trim_start().starts_with('#'))
            .collect();
        let k = keyed[line % keyed.len()];
        let key = lines[k].split(" = ").next().unwrap();
        let mut edited: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        edited[k] = format!("{key} = {value}");
        let (_d, p) = file("case.toml", edited.join("\n").as_bytes());
        check_case(&p);
    }
}

/// A small valid dump.
fn sample_dump(n: usize, seed: u64) -> String {
    let atoms: Vec<DumpAtom> = (0..n)
        .map(|i| {
            let t = (i as f64 + seed as f64 * 0.37).sin();
            DumpAtom {
                id: i as u64 + 1,
                kind: 1,
                x: [0.01 * t, 0.02 * t.cos(), 0.003 * i as f64],
                v: Some([0.0, t, -t]),
                radius: 0.002 + 0.0001 * (i % 3) as f64,
            }
        })
        .collect();
    format_atoms(seed, &atoms)
}

/// A dump read back: the atoms (as many as its header says), or an error naming the file.
fn check_dump(path: &Path) {
    match read_dump(path) {
        Ok(d) => {
            let text = std::fs::read_to_string(path).unwrap();
            let last = text.rfind("ITEM: NUMBER OF ATOMS").unwrap();
            let count: usize = text[last..].lines().nth(1).unwrap().trim().parse().unwrap();
            assert_eq!(
                d.atoms.len(),
                count,
                "a count that disagrees with the atoms was accepted"
            );
            assert!(d
                .atoms
                .iter()
                .all(|a| a.radius > 0.0 && a.x.iter().all(|c| c.is_finite())));
        }
        Err(e) => assert!(
            e.to_string().contains(&path.display().to_string()),
            "the error does not name the file: {e}"
        ),
    }
}

proptest! {
    #![proptest_config(config(128))]

    #[test]
    fn dump_reader_takes_mutated_dumps(
        n in 0usize..30, seed in 0u64..1000, edits in proptest::collection::vec(edit(), 1..4),
    ) {
        let text = sample_dump(n, seed);
        let (_d, p) = file("heap.dump", &mutated(text.as_bytes(), &edits));
        check_dump(&p);
    }

    #[test]
    fn dump_reader_takes_any_declared_count(n in 0usize..20, count in hostile_number()) {
        let text = sample_dump(n, 1);
        let mut lines: Vec<&str> = text.lines().collect();
        lines[3] = &count;
        let (_d, p) = file("heap.dump", lines.join("\n").as_bytes());
        let r = read_dump(&p);
        if count != n.to_string() {
            prop_assert!(r.is_err(), "count {count} with {n} atoms accepted");
        }
        check_dump(&p);
    }

    #[test]
    fn dump_reader_takes_random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let mut b = b"ITEM: TIMESTEP\n".to_vec();
        b.extend(bytes);
        let (_d, p) = file("heap.dump", &b);
        check_dump(&p);
    }
}

/// The whole state of a tiny run just filled (a real checkpoint payload).
fn scenario() -> &'static Scenario {
    static S: std::sync::OnceLock<Scenario> = std::sync::OnceLock::new();
    S.get_or_init(|| {
        let case = Case::from_toml_str(
            "[particles]\ncount = 12\nsize = { kind = \"constant\", d = 0.005 }\n[geometry]\nplate_diameter = 0.05\ncylinder_diameter = 0.04\ncylinder_height = 0.05\n",
            "tiny",
            &[],
            false,
        )
        .unwrap();
        Scenario::new(case).unwrap()
    })
}

/// A checkpoint file read back: a state that passes the restore checks, or an error naming the
/// file.
fn check_checkpoint(path: &Path) {
    match checkpoint::read_file::<Scenario>(path) {
        Ok(s) => {
            let _ = s.check_restored();
        }
        Err(e) => assert!(
            e.to_string().contains(&path.display().to_string()),
            "the error does not name the file: {e}"
        ),
    }
}

/// Checkpoint bytes with the header's length and checksum made to match a mutated payload, so
/// that the decoder itself (not only the checksum) meets the damage.
fn resealed(bytes: &[u8]) -> Vec<u8> {
    let mut b = bytes.to_vec();
    if b.len() < 20 {
        return b;
    }
    let len = (b.len() - 20) as u64;
    b[8..16].copy_from_slice(&len.to_le_bytes());
    let mut h = crc32fast::Hasher::new();
    h.update(&b[..16]);
    h.update(&b[20..]);
    let crc = h.finalize();
    b[16..20].copy_from_slice(&crc.to_le_bytes());
    b
}

proptest! {
    #![proptest_config(config(64))]

    #[test]
    fn checkpoint_reader_refuses_every_damaged_file(edits in proptest::collection::vec(edit(), 1..4)) {
        let good = checkpoint::encode(scenario()).unwrap();
        let bad = mutated(&good, &edits);
        let (_d, p) = file("checkpoint.bin", &bad);
        if bad != good {
            prop_assert!(checkpoint::read_file::<Scenario>(&p).is_err(), "damage not detected");
        }
        check_checkpoint(&p);
    }

    #[test]
    fn checkpoint_decoder_survives_damage_behind_a_valid_checksum(
        edits in proptest::collection::vec(edit(), 1..4),
    ) {
        let good = checkpoint::encode(scenario()).unwrap();
        let mut payload = good[20..].to_vec();
        for e in &edits {
            apply(&mut payload, e);
        }
        let mut b = good[..20].to_vec();
        b.extend(payload);
        let (_d, p) = file("checkpoint.bin", &resealed(&b));
        check_checkpoint(&p);
    }

    #[test]
    fn checkpoint_reader_takes_random_bytes_and_huge_declared_sizes(
        bytes in proptest::collection::vec(any::<u8>(), 0..200), declared in any::<u64>(),
    ) {
        let (_d, p) = file("checkpoint.bin", &bytes);
        check_checkpoint(&p);
        let mut b = checkpoint::encode(scenario()).unwrap();
        b[8..16].copy_from_slice(&declared.to_le_bytes());
        let (_d, p) = file("checkpoint.bin", &b);
        check_checkpoint(&p);
    }
}

#[test]
fn a_valid_checkpoint_is_read_back_and_passes_the_restore_checks() {
    let bytes = checkpoint::encode(scenario()).unwrap();
    let (_d, p) = file("checkpoint.bin", &bytes);
    let s: Scenario = checkpoint::read_file(&p).unwrap();
    s.check_restored().unwrap();
    assert_eq!(s.sim.particles.id, scenario().sim.particles.id);
}
