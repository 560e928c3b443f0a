#!/usr/bin/env bash
# Throughput figures, one after another on an otherwise idle GPU, within BUDGET seconds
# (default 420) in all: FetchReach SAC and TD3 full training against num_envs
# (train_throughput.py), a FetchReach DDPG training run at 1,024 envs (its metrics.csv), HER
# sampling and the update step (her_throughput.py), and brax's SAC training our FetchPush, the
# peer (peer_brax.py, needs brax). On a CUDA machine (setup: benchmarks/gpu_jobs.sh):
#   . benchmarks/device_setup.sh && BUDGET=420 bash benchmarks/jobs/throughput.sh
# Writes JSON under ${OUT:-runs}, for `python benchmarks/report.py ${OUT:-runs}`. Each step
# gets at most its own limit and never more than the time left, so a slow step cannot eat the
# later ones' time; steps are in priority order.
out=${OUT:-runs}
mkdir -p "$out" /tmp/runs
deadline=$((SECONDS + ${BUDGET:-420}))
step() {  # step LIMIT CMD...: runs CMD under min(LIMIT, time left)
  local limit=$1; shift
  local left=$((deadline - SECONDS))
  [ "$left" -lt "$limit" ] && limit=$left
  [ "$limit" -gt 10 ] || { echo "skipped (no time left): $*"; return 0; }
  echo "[$(date +%T)] (${limit}s) $*"
  timeout "$limit" "$@"
}
for a in sac td3; do
  step 120 python3 benchmarks/train_throughput.py configs/fetch_reach/$a.yaml --num-envs 1024 4096 16384 --epochs 2 \
    --set train.cycles_per_epoch=2 train.updates_per_cycle=50 algo.batch_size=1024 train.eval.envs=64 train.buffer_size=2000000 \
    --out "$out/train_reach_$a.json"
done
step 80 python3 -m rpl_jax train configs/fetch_reach/ddpg.yaml --set train.num_envs=1024 --set algo.batch_size=1024 \
  --set train.checkpoint_every=0 --out /tmp/runs/reach_gpu_ddpg
cp /tmp/runs/reach_gpu_ddpg/metrics.csv "$out/reach_gpu_ddpg_metrics.csv" 2>/dev/null
step 90 python3 benchmarks/her_throughput.py --out "$out/her_throughput.json"
left=$((deadline - SECONDS - 15))
PYTHONUNBUFFERED=1 step 200 python3 benchmarks/peer_brax.py --algo sac --wall-cap $((left > 30 ? left - 20 : 10)) --out "$out/peer_brax_sac.json"
