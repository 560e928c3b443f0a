#!/usr/bin/env bash
# Copies the small files of every run directory under SRC (default /tmp/runs) to DEST
# (default $OUT): metrics.csv, config.yaml and, for sweeps, summary.csv. Checkpoints,
# TensorBoard events and exported policies stay behind.
src=${1:-/tmp/runs}
dest=${2:-$OUT}
find "$src" \( -name metrics.csv -o -name config.yaml -o -name summary.csv \) -print0 |
  while IFS= read -r -d '' f; do
    rel=${f#"$src"/}
    mkdir -p "$dest/$(dirname "$rel")"
    cp "$f" "$dest/$rel"
  done
