"""``algo.sac.init_log_std``: the SAC residual's exploration width at initialisation."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rpl_jax import config
from rpl_jax.networks import GaussianActor, tanh_gaussian_sample


def _actor_out(init_log_std):
    actor = GaussianActor((32, 32), 4, zero_last=True, init_log_std=init_log_std)
    x = jax.random.normal(jax.random.key(1), (64, 10))
    params = actor.init(jax.random.key(0), x)
    return params, actor.apply(params, x)


def test_zero_last_layer_starts_at_the_configured_std_and_a_zero_mean():
    _, (mean, log_std) = _actor_out(-1.5)
    np.testing.assert_array_equal(mean, 0.0)
    np.testing.assert_allclose(log_std, -1.5)
    # the sampled residual's spread follows: std 1 before tanh gives |tanh(u)| ~ 0.6, std 0.22 ~ 0.18
    r = jax.vmap(lambda k: tanh_gaussian_sample(k, mean[0], log_std[0])[0])(jax.random.split(jax.random.key(2), 4000))
    assert 0.15 < float(jnp.mean(jnp.abs(r))) < 0.21


def test_the_offset_shifts_log_std_only_and_the_default_adds_nothing():
    x = jax.random.normal(jax.random.key(1), (64, 10))
    plain = GaussianActor((32, 32), 4, zero_last=False, log_std_max=10.0)  # no clip in the way
    params = plain.init(jax.random.key(0), x)  # random last layer: log_std far from 0
    mean0, log_std0 = plain.apply(params, x)
    mean1, log_std1 = GaussianActor((32, 32), 4, zero_last=False, log_std_max=10.0, init_log_std=0.7).apply(params, x)
    np.testing.assert_array_equal(mean1, mean0)
    np.testing.assert_allclose(log_std1, log_std0 + 0.7, rtol=0, atol=1e-6)
    assert float(jnp.max(jnp.abs(log_std0))) > 0.01


def test_init_log_std_outside_the_clip_range_is_one_clear_error():
    with pytest.raises(ValueError, match=r"algo.sac.init_log_std: must be in \[algo.sac.log_std_min, algo.sac.log_std_max\] = \[-20.0, 2.0\], got 3.0"):
        config.load(None, ["algo.name=sac", "algo.sac.init_log_std=3.0"], check_env=False)


def test_null_means_std_one_from_scratch_and_a_fifth_for_a_residual():
    # The residual explores about 0.2 of its range, as DDPG's noise does; explicit values win.
    algo = lambda *sets: config.load(None, list(sets), check_env=False).algo  # noqa: E731
    residual = ("algo.residual=true", "env.controller=imperfect")
    assert config.init_log_std(algo("algo.name=sac")) == 0.0
    assert config.init_log_std(algo("algo.name=sac", *residual)) == pytest.approx(np.log(0.2))
    assert config.init_log_std(algo("algo.name=sac", *residual, "algo.sac.init_log_std=-0.5")) == -0.5
    assert config.init_log_std(algo("algo.name=ddpg", *residual)) == 0.0  # SAC's alone


def test_a_null_std_outside_the_clip_range_names_the_value_in_force():
    with pytest.raises(ValueError, match=r"algo.sac.init_log_std: .* got null \(in force: -1.609\)"):
        config.load(None, ["algo.name=sac", "algo.residual=true", "env.controller=imperfect", "algo.sac.log_std_min=-1.0"],
                    check_env=False)
