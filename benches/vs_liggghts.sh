#!/usr/bin/env bash
# Side-by-side speed of repose and LIGGGHTS on the same settled 4 mm packing.
#
#   benches/vs_liggghts.sh [STEPS]        (default 2000 steps per phase)
#
# 1. installs LIGGGHTS + Open MPI if missing (Debian packages `liggghts openmpi-bin`);
# 2. builds repose (release) and the fixed-work runner `crates/repose-dem/examples/steps.rs`;
# 3. repose settles the 12,315-grain 4 mm packing (μs 0.6, μr 0.3, cdt as LIGGGHTS normalises it
#    (contact.cdt_normalise = full), e 0.1, E 5 MPa,
#    dt = 0.15 T_R, skin 0.4 mm) and writes it as a dump; `repose export-liggghts --from-packing`
#    turns it into a LIGGGHTS deck with the same model, dt and skin;
# 4. both codes run STEPS steps of the settled packing (cylinder kept), then STEPS steps of the
#    collapse (cylinder removed); repose with RAYON_NUM_THREADS=2, LIGGGHTS with `mpirun -np 2`
#    (its "Loop time" line);
# 5. does that RUNS times (default 3), the two codes in turn, and prints
#    `collapse: repose X (min, max) p-steps/s, LIGGGHTS Y (min, max), ratio Z (min, max)` and
#    `settled: ...` (medians over the rounds; the ratio per round), the CPU model and the repose
#    kernel chosen, and appends them to benches/RESULTS.md with the date and load.
#
# Differences: repose's collapse run starts from the packing; LIGGGHTS' follows its settled run
# (STEPS more steps of an already settled bed). Wall-clock figures: the load average is recorded
# because the machine may be shared; on a busy machine MPIRUN_ARGS="--mca mpi_yield_when_idle 1"
# keeps Open MPI from busy-polling (the default run uses no extra options).
set -euo pipefail
STEPS="${1:-2000}"
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
WORK="${VS_LIGGGHTS_DIR:-$(mktemp -d /tmp/vs_liggghts.XXXXXX)}"
mkdir -p "$WORK"
cd "$ROOT"

if ! command -v liggghts >/dev/null || ! command -v mpirun >/dev/null; then
    echo "installing LIGGGHTS and Open MPI (apt-get)..." >&2
    apt-get update -qq && apt-get install -y -qq liggghts openmpi-bin >&2
fi

cargo build --release -p repose -p repose-dem --example steps >&2
REPOSE="$ROOT/target/release/repose"
STEPPER="$ROOT/target/release/examples/steps"

# the settled packing: settle once, keep the whole state (bincode) and a dump of it
if [ ! -f "$WORK/pack4mm.bin" ]; then
    echo "settling the 4 mm packing with repose (0.4 s simulated)..." >&2
    RAYON_NUM_THREADS=2 "$STEPPER" --save "$WORK/pack4mm.bin" --steps 0 >&2
fi
RAYON_NUM_THREADS=2 "$STEPPER" --load "$WORK/pack4mm.bin" --dump "$WORK/packing.dump" --steps 0 >&2
"$REPOSE" export-liggghts --config examples/coke-4mm.toml --set contact.cdt_normalise=full \
    --from-packing "$WORK/packing.dump" \
    --out "$WORK/deck" --overwrite >&2

# LIGGGHTS bench deck: the exported setup up to the integrator, then two fixed-length runs
DECK="$WORK/deck"
sed -n '1,/^fix integr all nve\/sphere/p' "$DECK/in.heap" | sed 's/^thermo [0-9]*/thermo 1000/' \
    >"$DECK/in.bench"
cat >>"$DECK/in.bench" <<EOF
# ---- bench: settled (cylinder kept), then collapse (cylinder removed), $STEPS steps each
run $STEPS
unfix wcyl
run $STEPS
EOF
# "Loop time of T on P procs for N steps with M atoms"
lig_rate() { awk '{print $9 * $12 / $4}' <<<"$1"; }
rep_field() { awk -v k="$2" '{for (i = 1; i < NF; i++) if ($i == k) print $(i + 1)}' <<<"$1"; }
# RUNS rounds, each side in turn (LIGGGHTS, then repose) so that both see the same machine
RUNS="${RUNS:-3}"
LS=(); LC=(); RS=(); RC=()
for r in $(seq 1 "$RUNS"); do
    echo "round $r of $RUNS: LIGGGHTS (mpirun -np 2)..." >&2
    (cd "$DECK" && mpirun --allow-run-as-root ${MPIRUN_ARGS:-} -np 2 liggghts -in in.bench -log log.bench >/dev/null)
    mapfile -t LOOPS < <(grep '^Loop time' "$DECK/log.bench")
    if [ "${#LOOPS[@]}" -lt 2 ]; then
        echo "error: $DECK/log.bench: expected two 'Loop time' lines" >&2
        exit 1
    fi
    LS+=("$(lig_rate "${LOOPS[0]}")"); LC+=("$(lig_rate "${LOOPS[1]}")")
    echo "round $r of $RUNS: repose (2 threads)..." >&2
    OUT_S=$(RAYON_NUM_THREADS=2 "$STEPPER" --load "$WORK/pack4mm.bin" --steps "$STEPS")
    OUT_C=$(RAYON_NUM_THREADS=2 "$STEPPER" --load "$WORK/pack4mm.bin" --steps "$STEPS" --collapse)
    RS+=("$(rep_field "$OUT_S" p_steps_per_s)"); RC+=("$(rep_field "$OUT_C" p_steps_per_s)")
done
KERNEL="$(rep_field "$OUT_S" kernel) ($(rep_field "$OUT_S" precision))"

# median, min, max of each side and of the per-round ratios
line() {  # phase, repose rates, LIGGGHTS rates (space-separated)
    python3 - "$1" "$2" "$3" <<'PY'
import statistics as st, sys
p, r, l = sys.argv[1], [float(x) for x in sys.argv[2].split()], [float(x) for x in sys.argv[3].split()]
q = [a / b for a, b in zip(r, l)]
f = lambda v, u="": f"{st.median(v):.3g}{u} (min {min(v):.3g}, max {max(v):.3g})"
print(f"{p}: repose {f(r)} p-steps/s, LIGGGHTS {f(l)} p-steps/s, ratio {st.median(q):.2f} (min {min(q):.2f}, max {max(q):.2f}) over {len(q)} rounds")
PY
}
S=$(line settled "${RS[*]}" "${LS[*]}")
C=$(line collapse "${RC[*]}" "${LC[*]}")
echo "$C"
echo "$S"
CPU=$(lscpu | sed -n 's/^Model name: *//p' | head -1)
echo "CPU: $CPU ($(nproc) cores); repose kernel $KERNEL"
LOAD=$(cut -d' ' -f1-3 /proc/loadavg)
{
    echo
    echo "### vs_liggghts.sh, $(date -u '+%Y-%m-%d %H:%M UTC')"
    echo
    echo "Machine: $(nproc) cores, $CPU; load average $LOAD (1/5/15 min) at the end; repose kernel $KERNEL."
    echo "12,315 grains (4 mm), $STEPS steps per phase, repose 2 threads, LIGGGHTS mpirun -np 2; median (min, max) of $RUNS rounds."
    echo
    echo "    $C"
    echo "    $S"
} >>"$ROOT/benches/RESULTS.md"
