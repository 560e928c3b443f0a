#!/usr/bin/env bash
# Runs the jobs of a job file at the same time on one GPU, each with its own share of GPU
# memory, its own time limit and its own log.
#
#   bash benchmarks/gpu_jobs.sh JOBFILE [SECONDS]
#
# Running the benchmark and training jobs on a CUDA machine (this script and seq_jobs.sh):
#
#   1. Install the project with a CUDA jax, from the repository root:
#        python3 -m pip install "jax[cuda12]" -e .
#      or, without network access, carry the wheels in .whl/ (benchmarks/device_setup.sh says
#      how to build them; the next step installs them with pip --no-index).
#   2. Prepare the shell: `. benchmarks/device_setup.sh` (a persistent compile cache in
#      .jax_cache/; prints the GPU and fails if jax sees none).
#   3. Choose jobs. benchmarks/jobs/*.jobs hold one job per line, "NAME COMMAND ..."; each file's
#      header says what its jobs measure. Select some by name:
#        grep -E '^(push_rpl|push_scratch) ' benchmarks/jobs/push.jobs > /tmp/j
#   4. Run them. Training jobs one after another: `bash benchmarks/seq_jobs.sh /tmp/j 540`
#      (sharing a GPU does not pay for them: six 5-seed training jobs on one H100 each ran 7-8x
#      slower than alone, less total throughput than in turn). Jobs that leave the GPU mostly
#      idle can share it: `bash benchmarks/gpu_jobs.sh /tmp/j 540`. Time each job's figures
#      on an otherwise idle GPU; figures of jobs that shared one are not single-job figures.
#      benchmarks/jobs/throughput.sh runs its own fixed list within a time budget.
#   5. Collect: every job writes under ${RUNS:-/tmp/runs} (its log is NAME.log there);
#      `bash benchmarks/collect_runs.sh /tmp/runs DEST` packs the runs' small files into one
#      tarball, DEST/runs.tgz, to copy back (seq_jobs.sh does it after every job when $OUT is
#      set). Read them with benchmarks/report.py and benchmarks/recipe_table.py.
#
# JOBFILE: one job per line, "NAME COMMAND ..." (blank lines and # comments skipped); "{RUNS}"
# in a command is replaced by the runs folder. Here every job runs under `timeout SECONDS`
# (default 540; SIGTERM, then SIGKILL GRACE=15 s later, so a job takes at most SECONDS + GRACE)
# with XLA_PYTHON_CLIENT_MEM_FRACTION set to 0.9 / number of jobs; its stdout+stderr go to
# ${RUNS:-/tmp/runs}/NAME.log. The exit status is 1 if any job failed or timed out.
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
