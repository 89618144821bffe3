#!/usr/bin/env bash
# The photo-measurement matrix: three simulated heaps (three friction pairs of the 4 mm coke
# case), photographed in several lab set-ups (the `repose render --style photo` presets at 5 and
# 10 px/mm, a camera 8° above the plate top, and the phone-like perspective JPEG) by repose's own
# photo renderer AND by POV-Ray (`--style pov --povray`), every view measured by
# `repose measure`, and compared with the angles of the same heap's orthographic silhouettes
# (`repose measure HEAP.dump`, SPEC.md §5) and with those of the same camera's silhouettes
# (`repose render --style camera-silhouette`: the camera's geometry alone, no light or noise),
# which separates what a tilted or close camera does from what the image processing does.
#
#   benches/photo_matrix.sh              # everything (about 2 h on 2 cores; POV-Ray is most of it)
#   RENDERERS=photo benches/photo_matrix.sh   # repose's renderer only
#   SETUPS="coke-front:10" HEAPS=b benches/photo_matrix.sh   # a subset
#   SUMMARY_ONLY=1 benches/photo_matrix.sh   # only the table of the cells already measured
#   REMEASURE=1 benches/photo_matrix.sh      # measure the cells' kept views again, no rendering
#
# Work files (heaps, images, measurements) go to $WORK (default target/photo-matrix, not in git);
# the result table goes to benches/results/photo-matrix/ (matrix.csv, matrix.md).
set -euo pipefail
cd "$(dirname "$0")/.."
WORK=${WORK:-target/photo-matrix}
RES=benches/results/photo-matrix
RENDERERS=${RENDERERS:-"photo pov"}
HEAPS=${HEAPS:-"a b c"}
# set-up name : preset : px/mm : elevation (deg, "-" = the preset's) : camera distance for
# `repose measure --camera-distance-mm` ("-" = far away)
SETUPS=${SETUPS:-"coke-front:10 coke-front:5 backlit:10 backlit:5 sand-dark:10 sand-dark:5 tilted-8deg:10 tilted-8deg:5 phone:10 phone:5"}
mkdir -p "$WORK" "$RES"
command -v povray >/dev/null || { [[ $RENDERERS != *pov* ]] || { echo "povray is not on PATH (apt-get install povray), or run with RENDERERS=photo" >&2; exit 2; }; }
# REPOSE=path/to/repose uses that binary instead of building the release one
if [ -z "${REPOSE:-}" ]; then nice -n 10 cargo build --release --quiet --bin repose; fi
R=${REPOSE:-$PWD/target/release/repose}

declare -A MU_S=([a]=0.3 [b]=0.6 [c]=0.9) MU_R=([a]=0.1 [b]=0.3 [c]=0.6)
for h in $HEAPS; do
  run=$WORK/heap-$h
  if [ ! -f "$run/heap.dump" ]; then
    echo "== simulating heap $h (mu_s ${MU_S[$h]}, mu_r ${MU_R[$h]})"
    nice -n 10 "$R" simulate --config examples/coke-4mm.toml --set friction.mu_s=${MU_S[$h]} \
      --set friction.mu_r=${MU_R[$h]} --out "$run" --overwrite > "$run.log" 2>&1
  fi
  [ -f "$WORK/truth-$h.json" ] || "$R" measure "$run/heap.dump" --json > "$WORK/truth-$h.json"
done

setup_args() {  # setup name -> render args and measure args
  case $1 in
    coke-front|backlit|sand-dark) echo "--preset $1|" ;;
    tilted-8deg) echo "--preset coke-front --elevation-deg 8|" ;;
    phone) echo "--preset phone|--camera-distance-mm 600" ;;
    *) echo "unknown set-up $1" >&2; exit 2 ;;
  esac
}

