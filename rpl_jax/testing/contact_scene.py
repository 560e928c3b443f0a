"""A primitive contact scene for tests of solver-level code: a slider pushes a free box across a
floor (Newton solver, pyramidal friction cones), so the constraint solver has contacts and
friction to resolve at every substep. It compiles in seconds where a Fetch task takes tens."""

from __future__ import annotations

import jax
import jax.numpy as jnp

XML = """
<mujoco model="pushed_box">
  <option timestep="0.002" iterations="4" ls_iterations="4" solver="Newton"/>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="pusher" pos="-0.2 0 0.05">
      <joint name="slide" type="slide" axis="1 0 0" damping="1"/>
      <geom type="sphere" size="0.04" mass="1"/>
    </body>
    <body name="box" pos="0 0 0.05">
      <freejoint/>
      <geom type="box" size="0.05 0.05 0.05" mass="0.5" friction="1 0.005 0.0001"/>
    </body>
  </worldbody>
  <actuator><motor joint="slide" gear="20"/></actuator>
</mujoco>
"""


def pushed_box(n: int, tolerance: float | None = None):
    """``(mjx_model, batched mjx data [n])``: the box at rest on the floor, the pusher 0.11 m
    behind it with full forward control, and each env's pusher offset by 1 mm so the batch is
    not ``n`` copies. ``tolerance`` (e.g. 0: every solver iteration runs) overrides the model's."""
    import mujoco
    from envs.mjx_quiet import mjx

    m = mujoco.MjModel.from_xml_string(XML)
    if tolerance is not None:
        m.opt.tolerance = tolerance
    model = mjx.put_model(m)
    d = mjx.make_data(model)
    d = jax.vmap(lambda i: d.replace(qpos=d.qpos.at[0].set(0.001 * i), ctrl=jnp.ones_like(d.ctrl)))(
        jnp.arange(n, dtype=jnp.float32))
    return model, d
