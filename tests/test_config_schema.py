"""The config schema is one source: every field carries its metadata, and the key sets, the
``HParams`` fields, the choice and range checks and the reference's constraints derive from it.
The cross-field rules each report only the keys they say they constrain."""

import dataclasses

import pytest

from rpl_jax import config
from rpl_jax.config import checks


def test_every_field_carries_a_spec_and_only_traced_ones_say_how_they_enter_hparams():
    for name, cls in config.SECTIONS.items():
        for key, f in config.leaf_fields(cls, name):
            spec = f.metadata.get("spec")
            assert isinstance(spec, config.Spec), f"{key} was not declared with config.field()"
            assert spec.role in config.ROLES
            assert (spec.role == config.TRACED) == (spec.hparam is not None), key
    assert list(config.SPECS) == list(config.flat(config.Config()))


def test_a_nested_section_gives_dotted_keys_and_reads_as_a_mapping():
    assert [k for k in config.SPECS if k.startswith("train.eval.")] == ["train.eval.mode", "train.eval.every",
                                                                         "train.eval.envs"]
    assert config.SPECS["train.eval.every"].role == config.RUN and config.CHOICES["train.eval.mode"] == ("phase", "ride")
    cfg = config.from_dict({"train": {"eval": {"mode": "ride", "envs": 8}}}, check_env=False)
    assert cfg.train.eval == config.EvalConfig(mode="ride", every=1, envs=8)
    assert config.flat(cfg)["train.eval.envs"] == 8 and config.value_of(cfg, "train.eval.mode") == "ride"
    assert config.to_nested(cfg)["train"]["eval"] == {"mode": "ride", "every": 1, "envs": 8}
    assert config.with_value(config.Config(), "train.eval.envs", 8).train.eval.envs == 8
    with pytest.raises(ValueError) as e:
        config.from_dict({"train": {"eval": {"mdoe": "ride", "envs": "many"}}}, check_env=False)
    assert "train.eval.mdoe: unknown key (did you mean 'mode'?)" in str(e.value), str(e.value)
    assert "train.eval.envs: expected int, got str 'many'" in str(e.value)
    with pytest.raises(ValueError, match="train.eval: expected a mapping, got int"):
        config.from_dict({"train": {"eval": 3}}, check_env=False)


def test_the_hparams_struct_has_exactly_one_field_per_traced_key():
    from rpl_jax.algos.common import TASK_HPARAMS, HParams

    assert len(config.HPARAM_NAMES) == len(set(config.HPARAM_NAMES)) == len(config.TRACED_KEYS)
    assert {f.name for f in dataclasses.fields(HParams)} == set(config.HPARAM_NAMES) | set(TASK_HPARAMS)
    assert not set(config.HPARAM_NAMES) & set(TASK_HPARAMS)


def test_the_roles_partition_the_keys_and_static_config_keeps_only_static_ones():
    sets = {role: set(config.keys(role)) for role in config.ROLES}
    assert sum(len(s) for s in sets.values()) == len(config.SPECS)
    assert set().union(*sets.values()) == set(config.SPECS)
    assert sets[config.TRACED] == set(config.TRACED_KEYS)
    assert sets[config.RUN] == set(config.RUN_KEYS) == {"train.epochs", "train.checkpoint_every", "train.eval.every",
                                                        "train.keep_best"}
    assert sets[config.PLACEMENT] == set(config.PLACEMENT_KEYS) == {"train.devices", "train.replay_shards"}
    assert sets[config.SEED] == {"train.seed"}
    assert set(config.static_config(config.Config())) == sets[config.STATIC]


def test_a_static_key_changes_the_hash_and_the_others_do_not():
    base = config.Config()
    for key, spec in config.SPECS.items():
        value = config.value_of(base, key)
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            continue
        bumped = config.with_value(base, key, value + 1)
        assert (config.static_hash(bumped) != config.static_hash(base)) == (spec.role == config.STATIC), key


@pytest.mark.parametrize("key", [k for k, s in config.SPECS.items() if s.choices or s.range])
def test_each_choice_and_range_is_checked_from_the_field(key):
    spec = config.SPECS[key]
    bad = "not-a-choice" if spec.choices else -1
    *sections, name = key.split(".")
    raw = {name: bad}
    for section in reversed(sections):
        raw = {section: raw}
    with pytest.raises(ValueError) as e:
        config.from_dict(raw, check_env=False)
    expected = (f"{key}: 'not-a-choice' is not one of" if spec.choices else f"{key}: must be {spec.range.text}, got -1")
    assert expected in str(e.value)


def test_field_refuses_an_unknown_role_and_a_traced_field_without_its_hparam():
    with pytest.raises(ValueError, match="role"):
        config.field(1, role="sometimes")
    with pytest.raises(ValueError, match="HParams"):
        config.field(1.0, role=config.TRACED)
    with pytest.raises(ValueError, match="HParams"):
        config.field(1.0, hparam=config.HParam())


# One config that breaks each rule (built without validation, as the rules see it after coercion).
BREAKS = {
    "_replay_rules": {"algo.batch_size": 512, "train.buffer_size": 256},
    "_sac_rules": {"algo.name": "sac", "algo.sac.log_std_min": 1.0, "algo.sac.log_std_max": 0.0,
                   "algo.sac.init_log_std": 5.0, "algo.sac.init_alpha": 0.0},
    "_residual_rules": {"algo.residual": True, "algo.residual_scale": 3.0},
    "_train_controller_rules": {"algo.train_controller": True},
    "_controller_params_rules": {"env.controller_params": {"gain": 1.0}},
    "_placement_rules": {"train.devices": 3, "train.replay_shards": 4, "train.num_envs": 5, "train.eval.envs": 7},
    "_eval_rules": {"train.eval.mode": "ride", "train.eval.every": 2, "algo.residual": True, "train.keep_best": True,
                    "train.devices": 2},
}


def _unchecked(values: dict) -> config.Config:
    cfg = config.Config()
    for key, value in values.items():
        cfg = config.with_value(cfg, key, value)
    return cfg


def test_every_rule_is_listed_once_and_documents_what_it_constrains():
    assert sorted(rule.__name__ for rule in checks.RULES) == sorted(BREAKS)
    docs = config.constraint_docs()
    assert set(docs) <= set(config.SPECS)
    for rule in checks.RULES:
        assert rule.docs and all(key in config.SPECS for key in rule.docs), rule.__name__


@pytest.mark.parametrize("rule", checks.RULES, ids=lambda rule: rule.__name__)
def test_a_rule_reports_only_keys_it_documents(rule):
    errors = rule(_unchecked(BREAKS[rule.__name__]))
    assert errors, f"{rule.__name__} found nothing wrong"
    assert rule(config.Config()) == []
    for error in errors:
        assert error.split(":")[0] in rule.docs, (rule.__name__, error)


def test_a_train_controller_needs_a_stateless_controller_with_ranges():
    algo = config.AlgoConfig(residual=True, train_controller=True)

    class Ctrl:
        name, stateful, ranges = "c", True, {}

    assert checks.trainable_controller_errors(config.AlgoConfig(), None) == []
    assert "got none" in checks.trainable_controller_errors(algo, None)[0]
    assert "needs a stateless controller with tunable parameters" in checks.trainable_controller_errors(algo, Ctrl)[0]
    Ctrl.stateful, Ctrl.ranges = False, {"gain": (0.0, 1.0)}
    assert checks.trainable_controller_errors(algo, Ctrl) == []
