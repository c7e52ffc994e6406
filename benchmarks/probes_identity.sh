#!/bin/bash
# Results unchanged by a refactor: every built-in case (and the model variants the refactor touches)
# run briefly with two source trees, probes.csv compared byte for byte; then a checkpoint written by
# the old tree resumed by the new one, against the old tree's run in one go.
#
#   bash benchmarks/probes_identity.sh OLD_SRC NEW_SRC [OUT]     (about 20 min on 2 cores, cold caches)
#
# OLD_SRC / NEW_SRC: the src folders of two checkouts (git worktree add ../old REV). Run from a
# virtual environment with emps's dependencies installed.
set -u
OLD=$1; NEW=$2; OUT=${3:-/tmp/probes_identity}
rm -rf "$OUT"; mkdir -p "$OUT/old" "$OUT/new" "$OUT/resume"
common="--overwrite --quiet --set output.vtu=false --set output.snapshots=false --set output.animation=false"
variants=(
  "dambreak|dambreak --set time.end=0.1"
  "dambreak_one_layer|dambreak --set time.end=0.1 --set wall.model=one-layer"
  "dambreak_cmps|dambreak --set time.end=0.1 --set gradient.model=cmps"
  "koshizuka_oka|koshizuka_oka --set time.end=0.1"
  "lobovsky|lobovsky --set time.end=0.05"
  "hydrostatic|hydrostatic --set time.end=0.1"
  "wavemaker|wavemaker --set time.end=0.3"
  "solitary_runup|solitary_runup --set time.end=0.3"
  "dambreak3d|dambreak3d --set time.end=0.01"
  "seawall3d|seawall3d --set time.end=0.02"
)
fail=0
for v in "${variants[@]}"; do
  name=${v%%|*}; args=${v#*|}
  for tree in old new; do
    src=$OLD; [ $tree = new ] && src=$NEW
    # shellcheck disable=SC2086
    PYTHONPATH=$src python -m emps.cli run $args --out "$OUT/$tree/$name" $common > "$OUT/$tree/$name.log" 2>&1
  done
  if cmp -s "$OUT/old/$name/probes.csv" "$OUT/new/$name/probes.csv"; then echo "$name: probes.csv identical"
  else echo "$name: probes.csv DIFFERS"; fail=1; fi
done
for v in "dambreak|dambreak --set resolution.l0=0.012 --set time.end=0.08" "wavemaker|wavemaker --set resolution.l0=0.02 --set time.end=0.2"; do
  name=${v%%|*}; args=${v#*|}
  # shellcheck disable=SC2086
  PYTHONPATH=$OLD python -m emps.cli run $args $common --out "$OUT/resume/$name.full" > /dev/null 2>&1
  # shellcheck disable=SC2086
  PYTHONPATH=$OLD python -m emps.cli run $args $common --set time.max_steps=60 --out "$OUT/resume/$name.part" > /dev/null 2>&1
  PYTHONPATH=$NEW python -m emps.cli run --resume "$OUT/resume/$name.part" --set time.max_steps=0 > /dev/null 2>&1
  if cmp -s "$OUT/resume/$name.full/probes.csv" "$OUT/resume/$name.part/probes.csv"; then
    echo "$name: an old checkpoint resumed by the new tree gives the old run's probes.csv"
  else echo "$name: resumed probes.csv DIFFERS"; fail=1; fi
done
exit $fail
