#!/usr/bin/env bash
# The photo calibration on the 4 mm coke case, end to end: "lab" photographs of a heap whose
# friction is hidden from the calibration, then `repose calibrate --photos` with a budget of 30
# runs, then the checks of its acceptance:
#   - the hidden pair lies inside the reported consistent region (a cell of its 61 × 61 grid
#     within half a step of the pair is consistent);
#   - the best pair's heap matches the photos within the seed-to-seed scatter of both angles
#     (the hidden material at three seeds: |best − photos| ≤ 2 sd of the seeds, sd floored at
#     0.25° since three seeds estimate it roughly).
#
#   benches/calibrate_4mm.sh                  # about 20 min on 2 idle cores (33 runs of the 4 mm case)
#   ENGINE=liggghts benches/calibrate_4mm.sh  # the calibration's runs by LIGGGHTS (the lab stays
#                                             # repose's); results in calibrate-4mm-liggghts/
#
# Lab: μs 0.55, μr 0.25 (hidden), seeds 2, 3, 4; the photos are repose's photo-realistic
# front-lit glossy coke (`render --style photo --preset coke-front`, 8 px/mm, 8 views) of the
# seed-2 heap. The calibration's own runs use the case's seed 1. Work files go to $WORK
# (default target/calibrate-4mm, not in git); the summary goes to
# benches/results/calibrate-4mm/ (summary.json, calibration.json, the three pictures).
set -euo pipefail
cd "$(dirname "$0")/.."
ENGINE=${ENGINE:-repose}
SUFFIX=$([ "$ENGINE" = repose ] || echo "-$ENGINE")
WORK=${WORK:-target/calibrate-4mm}
RES=benches/results/calibrate-4mm$SUFFIX
BUDGET=${BUDGET:-30}
mkdir -p "$WORK" "$RES"
if [ -z "${REPOSE:-}" ]; then cargo build --release --quiet --bin repose; fi
R=${REPOSE:-$PWD/target/release/repose}
CASE=examples/coke-4mm.toml
t0=$(date +%s)
for seed in 2 3 4; do
  run=$WORK/hidden-$seed
  [ -f "$run/run.json" ] || "$R" simulate --config $CASE --set friction.mu_s=0.55 \
    --set friction.mu_r=0.25 --set numerics.seed=$seed --out "$run" --overwrite > "$run.log" 2>&1
done
[ -f "$WORK/photos/view_07.png" ] || "$R" render "$WORK/hidden-2" --style photo \
  --preset coke-front --px-per-mm 8 --out "$WORK/photos" > "$WORK/render.log"
t1=$(date +%s)
"$R" calibrate --photos "$WORK/photos" --config $CASE --vary mu_s=0.2:1.0 --vary mu_r=0.05:0.8 \
  --budget "$BUDGET" --seed 1 --engine "$ENGINE" --out "$WORK/cal$SUFFIX" 2> "$WORK/calibrate$SUFFIX.log"
t2=$(date +%s)
cp "$WORK/cal$SUFFIX/calibration.json" "$WORK/cal$SUFFIX"/calibration_*.png "$RES/"
python3 - "$WORK" "$RES" "$((t1 - t0))" "$((t2 - t1))" "$(lscpu | sed -n 's/^Model name: *//p' | head -1)" "$SUFFIX" "$ENGINE" <<'PY'
import json, sys, statistics
work, res, t_lab, t_cal, cpu, suffix, engine = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5], sys.argv[6], sys.argv[7]
seeds = {}
for s in (2, 3, 4):
    m = json.load(open(f"{work}/hidden-{s}/measurement.json"))["summary"]
    seeds[s] = {k: m[f"{k}_deg"]["mean"] for k in ("regression", "triangle")}
cal = json.load(open(f"{work}/cal{suffix}/calibration.json"))
hidden = (0.55, 0.25)
reg = cal["consistent"]
box = [(0.2, 1.0), (0.05, 0.8)]
steps = reg["steps"]
half = [0.5 * (hi - lo) / (steps - 1) + 1e-9 for lo, hi in box]
inside = any(abs(p[0] - hidden[0]) <= half[0] and abs(p[1] - hidden[1]) <= half[1] for p in reg["points"])
best = cal["best"]
out = {"cpu": cpu, "engine": engine, "lab_wall_s": t_lab, "calibration_wall_s": t_cal, "runs": len(cal["runs"]),
       "hidden": {"mu_s": hidden[0], "mu_r": hidden[1], "seeds": seeds},
       "photos": {k: cal["target"][k] for k in ("regression", "triangle")},
       "best": {"values": best["values"], "regression_deg": best["regression_deg"],
                "triangle_deg": best["triangle_deg"], "misfit": best["misfit"]},
       "consistent": {"fraction": reg["fraction"], "hidden_inside": inside,
                      "ranges": reg.get("ranges")}}
ok = inside and reg["fraction"] < 0.95
for k in ("regression", "triangle"):
    vals = [seeds[s][k] for s in seeds]
    sd = statistics.stdev(vals)
    tol = 2 * max(sd, 0.25)
    d = best[f"{k}_deg"] - cal["target"][k]["mean"]
    out[f"{k}_check"] = {"seed_mean": statistics.mean(vals), "seed_sd": sd, "best_minus_photos": d,
                         "tolerance": tol, "ok": abs(d) <= tol}
    ok = ok and abs(d) <= tol
out["ok"] = ok
json.dump(out, open(f"{res}/summary.json", "w"), indent=2)
print(json.dumps(out, indent=2))
PY
