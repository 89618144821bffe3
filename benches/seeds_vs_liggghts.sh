#!/usr/bin/env bash
# A case run by both codes from their own random fills, several seeds each: repose's
# `simulate` against the exported LIGGGHTS deck (`export-liggghts --run NP`), both heaps measured by
# the same pipeline (`repose measure HEAP.dump --json`: the orthographic views of SPEC §5).
#
#   benches/seeds_vs_liggghts.sh [CONFIG] [SEEDS...]      (default examples/coke-4mm.toml 1 2 3)
#
# Environment: OUT (default target/seeds/NAME), THREADS (repose threads, default 2), NP (LIGGGHTS
# ranks, default 2), SETS (extra `--set` arguments for both codes, e.g. "lift.mode=speed").
# Finished runs are kept and not rerun (delete OUT to start again). Prints one line per run and
# per code `mean ± std` of both angles, grains on the plate and heap height, and writes
# OUT/summary.json (paths relative to OUT). Needs python3 (JSON), liggghts and mpirun.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
cd "$ROOT"
CONFIG="${1:-examples/coke-4mm.toml}"
shift || true
SEEDS=("$@")
[ ${#SEEDS[@]} -gt 0 ] || SEEDS=(1 2 3)
NAME="$(basename "$CONFIG" .toml)"
OUT="${OUT:-$ROOT/target/seeds/$NAME}"
THREADS="${THREADS:-2}"
NP="${NP:-2}"
SETARGS=()
for s in ${SETS:-}; do SETARGS+=(--set "$s"); done

for p in liggghts mpirun python3; do
    command -v "$p" >/dev/null || { echo "error: $p is not on PATH (apt-get install -y liggghts openmpi-bin python3)" >&2; exit 2; }
done
cargo build --release >&2
REPOSE="$ROOT/target/release/repose"
mkdir -p "$OUT"

for seed in "${SEEDS[@]}"; do
    r="$OUT/repose-$seed"
    if [ ! -f "$r/run.json" ]; then
        echo "repose, seed $seed..." >&2
        /usr/bin/time -f "%e" -o "$r.time" "$REPOSE" simulate --config "$CONFIG" \
            --set "numerics.seed=$seed" "${SETARGS[@]}" --threads "$THREADS" --out "$r" --overwrite 2>"$r.log"
    fi
    [ -f "$r/heap.measure.json" ] || "$REPOSE" measure "$r/heap.dump" --json >"$r/heap.measure.json" 2>/dev/null || true
    l="$OUT/liggghts-$seed"
    if [ ! -f "$l/heap.dump" ]; then
        echo "LIGGGHTS, seed $seed (np $NP)..." >&2
        rm -rf "$l"
        /usr/bin/time -f "%e" -o "$l.time" "$REPOSE" export-liggghts --config "$CONFIG" \
            --set "numerics.seed=$seed" "${SETARGS[@]}" --out "$l" --run "$NP" >"$l.stdout" 2>"$l.log"
    fi
    [ -f "$l/heap.measure.json" ] || "$REPOSE" measure "$l/heap.dump" --json >"$l/heap.measure.json" 2>/dev/null || true
done

python3 - "$OUT" "$CONFIG" "$(lscpu | sed -n 's/^Model name: *//p' | head -1)" "${SETS:-}" "${SEEDS[@]}" <<'EOF'
import json, math, os, re, statistics, sys
out, config, cpu, sets, seeds = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5:]

def dump_heap(path):
    """Grains and heap height (highest grain top, mm) of a dump's last snapshot."""
    lines = open(path).read().split("\n")
    n = int(lines[3]); cols = lines[8].split()[2:]
    ix, iz, ir = cols.index("x"), cols.index("z"), cols.index("radius")
    top = 0.0
    for l in lines[9:9 + n]:
        w = l.split()
        top = max(top, float(w[iz]) + float(w[ir]))
    return n, top * 1e3

def end_time(code, d):
    if code == "repose":
        j = json.load(open(os.path.join(d, "run.json")))
        return j.get("simulated_s") or j.get("sim_time_s"), j.get("stopped_by")
    log = open(os.path.join(d, "liggghts.out")).read() if os.path.exists(os.path.join(d, "liggghts.out")) else ""
    m = re.findall(r"REPOSE rest t=(\S+)", log)
    return (float(m[-1]) if m else None), None

rows = {"repose": [], "liggghts": []}
for code in rows:
    for s in seeds:
        d = os.path.join(out, f"{code}-{s}")
        try:
            m = json.load(open(os.path.join(d, "heap.measure.json")))
        except Exception as e:
            print(f"{code} seed {s}: no measurement ({e})", file=sys.stderr); continue
        n, h = dump_heap(os.path.join(d, "heap.dump"))
        wall = float(open(d + ".time").read().split()[-1]) if os.path.exists(d + ".time") else None
        t_end, stop = end_time(code, d)
        sm = m["summary"]
        row = dict(seed=int(s), folder=os.path.relpath(d, out), on_plate=n, height_mm=round(h, 2),
                   regression_deg=sm["regression_deg"]["mean"], regression_std=sm["regression_deg"]["std"],
                   triangle_deg=sm["triangle_deg"]["mean"], triangle_std=sm["triangle_deg"]["std"],
                   views=sm["views"], failures=len(m.get("failures", [])), wall_s=wall,
                   end_of_run_s=t_end, stopped_by=stop)
        rows[code].append(row)
        print(f"{code:8s} seed {s}: {n} on the plate, {h:.1f} mm, regression {row['regression_deg']:.2f}°, "
              f"triangle {row['triangle_deg']:.2f}°, run ends at {t_end} s, wall {wall} s")

def ms(v):
    return (statistics.mean(v), statistics.stdev(v) if len(v) > 1 else 0.0)

summary = {}
for code, rs in rows.items():
    if not rs:
        continue
    summary[code] = {k: dict(zip(("mean", "std"), ms([r[k] for r in rs])))
                     for k in ("regression_deg", "triangle_deg", "on_plate", "height_mm")}
    summary[code]["runs"] = len(rs)
    s = summary[code]
    print(f"{code}: regression {s['regression_deg']['mean']:.2f} ± {s['regression_deg']['std']:.2f}°, "
          f"triangle {s['triangle_deg']['mean']:.2f} ± {s['triangle_deg']['std']:.2f}°, "
          f"on plate {s['on_plate']['mean']:.0f} ± {s['on_plate']['std']:.0f}, "
          f"height {s['height_mm']['mean']:.1f} ± {s['height_mm']['std']:.1f} mm ({len(rs)} seeds)")
if "repose" in summary and "liggghts" in summary:
    a, b = summary["repose"], summary["liggghts"]
    d = {k: a[k]["mean"] - b[k]["mean"] for k in ("regression_deg", "triangle_deg", "height_mm")}
    d["on_plate_pct"] = 100 * (a["on_plate"]["mean"] / b["on_plate"]["mean"] - 1)
    summary["repose_minus_liggghts"] = d
    print(f"repose − LIGGGHTS: regression {d['regression_deg']:+.2f}°, triangle {d['triangle_deg']:+.2f}°, "
          f"on plate {d['on_plate_pct']:+.2f} %, height {d['height_mm']:+.1f} mm")
json.dump(dict(config=config, sets=sets, cpu=cpu, runs=rows, summary=summary),
          open(os.path.join(out, "summary.json"), "w"), indent=1)
EOF
