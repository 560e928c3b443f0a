#!/usr/bin/env bash
# Packs the small files of every run under SRC into one tarball, DEST/runs.tgz, to copy back
# from a GPU machine (the last step of benchmarks/gpu_jobs.sh's procedure):
#
#   bash benchmarks/collect_runs.sh [SRC [DEST]]      # SRC default /tmp/runs, DEST default $OUT
#   tar xzf runs.tgz                                  # on your machine
#
# What goes in: metrics.csv, config.yaml, summary.csv (sweeps), *.log and *.json, and the
# exported policies whose params.npz is under ${POLICY_KB:-512} KiB (the pusher's 32-unit
# actors, for benchmarks/plot_pusher_tracking.py --policy; the 256-unit Fetch actors stay
# behind, as do checkpoints and TensorBoard events). Joint training's learned controller
# parameters (``controller/*`` of every params.npz, big or small) are written beside it as
# policy/seed_N/phi.json first, and packed. The tarball is written under a name of its own
# (per process) and renamed, so a snapshot loop and a final call never mix their files, and a
# job killed while packing leaves the last complete one: during long jobs, run it in a loop in
# the background (`while sleep 60; do bash benchmarks/collect_runs.sh >/dev/null; done &`).
src=${1:-/tmp/runs}
dest=${2:-${OUT:-}}
[ -n "$dest" ] || { echo "collect_runs: give DEST or set OUT" >&2; exit 2; }
kb=${POLICY_KB:-512}
mkdir -p "$dest"
find "$src" -path '*/policy/seed_*' -name params.npz -print0 | xargs -0 -r python3 -c '
import json, os, sys
import numpy as np
for path in sys.argv[1:]:
    with np.load(path) as z:
        phi = {k.split("/", 1)[1]: float(z[k]) for k in z.files if k.startswith("controller/")}
    if phi:
        with open(os.path.join(os.path.dirname(path), "phi.json"), "w") as out:
            json.dump(phi, out, sort_keys=True)
' 2>/dev/null
(cd "$src" && {
  find . \( -name metrics.csv -o -name config.yaml -o -name summary.csv -o -name '*.log' -o -name '*.json' \) \
    -not -path '*/policy/*' -print0
  find . -path '*/policy/seed_*' -name phi.json -print0
  find . -path '*/policy/seed_*' -name params.npz -size -"${kb}"k -print0 | while IFS= read -r -d '' f; do
    d=$(dirname "$f"); printf '%s\0%s\0' "$f" "$d/policy.yaml"
  done
} | tar czf "$dest/runs.tgz.part.$$" --null -T -) && mv -f "$dest/runs.tgz.part.$$" "$dest/runs.tgz"
tar tzf "$dest/runs.tgz" | head -n 60
