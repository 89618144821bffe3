//! What a LIGGGHTS run leaves in its log: the deck's `REPOSE ...` lines and the run timings.

/// What a LIGGGHTS log says: the `REPOSE ...` lines and the run timings.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LogSummary {
    /// `REPOSE <tag> key=value ...` lines as (tag, key, value).
    pub values: Vec<(String, String, String)>,
    /// Sum of the `Loop time` of every run, s.
    pub loop_seconds: f64,
    /// Sum over runs of steps × atoms (atoms at the end of each run).
    pub particle_steps: f64,
    /// Total steps run.
    pub steps: u64,
    /// MPI ranks (from the `Loop time ... on P procs` lines).
    pub procs: usize,
    /// Each `REPOSE <tag>` line in order, with the loop time and steps run before it: the phases
    /// of the deck (`settle`, `lift`, `rest`) are the spans between these marks.
    pub marks: Vec<Mark>,
}

/// A `REPOSE <tag>` line of the log and how far the run had got when it was printed.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mark {
    /// The tag (`inserted`, `settle`, `lift`, `rest`, `final`).
    pub tag: String,
    /// Sum of the `Loop time` of the runs before the line, s.
    pub loop_seconds: f64,
    /// Steps run before the line.
    pub steps: u64,
}

impl LogSummary {
    /// The value of `key` on the last `REPOSE tag` line.
    pub fn get(&self, tag: &str, key: &str) -> Option<&str> {
        self.values
            .iter()
            .rev()
            .find(|(t, k, _)| t == tag && k == key)
            .map(|(_, _, v)| v.as_str())
    }

    /// The mark of the last `REPOSE tag` line.
    pub fn mark(&self, tag: &str) -> Option<&Mark> {
        self.marks.iter().rev().find(|m| m.tag == tag)
    }

    /// Particle-steps per second of wall time over all runs.
    pub fn throughput(&self) -> f64 {
        if self.loop_seconds > 0.0 {
            self.particle_steps / self.loop_seconds
        } else {
            0.0
        }
    }
}

/// Parses the screen output / log of a deck run.
pub fn parse_log(text: &str) -> LogSummary {
    let mut out = LogSummary::default();
    for line in text.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        if w.len() >= 2 && w[0] == "REPOSE" {
            out.marks.push(Mark {
                tag: w[1].to_string(),
                loop_seconds: out.loop_seconds,
                steps: out.steps,
            });
            for kv in &w[2..] {
                if let Some((k, v)) = kv.split_once('=') {
                    out.values
                        .push((w[1].to_string(), k.to_string(), v.to_string()));
                }
            }
        } else if line.starts_with("Loop time of ") && w.len() >= 11 {
            // Loop time of T on P procs for S steps with A atoms
            let (t, p, st, a) = (
                w[3].parse::<f64>(),
                w[5].parse::<usize>(),
                w[8].parse::<u64>(),
                w[11].parse::<f64>(),
            );
            if let (Ok(t), Ok(p), Ok(st), Ok(a)) = (t, p, st, a) {
                out.loop_seconds += t;
                out.procs = p;
                out.steps += st;
                out.particle_steps += st as f64 * a;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_parsing_reads_values_and_timings() {
        let log = "Loop time of 1.5 on 2 procs for 100 steps with 400 atoms\n\
                   REPOSE settle t=0.1\n\
                   Loop time of 2.5 on 2 procs for 1000 steps with 400 atoms, finish time x\n\
                   Loop time of 0.5 on 2 procs for 500 steps with 200 atoms\n\
                   REPOSE final on_plate=321 atoms=400\n";
        let s = parse_log(log);
        assert_eq!(s.get("final", "on_plate"), Some("321"));
        assert_eq!(s.get("settle", "t"), Some("0.1"));
        let settle = s.mark("settle").unwrap();
        assert_eq!((settle.loop_seconds, settle.steps), (1.5, 100));
        let last = s.mark("final").unwrap();
        assert_eq!((last.loop_seconds, last.steps), (4.5, 1600));
        assert!(s.mark("lift").is_none());
        assert_eq!(s.steps, 1600);
        assert_eq!(s.procs, 2);
        assert!((s.throughput() - (40_000.0 + 400_000.0 + 100_000.0) / 4.5).abs() < 1e-9);
    }
}
