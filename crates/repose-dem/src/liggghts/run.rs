//! Running a deck folder with LIGGGHTS (`mpirun -np N liggghts -in in.heap`).
use super::log::{parse_log, LogSummary};
use super::ExportError;
use std::path::Path;

/// Whether a `liggghts` executable is on PATH.
pub fn liggghts_available() -> bool {
    std::process::Command::new("liggghts")
        .args(["-log", "none", "-h"])
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok()
}

/// Runs `in.heap` in `dir` with `np` MPI ranks (`mpirun -np N liggghts -in in.heap`; plain
/// `liggghts` for np = 1), writes its output to `dir/liggghts.out` and returns the parsed log.
pub fn run_deck(dir: &Path, np: usize) -> Result<LogSummary, ExportError> {
    let mut cmd = if np <= 1 {
        std::process::Command::new("liggghts")
    } else {
        let mut c = std::process::Command::new("mpirun");
        c.args([
            "--allow-run-as-root",
            "--oversubscribe",
            "-np",
            &np.to_string(),
            "liggghts",
        ]);
        c
    };
    cmd.args(["-in", "in.heap", "-log", "log.liggghts"])
        .current_dir(dir)
        .stdin(std::process::Stdio::null());
    let out = cmd.output().map_err(|e| ExportError::Run {
        dir: dir.to_path_buf(),
        message: format!("cannot start LIGGGHTS ({e}); install it with `apt-get install -y liggghts openmpi-bin`"),
    })?;
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    let path = dir.join("liggghts.out");
    std::fs::write(&path, &text).map_err(|source| ExportError::Io { path, source })?;
    let failed = !out.status.success() || text.lines().any(|l| l.starts_with("ERROR"));
    if failed {
        let tail: Vec<&str> = text.lines().rev().take(15).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        return Err(ExportError::Run {
            dir: dir.to_path_buf(),
            message: format!(
                "exit status {}; last lines:\n{}",
                out.status,
                tail.join("\n")
            ),
        });
    }
    Ok(parse_log(&text))
}
