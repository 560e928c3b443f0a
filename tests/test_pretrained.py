"""The policies under ``pretrained/``: each loads (its checksum verified) and the ScrewCap one
still does what ``pretrained/README.md`` says, with less torque than its controller alone."""

import json
import os

import jax
import pytest

from envs.env import VecEnv
from rpl_jax.export import find_policies, load_policy_apply, read_meta
from rpl_jax.rollout import evaluate_episodes, make_episode_fn

ROOT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "pretrained")
NAMES = sorted(n for n in os.listdir(ROOT) if os.path.isdir(os.path.join(ROOT, n)))


def test_the_readme_lists_every_pretrained_policy():
    readme = open(os.path.join(ROOT, "README.md")).read()
    assert NAMES and all(f"`{n}`" in readme for n in NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_every_seed_loads_and_its_eval_json_names_it(name):
    paths = find_policies(os.path.join(ROOT, name))
    assert len(paths) == 5
    for path in paths:
        meta = read_meta(path)
        assert "params_sha256" in meta  # so a changed params.npz is refused on load
        load_policy_apply(path)
    scored = json.load(open(os.path.join(ROOT, name, "eval.json")))["policies"]
    assert [os.path.basename(p["policy"]) for p in scored] == [os.path.basename(p) for p in paths]
    assert all(p["success_rate"] == 1.0 for p in scored)


def test_the_screw_cap_residual_succeeds_with_less_torque_than_its_controller():
    env, apply, params, cstate0 = load_policy_apply(os.path.join(ROOT, "screwcap_pd", "seed_0"))
    venv = VecEnv(env, 16)
    fn = make_episode_fn(venv, apply, cstate0, takes_params=True)
    got = evaluate_episodes(venv, None, cstate0, 16, jax.random.key(0), episode_fn=fn, params=params)
    assert got["success_rate"] == 1.0
    assert got["final_mean_abs_torque"] < 0.74  # the pd law alone: 0.775 N m (benchmarks/RESULTS.md)


def test_a_changed_params_file_is_refused(tmp_path):
    import shutil

    src = os.path.join(ROOT, "screwcap_pd", "seed_0")
    dst = tmp_path / "seed_0"
    shutil.copytree(src, dst)
    with open(dst / "params.npz", "r+b") as f:
        f.seek(-40, os.SEEK_END)
        byte = f.read(1)
        f.seek(-40, os.SEEK_END)
        f.write(bytes([byte[0] ^ 1]))
    with pytest.raises(ValueError, match="params.npz"):
        load_policy_apply(str(dst))
