import glob
import math

import pytest

from rpl_jax import config


def test_defaults_are_seed_002_a1():
    cfg = config.from_dict({}, check_env=False)
    a = cfg.algo
    assert (a.hidden, a.depth, a.actor_lr, a.critic_lr, a.batch_size, a.gamma, a.polyak) == (256, 3, 1e-3, 1e-3, 256, 0.98, 0.95)
    assert (a.random_eps, a.noise_eps, a.action_l2, a.obs_clip, a.norm_clip) == (0.3, 0.2, 1.0, 200.0, 5.0)
    assert cfg.train.her.k == 4 and cfg.train.her.strategy == "future"


def test_overrides_parse_values_and_scientific_notation():
    cfg = config.load(None, ["algo.actor_lr=3e-4", "train.num_envs=64", "algo.residual=true", "env.controller=p",
                             "env.overrides.reward_type=dense"], check_env=False)
    assert cfg.algo.actor_lr == 3e-4 and isinstance(cfg.algo.actor_lr, float)
    assert cfg.train.num_envs == 64 and cfg.algo.residual is True
    assert cfg.env.overrides == {"reward_type": "dense"}


def test_all_errors_reported_at_once_with_did_you_mean():
    with pytest.raises(ValueError) as e:
        config.from_dict({"algo": {"actor_lrr": 1e-3, "gamma": "high", "name": "ddgp"},
                          "train": {"num_envs": 0, "epochs": 2.5}, "trian": {}}, check_env=False)
    msg = str(e.value)
    for part in ("algo.actor_lrr: unknown key (did you mean 'actor_lr'?)", "algo.gamma: expected float",
                 "train.epochs: expected int", "trian: unknown section (did you mean 'train'?)",
                 "algo.name: 'ddgp' is not one of", "train.num_envs: must be > 0"):
        assert part in msg, msg
    assert msg.startswith("6 config error(s)")


def test_impossible_values():
    with pytest.raises(ValueError) as e:
        config.from_dict({"algo": {"name": "ddgp", "batch_size": 512, "gamma": 1.5, "critic_lr": math.nan},
                          "train": {"num_envs": 0, "buffer_size": 256}}, check_env=False)
    msg = str(e.value)
    for part in ("algo.name: 'ddgp' is not one of ddpg, td3, sac (did you mean 'ddpg'?)",
                 "train.num_envs: must be > 0", "algo.gamma: must be in [0, 1]", "algo.critic_lr: must be finite",
                 "algo.batch_size: 512 is larger than the buffer"):
        assert part in msg, msg


def test_a_removed_key_is_one_clear_error_naming_what_replaced_it():
    raw = {"algo": {"burn_in": True, "burn_in_beta": 0.005, "accept_actor": True, "actor_warmup": 10.0, "hiden": 3}}
    with pytest.raises(ValueError) as err:
        config.from_dict(raw, check_env=False)
    msg = str(err.value)
    assert "5 config error(s)" in msg
    assert "algo.burn_in: removed: residual training always holds its actor until the critic predicts" in msg
    assert "algo.burn_in_beta: removed: the critic gate replaced the loss-settling burn-in" in msg
    assert "algo.accept_actor: removed: residual training judges every actor epoch by its evaluation guard" in msg
    assert "algo.actor_warmup: removed" in msg and "delete the key" in msg
    assert "algo.hiden: unknown key (did you mean 'hidden'?)" in msg  # an unknown key is still a typo


@pytest.mark.parametrize("key, value, reason", [
    ("noise_spread", "1.0", "the evaluation guard keeps the controller without a per-env noise ladder"),
    ("observe_base", "true", "the evaluation guard keeps a stochastic controller without the actor and critic "
                             "seeing its action"),
    ("effective_residual", "true", "storing the residual that acted did not remove the drop it was meant for"),
])
def test_a_removed_switch_is_one_clear_error_with_its_reason(key, value, reason):
    off = {"noise_spread": "0.0"}.get(key, "false")
    for given in (value, off):  # naming the key at all is the error, its old default included
        with pytest.raises(ValueError) as err:
            config.load(None, ["algo.residual=true", "env.controller=p", f"algo.{key}={given}"], check_env=False)
        msg = str(err.value)
        assert msg.startswith("1 config error(s)"), msg
        assert f"algo.{key}: removed: {reason}" in msg and "(docs/residual_recipe.md); delete the key" in msg


