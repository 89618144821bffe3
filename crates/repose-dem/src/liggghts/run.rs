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

/// The file the screen output of a deck run goes to, in the deck folder.
pub const SCREEN_FILE: &str = "liggghts.out";

/// The command that runs `in.heap` in `dir` with `np` MPI ranks (`mpirun -np N liggghts -in
/// in.heap -log log.liggghts`; plain `liggghts` for np = 1), stdin closed. The caller chooses
/// where its output goes and how it is waited for; [`check_run`] then reads the outcome.
pub fn deck_command(dir: &Path, np: usize) -> std::process::Command {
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
    cmd
}

/// The error of a LIGGGHTS that could not be started.
fn not_started(dir: &Path, e: std::io::Error) -> ExportError {
    ExportError::Run {
        dir: dir.to_path_buf(),
        message: format!(
            "cannot start LIGGGHTS ({e}); install it with `apt-get install -y liggghts openmpi-bin`"
        ),
    }
}

/// Runs `in.heap` in `dir` with `np` MPI ranks ([`deck_command`]), writes its output to
/// `dir/liggghts.out` and returns the parsed log.
pub fn run_deck(dir: &Path, np: usize) -> Result<LogSummary, ExportError> {
    let out = deck_command(dir, np)
        .output()
        .map_err(|e| not_started(dir, e))?;
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    let path = dir.join(SCREEN_FILE);
    std::fs::write(&path, &text).map_err(|source| ExportError::Io { path, source })?;
    check_run(dir, &text, out.status)
}

/// The outcome of a deck run in `dir` from its screen output and exit status: the parsed log, or
/// an error with the last lines when LIGGGHTS failed (a non-zero exit or an `ERROR` line).
pub fn check_run(
    dir: &Path,
    text: &str,
    status: std::process::ExitStatus,
) -> Result<LogSummary, ExportError> {
    let failed = !status.success() || text.lines().any(|l| l.starts_with("ERROR"));
    if failed {
        let tail: Vec<&str> = text.lines().rev().take(15).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        return Err(ExportError::Run {
            dir: dir.to_path_buf(),
            message: format!("exit status {status}; last lines:\n{}", tail.join("\n")),
        });
    }
    Ok(parse_log(text))
}
