#!/usr/bin/env bash
# Runs the jobs of a job file one after another on one GPU, the way to run training jobs
# (jobs sharing a card run slower in total than in turn).
#
#   bash benchmarks/seq_jobs.sh JOBFILE [SECONDS]
#
# On a CUDA machine, from the repository root:
#
#   python3 -m pip install "jax[cuda12]" -e .      # or carry wheels in .whl/ (device_setup.sh)
#   . benchmarks/device_setup.sh                   # compile cache, prints the GPU
#   bash benchmarks/seq_jobs.sh benchmarks/jobs/recipe.jobs 540                   # every job
#   grep '^push_rpl ' benchmarks/jobs/push.jobs > /tmp/j; bash benchmarks/seq_jobs.sh /tmp/j 540
#
# JOBFILE as for benchmarks/gpu_jobs.sh (one "NAME COMMAND ..." per line; its header describes
# the whole procedure). Each job runs under `timeout SECONDS` (default 150; SIGKILL 10 s after
# the SIGTERM that lets `rpl-jax train` finish its epoch and checkpoint), its stdout+stderr in
# ${RUNS:-/tmp/runs}/NAME.log; after each, its last "epoch" line is printed and, when $OUT is
# set, every run so far is packed into $OUT/runs.tgz (benchmarks/collect_runs.sh), so what
# finished is already packed if the machine goes away. The exit status is 1 if any job failed.
set -u
jobfile=$1
limit=${2:-150}
out=${RUNS:-/tmp/runs}
mkdir -p "$out"
mapfile -t lines < <(grep -v -e '^[[:space:]]*#' -e '^[[:space:]]*$' "$jobfile")
[ "${#lines[@]}" -gt 0 ] || { echo "no jobs in $jobfile" >&2; exit 2; }
status=0
for line in "${lines[@]}"; do
  name=${line%% *}
  cmd=${line#* }
  echo "[$(date +%T)] start $name"
  timeout -k 10 "$limit" bash -c "${cmd//\{RUNS\}/$out}" > "$out/$name.log" 2>&1 < /dev/null
  rc=$?
  echo "[$(date +%T)] done $name rc=$rc"; grep "^epoch" "$out/$name.log" | tail -n 1 | cut -c1-160
  [ "$rc" -eq 0 ] || status=1
  [ -n "${OUT:-}" ] && POLICY_KB=${POLICY_KB:-512} bash benchmarks/collect_runs.sh "$out" "$OUT" > /dev/null 2>&1
done
exit $status
