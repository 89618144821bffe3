#!/usr/bin/env bash
# The polydisperse cross-check over several beds: per code, the mean ± std over the beds.
#
#   benches/crosscheck_beds.sh OUT BED_DIR...
#   SEEDS="3 4" WORK=DIR benches/crosscheck_beds.sh OUT [BED_DIR...]
#
# A bed folder is what `repose export-liggghts --cross-check` writes (a bed settled by repose,
# collapsed by both codes). The script looks in each for the heaps, plain or gzipped:
#   repose_heap.dump                       repose's heap
#   heap.dump or liggghts_heap.dump        LIGGGHTS' heap (the ranks of crosscheck.json)
#   liggghts_np1_heap.dump                 optional: LIGGGHTS on one rank from the same bed
#   repose_perturbed_heap.dump             optional: repose from the same bed with the time step
#                                          changed by a millionth (`repose simulate --from-packing
#                                          BED --set numerics.dt_fraction=0.15000015`, run to the
#                                          same end time)
# The optional heaps say how far one bed's heap moves within one code when nothing but the
# round-off changes (the domain decomposition; the time step's last digits): the noise floor of
# a one-bed comparison. They are not in the means.
# and measures every heap again with today's pipeline (`repose measure HEAP --json`: 8 views,
# 10 px/mm, the 120 mm plate), so that beds cross-checked by older builds are read alike.
#
# With SEEDS, it first runs one bed per seed into WORK/seed-S (settle with repose, then both
# codes; about 45 min + 75 min + 23 min each on 2 cores):
#   repose export-liggghts --config examples/crosscheck-psd.toml --set numerics.seed=S \
#       --discretise 8 --out WORK/seed-S --cross-check 2
# and adds those folders to the list.
#
# Writes OUT/beds.json (every heap's figures, the means and stds per code, the differences of
# the means with their standard errors) and prints a table. Needs python3.
set -euo pipefail
OUT="${1:?usage: benches/crosscheck_beds.sh OUT BED_DIR...}"
shift
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
REPOSE="${REPOSE:-$ROOT/target/release/repose}"
command -v python3 >/dev/null || { echo "error: python3 is not on PATH" >&2; exit 2; }
if [ ! -x "$REPOSE" ]; then
    (cd "$ROOT" && cargo build --release -p repose >&2)
fi
BEDS=("$@")
if [ -n "${SEEDS:-}" ]; then
    WORK="${WORK:?WORK=DIR is needed with SEEDS}"
    for s in $SEEDS; do
        d="$WORK/seed-$s"
        if [ ! -f "$d/crosscheck.json" ]; then
            "$REPOSE" export-liggghts --config "$ROOT/examples/crosscheck-psd.toml" \
                --set numerics.seed="$s" --discretise 8 --out "$d" --cross-check 2 --overwrite >&2
        fi
        BEDS+=("$d")
    done
fi
[ "${#BEDS[@]}" -gt 0 ] || { echo "error: no bed folder given" >&2; exit 2; }
mkdir -p "$OUT"
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT

# measure one heap (plain or .gz) into a JSON file; prints its path
measure() {
    local f="$1" tag="$2" src="$1"
    if [[ "$f" == *.gz ]]; then
        src="$TMP/$tag.dump"
        gunzip -c "$f" >"$src"
    fi
    "$REPOSE" measure "$src" --json >"$TMP/$tag.json"
    echo "$TMP/$tag.json"
}
find_heap() { # first existing of the names in $1, plain or gzipped
    local d="$1"
    shift
    for n in "$@"; do
        for f in "$d/$n" "$d/$n.gz"; do
            [ -f "$f" ] && { echo "$f"; return 0; }
        done
    done
    return 0
}

LIST="$TMP/list.tsv"
: >"$LIST"
k=0
for d in "${BEDS[@]}"; do
    k=$((k + 1))
    rp="$(find_heap "$d" repose_heap.dump)"
    lg="$(find_heap "$d" heap.dump liggghts_heap.dump)"
    [ -n "$rp" ] && [ -n "$lg" ] || { echo "error: $d: no repose_heap.dump or LIGGGHTS heap" >&2; exit 1; }
    printf '%s\trepose\t%s\t%s\n' "$d" "$rp" "$(measure "$rp" "b$k-repose")" >>"$LIST"
    printf '%s\tliggghts\t%s\t%s\n' "$d" "$lg" "$(measure "$lg" "b$k-liggghts")" >>"$LIST"
    np1="$(find_heap "$d" liggghts_np1_heap.dump)"
    if [ -n "$np1" ]; then
        printf '%s\tliggghts-1-rank\t%s\t%s\n' "$d" "$np1" "$(measure "$np1" "b$k-np1")" >>"$LIST"
    fi
    pert="$(find_heap "$d" repose_perturbed_heap.dump)"
    if [ -n "$pert" ]; then
        printf '%s\trepose-perturbed\t%s\t%s\n' "$d" "$pert" "$(measure "$pert" "b$k-pert")" >>"$LIST"
    fi
