//! Faults a hostile but realistic user meets, one test (or more) per item of the fault list:
//! an interrupted final move, concurrent writers and killed sweeps, huge dump headers, damaged
//! checkpoints, closed pipes, silently wrong results and unclear messages. Every run is the
//! tiny case of tests/common (about a second).
use repose_dem::dump::{format_atoms, DumpAtom};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

mod common;
mod fault_kit;
use fault_kit::*;

/// A cone of 5 mm grains in rings on the 120 mm plate as a dump (about 40° flanks): a heap that
/// renders and measures like a simulated one, made in no time.
/// The rows of `repose measure`'s table, one per view (the notes under it may name views too).
fn view_rows(table: &str) -> usize {
    table
        .lines()
        .filter(|l| {
            l.split_whitespace()
                .nth(1)
                .is_some_and(|w| w.contains("view_0"))
        })
        .count()
}

fn cone_dump(dir: &Path) -> PathBuf {
    let (r, radius, height): (f64, f64, f64) = (0.0025, 0.045, 0.038);
    let mut atoms = Vec::new();
    let mut z = r;
    while z < height {
        let rim = radius * (1.0 - z / height);
        let rings = (rim / (2.0 * r)).floor() as usize;
        for k in 0..=rings {
            let rho = k as f64 * 2.0 * r;
            let n = ((std::f64::consts::TAU * rho / (2.0 * r)).floor() as usize).max(1);
            for j in 0..n {
                let a = std::f64::consts::TAU * j as f64 / n as f64 + 0.3 * z / r;
                atoms.push(DumpAtom {
                    id: atoms.len() as u64 + 1,
                    kind: 1,
                    x: [rho * a.cos(), rho * a.sin(), z],
                    v: None,
                    radius: r,
                });
            }
        }
        z += 2.0 * r;
    }
    let p = dir.join("cone.dump");
    std::fs::write(&p, format_atoms(0, &atoms)).unwrap();
    p
}

/// The atom count of a dump (line 4).
fn atom_count(dump: &Path) -> usize {
    let text = std::fs::read_to_string(dump).unwrap();
    text.lines().nth(3).unwrap().parse().unwrap()
}

/// The dump text with its atom count (line 4) replaced.
fn with_count(dump: &Path, count: &str, name: &str) -> PathBuf {
    let text = std::fs::read_to_string(dump).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines[3] = count;
    let p = dump.with_file_name(name);
    std::fs::write(&p, lines.join("\n") + "\n").unwrap();
    p
}

// 1. Killed (here: failed) while the finished results are moved into place, then resumed:
// every file is there, and they are the new run's.
#[test]
fn an_interrupted_final_move_resumes_with_every_file_present() {
    let (dir, case) = tiny();
    let (r, fresh) = (dir.path().join("r"), dir.path().join("fresh"));
    assert_exit(&run(&["simulate", "--config", s(&case), "--out", s(&r)]), 0);
    // run.json cannot be replaced (a folder stands in its place), so the publishing fails.
    std::fs::remove_file(r.join("run.json")).unwrap();
    std::fs::create_dir_all(r.join("run.json/blocked")).unwrap();
    let set = ["--set", "friction.mu_s=0.3"];
    let mut args = vec![
        "simulate",
        "--config",
        s(&case),
        "--overwrite",
        "--out",
        s(&r),
    ];
    args.extend(set);
    let o = run(&args);
    assert_exit(&o, 2);
    assert!(stderr(&o).contains("run.json"), "{}", stderr(&o));
    std::fs::remove_dir_all(r.join("run.json")).unwrap();
    let o = run(&["simulate", "--resume", s(&r)]);
    assert_exit(&o, 0);
    assert_intact(&r);
    assert!(std::fs::read_to_string(r.join("case.toml"))
        .unwrap()
        .contains("mu_s = 0.3"));
    let mut args = vec!["simulate", "--config", s(&case), "--out", s(&fresh)];
    args.extend(set);
    assert_exit(&run(&args), 0);
    assert!(
        heap(&r) == heap(&fresh),
        "the resumed heap is not the new run's"
    );
    assert_eq!(
        std::fs::read(r.join("case.toml")).unwrap(),
        std::fs::read(fresh.join("case.toml")).unwrap()
    );
}

