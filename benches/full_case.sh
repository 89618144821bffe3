#!/usr/bin/env bash
# The whole test of a case, end to end, timed (issue 6: the 1–13 mm case in under 2 h).
#
#   benches/full_case.sh [CONFIG] [OUT]   (default examples/coke-psd.toml, target/full-case/NAME)
#
# Runs `repose simulate` (release, THREADS threads, default 2) — fill, settle, lift, run to rest,
# 8 views measured — keeping its progress log next to the results (OUT.log), and prints one line:
# wall time, peak memory, the rate of each phase, why the run ended, and the projected wall time
# had the run after the lift lasted COLLAPSE_S simulated seconds (default 2): the wall time plus
# the missing steps at the rate of the run's last 0.1 s simulated (or nothing if it ran longer).
# Appends the line to benches/RESULTS.md with the date, machine and load. Needs python3 (JSON).
# The 1–13 mm case takes about 1.5 h on 2 cores.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
cd "$ROOT"
CONFIG="${1:-examples/coke-psd.toml}"
NAME="$(basename "$CONFIG" .toml)"
OUT="${2:-$ROOT/target/full-case/$NAME}"
THREADS="${THREADS:-2}"
COLLAPSE_S="${COLLAPSE_S:-2}"

cargo build --release >&2
mkdir -p "$(dirname "$OUT")"
LOAD0=$(cut -d' ' -f1-3 /proc/loadavg)
t0=$(date +%s.%N)
"$ROOT/target/release/repose" simulate --config "$CONFIG" --out "$OUT" --threads "$THREADS" \
    --overwrite 2> >(tee "$OUT.log" >&2)
t1=$(date +%s.%N)

line=$(python3 - "$OUT/run.json" "$OUT.log" "$t0" "$t1" "$COLLAPSE_S" <<'EOF'
import json, re, sys
run = json.load(open(sys.argv[1]))
log = open(sys.argv[2]).read().splitlines()
wall = float(sys.argv[4]) - float(sys.argv[3])
collapse_s = float(sys.argv[5])
dt = run["dt_s"]
ph = {p["phase"]: p for p in run["phases"]}
rate = lambda p: p["steps"] / p["wall_s"] if p["wall_s"] > 0 else float("nan")
rest = ph["run-to-rest"]
# (t, wall) of the progress lines after the lift; the end rate is over the last 0.1 s simulated
pts = [(float(m.group(1)), float(m.group(2))) for l in log if l.startswith(("run-to-rest", "done"))
       for m in [re.search(r"t = ([\d.]+) s.*\(wall ([\d.]+) s\)", l)] if m]
t_end, w_end = pts[-1]
a = min(pts, key=lambda p: abs(p[0] - (t_end - 0.1)))
end_rate = (t_end - a[0]) / dt / (w_end - a[1]) if w_end > a[1] else float("nan")
missing = max(0.0, rest["start_s"] + collapse_s - rest["end_s"]) / dt
projected = wall + (missing / end_rate if missing > 0 else 0.0)
print(f"full case {run['case']}: {run['particles_initial']} grains, wall {wall:.0f} s ({wall / 3600:.2f} h), "
      f"peak {run['peak_rss_mb']:.0f} MB, settle {ph['settle']['end_s']:.3f} s at {rate(ph['settle']):.1f} steps/s, "
      f"run to rest {rest['end_s'] - rest['start_s']:.3f} s at {rate(rest):.1f} steps/s (last 0.1 s: {end_rate:.1f}), "
      f"stopped by {run['stopped_by']}, {run['particles_on_plate']} on the plate, regression "
      f"{run['regression_deg']['mean']:.2f}°, triangle {run['triangle_deg']['mean']:.2f}°; "
      f"projected with {collapse_s:g} s after the lift: {projected:.0f} s ({projected / 3600:.2f} h)")
EOF
)
echo "$line"
CPU=$(lscpu | sed -n 's/^Model name: *//p' | head -1)
{
    echo
    echo "### full_case.sh $CONFIG, $(date -u '+%Y-%m-%d %H:%M UTC')"
    echo
    echo "Machine: $(nproc) cores, $CPU; $THREADS threads; load average $LOAD0 before, $(cut -d' ' -f1-3 /proc/loadavg) after."
    echo
    echo "    $line"
} >>"$ROOT/benches/RESULTS.md"
