#!/usr/bin/env bash
# Runs the jobs of JOBFILE one after another (GPU training jobs sharing a card run slower in
# total than in turn), each under `timeout SECONDS` (default 150), logs in ${RUNS:-/tmp/runs}/NAME.log;
# then packs the runs into $OUT/runs.tgz (benchmarks/collect_runs.sh). JOBFILE as for gpu_jobs.sh.
set -u
jobfile=$1
limit=${2:-150}
out=${RUNS:-/tmp/runs}
mkdir -p "$out"
grep -v -e '^[[:space:]]*#' -e '^[[:space:]]*$' "$jobfile" | while read -r name cmd; do
  echo "[$(date +%T)] start $name"
  timeout -k 10 "$limit" bash -c "${cmd//\{RUNS\}/$out}" > "$out/$name.log" 2>&1 < /dev/null
  echo "[$(date +%T)] done $name rc=$?"; grep "^epoch" "$out/$name.log" | tail -n 1 | cut -c1-160
  [ -n "${OUT:-}" ] && POLICY_KB=${POLICY_KB:-512} bash benchmarks/collect_runs.sh "$out" "$OUT" > /dev/null 2>&1
done
