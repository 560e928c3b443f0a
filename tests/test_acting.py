"""rpl-jax rollout and render pick what acts by one function (rpl_jax.commands.acting): the
same choices and the same errors for both, raised before anything is built."""

from types import SimpleNamespace

import pytest

from rpl_jax.commands.acting import acting


def args(**kw):
    return SimpleNamespace(**{"env": None, "controller": None, "policy": None, "overrides": [], **kw})


@pytest.mark.parametrize("kw, match", [
    ({}, "give --env NAME"),
    ({"env": "FetchPush", "params": "{push_gain: 0.3}"}, "--params sets a controller's parameters"),
    ({"env": "NoSuchTask"}, "NoSuchTask"),
    ({"policy": "anything", "controller": "imperfect"}, "--policy brings its own controller"),
    ({"policy": "anything", "params": "{push_gain: 0.3}"}, "--policy brings its own controller"),
])
def test_bad_combinations_are_one_error(kw, match):
    with pytest.raises(ValueError, match=match):
        acting(args(**kw))


def test_a_controller_and_random_actions():
    ctrl = acting(args(env="FetchReach", controller="p"))
    assert (ctrl.env_name, ctrl.label) == ("FetchReach", "p") and ctrl.env.action_size == 4
    rand = acting(args(env="FetchReach"))
    assert rand.label == "random"
    # render has no --params: its namespace lacks the attribute, and acting reads it as absent.
    assert not hasattr(args(env="FetchReach"), "params")
