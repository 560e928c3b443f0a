"""The ``accelerator:`` block: one config file sized for a CPU and for a GPU."""

import jax
import pytest

from rpl_jax import config

PATH = "configs/fetch_push/rpl_ddpg_her.yaml"


def test_cpu_uses_the_top_level_sizes():
    cfg = config.load(PATH)
    assert (cfg.train.num_envs, cfg.algo.batch_size) == (16, 256)


def test_accelerator_block_applies_on_gpu_and_set_still_wins(monkeypatch):
    monkeypatch.setattr(jax, "default_backend", lambda: "gpu")
    cfg = config.load(PATH)
    assert (cfg.train.num_envs, cfg.algo.batch_size, cfg.train.updates_per_cycle) == (1024, 1024, 400)
    cfg = config.load(PATH, ["train.num_envs=64"])
    assert cfg.train.num_envs == 64 and cfg.algo.batch_size == 1024


def test_bad_accelerator_entries_fail_even_on_cpu(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("env: {name: FetchReach}\naccelerator:\n  train.num_envz: 4\n")
    with pytest.raises(ValueError, match="num_envz.*did you mean 'num_envs'"):
        config.load(str(bad))
