#!/usr/bin/env bash
# Two source trees side by side on one machine, alternately (a shared machine drifts: compare ratios).
#
#   benchmarks/compare_trees.sh OLD_SRC NEW_SRC OUT      # e.g. /tmp/old/src src /tmp/compare
#
# OLD_SRC, NEW_SRC: the `src` folders of two checkouts (git worktree add /tmp/old <commit>), run
# with the active environment's dependencies (PYTHONPATH selects the tree). For each tree:
#   1. probes.csv of the built-in cases: dambreak and hydrostatic (both wall models),
#      koshizuka_oka, lobovsky to 0.3 s, dambreak3d to 0.2 s, into OUT/<tree>/<case>/;
#   2. three rounds of `emps bench --sizes 0.002 --radii 3.5 2.1 --threads 1 2` and of the dam
#      break's loop, old and new alternately, into OUT/bench_<tree>_<round>/ and OUT/db_<tree>_<round>/;
# then prints which probes differ (cmp) and the speed ratios new/old (best and median of the rounds).
set -euo pipefail
OLD=$(realpath "$1"); NEW=$(realpath "$2"); OUT=$3
mkdir -p "$OUT"
cases=("dambreak:dambreak" "dambreak_ol:dambreak --set wall.model=one-layer" "hydrostatic:hydrostatic"
       "hydrostatic_ol:hydrostatic --set wall.model=one-layer" "koshizuka_oka:koshizuka_oka"
       "lobovsky:lobovsky --set time.end=0.3" "dambreak3d:dambreak3d --set time.end=0.2")
for tree in old new; do
  src=$OLD; [ $tree = new ] && src=$NEW
  mkdir -p "$OUT/$tree"
  for spec in "${cases[@]}"; do
    name=${spec%%:*}; args=${spec#*:}
    PYTHONPATH=$src emps run $args --out "$OUT/$tree/$name" --overwrite --quiet > "$OUT/$tree/$name.log" 2>&1 \
      || PYTHONPATH=$src emps run $args --out "$OUT/$tree/$name" --quiet > "$OUT/$tree/$name.log" 2>&1
  done
done
for r in 1 2 3; do
  for tree in old new; do
    src=$OLD; [ $tree = new ] && src=$NEW
    PYTHONPATH=$src emps bench --sizes 0.002 --radii 3.5 2.1 --threads 1 2 --out "$OUT/bench_${tree}_$r" > "$OUT/bench_${tree}_$r.log" 2>&1
    rm -rf "$OUT/db_${tree}_$r"
    PYTHONPATH=$src emps run dambreak --out "$OUT/db_${tree}_$r" --quiet --set output.vtu=false --set output.snapshots=false > /dev/null 2>&1
  done
done
for spec in "${cases[@]}"; do
  name=${spec%%:*}
  if cmp -s "$OUT/old/$name/probes.csv" "$OUT/new/$name/probes.csv"; then echo "$name: probes.csv identical"; else echo "$name: probes.csv differs"; fi
done
python3 - "$OUT" <<'PY'
import glob, json, statistics as st, sys
out = sys.argv[1]
def rows(tree):
    d = {}
    for f in sorted(glob.glob(f"{out}/bench_{tree}_*/bench.json")):
        for r in json.load(open(f))["results"]:
            d.setdefault((r["wall"], r["radius"], r["threads"]), []).append(r["particle_steps_per_s"])
    return d
o, n = rows("old"), rows("new")
for k in sorted(o):
    print(f"{k[0]:10s} re={k[1]:.1f} threads={k[2]}: new/old best {max(n[k]) / max(o[k]):.3f}, median {st.median(n[k]) / st.median(o[k]):.3f}")
for tree in ("old", "new"):
    w = [json.load(open(f))["wall_time_s"] for f in sorted(glob.glob(f"{out}/db_{tree}_*/summary.json"))]
    print(f"{tree}: dam-break loop {[round(v, 2) for v in w]} s, median {st.median(w):.2f} s")
PY
