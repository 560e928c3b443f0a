"""``base:`` in a config file: a config that extends another, key by key."""

import jax
import pytest
import yaml

from rpl_jax import checkpoint, config


def _write(path, text):
    path.write_text(text)
    return str(path)


def test_child_wins_key_by_key_over_its_base_and_the_base_chain(tmp_path, monkeypatch):
    _write(tmp_path / "root.yaml", "env: {name: FetchPush, controller: slippery, controller_params: {push_gain: 0.4, standoff: 0.06}}\n"
           "algo: {residual: true, batch_size: 256, actor_lr: 0.002}\ntrain: {num_envs: 16}\n"
           "accelerator: {train.num_envs: 512, algo.batch_size: 1024}\n")
    _write(tmp_path / "mid.yaml", "base: root.yaml\nalgo: {actor_lr: 0.0005}\n")
    sub = tmp_path / "sub"
    sub.mkdir()
    child = _write(sub / "child.yaml", "base: ../mid.yaml\nenv: {controller_params: {push_gain: 0.05}}\n"
                   "accelerator: {train.num_envs: 256}\n")
    cfg = config.load(child)
    assert cfg.env.controller_params == {"push_gain": 0.05, "standoff": 0.06}
    assert (cfg.env.controller, cfg.algo.actor_lr, cfg.algo.batch_size, cfg.train.num_envs) == ("slippery", 0.0005, 256, 16)
    monkeypatch.setattr(jax, "default_backend", lambda: "gpu")
    cfg = config.load(child, ["algo.actor_lr=0.003"])
    assert (cfg.train.num_envs, cfg.algo.batch_size, cfg.algo.actor_lr) == (256, 1024, 0.003)


def test_a_cycle_a_missing_base_and_a_bad_base_value_are_clear_errors(tmp_path):
    a = _write(tmp_path / "a.yaml", "base: b.yaml\n")
    _write(tmp_path / "b.yaml", "base: a.yaml\n")
    with pytest.raises(ValueError, match=r"cycle: .*a\.yaml -> .*b\.yaml -> .*a\.yaml"):
        config.load(a)
    missing = _write(tmp_path / "m.yaml", "base: nowhere.yaml\n")
    with pytest.raises(ValueError, match="cannot read .*nowhere.yaml"):
        config.load(missing)
    bad = _write(tmp_path / "n.yaml", "base: [a.yaml]\n")
    with pytest.raises(ValueError, match=r"base: expected the path of a config file .*\['a.yaml'\]"):
        config.load(bad)


# The shipped configs that RESULTS.md reports GPU runs of, the resolved config those runs
# saved, and the `--set` overrides their jobs added: if a shipped file changes, its measured
# result no longer describes it. Keys removed since a run (config.RETIRED) are dropped from what
# it saved, a removed switch only where the run left it off (config.SWITCHES_OFF), and the
# residual bound is compared as resolved (null means config.RESIDUAL_SCALE); a moved key
# (config.MOVED) is read at its place now.
MEASURED = {
    "configs/fetch_pick_and_place/rpl_ddpg_her_perfect.yaml": (
        "benchmarks/results/recipe/h200_pick_perfect_nospread_evalguard/config.yaml", []),
    "configs/fetch_pick_and_place/rpl_ddpg_her_sticky.yaml": (
        "benchmarks/results/recipe/h100_pick_sticky_clip/config.yaml", []),
    "configs/fetch_push/rpl_ddpg_her.yaml": ("benchmarks/results/recipe/h100_push_imperfect_clip/config.yaml", []),
    "configs/fetch_push/rpl_ddpg_her_overshoot.yaml": ("benchmarks/results/recipe/h200_push_overshoot/config.yaml", []),
    "configs/fetch_push/rpl_ddpg_her_slippery.yaml": (
        "benchmarks/results/recipe/h200_push_slippery_u2000/config.yaml", []),
    "configs/fetch_slide/rpl_ddpg_her_slap.yaml": ("benchmarks/results/recipe/h200_slide_slap_u2000/config.yaml", []),
    "configs/fetch_slide/rpl_ddpg_her_slap_tuned.yaml": ("benchmarks/results/recipe/h100_slide_slap_tuned_clip/config.yaml", []),
    "configs/fetch_slide/rpl_ddpg_her_friction.yaml": ("benchmarks/results/recipe/h100_slide_friction_clip/config.yaml", []),
    "configs/fetch_pick_and_place/scratch_ddpg_her.yaml": (
        "benchmarks/results/scratch/h100_pick_scratch_utd4/config.yaml", []),
    "configs/fetch_slide/scratch_ddpg_her.yaml": ("benchmarks/results/scratch/h100_slide_scratch_utd4/config.yaml", []),
    "configs/screw/rpl_td3.yaml": ("benchmarks/results/recipe/h100_screw_evalguard/config.yaml", []),
    "configs/screw/scratch_td3.yaml": ("benchmarks/results/screw/h100_screw_scratch/config.yaml", []),
}


@pytest.mark.parametrize("path", sorted(MEASURED))
def test_shipped_config_on_a_gpu_is_the_one_measured(path, monkeypatch):
    monkeypatch.setattr(jax, "default_backend", lambda: "gpu")
    saved, job_sets = MEASURED[path]
    cfg = config.load(path, job_sets)
    got = yaml.safe_load(config.dump(cfg))
    got["algo"]["residual_scale"] = config.residual_scale(cfg.algo) if cfg.algo.residual else None
    got["algo"]["sac"]["init_log_std"] = config.init_log_std(cfg.algo)  # null: the value in force
    ran = yaml.safe_load(open(saved))
    ran["train"].pop("checkpoint_every")  # the GPU jobs do not checkpoint
    ran = checkpoint.saved_config(ran)  # as a resume reads it: off switches dropped, moved keys in place
    for key in set(config.RETIRED) - set(config.SWITCHES_OFF):
        section, field = key.split(".")
        ran[section].pop(field, None)
    if ran["algo"].setdefault("sac", {}).get("init_log_std") is None:
        ran["algo"]["sac"]["init_log_std"] = config.init_log_std(cfg.algo)  # saved unresolved
    if cfg.algo.residual and ran["algo"].get("residual_scale") is None:
        ran["algo"]["residual_scale"] = config.RESIDUAL_SCALE  # saved unresolved: null means the default
    if not cfg.algo.residual and ran["algo"].get("residual_scale") == 1.0:
        ran["algo"]["residual_scale"] = None  # from scratch: unused, now null
    diffs = {f"{s}.{k}": (v, got[s].get(k, "removed")) for s in ran for k, v in ran[s].items()
             if not _same(v, got[s].get(k, "removed"))}
    assert not diffs


def _same(a, b):
    """Equal, or floats equal to float32 rounding (the runs saved 0.05 as 0.05000000074505806)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, float) and isinstance(b, float):
        return abs(a - b) <= 1e-6 * max(1.0, abs(a))
    return a == b