// 2. A run folder is written by one process at a time.
#[test]
fn a_locked_run_folder_is_refused_naming_the_holder_and_a_stale_lock_taken_over() {
    let (dir, case) = tiny();
    let mix = dir.path().join("mix");
    let lock = hold_lock(&mix);
    for extra in [None, Some("--overwrite")] {
        let mut args = vec!["simulate", "--config", s(&case), "--out", s(&mix)];
        args.extend(extra);
        let o = run(&args);
        assert_exit(&o, 2);
        let e = stderr(&o);
        assert!(
            e.contains("mix: the run folder is in use")
                && e.contains(&format!("PID {}", std::process::id()))
                && e.contains("the fault test"),
            "{e}"
        );
    }
    assert_eq!(
        names(&mix),
        [".lock"],
        "a refused run wrote into the folder"
    );
    drop(lock);
    // A lock file left by a process that is gone is taken over, with a note.
    let mut gone = Command::new("true").spawn().unwrap();
    gone.wait().unwrap();
    std::fs::write(
        mix.join(".lock"),
        format!(
            "pid = {}\nhost = {}\nstarted_unix = 0\ncommand = repose simulate\n",
            gone.id(),
            host()
        ),
    )
    .unwrap();
    let o = run(&["simulate", "--config", s(&case), "--out", s(&mix)]);
    assert_exit(&o, 0);
    assert!(
        stderr(&o).contains(&format!("taking over the lock left by PID {}", gone.id())),
        "{}",
        stderr(&o)
    );
    assert_intact(&mix);
}

#[test]
fn a_second_simulate_into_a_running_folder_is_refused_and_the_first_is_unharmed() {
    let (dir, case) = tiny();
    let mix = dir.path().join("mix");
    // The first run holds the folder for about two simulated seconds (no early rest).
    let mut first = repose(&[
        "simulate",
        "--config",
        s(&case),
        "--set",
        "rest.ke=1e-30",
        "--out",
        s(&mix),
    ])
    .stdout(Stdio::null())
    .stderr(Stdio::null())
    .spawn()
    .unwrap();
    assert!(wait_for(Duration::from_secs(60), || lock_pid(&mix)
        == Some(first.id())));
    let o = run(&[
        "simulate",
        "--config",
        s(&case),
        "--overwrite",
        "--out",
        s(&mix),
    ]);
    let still_running = first.try_wait().unwrap().is_none();
    assert!(still_running, "the first run ended too soon for this test");
    assert_exit(&o, 2);
    assert!(
        stderr(&o).contains(&format!("in use: PID {}", first.id())),
        "{}",
        stderr(&o)
    );
    assert!(first.wait().unwrap().success());
    assert_intact(&mix);
}

/// Point folders of a sweep, in grid order.
fn point_dirs(sweep: &Path) -> Vec<PathBuf> {
    let points = sweep.join("points");
    if !points.is_dir() {
        return Vec::new();
    }
    names(&points)
        .into_iter()
        .filter(|n| !n.ends_with(".log"))
        .map(|n| points.join(n))
        .collect()
}

// 2. A killed sweep stops its children, and a rerun continues the sweep.
#[test]
fn a_killed_or_stopped_sweep_stops_its_children_and_a_rerun_completes() {
    let (dir, case) = tiny();
    for (signal, name) in [(libc::SIGKILL, "kill"), (libc::SIGTERM, "term")] {
        let out = dir.path().join(name);
        let args = [
            "sweep",
            "--config",
            s(&case),
            "--grid",
            "mu_s=0.4,0.6",
            "--jobs",
            "2",
            "--out",
            s(&out),
        ];
        let sweep = repose(&args)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let running = || -> Vec<u32> {
            point_dirs(&out)
                .iter()
                .filter_map(|d| lock_pid(d))
                .filter(|&p| alive(p))
                .collect()
        };
        assert!(
            wait_for(Duration::from_secs(60), || running().len() == 2),
            "the points did not start"
        );
        let children = running();
        // SAFETY: a signal to the sweep this test started.
        unsafe { libc::kill(sweep.id() as i32, signal) };
        let o = sweep.wait_with_output().unwrap();
        if signal == libc::SIGTERM {
            assert_eq!(o.status.code(), Some(128 + libc::SIGTERM), "{}", stderr(&o));
            assert!(stderr(&o).contains("stopped by SIGTERM"), "{}", stderr(&o));
        }
        assert!(
            wait_for(Duration::from_secs(20), || children
                .iter()
                .all(|&p| !alive(p))),
            "children of the stopped sweep still run: {children:?}"
        );
        let o = run(&args);
        assert_exit(&o, 0);
        assert!(
            stderr(&o).contains("2 of 2 point(s) finished"),
            "{}",
            stderr(&o)
        );
        for d in point_dirs(&out) {
            assert_intact(&d);
        }
    }
}

