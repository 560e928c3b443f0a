#!/usr/bin/env bash
# Packs the small files of every run under SRC (default /tmp/runs) into DEST/runs.tgz (DEST
# default $OUT): metrics.csv, config.yaml, summary.csv (sweeps), *.log and *.json. Checkpoints,
# TensorBoard events and exported policies stay behind. One file, because the device returns
# at most 8 files per call. Unpack with `tar xzf runs.tgz`.
src=${1:-/tmp/runs}
dest=${2:-$OUT}
mkdir -p "$dest"
(cd "$src" && find . \( -name metrics.csv -o -name config.yaml -o -name summary.csv -o -name '*.log' -o -name '*.json' \) \
  -not -path '*/policy/*' -print0 | tar czf "$dest/runs.tgz" --null -T -)
tar tzf "$dest/runs.tgz" | head -n 50
