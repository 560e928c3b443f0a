"""A trained policy as one file that runs without this project (``rpl-jax export``): an ONNX
model (``jax2onnx``) or a serialized ``jax.export`` artifact that plain JAX loads. It holds the
deterministic :meth:`rpl_jax.policy.ResidualPolicy.act` with its parameters inside, batched
over a leading axis, and is checked against the JAX policy as it is written; the contract of
its inputs and outputs: :class:`DeployPolicy` (and docs/deploy.md).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
from typing import Any, Callable

import numpy as np

FORMATS = ("onnx", "jax")
GOAL_KEYS = ("observation", "achieved_goal", "desired_goal")
SIGNATURE_SUFFIX = ".json"
BATCH = "batch"  # the name of the leading axis of every input and output
ONNX_OPSET = 17
CHECK_STEPS = 10  # a stateful controller's check rows carry their state over this many steps
# Largest difference from the JAX policy an export may show on its check, past which
# `rpl-jax export` fails. ONNX runs other float32 kernels: ~1e-6 on well-conditioned rows, up to
# 2e-4 on draws where the float32 policy itself is 1e-3 off its float64 value (the pusher's
# inverse kinematics near a singular pose; docs/deploy.md); a wrong conversion is off by far more.
TOLERANCE = {"onnx": 1e-3, "jax": 1e-5}


def signature_path(out: str) -> str:
    """The sidecar JSON written beside the exported file ``out``."""
    return out + SIGNATURE_SUFFIX


def check_request(policy: str, fmt: str, out: str) -> tuple[str, str | None]:
    """Refuses, before anything is loaded or traced, an unknown ``fmt``, a ``policy`` path that
    holds no exported policy, an ``out`` (or its sidecar) that exists or cannot be written, and
    ``--format onnx`` without ``jax2onnx``. Returns :func:`rpl_jax.export.pick_policy`'s
    ``(policy directory, why)``."""
    import importlib.util

    from envs.validation import unknown_name_error
    from rpl_jax.export import pick_policy
    from rpl_jax.paths import check_out_file

    if fmt not in FORMATS:
        raise unknown_name_error("--format", fmt, FORMATS)
    check_out_file(out)
    check_out_file(signature_path(out), "--out (its sidecar)")
    if fmt == "onnx" and importlib.util.find_spec("jax2onnx") is None:
        raise ValueError("--format onnx needs jax2onnx, which is not installed: pip install 'rpl_jax[onnx]'")
    return pick_policy(policy)


@dataclasses.dataclass
class DeployPolicy:
    """The exported function and its contract.

    What is exported: the observation clip and normalisation, the controller (with the
    config's or the learned parameters), the residual actor's deterministic action (no
    exploration noise), ``algo.residual_scale`` and the clip to [-1, 1].

    - inputs, in this order: a goal-conditioned task's observation as one input per key,
      ``observation``, ``achieved_goal``, ``desired_goal`` (gymnasium-robotics' order; every
      key is an input, used or not), or a flat task's one ``obs``; then a stateful
      controller's state, one input per leaf, ``state.<key>`` (keys sorted, as JAX flattens
      a dict);
    - outputs: ``action`` then ``next_state.<key>`` for each state input;
    - every input and output is ``[batch, ...]`` in the policy's dtypes (float32); the state
      of a new episode is the sidecar's ``initial_state``, broadcast over the batch;
    - the sidecar ``OUT.json`` lists the inputs and outputs (names, shapes, dtypes, in order),
      the initial state, the source policy and the check against the JAX policy.

    A controller whose action depends on the PRNG key (FetchPickAndPlace's ``sticky``) is
    refused: the exported function has no key, and the ONNX random operators would not replay
    JAX's stream anyway.

    Attributes:
      fn: ``fn(*inputs) -> (action, *next_state)``, every array ``[batch, ...]``.
      reference: the same through :meth:`rpl_jax.policy.ResidualPolicy.act` (``jax.vmap``-ed),
        what an export is checked against.
      inputs, outputs: ``[{"name", "shape" (without the batch axis), "dtype"}]`` in order.
      num_obs: how many of the inputs are the observation (the rest is the state).
      initial_state: ``{input name: value}`` of a new episode's controller state.
      obs_stats: per observation input, ``(mean, std)`` to draw check observations from.
      meta: the policy's ``policy.yaml`` (without its config) and its path.
    """

    fn: Callable
    reference: Callable
    inputs: list
    outputs: list
    num_obs: int
    initial_state: dict
    obs_stats: list
    meta: dict


def _leaf_name(prefix: str, path: tuple) -> str:
    parts = [prefix]
    for k in path:
        parts.append(str(getattr(k, "key", getattr(k, "idx", getattr(k, "name", k)))))
    return ".".join(parts)


def _spec(name: str, x: Any) -> dict:
    """``{"name", "shape", "dtype"}`` of an array or a ``jax.ShapeDtypeStruct``."""
    return {"name": name, "shape": [int(d) for d in x.shape], "dtype": str(np.dtype(x.dtype))}


def build(path: str) -> DeployPolicy:
    """The deployable function of the policy directory ``path`` (traced, nothing compiled).

    Raises ``ValueError`` for a controller whose action depends on the PRNG key."""
    import jax

    from rpl_jax.export import load_residual_policy, read_meta

    meta = read_meta(path)
    env, policy = load_residual_policy(path)
    keys, obs_leaves = _obs_inputs(env)
    state_paths, state_tree = jax.tree_util.tree_flatten_with_path(policy.init_cstate())
    state_leaves = [np.asarray(v) for _, v in state_paths]
    state_names = [_leaf_name("state", p) for p, _ in state_paths]
    n_obs = len(obs_leaves)

    def single(*xs):  # one env: (*obs, *state, raw key) -> (action, *next_state)
        obs = dict(zip(keys, xs[:n_obs])) if keys else xs[0]
        cstate = jax.tree_util.tree_unflatten(state_tree, xs[n_obs:-1])
        action, cstate = policy.act(obs, cstate, xs[-1])
        return (action, *jax.tree_util.tree_leaves(cstate))

    specs = [jax.ShapeDtypeStruct(o.shape, o.dtype) for o in obs_leaves]
    specs += [jax.ShapeDtypeStruct(v.shape, v.dtype) for v in state_leaves]
    inner, action_shape = _keyless(single, specs, path, meta)

    def fn(*xs):
        return tuple(jax.vmap(lambda *x: tuple(inner(*x)))(*xs))

    def reference(*xs):
        return tuple(jax.vmap(lambda *x: single(*x, jax.random.PRNGKey(0)))(*xs))

    inputs = [_spec(n, o) for n, o in zip(keys or ["obs"], obs_leaves)]
    inputs += [_spec(n, v) for n, v in zip(state_names, state_leaves)]
    outputs = [_spec("action", action_shape)] + [_spec("next_" + n, v) for n, v in zip(state_names, state_leaves)]
    return DeployPolicy(fn=fn, reference=reference, inputs=inputs, outputs=outputs, num_obs=n_obs,
                        initial_state={n: v.tolist() for n, v in zip(state_names, state_leaves)},
                        obs_stats=_obs_stats(policy.norm, keys), meta={
                            "policy": os.path.abspath(path), **{k: meta.get(k) for k in (
                                "env", "controller", "seed", "epoch", "params_sha256")}})


def _obs_inputs(env: Any) -> tuple[list | None, list]:
    """``(keys, shapes)`` of the observation inputs: a goal task's keys in :data:`GOAL_KEYS`
    order, then any others sorted; ``(None, [shape])`` for a flat observation."""
    import jax

    obs_shape = jax.eval_shape(env.reset, jax.random.key(0)).obs
    if not isinstance(obs_shape, dict):
        return None, [obs_shape]
    keys = [k for k in GOAL_KEYS if k in obs_shape] + sorted(k for k in obs_shape if k not in GOAL_KEYS)
    return keys, [obs_shape[k] for k in keys]


def _keyless(single: Callable, specs: list, path: str, meta: dict) -> tuple[Callable, Any]:
    """``single`` traced on ``specs`` and a raw key, with the key and dead code taken out:
    ``(fn(*inputs) -> outputs, the action's shape)``; ``ValueError`` where the action still
    depends on the key."""
    import jax
    import jax.numpy as jnp
    from jax.extend.core import ClosedJaxpr, jaxpr_as_fun

    closed = jax.make_jaxpr(single)(*specs, jax.ShapeDtypeStruct((2,), jnp.uint32))
    # Dead code out (e.g. a key split nothing uses; jax2onnx would convert it), every observation
    # and state input kept; whether the key is still used tells a stochastic policy.
    dced, used = _dce(closed.jaxpr, len(specs))
    if used[-1]:
        raise ValueError(
            f"{path}: its controller {meta['controller']!r} ({meta['env']}) draws random numbers at every step "
            "(its action depends on the PRNG key); an exported policy is a deterministic function of its inputs, "
            "so export a policy trained over a deterministic controller")
    return jaxpr_as_fun(ClosedJaxpr(dced, closed.consts)), closed.out_avals[0]


def _dce(jaxpr: Any, keep: int) -> tuple[Any, list]:
    """``(jaxpr without dead code, which inputs it uses)``, the first ``keep`` inputs kept."""
    from jax._src.interpreters import partial_eval as pe  # jax has no public dead-code elimination

    n_in = len(jaxpr.invars)
    return pe.dce_jaxpr(jaxpr, [True] * len(jaxpr.outvars), instantiate=[True] * keep + [False] * (n_in - keep))


def _obs_stats(norm: dict, keys: list | None) -> list:
    """``(mean, std)`` per observation input from the normaliser (goals: the goal statistics,
    which saw desired and achieved goals); std at least 0.05, so an untrained normaliser
    still spreads the draws."""

    def one(stats):
        mean = np.asarray(stats.mean, np.float64)
        std = np.sqrt(np.asarray(stats.m2, np.float64) / max(float(stats.count), 1.0))
        return mean, np.maximum(std, 0.05)

    if keys is None:
        return [one(norm["obs"])]
    return [one(norm["observation"] if k == "observation" else norm["goal"]) for k in keys]


def sample_inputs(dp: DeployPolicy, n: int, seed: int = 0) -> list:
    """``n`` rows of inputs: observations drawn around the normaliser's statistics (mean +
    1.5 std N(0, 1)); a stateful controller's state carried by the JAX policy over
    :data:`CHECK_STEPS` steps of ``n / CHECK_STEPS`` rows each from the initial state."""
    import jax

    rng = np.random.default_rng(seed)
    stateful = len(dp.inputs) > dp.num_obs
    steps = min(CHECK_STEPS, n) if stateful else 1
    rows = -(-n // steps)
    obs = [(m + 1.5 * s * rng.standard_normal((steps, rows) + m.shape)).astype(spec["dtype"])
           for (m, s), spec in zip(dp.obs_stats, dp.inputs)]
    state = [np.broadcast_to(np.asarray(dp.initial_state[s["name"]], s["dtype"]), (rows, *s["shape"]))
             for s in dp.inputs[dp.num_obs:]]
    reference = jax.jit(dp.reference)
    chunks = []
    for t in range(steps):
        x = [o[t] for o in obs] + state
        chunks.append(x)
        if t + 1 < steps:
            state = [np.asarray(v) for v in reference(*x)[1:]]
    return [np.concatenate([c[i] for c in chunks])[:n] for i in range(len(dp.inputs))]


def export_onnx(dp: DeployPolicy, out: str) -> dict:
    """Writes ``dp`` as an ONNX model to ``out``; returns what the sidecar records of it."""
    from jax2onnx import to_onnx

    specs = _batched_specs(dp)
    serde = logging.getLogger("onnx_ir.serde")
    level = serde.level
    serde.setLevel(logging.ERROR)  # "value type ... not known": shape hints it drops, not the graph
    try:
        model = to_onnx(dp.fn, specs, model_name="rpl_jax_policy", opset=ONNX_OPSET,
                        input_names=[s["name"] for s in dp.inputs], output_names=[s["name"] for s in dp.outputs])
    finally:
        serde.setLevel(level)
    # jax2onnx's intermediate shape hints disagree with ONNX's inference on some scalars (the
    # runtime warns "Error merging shape info"); the runtime infers them itself.
    del model.graph.value_info[:]
    _write(out, model.SerializeToString())
    return {"opset": ONNX_OPSET, "jax2onnx": _version("jax2onnx")}


def export_jax(dp: DeployPolicy, out: str, platforms: tuple = ("cpu", "cuda")) -> dict:
    """Writes ``dp`` as a serialized ``jax.export`` artifact (lowered for ``platforms``)."""
    import jax
    from jax import export as jax_export

    exported = jax_export.export(jax.jit(dp.fn), platforms=platforms)(*_batched_specs(dp))
    _write(out, bytes(exported.serialize()))
    return {"platforms": list(exported.platforms), "jax": jax.__version__,
            "calling_convention_version": exported.calling_convention_version}


def _batched_specs(dp: DeployPolicy) -> list:
    """The inputs' shapes with a symbolic leading axis :data:`BATCH`."""
    import jax
    from jax import export as jax_export

    b, = jax_export.symbolic_shape(BATCH)
    return [jax.ShapeDtypeStruct((b, *s["shape"]), s["dtype"]) for s in dp.inputs]


def _write(path: str, data: bytes) -> None:
    parent = os.path.dirname(os.path.abspath(path))
    os.makedirs(parent, exist_ok=True)
    tmp = os.path.join(parent, f".{os.path.basename(path)}.tmp-{os.getpid()}")
    with open(tmp, "wb") as f:
        f.write(data)
    os.replace(tmp, path)


def _version(package: str) -> str | None:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(package)
    except PackageNotFoundError:
        return None


def load_onnx(path: str) -> Callable:
    """``run(*inputs) -> outputs`` of an exported ONNX model on onnxruntime's CPU provider."""
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.log_severity_level = 3
    session = ort.InferenceSession(path, options, providers=["CPUExecutionProvider"])
    names = [i.name for i in session.get_inputs()]
    return lambda *xs: session.run(None, dict(zip(names, xs)))


def load_jax(path: str) -> Callable:
    """``run(*inputs) -> outputs`` of a serialized ``jax.export`` artifact (plain JAX)."""
    from jax import export as jax_export

    with open(path, "rb") as f:
        exported = jax_export.deserialize(bytearray(f.read()))
    return lambda *xs: exported.call(*xs)


def max_differences(dp: DeployPolicy, run: Callable, inputs: list) -> dict:
    """``{output name: max |exported - JAX|}`` over ``inputs``; an entry that is NaN in both
    counts as equal, NaN in one only as ``inf`` (see :func:`nonfinite_rows`)."""
    import jax

    want = jax.jit(dp.reference)(*inputs)
    got = run(*inputs)
    out = {}
    for s, g, w in zip(dp.outputs, got, want):
        g, w = np.asarray(g, np.float64), np.asarray(w, np.float64)
        diff = np.where((g == w) | (np.isnan(g) & np.isnan(w)), 0.0, np.abs(g - w))
        out[s["name"]] = float(np.max(np.nan_to_num(diff, nan=np.inf), initial=0.0))
    return out


def nonfinite_rows(dp: DeployPolicy, inputs: list) -> int:
    """Rows of ``inputs`` where the JAX policy's action is not finite (a draw outside what the
    controller's geometry admits, e.g. an unreachable arm pose)."""
    import jax

    action = np.asarray(jax.jit(dp.reference)(*inputs)[0])
    return int(np.sum(~np.isfinite(action.reshape(len(action), -1)).all(axis=-1)))


def export(policy: str, fmt: str, out: str, check: int = 1000) -> dict:
    """Exports the policy at ``policy`` (a run or a policy directory: :func:`check_request`) as
    ``fmt`` to ``out`` and its sidecar, checked against the JAX policy on ``check`` rows of
    :func:`sample_inputs` (0: not checked; ONNX unchecked where onnxruntime is missing).
    Returns the sidecar's contents."""
    import importlib.util

    path, _ = check_request(policy, fmt, out)
    dp = build(path)
    written = export_onnx(dp, out) if fmt == "onnx" else export_jax(dp, out)
    signature = {
        "format": fmt, "file": os.path.basename(out), **written, "source": dp.meta,
        "batch_axis": f"every input and output has a leading axis {BATCH!r} of any size (1 for one env)",
        "inputs": [{**s, "shape": [BATCH, *s["shape"]]} for s in dp.inputs],
        "outputs": [{**s, "shape": [BATCH, *s["shape"]]} for s in dp.outputs],
        "initial_state": dp.initial_state,
        "action_range": [-1.0, 1.0],
    }
    if check and (fmt == "jax" or importlib.util.find_spec("onnxruntime") is not None):
        run = load_onnx(out) if fmt == "onnx" else load_jax(out)
        inputs = sample_inputs(dp, check)
        diffs = max_differences(dp, run, inputs)
        signature["check"] = {"rows": int(check), "max_abs_diff": diffs, "nonfinite_rows": nonfinite_rows(dp, inputs),
                              "inputs": "observations drawn around the normaliser's statistics"
                                        + (f", the state carried over {CHECK_STEPS} steps"
                                           if len(dp.inputs) > dp.num_obs else "")}
    elif check:
        signature["check"] = "not checked: onnxruntime is not installed (pip install 'rpl_jax[onnx]')"
    with open(signature_path(out), "w") as f:
        json.dump(signature, f, indent=1)
        f.write("\n")
    return signature


def run_export(policy: str, fmt: str, out: str, check: int) -> int:
    """``rpl-jax export``: :func:`export`, then what was written and how close it came. A check
    beyond :data:`TOLERANCE` is an error (the files stay, to inspect)."""
    import sys

    path, why = check_request(policy, fmt, out)
    if why:
        print(why, file=sys.stderr)
    sig = export(path, fmt, out, check=check)
    shapes = lambda specs: ", ".join(f"{s['name']} [{', '.join(map(str, s['shape']))}]" for s in specs)  # noqa: E731
    print(f"wrote {out} ({fmt}) and {signature_path(out)}")
    print(f"inputs  {shapes(sig['inputs'])}")
    print(f"outputs {shapes(sig['outputs'])}")
    done = sig.get("check")
    if not isinstance(done, dict):
        print(done or "not checked")
        return 0
    print(f"checked on {done['rows']} observations against the JAX policy: max abs difference "
          + ", ".join(f"{k} {v:.3g}" for k, v in done["max_abs_diff"].items())
          + (f" ({done['nonfinite_rows']} row(s) where the JAX policy's action is not finite)"
             if done["nonfinite_rows"] else ""))
    worst = max(done["max_abs_diff"].values())
    if not worst <= TOLERANCE[fmt]:
        raise ValueError(f"{out} differs from the JAX policy by up to {worst:.3g}, more than {TOLERANCE[fmt]:g}: "
                         "do not deploy it (the files are kept to inspect)")
    return 0