// 2. A rerun never resumes a point that a live process is running.
#[test]
fn a_sweep_leaves_alone_a_point_another_process_is_running() {
    let (dir, case) = tiny();
    let out = dir.path().join("sweep");
    let point = out.join("points/p0000_mu_s=0.5");
    let _lock = hold_lock(&point);
    let o = run(&[
        "sweep",
        "--config",
        s(&case),
        "--grid",
        "mu_s=0.5",
        "--out",
        s(&out),
    ]);
    assert_exit(&o, 1);
    let e = stderr(&o);
    assert!(
        e.contains("BUSY") && e.contains(&format!("being run by PID {}", std::process::id())),
        "{e}"
    );
    assert_eq!(names(&point), [".lock"]);
    assert!(!out.join("points/p0000_mu_s=0.5.log").exists());
}

// 3. A huge atom count in a dump header: an error naming file and line in every command.
#[test]
fn huge_atom_counts_in_a_dump_header_are_errors_naming_file_and_line() {
    let (dir, case) = tiny();
    let cone = cone_dump(dir.path());
    let n = atom_count(&cone);
    for count in ["99999999999999", "18446744073709551615"] {
        let bad = with_count(&cone, count, "x.dump");
        let deck = dir.path().join("deck");
        let views = dir.path().join("views");
        for args in [
            vec!["measure", s(&bad)],
            vec!["render", s(&bad), "--out", s(&views)],
            vec!["compare", s(&bad), s(&cone)],
            vec![
                "export-liggghts",
                "--config",
                s(&case),
                "--from-packing",
                s(&bad),
                "--out",
                s(&deck),
            ],
        ] {
            let o = run(&args);
            assert_exit(&o, 2);
            let e = stderr(&o);
            assert!(
                e.contains("x.dump: ")
                    && e.contains(&format!(
                        "line {}: the snapshot announces {count} atoms but the file ends after {n}",
                        10 + n
                    )),
                "{args:?}: {e}"
            );
        }
    }
}

// 4. A damaged checkpoint is refused; the previous one is used, to the same heap.
#[test]
fn a_damaged_checkpoint_is_refused_and_the_previous_one_used() {
    let (dir, case) = tiny();
    let reference = dir.path().join("ref");
    assert_exit(
        &run(&["simulate", "--config", s(&case), "--out", s(&reference)]),
        0,
    );
    type Damage = fn(&mut Vec<u8>);
    let zero_tail: Damage = |b| {
        let n = b.len();
        b[n.saturating_sub(4096)..].fill(0)
    };
    let flip_one: Damage = |b| {
        let k = b.len() / 2;
        b[k] ^= 0x01
    };
    for (name, damage, both) in [
        ("zeroed", zero_tail, false),
        ("flipped", flip_one, false),
        ("both", flip_one, true),
    ] {
        let out = dir.path().join(name);
        let o = repose(&["simulate", "--config", s(&case), "--out", s(&out)])
            .env("REPOSE_CRASH_AT", "checkpoint#4")
            .output()
            .unwrap();
        assert_eq!(o.status.code(), None, "not killed: {}", stderr(&o));
        let work = out.join(".partial");
        let mut files = vec![work.join("checkpoint.bin")];
        if both {
            files.push(work.join("checkpoint.prev.bin"));
        }
        for f in files {
            let mut bytes = std::fs::read(&f).unwrap();
            damage(&mut bytes);
            std::fs::write(&f, bytes).unwrap();
        }
        let o = run(&["simulate", "--resume", s(&out)]);
        let e = stderr(&o);
        if both {
            assert_exit(&o, 2);
            assert!(
                e.contains("checkpoint.bin: not a usable repose checkpoint")
                    && e.contains("checksum")
                    && e.contains("checkpoint.prev.bin"),
                "{e}"
            );
        } else {
            assert_exit(&o, 0);
            assert!(
                e.contains("warning: ") && e.contains("using the previous checkpoint"),
                "{e}"
            );
            assert!(heap(&out) == heap(&reference), "{name}: another heap");
            assert_intact(&out);
        }
    }
}

