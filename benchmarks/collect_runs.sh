#!/usr/bin/env bash
# Packs the small files of every run under SRC (default /tmp/runs) into DEST/runs.tgz (DEST
# default $OUT): metrics.csv, config.yaml, summary.csv (sweeps), *.log and *.json, and the
# exported policies whose params.npz is under ${POLICY_KB:-512} KiB (the pusher's 32-unit
# actors, for benchmarks/plot_pusher_tracking.py --policy; the 256-unit Fetch actors stay
# behind, as do checkpoints and TensorBoard events). One file, because the device returns at
# most 8 files per call. Unpack with `tar xzf runs.tgz`.
src=${1:-/tmp/runs}
dest=${2:-$OUT}
kb=${POLICY_KB:-512}
mkdir -p "$dest"
(cd "$src" && {
  find . \( -name metrics.csv -o -name config.yaml -o -name summary.csv -o -name '*.log' -o -name '*.json' \) \
    -not -path '*/policy/*' -print0
  find . -path '*/policy/seed_*' -name params.npz -size -"${kb}"k -print0 | while IFS= read -r -d '' f; do
    d=$(dirname "$f"); printf '%s\0%s\0' "$f" "$d/policy.yaml"
  done
} | tar czf "$dest/runs.tgz" --null -T -)
tar tzf "$dest/runs.tgz" | head -n 60
