//! The progress display of `repose simulate`.
use crate::sim_measure::HistoryEntry;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use repose_dem::scenario::{Phase, Scenario};
use repose_vision::Method;
use std::io::IsTerminal;
use std::path::Path;
use std::time::Instant;

/// Progress display: an indicatif bar on a terminal, plain lines (every few seconds and at phase
/// changes and checkpoints) otherwise. All on stderr.
pub(super) struct Progress {
    bar: Option<ProgressBar>,
    started: Instant,
    last_line: Instant,
    last_phase: Phase,
    last_step: u64,
    last_wall: Instant,
    steps_per_s: f64,
    /// The last measured mean angle of each method.
    angles: Option<Vec<f64>>,
}

impl Progress {
    pub(super) fn new(s: &Scenario) -> Progress {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar =
                ProgressBar::with_draw_target(Some(budget_ms(s)), ProgressDrawTarget::stderr());
            bar.set_style(
                ProgressStyle::with_template(
                    "{spinner} [{bar:30}] {msg} (elapsed {elapsed}, ETA ≤ {eta})",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            bar
        });
        let now = Instant::now();
        Progress {
            bar,
            started: now,
            last_line: now,
            last_phase: s.phase,
            last_step: s.sim.step_count,
            last_wall: now,
            steps_per_s: 0.0,
            angles: None,
        }
    }

    fn message(&self, s: &Scenario) -> String {
        let angles = match &self.angles {
            Some(a) => {
                let a: Vec<String> = a.iter().map(|v| format!("{v:.2}°")).collect();
                format!("  angles {}", a.join(" / "))
            }
            None => String::new(),
        };
        let mem = match repose_dem::memory::process_mb("VmRSS:") {
            Some(m) => format!("  {m:.0} MB"),
            None => String::new(),
        };
        format!(
            "{:<11} t = {:.3} s  KE {:.2e} J/grain  {} grains  {:.0} steps/s{angles}{mem}",
            s.phase.name(),
            s.sim.time,
            s.ke_per_particle(),
            s.sim.particles.len(),
            self.steps_per_s
        )
    }

    /// Remembers the latest measured angles for the progress message.
    pub(super) fn note_angles(&mut self, e: &HistoryEntry) {
        let angles: Vec<f64> = Method::ALL.iter().filter_map(|&m| e.angle(m).0).collect();
        if !angles.is_empty() {
            self.angles = Some(angles);
        }
    }

    pub(super) fn update(&mut self, s: &Scenario) {
        let now = Instant::now();
        let dt = now.duration_since(self.last_wall).as_secs_f64();
        if dt > 0.5 {
            self.steps_per_s = (s.sim.step_count - self.last_step) as f64 / dt;
            self.last_step = s.sim.step_count;
            self.last_wall = now;
        }
        let phase_changed = s.phase != self.last_phase;
        self.last_phase = s.phase;
        match &self.bar {
            Some(bar) => {
                bar.set_length(budget_ms(s));
                bar.set_position((s.sim.time * 1e3) as u64);
                bar.set_message(self.message(s));
            }
            None => {
                let every = s.case.output.progress_interval_s;
                if phase_changed || now.duration_since(self.last_line).as_secs_f64() >= every {
                    self.last_line = now;
                    eprintln!(
                        "{} (wall {:.1} s)",
                        self.message(s),
                        self.started.elapsed().as_secs_f64()
                    );
                }
            }
        }
    }

    pub(super) fn println(&self, line: &str) {
        match &self.bar {
            Some(bar) => bar.println(line),
            None => eprintln!("{line}"),
        }
    }

    pub(super) fn note_checkpoint(&self, s: &Scenario, path: &Path) {
        if self.bar.is_none() {
            eprintln!(
                "checkpoint: t = {:.4} s, step {} -> {}",
                s.sim.time,
                s.sim.step_count,
                path.display()
            );
        }
    }

    pub(super) fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// Upper bound of the simulated duration in ms (progress bar length).
fn budget_ms(s: &Scenario) -> u64 {
    (s.time_budget() * 1e3).ceil().max(1.0) as u64
}