/// Runs `repose args` with its stdout closed before it writes (as `| head -0` would).
fn with_closed_stdout(args: &[&str]) -> std::process::Output {
    let mut child = repose(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    child.wait_with_output().unwrap()
}

// 5. Every command ends quietly when its reader goes away.
#[test]
fn every_command_ends_quietly_when_stdout_is_closed() {
    let (dir, case) = tiny();
    let d = |n: &str| dir.path().join(n);
    let r = d("r");
    let sim = with_closed_stdout(&["simulate", "--config", s(&case), "--out", s(&r)]);
    // A finished one-point sweep (the real run above) and a table to calibrate on.
    let sweep = d("sweep");
    std::fs::create_dir_all(sweep.join("points")).unwrap();
    copy_dir(&r, &sweep.join("points/p0000_mu_s=0.6"));
    let table = d("table");
    write_table(&table);
    let (views, deck) = (d("views"), d("deck"));
    let outputs = [
        sim,
        with_closed_stdout(&["render", s(&r), "--out", s(&views)]),
        with_closed_stdout(&["measure", s(&views)]),
        with_closed_stdout(&["compare", s(&views), s(&r)]),
        with_closed_stdout(&["export-liggghts", "--config", s(&case), "--out", s(&deck)]),
        with_closed_stdout(&[
            "sweep",
            "--config",
            s(&case),
            "--grid",
            "mu_s=0.6",
            "--out",
            s(&sweep),
        ]),
        with_closed_stdout(&["calibrate", "--sweep", s(&table), "--target", "32"]),
        with_closed_stdout(&[
            "calibrate",
            "--sweep",
            s(&table),
            "--target",
            "32",
            "--json",
        ]),
    ];
    for (k, o) in outputs.iter().enumerate() {
        let e = stderr(o);
        assert!(
            !e.contains("Broken pipe") && !e.contains("panicked"),
            "command {k}: {e}"
        );
        assert_eq!(o.status.code(), Some(0), "command {k}: {e}");
    }
}

/// A sweep.csv of a 3 × 3 grid whose angles rise with both parameters (20° to 40°).
fn write_table(dir: &Path) {
    use repose::grid::{parse_axis, points, write_csv, Row};
    let axes = [
        parse_axis("mu_s=0.2,0.4,0.6").unwrap(),
        parse_axis("mu_r=0.1,0.2,0.3").unwrap(),
    ];
    let rows: Vec<Row> = points(&axes)
        .into_iter()
        .map(|p| {
            let a = 10.0 + 25.0 * p.values[0] + 50.0 * p.values[1];
            Row {
                index: p.index,
                angles: repose_vision::ByMethod::from_fn(|m| {
                    if m == repose_vision::Method::Regression {
                        (a, 0.5)
                    } else {
                        (a + 2.0, 0.5)
                    }
                }),
                values: p.values,
                height_mm: 30.0,
                particles_on_plate: 1000,
                wall_s: 10.0,
                silhouette: None,
            }
        })
        .collect();
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("sweep.csv"), write_csv(&axes, &rows)).unwrap();
}

// 6. A dump whose atom count disagrees with its lines is refused, both ways.
#[test]
fn a_dump_count_that_disagrees_with_its_lines_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let cone = cone_dump(dir.path());
    let n = atom_count(&cone);
    let fewer = with_count(&cone, &(n - 7).to_string(), "fewer.dump");
    let o = run(&["measure", s(&fewer)]);
    assert_exit(&o, 2);
    let e = stderr(&o);
    assert!(
        e.contains("fewer.dump: cannot render the dump: ")
            && e.contains(&format!(
                "line {}: the snapshot announces {} atoms (line 4) but 7 more line(s) follow",
                10 + n - 7,
                n - 7
            )),
        "{e}"
    );
    let more = with_count(&cone, &(n + 1).to_string(), "more.dump");
    let o = run(&["measure", s(&more)]);
    assert_exit(&o, 2);
    assert!(
        stderr(&o).contains(&format!(
            "announces {} atoms but the file ends after {n}",
            n + 1
        )),
        "{}",
        stderr(&o)
    );
    // The true count is read: every view is rendered and measured (the terraced cone hides its
    // plate top from 6 of the 8 views, which take the other views' plate).
    let o = run(&["measure", s(&cone)]);
    assert_ne!(o.status.code(), Some(2), "{}", stderr(&o));
    let table = String::from_utf8_lossy(&o.stdout);
    assert_eq!(view_rows(&table), 8, "{table}");
    assert!(!table.contains("not measured"), "{table}");
}

