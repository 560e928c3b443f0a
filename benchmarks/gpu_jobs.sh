#!/usr/bin/env bash
# Runs several jobs at once on one GPU, each with its own share of GPU memory and its own log.
#
#   bash benchmarks/gpu_jobs.sh JOBFILE [SECONDS]
#
# JOBFILE: one job per line, "NAME COMMAND ..." (blank lines and # comments skipped). Every
# job runs under `timeout SECONDS` (default 540; SIGTERM, then SIGKILL GRACE=15 s later, so
# leave the device call SECONDS + GRACE + the packing's few seconds), with XLA_PYTHON_CLIENT_MEM_FRACTION set to
# 0.9 / number of jobs; its stdout+stderr go to ${RUNS:-/tmp/runs}/NAME.log. "{RUNS}" in a
# command is replaced by that folder. The device returns at most 8 files per call, so pack the
# results afterwards: `bash benchmarks/collect_runs.sh` (one tarball in $OUT).
# Wall-clock figures of jobs that shared the GPU are not single-job figures: RESULTS.md says
# which jobs ran together.
# Sharing does not pay for training jobs: in session 8 six 5-seed jobs on one H100 each ran 7-8x
# slower than alone (less total throughput than one after another). Give it one job per call.
set -u
jobfile=$1
limit=${2:-540}
out=${RUNS:-/tmp/runs}
mkdir -p "$out"
mapfile -t lines < <(grep -v -e '^[[:space:]]*#' -e '^[[:space:]]*$' "$jobfile")
n=${#lines[@]}
[ "$n" -gt 0 ] || { echo "no jobs in $jobfile" >&2; exit 2; }
frac=$(python3 -c "print(round(0.9 / $n, 3))")
echo "$n job(s), memory fraction $frac each, limit ${limit}s"
pids=()
names=()
for line in "${lines[@]}"; do
  name=${line%% *}
  cmd=${line#* }
  cmd=${cmd//\{RUNS\}/$out}
  echo "[$(date +%T)] start $name: $cmd"
  # SIGTERM at the limit lets `rpl-jax train` finish its epoch and checkpoint (exact resume);
  # a job still running ${GRACE:-15}s later (e.g. inside its first, compiling epoch) is killed.
  XLA_PYTHON_CLIENT_MEM_FRACTION=$frac timeout -k "${GRACE:-15}" "$limit" bash -c "$cmd" > "$out/$name.log" 2>&1 &
  pids+=($!)
  names+=("$name")
done
status=0
for i in "${!pids[@]}"; do
  wait "${pids[$i]}"
  rc=$?
  echo "[$(date +%T)] done ${names[$i]} rc=$rc"
  tail -n 3 "$out/${names[$i]}.log"
  [ "$rc" -eq 0 ] || status=1
done
exit $status