[ -n "${SUMMARY_ONLY:-}" ] || for h in $HEAPS; do
  for s in $SETUPS; do
    name=${s%%:*}; ppm=${s##*:}
    IFS='|' read -r rargs margs <<< "$(setup_args "$name")"
    for r in $RENDERERS; do
      dir=$WORK/$h/$r-$name-$ppm
      if [ -n "${REMEASURE:-}" ] && [ -f "$dir/times" ]; then
        # the views are kept: only measure them again (e.g. with a newer binary)
        "$R" measure "$dir/views" --json $margs --overlay "$dir/overlays" > "$dir/measure.json" 2> "$dir/measure.log" || true
      elif [ ! -f "$dir/measure.json" ]; then
        echo "== heap $h, $name at $ppm px/mm, renderer $r"
        rm -rf "$dir"; mkdir -p "$dir"
        t0=$(date +%s.%N)
        if [ "$r" = photo ]; then
          nice -n 10 "$R" render "$WORK/heap-$h" --style photo $rargs --px-per-mm "$ppm" --out "$dir/views" > "$dir/render.log"
        else
          nice -n 10 "$R" render "$WORK/heap-$h" --style pov --povray $rargs --px-per-mm "$ppm" --out "$dir/views" > "$dir/render.log"
        fi
        t1=$(date +%s.%N)
        "$R" measure "$dir/views" --json $margs --overlay "$dir/overlays" > "$dir/measure.json" 2> "$dir/measure.log" || true
        t2=$(date +%s.%N)
        echo "$t0 $t1 $t2" > "$dir/times"
      fi
    done
    # the same camera's silhouettes (`--style camera-silhouette`: no light, texture or noise):
    # what the camera's geometry alone does to the angles, apart from the image processing
    dir=$WORK/$h/camera-$name-$ppm
    if [ -n "${REMEASURE:-}" ] || [ ! -f "$dir/measure.json" ]; then
      rm -rf "$dir"; mkdir -p "$dir"
      "$R" render "$WORK/heap-$h" --style camera-silhouette $rargs --px-per-mm "$ppm" --out "$dir/views" > "$dir/render.log"
      "$R" measure "$dir/views" --json $margs --overlay "$dir/overlays" > "$dir/measure.json" 2> "$dir/measure.log" || true
    fi
  done
done

python3 - "$WORK" "$RES" "$HEAPS" "$SETUPS" "$RENDERERS" <<'PY'
import json, sys, os, statistics
work, res, heaps, setups, renderers = sys.argv[1], sys.argv[2], sys.argv[3].split(), sys.argv[4].split(), sys.argv[5].split()
nan = float("nan")

def per_view(m):
    """view index -> (regression, triangle) of the measured views"""
    out = {}
    for v in m["views"]:
        k = int(os.path.basename(v["image"]).split("_")[1].split(".")[0])
        out[k] = (v["regression_deg"]["mean"], v["triangle_deg"])
    return out

def compare(m, ref):
    """mean differences and worst single-view differences of m against the per-view angles ref"""
    pv, sm = per_view(m), m["summary"]
    dreg = [pv[k][0] - ref[k][0] for k in pv if k in ref]
    dtri = [pv[k][1] - ref[k][1] for k in pv if k in ref]
    mean = lambda d: sum(d) / len(d) if d else nan
    return dict(d_reg=mean(dreg), d_tri=mean(dtri),
                worst_view_reg=max((abs(x) for x in dreg), default=nan),
                worst_view_tri=max((abs(x) for x in dtri), default=nan))

def load(path):
    try:
        return json.load(open(path)), None
    except Exception as e:
        return None, str(e)

rows = []
for h in heaps:
    truth = json.load(open(f"{work}/truth-{h}.json"))
    tpv = per_view(truth)
    treg, ttri = truth["summary"]["regression_deg"]["mean"], truth["summary"]["triangle_deg"]["mean"]
    for s in setups:
        name, ppm = s.split(":")
        cam, _ = load(f"{work}/{h}/camera-{name}-{ppm}/measure.json")
        cpv = per_view(cam) if cam and cam["summary"] else None
        for r in renderers + ["camera"]:
            d = f"{work}/{h}/{r}-{name}-{ppm}"
            if not os.path.exists(f"{d}/measure.json"):
                continue  # not run (yet): left out of the table, not counted as failed
            m, err = load(f"{d}/measure.json")
            if m is None:
                rows.append(dict(heap=h, setup=name, px_per_mm=ppm, renderer=r, views=0, failed=8, error=err))
                continue
            views = m["views"]
            sm = m["summary"]
            elev = [v["camera"]["elevation_deg"] for v in views if v.get("camera")]
            row = dict(heap=h, setup=name, px_per_mm=ppm, renderer=r, views=len(views) + len(m["failures"]),
                       failed=len(m["failures"]), truth_reg=treg, truth_tri=ttri,
                       reg=sm["regression_deg"]["mean"] if sm else nan,
                       tri=sm["triangle_deg"]["mean"] if sm else nan,
                       elevation=statistics.mean(elev) if elev else 0.0)
            # against the orthographic silhouettes (the issue's criterion): the mean angles' differences
            c = compare(m, tpv)
            row.update(c)
            if sm:
                row["d_reg"], row["d_tri"] = sm["regression_deg"]["mean"] - treg, sm["triangle_deg"]["mean"] - ttri
            # against the same camera's silhouettes: the image processing alone
            if r != "camera" and cpv:
                c = compare(m, cpv)
                row.update({f"{k}_cam": v for k, v in c.items()})
            rows.append(row)
keys = ["heap", "setup", "px_per_mm", "renderer", "views", "failed", "truth_reg", "reg", "d_reg", "worst_view_reg",
        "truth_tri", "tri", "d_tri", "worst_view_tri", "elevation",
        "d_reg_cam", "worst_view_reg_cam", "d_tri_cam", "worst_view_tri_cam"]
with open(f"{res}/matrix.csv", "w") as f:
    f.write(",".join(keys) + "\n")
    for r in rows:
        f.write(",".join(f"{r.get(k):.3f}" if isinstance(r.get(k), float) else str(r.get(k, "")) for k in keys) + "\n")
within = lambda r, sfx="": (r.get("failed", 1) == 0 and abs(r.get("d_reg" + sfx, nan)) <= 0.5 and abs(r.get("d_tri" + sfx, nan)) <= 0.5
                            and r.get("worst_view_reg" + sfx, nan) <= 1.5 and r.get("worst_view_tri" + sfx, nan) <= 1.5)
ok = lambda r: within(r)
ok_cam = lambda r: within(r, "_cam")
rname = {"photo": "repose", "pov": "POV-Ray", "camera": "camera silhouettes"}
with open(f"{res}/matrix.md", "w") as f:
    f.write("| heap (μs, μr) | set-up | px/mm | renderer | failed | regression: truth → measured (Δ, worst view) | triangle: truth → measured (Δ, worst view) | elevation found | ok | vs the camera's silhouettes: regression (Δ, worst view), triangle (Δ, worst view) |\n")
    f.write("|---|---|---|---|---|---|---|---|---|---|\n")
    pairs = {"a": "0.3, 0.1", "b": "0.6, 0.3", "c": "0.9, 0.6"}
    for r in rows:
        if "reg" not in r:
            f.write(f"| {r['heap']} | {r['setup']} | {r['px_per_mm']} | {rname[r['renderer']]} | {r['failed']} | — | — | — | NO | — |\n"); continue
        cam = (f"{r['d_reg_cam']:+.2f}°, {r['worst_view_reg_cam']:.2f}°; {r['d_tri_cam']:+.2f}°, {r['worst_view_tri_cam']:.2f}°"
               if "d_reg_cam" in r else "—")
        f.write(f"| {r['heap']} ({pairs.get(r['heap'], '')}) | {r['setup']} | {r['px_per_mm']} | {rname[r['renderer']]} | {r['failed']}/{r['views']} "
                f"| {r['truth_reg']:.2f}° → {r['reg']:.2f}° ({r['d_reg']:+.2f}°, {r['worst_view_reg']:.2f}°) "
                f"| {r['truth_tri']:.2f}° → {r['tri']:.2f}° ({r['d_tri']:+.2f}°, {r['worst_view_tri']:.2f}°) "
                f"| {r['elevation']:.1f}° | {'yes' if ok(r) else 'NO'} | {cam} |\n")
    # issue 12's acceptance matrix: the presets and the phone, at 5 and 10 px/mm; tilted-8deg is an extra
    accept = {"coke-front", "backlit", "sand-dark", "phone"}
    for label, sel in (("acceptance set-ups (coke-front, backlit, sand-dark, phone)", lambda r: r["setup"] in accept),
                       ("extra set-up tilted-8deg", lambda r: r["setup"] not in accept)):
        part = [r for r in rows if sel(r)]
        if not [r for r in part if "reg" in r]:
            continue
        for rend in [x for x in renderers + ["camera"] if any(r["renderer"] == x for r in part)]:
            pr = [r for r in part if r["renderer"] == rend]
            gr = [r for r in pr if "reg" in r]
            f.write(f"\n{label}, {rname[rend]}: {sum(ok(r) for r in pr)} of {len(pr)} cells pass against the orthographic silhouettes "
                    f"(0 failed views, both means within 0.5°, every view within 1.5°); "
                    f"failed views: {sum(r.get('failed', 0) for r in pr)} of {sum(r.get('views', 0) for r in pr)}; "
                    f"largest |Δ mean|: regression {max(abs(r['d_reg']) for r in gr):.2f}°, triangle {max(abs(r['d_tri']) for r in gr):.2f}°; "
                    f"largest single-view error: regression {max(r['worst_view_reg'] for r in gr):.2f}°, triangle {max(r['worst_view_tri'] for r in gr):.2f}°")
            cr = [r for r in gr if "d_reg_cam" in r]
            if cr:
                f.write(f". Against the same camera's silhouettes: {sum(ok_cam(r) for r in pr)} of {len(pr)} cells pass; "
                        f"largest |Δ mean|: regression {max(abs(r['d_reg_cam']) for r in cr):.2f}°, triangle {max(abs(r['d_tri_cam']) for r in cr):.2f}°; "
                        f"largest single-view difference: regression {max(r['worst_view_reg_cam'] for r in cr):.2f}°, triangle {max(r['worst_view_tri_cam'] for r in cr):.2f}°")
            f.write(".\n")
print(open(f"{res}/matrix.md").read())
PY