// 6. Without sweep.toml, a sweep of another case does not take the old points for its own.
#[test]
fn a_sweep_of_another_case_never_takes_old_points() {
    let (dir, case) = tiny();
    let out = dir.path().join("sweep");
    let args = [
        "sweep",
        "--config",
        s(&case),
        "--grid",
        "mu_s=0.5",
        "--out",
        s(&out),
    ];
    assert_exit(&run(&args), 0);
    let table = std::fs::read(out.join("sweep.csv")).unwrap();
    std::fs::remove_file(out.join("sweep.toml")).unwrap();
    let mut other = args.to_vec();
    other.extend(["--set", "friction.mu_r=0.1"]);
    let o = run(&other);
    assert_exit(&o, 2);
    assert!(
        stderr(&o).contains(
            "has no sweep.toml, and 1 of its points were run with a case other than this sweep's"
        ),
        "{}",
        stderr(&o)
    );
    assert!(!out.join("sweep.toml").exists());
    assert_eq!(std::fs::read(out.join("sweep.csv")).unwrap(), table);
    // The same sweep again takes its points back and describes itself again.
    let o = run(&args);
    assert_exit(&o, 0);
    assert!(
        stderr(&o).contains("skipped (finished earlier)"),
        "{}",
        stderr(&o)
    );
    assert!(out.join("sweep.toml").exists());
    // A point folder holding a run of another case (copied in) is refused, not measured.
    let point = out.join("points/p0000_mu_s=0.5");
    let text = std::fs::read_to_string(point.join("case.toml")).unwrap();
    std::fs::write(
        point.join("case.toml"),
        text.replace("mu_r = 0.3", "mu_r = 0.2"),
    )
    .unwrap();
    let o = run(&args);
    assert_exit(&o, 1);
    assert!(
        stderr(&o).contains("holds a run of a different case"),
        "{}",
        stderr(&o)
    );
}

