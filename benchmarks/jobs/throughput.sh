#!/usr/bin/env bash
# Issue 3 and 9 figures, one after another on an otherwise idle GPU (about 9 minutes):
#   . benchmarks/device_setup.sh && bash benchmarks/jobs/throughput.sh
# Writes JSON under ${OUT:-runs}; every command has its own time limit so one slow step
# cannot eat the others' time.
out=${OUT:-runs}
mkdir -p "$out"
set -x
for a in sac td3; do
  timeout 150 python3 benchmarks/train_throughput.py configs/fetch_reach/$a.yaml --num-envs 1024 4096 16384 --epochs 2 \
    --set train.cycles_per_epoch=2 train.updates_per_cycle=50 algo.batch_size=1024 train.num_eval_envs=64 train.buffer_size=2000000 \
    --out "$out/train_reach_$a.json"
done
timeout 90 python3 -m rpl_jax train configs/fetch_reach/ddpg.yaml --set train.num_envs=1024 --set algo.batch_size=1024 \
  --set train.checkpoint_every=0 --out /tmp/runs/reach_gpu_ddpg && cp /tmp/runs/reach_gpu_ddpg/metrics.csv "$out/reach_gpu_ddpg_metrics.csv"
timeout 100 python3 benchmarks/her_throughput.py --out "$out/her_throughput.json"
PYTHONUNBUFFERED=1 timeout 200 python3 benchmarks/peer_brax.py --algo sac --wall-cap 170 --out "$out/peer_brax_sac.json"
