//! Test helpers shared by the workspace's test suites.
//!
//! Tests that need a program the project did not make (LIGGGHTS, `mpirun`, POV-Ray, Chromium) or
//! data outside the repository (the shared lab photos) call [`require_program`] or
//! [`require_path`] first. Where the program is there, the test runs. Where it is missing:
//!
//! - with `REPOSE_REQUIRE_EXTERNAL=1` (CI sets it) the test **fails**, naming what is missing;
//! - otherwise the test returns early and a `SKIPPED` line is written straight to the process's
//!   standard error. The test harness only captures `print!`/`eprint!` output, so the line is
//!   shown even though the test counts as passed: a local run without the peers says what it
//!   did not check.
//!
//! [`silhouette`] computes the exact silhouette area of a set of spheres, independently of the
//! renderer, for the expected triangle angle of a simulated heap.
#![warn(missing_docs)]

pub mod silhouette;

use std::io::Write;
use std::path::{Path, PathBuf};

/// The environment variable that turns a missing external requirement into a failure.
pub const REQUIRE_ENV: &str = "REPOSE_REQUIRE_EXTERNAL";

/// Whether missing external programs and data must fail the tests (CI).
pub fn required() -> bool {
    matches!(
        std::env::var(REQUIRE_ENV).as_deref(),
        Ok("1") | Ok("true") | Ok("yes")
    )
}

/// The full path of `program` on `PATH`, if it is there and executable.
pub fn find_program(program: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(program))
        .find(|p| is_executable(p))
}

fn is_executable(p: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(p)
        .map(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        .unwrap_or(false)
}

/// Decides whether a test that needs `what` can run: `true` if `available`; otherwise panics
/// when [`required`], or writes a visible `SKIPPED` line naming `test`, `what` and `hint` and
/// returns `false`.
pub fn require(available: bool, test: &str, what: &str, hint: &str) -> bool {
    if available {
        return true;
    }
    if required() {
        panic!("{test}: {what} is missing and {REQUIRE_ENV}=1 requires it ({hint})");
    }
    // Direct write: not captured by the test harness, so the skip is seen.
    let _ = writeln!(
        std::io::stderr(),
        "SKIPPED {test}: {what} is missing ({hint}); set {REQUIRE_ENV}=1 to make this a failure"
    );
    false
}

/// The number of cases per fuzz property: `default`, or `REPOSE_FUZZ_CASES` for a longer hunt.
pub fn fuzz_cases(default: u32) -> u32 {
    std::env::var("REPOSE_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Writes `line` straight to the process's standard error, so that it is shown even for a
/// passing test (the harness captures only `print!`/`eprint!`): for what a test did and did not
/// check on this machine, e.g. which SIMD kernels the CPU let it compare.
pub fn note(line: &str) {
    let _ = writeln!(std::io::stderr(), "{line}");
}

/// `true` if every program in `programs` is on `PATH`; see [`require`] for what happens if not.
/// `hint` says how to install them (e.g. `apt-get install -y liggghts openmpi-bin`).
pub fn require_program(test: &str, programs: &[&str], hint: &str) -> bool {
    let missing: Vec<&str> = programs
        .iter()
        .copied()
        .filter(|p| find_program(p).is_none())
        .collect();
    let what = format!("program {} (not on PATH)", missing.join(", "));
    require(missing.is_empty(), test, &what, hint)
}

/// The first of `candidates` that exists; if none does, see [`require`] (`None` = skip).
pub fn require_path(test: &str, candidates: &[PathBuf], hint: &str) -> Option<PathBuf> {
    let found = candidates.iter().find(|p| p.exists()).cloned();
    let list: Vec<String> = candidates.iter().map(|p| p.display().to_string()).collect();
    let what = format!("data at {}", list.join(" or "));
    require(found.is_some(), test, &what, hint).then(|| found.unwrap())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_a_program_that_exists_and_not_one_that_does_not() {
        assert!(find_program("sh").is_some());
        assert!(find_program("no-such-program-repose-xyz").is_none());
    }

    #[test]
    fn a_missing_requirement_skips_or_fails_by_the_environment() {
        // Both branches in one test: the environment is process-wide.
        let r = std::panic::catch_unwind(|| require(false, "t", "thing", "hint"));
        if required() {
            assert!(r.is_err(), "must fail when required");
        } else {
            assert_eq!(r.ok(), Some(false));
        }
        assert!(require(true, "t", "thing", "hint"));
    }
}

/// The spheres (centre, radius) of the last snapshot of a LAMMPS/LIGGGHTS `dump custom` file with
/// columns `x y z radius` (any order, any others), read without repose's own dump reader; a
/// name ending in `.gz` is decompressed first.
pub fn dump_spheres(path: &Path) -> Vec<([f64; 3], f64)> {
    let read = || -> std::io::Result<String> {
        if path.extension().is_some_and(|e| e == "gz") {
            use std::io::Read;
            let mut text = String::new();
            flate2::read::GzDecoder::new(std::fs::File::open(path)?).read_to_string(&mut text)?;
            Ok(text)
        } else {
            std::fs::read_to_string(path)
        }
    };
    let text = read().unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let start = text
        .rfind("ITEM: TIMESTEP")
        .unwrap_or_else(|| panic!("{}: not a dump", path.display()));
    let mut lines = text[start..].lines();
    let mut cols: Vec<&str> = vec![];
    for l in lines.by_ref() {
        if let Some(c) = l.strip_prefix("ITEM: ATOMS") {
            cols = c.split_whitespace().collect();
            break;
        }
    }
    let col = |name: &str| {
        cols.iter()
            .position(|c| *c == name)
            .unwrap_or_else(|| panic!("{}: no column {name}", path.display()))
    };
    let (ix, iy, iz, ir) = (col("x"), col("y"), col("z"), col("radius"));
    lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let w: Vec<f64> = l
                .split_whitespace()
                .map(|x| x.parse().unwrap_or(f64::NAN))
                .collect();
            ([w[ix], w[iy], w[iz]], w[ir])
        })
        .collect()
}