// 7. Messages that say what is wrong, as a user would want them.
#[test]
fn messages_say_what_is_wrong() {
    // the table's rows, one per view (the notes under it may name views too)
    let view_rows = |table: &str| {
        table
            .lines()
            .filter(|l| {
                l.split_whitespace()
                    .nth(1)
                    .is_some_and(|w| w.starts_with("view_0"))
            })
            .count()
    };
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n);
    let cone = cone_dump(dir.path());
    let photos = d("photos");
    assert_exit(&run(&["render", s(&cone), "--out", s(&photos)]), 0);
    let err = |args: &[&str], code: i32| {
        let o = run(args);
        assert_exit(&o, code);
        stderr(&o)
    };
    // A negative number reaches the option's own check, not clap's advice to write `-- -5`.
    let e = err(&["measure", "--plate-diameter-mm", "-5", s(&photos)], 2);
    assert!(
        e.contains("'-5' is not a number greater than 0") && !e.contains("-- -5"),
        "{e}"
    );
    // A garbage .dump is reported as a dump.
    std::fs::write(d("g.dump"), "garbage\n").unwrap();
    let e = err(&["measure", s(&d("g.dump"))], 2);
    assert!(
        e.contains("g.dump: cannot render the dump: no `ITEM: TIMESTEP` line")
            && !e.contains("decode"),
        "{e}"
    );
    // compare on an empty folder says so.
    std::fs::create_dir(d("empty")).unwrap();
    let e = err(&["compare", s(&d("empty")), s(&photos)], 2);
    assert!(e.contains("empty: no images in this folder"), "{e}");
    // A header declaring a huge image says the image is too large.
    std::fs::write(d("huge.png"), png_header(100_000, 100_000)).unwrap();
    let e = err(&["measure", s(&d("huge.png"))], 2);
    assert!(
        e.contains("huge.png") && e.contains("too large") && e.contains("100000 × 100000 px"),
        "{e}"
    );
    // A device is not a missing file (and is not read forever).
    let e = err(&["render", "/dev/zero", "--out", s(&d("v"))], 2);
    assert!(e.contains("/dev/zero: is a device"), "{e}");
    // Messages are not doubled.
    let e = err(
        &[
            "simulate",
            "--config",
            s(&d("none.toml")),
            "--out",
            s(&d("x")),
        ],
        2,
    );
    assert_eq!(e.matches("(os error 2)").count(), 1, "{e}");
    let bad = d("norad.dump");
    let text = std::fs::read_to_string(&cone).unwrap();
    let last = text.lines().last().unwrap();
    let negative: Vec<&str> = last.split(' ').collect();
    let broken = format!("{} -0.001", negative[..8].join(" "));
    std::fs::write(&bad, text.replace(last, &broken)).unwrap();
    let e = err(&["measure", s(&bad)], 2);
    let shown = bad.display().to_string();
    assert!(
        e.contains(&format!("{shown}: cannot render the dump: line"))
            && !e.contains(&format!("{shown}: {shown}")),
        "{e}"
    );
    // A run folder is measured by its views, not by the other pictures in it.
    let runf = d("run");
    std::fs::create_dir(&runf).unwrap();
    copy_dir(&photos, &runf.join("views"));
    std::fs::copy(photos.join("view_00.png"), runf.join("angle_history.png")).unwrap();
    std::fs::write(runf.join("run.json"), "{}").unwrap();
    let o = run(&["measure", s(&runf)]);
    let table = String::from_utf8_lossy(&o.stdout);
    // one row per view (the notes under the table may name views too)
    let rows = table
        .lines()
        .filter(|l| {
            l.split_whitespace()
                .nth(1)
                .is_some_and(|w| w.starts_with("view_0"))
        })
        .count();
    assert_eq!(rows, 8, "{table}");
    assert!(!table.contains("angle_history"), "{table}");
    assert!(stderr(&o).contains("is a run folder: measuring its views"));
    // Broken links and FIFOs in a photo folder are warned about.
    std::os::unix::fs::symlink(d("nowhere.png"), photos.join("view_08.png")).unwrap();
    let fifo = photos.join("view_09.png");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let o = run(&["measure", s(&photos)]);
    let e = stderr(&o);
    assert!(
        e.contains("view_08.png: a broken symbolic link") && e.contains("view_09.png: a FIFO"),
        "{e}"
    );
    let table = String::from_utf8_lossy(&o.stdout);
    assert_eq!(view_rows(&table), 8, "{table}");
    // Absurd scales are refused.
    let e = err(&["measure", "--mm-per-px", "1e300", s(&runf)], 2);
    assert!(e.contains("'1e300' is not a plausible scale"), "{e}");
    // A billion grains are refused at once, with the memory they would need.
    let case = common::tiny_case(dir.path(), 0.0, 0.0);
    for count in ["1e9", "1000000000"] {
        let e = err(
            &[
                "simulate",
                "--config",
                s(&case),
                "--set",
                &format!("particles.count={count}"),
                "--out",
                s(&d("big")),
            ],
            2,
        );
        assert!(
            e.contains("particles.count = 1000000000: the grains need about 2000.0 GB of memory"),
            "{e}"
        );
    }
    assert!(!d("big").exists(), "a refused case created its run folder");
}

// 7. Every point of a big grid is checked before anything runs (in parallel, with progress
// lines when it takes a while); the first bad one is named.
#[test]
fn every_point_of_a_big_grid_is_checked_and_the_bad_one_named() {
    let (dir, case) = tiny();
    let out = dir.path().join("sweep");
    let o = run(&[
        "sweep",
        "--config",
        s(&case),
        "--grid",
        "numerics.dt_fraction=0.01:0.51:0.01",
        "--grid",
        "mu_r=0.001:1.0:0.001",
        "--out",
        s(&out),
    ]);
    assert_exit(&o, 2);
    let e = stderr(&o);
    assert!(
        e.contains("grid point p50000_dt_fraction=0.51_mu_r=0.001")
            && e.contains("`numerics.dt_fraction` = 0.51 is out of range"),
        "{e}"
    );
    assert!(!out.exists(), "a refused sweep created its folder");
}
