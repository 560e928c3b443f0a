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
    assert (cfg.train.num_envs, cfg.algo.batch_size, cfg.train.updates_per_cycle) == (2048, 1024, 2000)
    cfg = config.load(PATH, ["train.num_envs=64"])
    assert cfg.train.num_envs == 64 and cfg.algo.batch_size == 1024


def test_bad_accelerator_entries_fail_even_on_cpu(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("env: {name: FetchReach}\naccelerator:\n  train.num_envz: 4\n")
    with pytest.raises(ValueError, match="num_envz.*did you mean 'num_envs'"):
        config.load(str(bad))


def test_sweep_over_a_config_with_an_accelerator_block(tmp_path, monkeypatch):
    from rpl_jax import sweep

    path = tmp_path / "s.yaml"
    path.write_text(f"base: {__import__('os').path.abspath(PATH)}\nset: {{train.epochs: 2}}\nseeds: 1\n"
                    "grid:\n  algo.actor_lr: [1.0e-3, 3.0e-4]\n")
    points = sweep.load_sweep(str(path)).points
    assert [(p.cfg.train.num_envs, p.cfg.train.epochs) for p in points] == [(16, 2), (16, 2)]
    monkeypatch.setattr(jax, "default_backend", lambda: "gpu")
    points = sweep.load_sweep(str(path)).points
    assert [p.cfg.train.num_envs for p in points] == [2048, 2048] and points[1].cfg.algo.actor_lr == 3e-4
