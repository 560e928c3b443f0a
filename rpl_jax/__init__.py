"""rpl_jax: massively parallel residual policy learning in JAX and MuJoCo MJX."""

__version__ = "0.1.0"
