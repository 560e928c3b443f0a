#!/usr/bin/env bash
# Does a GPU training run repeat bit for bit on one machine? Two cold runs (no compile cache)
# with XLA's default flags, then two with deterministic ops and no autotuning; each pair's
# metrics.csv compared with the wall-clock column dropped.
#
#   bash benchmarks/gpu_determinism.sh OUT_DIR [EPOCHS] [CONFIG]
#
# Prints one line per pair: "default: identical" or "default: differ at ...", the first
# differing row. Two H100 machines have differed in the critic loss's third digit on the same
# run; this tells whether one machine repeats itself and whether the flags fix it. Job
# gpu_determinism of benchmarks/jobs/push_fast.jobs runs it (setup: benchmarks/gpu_jobs.sh).
set -u
out=$1
epochs=${2:-3}
config=${3:-configs/fetch_push/rpl_ddpg_her.yaml}
mkdir -p "$out"
for mode in default det; do
  flags=${XLA_FLAGS:-}
  [ "$mode" = det ] && flags="$flags --xla_gpu_deterministic_ops=true --xla_gpu_autotune_level=0"
  for rep in a b; do
    XLA_FLAGS=$flags JAX_COMPILATION_CACHE_DIR= RPL_JAX_XLA_CACHE=off \
      python3 -m rpl_jax train "$config" --seeds 2 --out "$out/${mode}_$rep" \
      --set train.checkpoint_every=0 --set train.epochs="$epochs" > "$out/${mode}_$rep.log" 2>&1 || echo "$mode $rep: rc $?"
    # Columns but wall_s (the second): the training's numbers only.
    cut -d, -f1,3- "$out/${mode}_$rep/metrics.csv" > "$out/${mode}_$rep.csv" 2>/dev/null
  done
  if cmp -s "$out/${mode}_a.csv" "$out/${mode}_b.csv" && [ -s "$out/${mode}_a.csv" ]; then
    echo "$mode: identical ($(($(wc -l < "$out/${mode}_a.csv") - 1)) rows)"
  else
    echo "$mode: differ at $(diff "$out/${mode}_a.csv" "$out/${mode}_b.csv" | head -3 | tr '\n' ' ')"
  fi
done | tee "$out/summary.txt"