def test_residual_training_needs_an_evaluation_every_epoch():
    with pytest.raises(ValueError, match=r"train.eval.every: residual training needs 1 .*got 2"):
        config.from_dict({"env": {"controller": "p"}, "algo": {"residual": True}, "train": {"eval": {"every": 2}}},
                         check_env=False)
    cfg = config.from_dict({"env": {"controller": "p"}, "algo": {"residual": True}}, check_env=False)
    assert config.residual_scale(cfg.algo) == config.RESIDUAL_SCALE == 0.3
    assert config.residual_scale(config.from_dict({}, check_env=False).algo) == 1.0


def test_residual_needs_controller_and_bool_is_not_int():
    with pytest.raises(ValueError, match="algo.residual: true needs env.controller"):
        config.from_dict({"algo": {"residual": True}}, check_env=False)
    with pytest.raises(ValueError, match="train.num_envs: expected int, got bool"):
        config.from_dict({"train": {"num_envs": True}}, check_env=False)


def test_env_names_checked_against_registry():
    with pytest.raises(ValueError, match="did you mean 'FetchReach'"):
        config.from_dict({"env": {"name": "FetchRaech"}})
    with pytest.raises(ValueError, match="unknown controller 'q' for FetchReach"):
        config.from_dict({"env": {"name": "FetchReach", "controller": "q"}, "algo": {"residual": True}})


def test_bad_override_syntax():
    with pytest.raises(ValueError, match="expected SECTION.KEY=VALUE"):
        config.apply_overrides({}, ["algo.gamma"])


@pytest.mark.parametrize("path", sorted(glob.glob("configs/**/*.yaml", recursive=True)))
def test_shipped_configs_load_and_round_trip(path):
    import yaml

    from rpl_jax import sweep

    if "grid" in (yaml.safe_load(open(path)) or {}):  # a sweep file: every point validates
        assert sweep.load_sweep(path).points
        return
    cfg = config.load(path)
    assert config.from_dict(yaml.safe_load(config.dump(cfg))) == cfg


def test_traced_keys_are_exactly_the_hparams_inputs():
    base = config.from_dict({"algo": {"name": "sac"}}, check_env=False)
    ref = config.hparams(base, action_size=4)
    for key, value in config.flat(base).items():
        if not isinstance(value, float) or isinstance(value, bool):
            continue
        bumped = config.with_value(base, key, value * 0.5 + 0.01)
        leaves = zip(*(__import__("jax").tree_util.tree_leaves(h) for h in (config.hparams(bumped, 4), ref)))
        changed = any(float(a) != float(b) for a, b in leaves)
        assert changed == (key in config.TRACED_KEYS), key
    assert "algo.hidden" in config.static_config(base) and "algo.actor_lr" not in config.static_config(base)


def test_hparams_are_float32_scalars():
    cfg = config.from_dict({"algo": {"name": "sac"}}, check_env=False)
    hp = config.hparams(cfg, action_size=4)
    assert float(hp.target_entropy) == -4.0 and abs(float(hp.her_p) - 0.8) < 1e-6
    assert all(x.shape == () and x.dtype == "float32" for x in __import__("jax").tree_util.tree_leaves(hp))


def test_a_resolved_config_from_before_the_recipe_reads_as_it_trained():
    old = {"env": {"name": "FetchPush", "controller": "imperfect"},
           "algo": {"residual": True, "burn_in": True, "burn_in_beta": 0.005, "accept_actor": False},
           "train": {}}
    cfg = config.from_dict(config.upgrade_resolved(old), check_env=False)
    assert config.residual_scale(cfg.algo) == 1.0  # written before the bound's default changed
    assert old["algo"]["burn_in"] is True  # the input is left as it was
    now = config.from_dict({"env": {"controller": "p"}, "algo": {"residual": True, "residual_scale": None}},
                           check_env=False)
    assert config.residual_scale(config.from_dict(config.upgrade_resolved(config.to_nested(now)),
                                                  check_env=False).algo) == 0.3