done

python3 - "$LIST" "$OUT/beds.json" <<'EOF'
import json, math, statistics as st, sys

rows = []
for line in open(sys.argv[1]):
    bed, code, heap, js = line.rstrip("\n").split("\t")
    m = json.load(open(js))
    s = m["summary"]
    count = None
    if heap.endswith(".gz"):
        import gzip
        text = gzip.open(heap, "rt").read()
    else:
        text = open(heap).read()
    lines = text.split("\n")
    count = int(lines[lines.index("ITEM: NUMBER OF ATOMS") + 1])
    rows.append({
        "bed": bed, "code": code, "heap": heap, "on_plate": count, "views": s["views"],
        "regression_deg": s["regression_deg"]["mean"],
        "regression_std_deg": s["regression_deg"]["std"],
        "triangle_deg": s["triangle_deg"]["mean"],
        "triangle_std_deg": s["triangle_deg"]["std"],
        "height_mm": s["height_mm"]["mean"],
    })

def agg(code):
    r = [x for x in rows if x["code"] == code]
    out = {"beds": len(r)}
    for k in ("regression_deg", "triangle_deg", "on_plate", "height_mm"):
        v = [x[k] for x in r]
        out[k] = st.mean(v)
        out[k.replace("_deg", "") + "_sd_over_beds" + ("_deg" if k.endswith("_deg") else "")] = (
            st.stdev(v) if len(v) > 1 else None)
    return out

rp, lg = agg("repose"), agg("liggghts")
diff = {}
for k in ("regression_deg", "triangle_deg"):
    a = [x[k] for x in rows if x["code"] == "repose"]
    b = [x[k] for x in rows if x["code"] == "liggghts"]
    d = [p - q for p, q in zip(a, b)]
    diff[k] = st.mean(d)
    # standard error of the mean paired difference (None with one bed)
    diff[k.replace("_deg", "_se_deg")] = st.stdev(d) / math.sqrt(len(d)) if len(d) > 1 else None
diff["on_plate_rel"] = rp["on_plate"] / lg["on_plate"] - 1
summary = {"heaps": rows, "repose": rp, "liggghts": lg, "repose_minus_liggghts": diff}
# the same bed, the same code, only the round-off changed
noise = []
for alt, base in (("liggghts-1-rank", "liggghts"), ("repose-perturbed", "repose")):
    for x in (r for r in rows if r["code"] == alt):
        y = next(r for r in rows if r["code"] == base and r["bed"] == x["bed"])
        noise.append({"bed": x["bed"], "pair": f"{alt} - {base}",
                      "regression_deg": x["regression_deg"] - y["regression_deg"],
                      "triangle_deg": x["triangle_deg"] - y["triangle_deg"],
                      "on_plate": x["on_plate"] - y["on_plate"]})
summary["same_bed_same_code"] = noise
json.dump(summary, open(sys.argv[2], "w"), indent=1)

print(f"{'bed':<40} {'code':<16} {'on plate':>8} {'regression':>16} {'triangle':>14} {'height':>7}")
for x in rows:
    print(f"{x['bed'][-40:]:<40} {x['code']:<16} {x['on_plate']:>8} "
          f"{x['regression_deg']:7.2f} ± {x['regression_std_deg']:5.2f} "
          f"{x['triangle_deg']:7.2f} ± {x['triangle_std_deg']:4.2f} {x['height_mm']:7.1f}")
def f(v):
    return "—" if v is None else f"{v:.2f}"
for name, a in (("repose", rp), ("LIGGGHTS", lg)):
    print(f"{name} over {a['beds']} bed(s): regression {a['regression_deg']:.2f} "
          f"(sd {f(a['regression_sd_over_beds_deg'])}), triangle {a['triangle_deg']:.2f} "
          f"(sd {f(a['triangle_sd_over_beds_deg'])}), on plate {a['on_plate']:.0f}")
print(f"repose − LIGGGHTS: regression {diff['regression_deg']:+.2f} (se {f(diff['regression_se_deg'])}), "
      f"triangle {diff['triangle_deg']:+.2f} (se {f(diff['triangle_se_deg'])}), "
      f"on plate {100 * diff['on_plate_rel']:+.2f} %")
for p in noise:
    print(f"same bed, same code ({p['pair']}, {p['bed']}): regression {p['regression_deg']:+.2f}, "
          f"triangle {p['triangle_deg']:+.2f}, on plate {p['on_plate']:+d}")
EOF
