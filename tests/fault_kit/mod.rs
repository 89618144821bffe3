//! Helpers of the fault tests: running repose, holding a run folder's lock from the test,
//! telling whether a process is alive, and checking that a run folder is intact.
#![allow(dead_code)]
use assert_cmd::cargo::cargo_bin;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

/// `repose` with `args`. `REPOSE_BIN` names another build to test (e.g. an older one, to see
/// these tests fail on the faults they reproduce).
pub fn repose(args: &[&str]) -> Command {
    let bin = std::env::var_os("REPOSE_BIN").map_or_else(|| cargo_bin("repose"), PathBuf::from);
    let mut c = Command::new(bin);
    c.args(args);
    c
}

/// Runs `repose args` to the end.
pub fn run(args: &[&str]) -> Output {
    repose(args).output().unwrap()
}

pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts that the process ended by itself (no panic, no abort) with `code`.
pub fn assert_exit(o: &Output, code: i32) {
    let err = stderr(o);
    assert!(
        !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
        "a panic: {err}"
    );
    assert_eq!(o.status.code(), Some(code), "{}: {err}", o.status);
}

/// This machine's host name, as repose records it in a lock file.
pub fn host() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .unwrap()
        .trim()
        .to_string()
}

/// Takes the lock of run folder `dir` as a repose process would, recording this test process
/// as the holder; the lock lasts as long as the returned file is open.
pub fn hold_lock(dir: &Path) -> std::fs::File {
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join(".lock");
    std::fs::write(
        &path,
        format!(
            "pid = {}\nhost = {}\nstarted_unix = 0\ncommand = the fault test\n",
            std::process::id(),
            host()
        ),
    )
    .unwrap();
    let f = std::fs::File::open(&path).unwrap();
    f.try_lock().unwrap();
    f
}

/// The PID recorded in a run folder's lock file, if there is one.
pub fn lock_pid(dir: &Path) -> Option<u32> {
    let text = std::fs::read_to_string(dir.join(".lock")).ok()?;
    text.lines()
        .find_map(|l| l.strip_prefix("pid = "))
        .and_then(|p| p.trim().parse().ok())
}

/// Whether process `pid` runs (a zombie does not).
pub fn alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Err(_) => false,
        Ok(stat) => {
            let state = stat.rsplit(')').next().unwrap_or("").trim_start();
            !state.starts_with('Z') && !state.starts_with('X')
        }
    }
}

/// Polls `cond` every 20 ms until it holds or `limit` passes; returns whether it held.
pub fn wait_for(limit: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let start = Instant::now();
    while start.elapsed() < limit {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    cond()
}

/// The names in a folder, sorted.
pub fn names(dir: &Path) -> Vec<String> {
    let mut n: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    n.sort();
    n
}

/// Asserts that `run` holds a complete run and nothing else: every result (the settled bed
/// included), no work folder, no temporary or half-swapped file, no lock.
pub fn assert_intact(run: &Path) {
    let with_vtk = run.join("vtk").exists();
    let mut expected = vec![
        "angle_history.png",
        "case.toml",
        "checkpoint.bin",
        "heap.dump",
        "measurement.json",
        "overlays",
        "run.json",
        "views",
    ];
    if with_vtk {
        expected.push("vtk");
    }
    // the settled bed, or the copy of the bed a --from-packing run started from
    expected.push(if run.join("packing.dump").exists() {
        "packing.dump"
    } else {
        "settled.dump"
    });
    expected.sort();
    assert_eq!(names(run), expected, "{}", run.display());
    let views: Vec<String> = names(&run.join("views"));
    assert_eq!(views.len(), 8, "{views:?}");
    assert!(views.iter().all(|v| v.ends_with(".png")), "{views:?}");
    if with_vtk {
        let pvd = std::fs::read_to_string(run.join("vtk/heap.pvd")).unwrap();
        let vtus = names(&run.join("vtk"))
            .iter()
            .filter(|n| n.ends_with(".vtu"))
            .count();
        assert_eq!(pvd.matches("<DataSet").count(), vtus);
    }
    serde_json::from_str::<serde_json::Value>(
        &std::fs::read_to_string(run.join("run.json")).unwrap(),
    )
    .expect("run.json is JSON");
}

/// A PNG that is only a header declaring `w` × `h` 8-bit grey pixels (and almost no data).
pub fn png_header(w: u32, h: u32) -> Vec<u8> {
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 0, 0, 0, 0]);
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    png.extend_from_slice(&13u32.to_be_bytes());
    png.extend_from_slice(&ihdr);
    png.extend_from_slice(&crc32(&ihdr).to_be_bytes());
    // A first data chunk (an empty zlib stream), where decoders stop reading the header.
    let idat = b"IDAT\x78\x9c\x03\x00\x00\x00\x00\x01";
    png.extend_from_slice(&8u32.to_be_bytes());
    png.extend_from_slice(idat);
    png.extend_from_slice(&crc32(idat).to_be_bytes());
    png.extend_from_slice(&0u32.to_be_bytes());
    png.extend_from_slice(b"IEND");
    png.extend_from_slice(&crc32(b"IEND").to_be_bytes());
    png
}

/// CRC-32 (IEEE) as PNG chunks use it.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// Copies a finished run's heap.dump bytes.
pub fn heap(run: &Path) -> Vec<u8> {
    std::fs::read(run.join("heap.dump")).unwrap()
}

/// A temporary folder and the tiny case in it.
pub fn tiny() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let case = crate::common::tiny_case(dir.path(), 0.1, 0.1);
    (dir, case)
}

/// Copies a folder tree.
pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let dst = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &dst);
        } else {
            std::fs::copy(e.path(), dst).unwrap();
        }
    }
}
