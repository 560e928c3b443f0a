#!/usr/bin/env bash
# Makes the reference environment of benchmarks/sim_to_sim.py: gymnasium-robotics 1.4.2's Fetch
# envs on C MuJoCo 3.3.7 (they run on mujoco < 3.4), apart from the project's own environment,
# whose pins it leaves alone.
#   benchmarks/sim_to_sim_venv.sh [DIR]     (default .sim2sim; then RPL_JAX_SIM2SIM_PYTHON=DIR/bin/python)
set -euo pipefail
dir=${1:-.sim2sim}
python3 -m venv "$dir"
"$dir/bin/python" -m pip install -q --upgrade pip
"$dir/bin/python" -m pip install -q "mujoco==3.3.7" "gymnasium-robotics==1.4.2" "gymnasium>=1.1" numpy
"$dir/bin/python" -c "import gymnasium as g, gymnasium_robotics as r; g.register_envs(r); g.make('FetchPush-v4').reset(seed=0); print('reference environment ready:', '$dir/bin/python')"
