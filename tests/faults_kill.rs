//! A run killed with SIGKILL at any moment resumes to the very heap of an uninterrupted run
//! (heap.dump byte for byte) and leaves an intact folder: killed right after it locked its
//! folder, after checkpoints and snapshots, while the final results are written, at every step
//! of their publishing over an earlier run (`--overwrite`, including halfway through each folder
//! swap), and at seeded random times.
//!
//! The named moments are the crash points of `src/run_dir/crash_point.rs`, listed by an
//! uninterrupted run (REPOSE_CRASH_LOG); each killed run is resumed with `--resume`, or started
//! again when it was killed before it wrote anything (as `repose sweep` does).
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

mod common;
mod fault_kit;
use fault_kit::*;

/// The crash points an uninterrupted run passes, in order.
fn crash_points(args: &[&str], log: &Path) -> Vec<String> {
    let o = repose(args).env("REPOSE_CRASH_LOG", log).output().unwrap();
    assert_exit(&o, 0);
    std::fs::read_to_string(log)
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect()
}

/// How one run is interrupted.
#[derive(Clone, Debug)]
enum Kill {
    /// At a named crash point.
    At(String),
    /// After this long.
    After(Duration),
}

/// Runs `args` until killed as `kill` says; returns whether it was killed (a timed kill may come
/// after the end).
fn run_killed(args: &[&str], kill: &Kill) -> bool {
    let mut cmd = repose(args);
    cmd.stdout(Stdio::null()).stderr(Stdio::null());
    match kill {
        Kill::At(label) => {
            let status = cmd.env("REPOSE_CRASH_AT", label).status().unwrap();
            use std::os::unix::process::ExitStatusExt;
            assert_eq!(status.signal(), Some(libc::SIGKILL), "{label}: not killed");
            true
        }
        Kill::After(t) => {
            let mut child = cmd.spawn().unwrap();
            let start = Instant::now();
            while start.elapsed() < *t {
                if child.try_wait().unwrap().is_some() {
                    return false;
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            child.kill().unwrap();
            !child.wait().unwrap().success()
        }
    }
}

/// Brings a killed run to its end as a user would: `--resume`, or the first command again when
/// the run was killed before it had written anything to resume.
fn recover(first: &[&str], out: &Path) {
    let o = run(&["simulate", "--resume", s(out), "--threads", "1"]);
    let nothing = ["no interrupted run to resume", "no such run folder"];
    if o.status.code() == Some(2) && nothing.iter().any(|n| stderr(&o).contains(n)) {
        assert_exit(&run(first), 0);
    } else if o.status.code() == Some(2) && stderr(&o).contains("this run is complete") {
        // A timed kill that came after the last file was in place: nothing is left to do (the
        // caller checks the folder and the heap).
    } else {
        assert_exit(&o, 0);
    }
}

/// Every `step`-th element of `v`.
fn every<T: Clone>(v: &[T], step: usize) -> Vec<T> {
    v.iter().step_by(step).cloned().collect()
}

#[test]
fn a_run_killed_at_any_moment_resumes_to_the_same_heap_and_an_intact_folder() {
    let (dir, case) = tiny();
    let d = |n: &str| dir.path().join(n);
    // The uninterrupted run, and the points it passes.
    let reference = d("reference");
    let started = Instant::now();
    let fresh_points = crash_points(
        &[
            "simulate",
            "--config",
            s(&case),
            "--out",
            s(&reference),
            "--threads",
            "1",
        ],
        &d("fresh.log"),
    );
    let run_time = started.elapsed();
    // An earlier run of another case, to be overwritten: its publishing has one step more.
    let earlier = d("earlier");
    let other = ["--set", "numerics.seed=2"];
    let mut args = vec!["simulate", "--config", s(&case), "--out", s(&earlier)];
    args.extend(other);
    assert_exit(&run(&args), 0);
    let probe = d("probe");
    copy_dir(&earlier, &probe);
    let overwrite_points = crash_points(
        &[
            "simulate",
            "--config",
            s(&case),
            "--overwrite",
            "--out",
            s(&probe),
            "--threads",
            "1",
        ],
        &d("overwrite.log"),
    );
    assert!(heap(&probe) == heap(&reference));

    let named = |points: &[String], prefix: &str| -> Vec<String> {
        points
            .iter()
            .filter(|p| p.starts_with(prefix))
            .cloned()
            .collect()
    };
    // (kill, overwrite an earlier run?)
    let mut plan: Vec<(Kill, bool)> = Vec::new();
    for p in named(&fresh_points, "locked#")
        .into_iter()
        .chain(every(&named(&fresh_points, "checkpoint#"), 4))
        .chain(every(&named(&fresh_points, "snapshot#"), 4))
        .chain(named(&fresh_points, "finish#"))
    {
        plan.push((Kill::At(p), false));
    }
    for p in named(&overwrite_points, "publish#")
        .into_iter()
        .chain(named(&overwrite_points, "swap#"))
    {
        plan.push((Kill::At(p), true));
    }
    // Seeded random moments over the whole run (a linear congruential generator).
    let mut x: u64 = 0x2545_f491_4f6c_dd1d;
    for _ in 0..5 {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let f = (x >> 11) as f64 / (1u64 << 53) as f64;
        plan.push((Kill::After(run_time.mul_f64(0.05 + 0.9 * f)), false));
    }
    assert!(
        plan.len() >= 20,
        "only {} kill points: {plan:?}",
        plan.len()
    );
    assert!(
        named(&overwrite_points, "publish#").len() >= 10,
        "{overwrite_points:?}"
    );

    let reference_heap = heap(&reference);
    let reference_case = std::fs::read(reference.join("case.toml")).unwrap();
    let next = std::sync::Mutex::new(plan.iter().enumerate());
    let killed = std::sync::atomic::AtomicUsize::new(0);
    std::thread::scope(|scope| {
        for _ in 0..2 {
            scope.spawn(|| loop {
                let Some((k, (kill, overwrite))) = next.lock().unwrap().next() else {
                    break;
                };
                let out: PathBuf = d(&format!("k{k:02}"));
                if *overwrite {
                    copy_dir(&earlier, &out);
                }
                let mut first = vec!["simulate", "--config", s(&case), "--out", s(&out)];
                if *overwrite {
                    first.push("--overwrite");
                }
                first.extend(["--threads", "1"]);
                if run_killed(&first, kill) {
                    killed.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                    recover(&first, &out);
                }
                assert!(
                    heap(&out) == reference_heap,
                    "{kill:?}: the resumed heap differs"
                );
                assert_eq!(
                    std::fs::read(out.join("case.toml")).unwrap(),
                    reference_case,
                    "{kill:?}"
                );
                assert_intact(&out);
            });
        }
    });
    let killed = killed.into_inner();
    assert!(killed >= 20, "only {killed} runs were killed");
    eprintln!(
        "{killed} of {} runs killed and resumed ({} crash points, {} random moments)",
        plan.len(),
        plan.len() - 5,
        5
    );
}

/// SIGTERM, SIGINT or SIGHUP (a cluster's time limit, Ctrl-C, a closed terminal) stops a run
/// at the end of its current chunk with a fresh checkpoint: nothing computed before the signal
/// is lost, the exit status says which signal, and `--resume` ends on the very heap of an
/// uninterrupted run.
#[test]
fn a_run_stopped_by_a_signal_checkpoints_and_resumes_to_the_same_heap() {
    let (dir, case) = tiny();
    let d = |n: &str| dir.path().join(n);
    let reference = d("reference");
    let base = ["simulate", "--config", s(&case), "--threads", "1"];
    let mut args = base.to_vec();
    args.extend(["--out", s(&reference)]);
    assert_exit(&run(&args), 0);
    for (name, signal) in [
        ("term", libc::SIGTERM),
        ("int", libc::SIGINT),
        ("hup", libc::SIGHUP),
    ] {
        let out = d(name);
        let log = d(&format!("{name}.log"));
        let mut args = base.to_vec();
        args.extend(["--out", s(&out)]);
        let child = repose(&args)
            .env("REPOSE_CRASH_LOG", &log)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // The second periodic checkpoint: well into the run, long before its end.
        let passed = |label: &str| {
            std::fs::read_to_string(&log)
                .unwrap_or_default()
                .lines()
                .any(|l| l == label)
        };
        assert!(wait_for(Duration::from_secs(120), || passed(
            "checkpoint#3"
        )));
        let at_signal = std::fs::read_to_string(&log).unwrap().lines().count();
        // SAFETY: kill(2) to our own child.
        unsafe {
            libc::kill(child.id() as libc::pid_t, signal);
        }
        let o = child.wait_with_output().unwrap();
        assert_exit(&o, 128 + signal);
        let err = stderr(&o);
        assert!(
            err.contains("checkpoint saved") && err.contains("--resume"),
            "{name}: {err}"
        );
        // One more checkpoint than at the signal, none of the results.
        let after = std::fs::read_to_string(&log).unwrap();
        assert!(
            after
                .lines()
                .skip(at_signal)
                .any(|l| l.starts_with("checkpoint#")),
            "{name}: no checkpoint after the signal: {after}"
        );
        assert!(!out.join("run.json").exists());
        let o = run(&["simulate", "--resume", s(&out), "--threads", "2"]);
        assert_exit(&o, 0);
        assert!(
            heap(&out) == heap(&reference),
            "{name}: the resumed heap differs"
        );
        assert_intact(&out);
    }
}