def test_a_moved_key_is_one_error_naming_its_place_in_a_file_an_accelerator_block_and_set(tmp_path):
    path = tmp_path / "old.yaml"
    path.write_text("train:\n  num_eval_envs: 8\n  epochs: 0\naccelerator:\n  train.eval_mode: ride\n")
    with pytest.raises(ValueError) as e:
        config.load(str(path), ["train.eval_every=2"], check_env=False, backend="gpu")
    text = str(e.value)
    assert text.startswith("4 config error(s):"), text  # every error at once, the range error too
    for old, new in (("num_eval_envs", "envs"), ("eval_mode", "mode"), ("eval_every", "every")):
        assert f"train.{old}: moved to train.eval.{new}\n" in text + "\n", text
    assert "train.epochs: must be > 0" in text
    # A run's own resolved config.yaml (read on --resume) holds them at their place now.
    saved = tmp_path / "config.yaml"
    saved.write_text("train:\n  num_eval_envs: 8\n  eval_every: 2\n  eval_mode: phase\n")
    assert config.load(str(saved), check_env=False, saved=True).train.eval == config.EvalConfig("phase", 2, 8)
    assert set(config.MOVED.values()) <= set(config.SPECS) and not set(config.MOVED) & set(config.SPECS)


def test_a_resolved_config_with_the_evaluation_keys_at_their_old_places_reads_at_the_new_ones():
    old = {"env": {"name": "FetchPush"}, "algo": {"residual_scale": None},
           "train": {"num_envs": 4, "num_eval_envs": 8, "eval_every": 2, "eval_mode": "phase", "epochs": 3}}
    upgraded = config.upgrade_resolved(old)
    assert upgraded["train"] == {"num_envs": 4, "epochs": 3, "eval": {"envs": 8, "every": 2, "mode": "phase"}}
    assert "num_eval_envs" in old["train"]  # the input is left as it was
    cfg = config.from_dict(upgraded, check_env=False)
    assert cfg.train.eval == config.EvalConfig(mode="phase", every=2, envs=8)
    now = config.to_nested(cfg)
    assert config.upgrade_resolved(now) == now and config.with_moved_keys(now) == now


def test_a_resolved_config_with_the_removed_switches_reads_unless_acting_read_one():
    now = config.to_nested(config.from_dict({"env": {"controller": "p"}, "algo": {"residual": True}},
                                            check_env=False))
    old = {**now, "algo": {**now["algo"], "noise_spread": 1.0, "observe_base": False, "effective_residual": True}}
    assert config.from_dict(config.upgrade_resolved(old), check_env=False) == config.from_dict(now, check_env=False)
    assert config.switches_on(old) == ["algo.noise_spread: 1.0", "algo.effective_residual: True"]
    assert config.without_off_switches(old)["algo"].keys() == now["algo"].keys() | {"noise_spread",
                                                                                     "effective_residual"}
    # The actor of a run with the controller's action in its input cannot act without it.
    with pytest.raises(ValueError, match=r"algo.observe_base: True: removed: .*cannot act without it"):
        config.upgrade_resolved({**now, "algo": {**now["algo"], "observe_base": True}})


def test_the_her_keys_moved_into_their_section():
    with pytest.raises(ValueError) as e:
        config.load(None, ["train.her_strategy=none", "train.her_k=2"], check_env=False)
    text = str(e.value)
    assert "train.her_strategy: moved to train.her.strategy" in text and "train.her_k: moved to train.her.k" in text
    old = {"env": {"name": "FetchPush"}, "algo": {"residual_scale": None},
           "train": {"num_envs": 4, "her_strategy": "final", "her_k": 2.0}}
    cfg = config.from_dict(config.upgrade_resolved(old), check_env=False)
    assert cfg.train.her == config.HerConfig(strategy="final", k=2.0)
