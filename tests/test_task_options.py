"""The shared task-options base (envs/options.py): each field's declared check, every error at
once in a fixed order, the task's own rules and kept values, and ``build_config``'s did-you-mean;
the task packages share it instead of importing each other."""

import ast
import dataclasses
import os

import pytest

from envs.options import (TaskOptions, build_config, choice, flag, nonnegative, positive, positive_int, value_range,
                          vector)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@dataclasses.dataclass(frozen=True)
class Probe(TaskOptions):
    mode: str = choice("a", ("a", "b", "c"))
    sign: int = choice(1, {1: "up", -1: "down"})
    gain: float = positive(1.0)
    steps: int = positive_int(3)
    offset: float = nonnegative(0.0)
    point: tuple = vector((0, 1))
    axis: tuple = vector((0.0, 0.0, 1.0), what="3 numbers, not all zero", nonzero=True)
    span: tuple = value_range((1, 2), low=0.0)
    on: bool = flag(False)
    free: object = None  # no declared check

    def own_errors(self, checked):
        if "span" in checked and self.mode == "c" and checked["span"][1] > 5:
            return [f"mode 'c' needs span high <= 5, got {checked['span'][1]}"]
        return []

    def kept(self, checked):
        return dict(checked, free=("kept", self.free))


def _error(**overrides):
    with pytest.raises(ValueError) as info:
        build_config(Probe, {}, overrides)
    return str(info.value)


def test_defaults_pass_and_checked_values_are_kept_as_floats():
    cfg = build_config(Probe, {"gain": 2}, {"free": 7})
    assert cfg.point == (0.0, 1.0) and all(isinstance(x, float) for x in cfg.point)
    assert cfg.span == (1.0, 2.0) and cfg.gain == 2 and cfg.free == ("kept", 7)


@pytest.mark.parametrize("overrides, message", [
    ({"mode": "d"}, "mode must be 'a', 'b' or 'c', got 'd'"),
    ({"sign": 0}, "sign must be 1 (up) or -1 (down), got 0"),
    ({"sign": True}, "sign must be 1 (up) or -1 (down), got True"),
    ({"gain": 0}, "gain must be a positive finite number, got 0"),
    ({"gain": True}, "gain must be a positive finite number, got True"),
    ({"gain": float("inf")}, "gain must be a positive finite number, got inf"),
    ({"steps": 2.0}, "steps must be a positive integer, got 2.0"),
    ({"offset": -1}, "offset must be a finite number >= 0, got -1"),
    ({"point": (1, 2, 3)}, "point must be 2 finite numbers, got (1, 2, 3)"),
    ({"axis": [0, 0, 0]}, "axis must be 3 numbers, not all zero, got [0, 0, 0]"),
    ({"span": (-1, 2)}, "span must be >= 0.0 (got low -1.0)"),
    ({"span": (3, 2)}, "span must have low <= high, got (3, 2)"),
    ({"on": 1}, "on must be true or false, got 1"),
    ({"mode": "c", "span": (0, 9)}, "mode 'c' needs span high <= 5, got 9.0"),
])
def test_each_declared_check_names_the_field_and_the_value(overrides, message):
    assert _error(**overrides).startswith("invalid task config: " + message)


def test_every_error_is_reported_at_once_kind_by_kind_then_the_tasks_own():
    text = _error(span=(3, 2), offset=-1, steps=0, mode="d", on="yes", free=1)
    order = ["mode must", "on must", "steps must", "offset must", "span must"]
    assert [text.index(x) for x in order] == sorted(text.index(x) for x in order), text
    assert text.count("; ") == 4
    # The task's rule reads the checked span: skipped while the span is not a valid range.
    assert _error(mode="c", span=(9, 2)) == "invalid task config: span must have low <= high, got (9, 2)"
    assert _error(mode="c", span=(0, 9), steps=0).endswith("; mode 'c' needs span high <= 5, got 9.0")


def test_an_unknown_option_gets_a_did_you_mean_and_the_valid_names():
    with pytest.raises(ValueError) as info:
        build_config(Probe, {}, {"gian": 1.0, "zzz": 0})
    assert str(info.value) == ("unknown task option(s): 'gian' (did you mean 'gain'?), 'zzz'; valid: "
                               + ", ".join(sorted(f.name for f in dataclasses.fields(Probe))))


@pytest.mark.parametrize("module", ["envs.fetch.options", "envs.pusher.options", "envs.screw.options"])
def test_the_shipped_defaults_validate_to_themselves(module):
    import importlib

    for cls, defaults in importlib.import_module(module).TASKS.values():
        cfg = build_config(cls, defaults, {})
        assert cfg.validated() == cfg


def test_a_number_or_a_vector_of_the_fetch_tasks_refuses_a_bool():
    import envs

    for overrides, message in [({"distance_threshold": True}, "distance_threshold must be a positive finite"),
                               ({"target_offset": (True, 0, 0)}, "target_offset must be 3 finite numbers")]:
        with pytest.raises(ValueError, match=message):
            envs.check_options("FetchPush", overrides)


def test_the_controllers_use_the_envs_displacement():
    from envs.fetch import controllers, options

    assert controllers.DISPLACEMENT is options.DISPLACEMENT == 0.05


def test_no_task_package_imports_another():
    tasks = ("fetch", "pusher", "screw")
    for task in tasks:
        folder = os.path.join(ROOT, "envs", task)
        for name in sorted(os.listdir(folder)):
            if not name.endswith(".py"):
                continue
            tree = ast.parse(open(os.path.join(folder, name)).read())
            imported = [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module]
            imported += [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
            others = [m for m in imported for t in tasks if t != task and m.startswith(f"envs.{t}")]
            assert not others, f"envs/{task}/{name} imports {others}"
