"""Writes docs/config_reference.md, the reference of every config key, from the schema.

    python tools/config_reference.py           # rewrites docs/config_reference.md
    python tools/config_reference.py --check   # exits 1 if the file is not what this writes

Everything in the reference comes from :mod:`rpl_jax.config`: the sections and fields of its
dataclasses, their types and defaults, the docstring under each field (a field without one is
an error), the allowed values (``CHOICES`` and the range tuples), the traced keys
(``TRACED_KEYS``) and the removed keys (``RETIRED``). The constraints that ``_value_errors``
checks across fields are summarised by hand in :data:`CONSTRAINTS` below, next to the rule
they describe. The task and controller names come from the ``envs`` registry.
``tests/test_config_reference.py`` fails when the checked-in file is stale.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import difflib
import inspect
import os
import sys
import types
import typing

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:  # `python tools/config_reference.py` from a checkout
    sys.path.insert(0, ROOT)

import envs  # noqa: E402  (the registry imports no task module)
from rpl_jax import config as config_lib  # noqa: E402

OUTPUT = os.path.join(ROOT, "docs", "config_reference.md")
COMMAND = "python tools/config_reference.py"

# What rpl_jax.config._value_errors / _placement_errors / divisibility_errors check beyond the
# per-key choices and ranges, one entry per key it concerns.
CONSTRAINTS = {
    "env.name": "a registered task (see [Tasks and controllers](#tasks-and-controllers))",
    "env.controller": "a controller of `env.name`, or null; set exactly when `algo.residual` is true",
    "env.overrides": "the task's options; checked by building the task before anything compiles",
    "env.controller_params": "names and ranges of the controller's tunable parameters; needs `env.controller`",
    "algo.batch_size": "<= `train.buffer_size`; divisible by `train.devices` and by the replay shard count",
    "algo.residual_scale": "(0, 2] or null; a number needs `algo.residual: true`",
    "algo.noise_spread": "0 with `algo.name: sac`",
    "algo.init_alpha": "> 0 with `algo.name: sac` and `algo.learn_alpha: true`",
    "algo.log_std_min": "< `algo.log_std_max`",
    "algo.init_log_std": "in [`algo.log_std_min`, `algo.log_std_max`]",
    "algo.residual": "true needs `env.controller`",
    "algo.effective_residual": "true needs `algo.residual: true`; not with `algo.train_controller`",
    "algo.observe_base": "true needs `algo.residual: true`; not with `algo.train_controller`",
    "algo.train_controller": "true needs `algo.residual: true` and a stateless controller with tunable parameters",
    "algo.target_min": "< `algo.target_max` when both are set",
    "train.num_envs": "divisible by `train.devices` and by the replay shard count",
    "train.num_eval_envs": "divisible by `train.devices`",
    "train.eval_every": "1 when `algo.residual` is true or `train.eval_mode` is `ride`",
    "train.eval_mode": "`ride` needs `train.eval_every: 1`, `train.devices: 1`, `algo.residual: false` and "
                       "`train.keep_best: false`",
    "train.keep_best": "not with `train.eval_mode: ride`",
    "train.devices": "a positive integer or `all`",
    "train.replay_shards": "a positive integer or null; a multiple of `train.devices`",
}


def field_docs(cls: type) -> dict[str, str]:
    """``{field: docstring}`` from the string literal under each field of ``cls``'s body."""
    tree = ast.parse(inspect.getsource(config_lib))
    body = next(node.body for node in tree.body if isinstance(node, ast.ClassDef) and node.name == cls.__name__)
    docs = {}
    for stmt, after in zip(body, body[1:] + [None]):
        if (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name) and isinstance(after, ast.Expr)
                and isinstance(after.value, ast.Constant) and isinstance(after.value.value, str)):
            docs[stmt.target.id] = after.value.value
    missing = [f.name for f in dataclasses.fields(cls) if f.name not in docs]
    if missing:
        raise ValueError(f"rpl_jax/config.py: {cls.__name__} field(s) {', '.join(missing)} have no docstring "
                         "(a string literal on the line after the field); the reference needs one per field")
    return docs


def _cell(text: str) -> str:
    """One Markdown table cell: one line, ``code`` as `code`, pipes and tag-like '<' escaped."""
    text = " ".join(inspect.cleandoc(text).split()).replace("``", "`")
    parts = text.split("`")
    for i in range(0, len(parts), 2):  # outside code spans
        parts[i] = parts[i].replace("<", "&lt;")
    return "`".join(parts).replace("|", "\\|")


def _type_name(hint: typing.Any) -> str:
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        return " \\| ".join("null" if h is type(None) else _type_name(h) for h in typing.get_args(hint))
    return {dict: "mapping"}.get(hint, getattr(hint, "__name__", str(hint)))


def _yaml(value: typing.Any) -> str:
    text = config_lib.safe_dump(value, default_flow_style=True).strip()
    return text.removesuffix("...").strip()


def _default(f: dataclasses.Field) -> str:
    value = f.default_factory() if f.default is dataclasses.MISSING else f.default
    return f"`{_yaml(value)}`"


def _allowed(key: str) -> str:
    parts = []
    if key in config_lib.CHOICES:
        parts.append(", ".join(f"`{c}`" for c in config_lib.CHOICES[key]))
    if key in config_lib._POSITIVE:
        parts.append("> 0")
    if key in config_lib._NON_NEGATIVE:
        parts.append(">= 0")
    if key in config_lib._UNIT:
        parts.append("[0, 1]")
    if key in CONSTRAINTS:
        parts.append(CONSTRAINTS[key])
    return _cell("; ".join(parts))


def _sizing() -> str:
    """The paragraph of rpl_jax.config's module docstring on sizing a run for many envs ('' if none)."""
    for paragraph in inspect.cleandoc(config_lib.__doc__ or "").split("\n\n"):
        if paragraph.startswith("Scaling to"):
            lines = " ".join(paragraph.split()).replace("``", "`")
            body = lines.split(": ", 1)[1] if ": " in lines[:40] else lines
            return _wrap(f"{body[:1].upper()}{body[1:]} (`T` is the task's episode length: a cycle collects one "
                         "episode per env.)")
    return ""


def _wrap(text: str, width: int = 100) -> str:
    lines, line = [], ""
    for word in text.split():
        if line and len(line) + 1 + len(word) > width:
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}" if line else word
    return "\n".join(lines + [line])


INTRO = """\
# Config reference

Generated by `{command}` from `rpl_jax/config.py`; do not edit by hand
(`{command} --check` tells whether this file is current, and the test suite runs that check).

## How a config file is laid out

A config is a YAML file with up to three sections, {sections}. Every key is
optional: a key that the file does not name takes the default below. Validation is strict and
happens before anything compiles: unknown keys (with a did-you-mean), removed keys, wrong types,
values outside their range and impossible combinations are reported together in one error. An
integer is accepted where a float is expected, numbers such as `5e-4` read as floats, every float
must be finite, and a key given twice in one mapping is an error.

```yaml
base: other.yaml            # optional: the config this one extends (path relative to this file)
env:
  name: FetchPush
  controller: imperfect
algo:
  residual: true
  actor_lr: 1.0e-3
train:
  num_envs: 16
accelerator:                # optional: SECTION.KEY: value, applied when JAX runs on a GPU or TPU
  train.num_envs: 512
  algo.batch_size: 1024
```

- `{base}:` names a config file that this one extends; bases may chain, but not in a cycle.
  Mappings (the sections, `accelerator:`, `env.overrides`, `env.controller_params`) merge key by
  key, the extending file's keys winning; any other value is replaced whole.
- `{accelerator}:` holds `SECTION.KEY: value` overrides that apply only when JAX runs on an
  accelerator, so one file is sized both for a CPU (its sections) and for a GPU. The merged
  block of a `base:` chain applies as a whole, so it wins over the sections of every file in the
  chain. Both variants are validated wherever the file is loaded.
- `--set SECTION.KEY=VALUE` (repeatable, e.g. `rpl-jax train CONFIG --set algo.actor_lr=3e-4`)
  overrides any key after the file and its `accelerator:` block; the value is read as YAML, and
  a deeper path reaches into a mapping key (`--set env.overrides.reward_type=dense`).

The order, last one winning: defaults, the `base:` chain, the file's own sections, the
`accelerator:` block (on an accelerator only), then `--set`.

## Which keys a sweep may vary

A sweep file (`rpl-jax sweep SWEEP.yaml`, keys `base`, `set`, `seeds`, `grid`) may put any key of
this reference in its grid. Points that differ only in the **traced** keys (marked in the tables;
{n_traced} keys) and in `train.seed` share one compiled, vmapped call per epoch, together with
their seeds. Any other key changes shapes, the compiled structure, the run length or the device
layout, so points that differ in it form separate groups, compiled and run one after another.

Traced: {traced}.
"""


def render() -> str:
    """The whole reference, deterministic for a given schema and task registry."""
    keys = config_lib.flat(config_lib.Config())
    stale = [key for key in CONSTRAINTS if key not in keys]
    if stale:
        raise ValueError(f"tools/config_reference.py: CONSTRAINTS names {', '.join(stale)}, not config keys")
    traced = set(config_lib.TRACED_KEYS)
    traced_sorted = sorted(traced, key=lambda k: (list(config_lib.SECTIONS).index(k.split(".")[0]), k))
    out = [INTRO.format(command=COMMAND, sections=", ".join(f"`{s}`" for s in config_lib.SECTIONS),
                        base=config_lib.BASE, accelerator=config_lib.ACCELERATOR, n_traced=len(traced),
                        traced=", ".join(f"`{k}`" for k in traced_sorted))]
    sizing = _sizing()
    if sizing:
        out += ["## Sizing for many envs", "", sizing, ""]
    section_docs = field_docs(config_lib.Config)
    for name, cls in config_lib.SECTIONS.items():
        docs = field_docs(cls)
        hints = typing.get_type_hints(cls)
        out += [f"## `{name}`", "", _cell(section_docs[name]), "",
                "| key | type | default | traced | allowed values / range | description |",
                "|---|---|---|---|---|---|"]
        for f in dataclasses.fields(cls):
            key = f"{name}.{f.name}"
            text = _cell(docs[f.name])
            if sizing:
                text = text.replace("(module docstring)", "(see [Sizing for many envs](#sizing-for-many-envs))")
            out.append(f"| `{key}` | {_type_name(hints[f.name])} | {_default(f)} | {'yes' if key in traced else ''} "
                       f"| {_allowed(key)} | {text} |")
        out.append("")
    out += ["## Tasks and controllers", "",
            "The values of `env.name`, and of `env.controller` for each task.", "",
            "| `env.name` | `env.controller` |", "|---|---|"]
    for task in envs.BUILTIN:  # not tasks a process registered (tests' probe tasks)
        out.append(f"| `{task}` | {', '.join(f'`{c}`' for c in envs.controller_names(task)) or '(none)'} |")
    out += ["", "## Removed keys", "",
            "A config that names one of these keys is refused with this explanation; delete the key.", "",
            "| key | what replaced it |", "|---|---|"]
    for key, why in sorted(config_lib.RETIRED.items()):
        out.append(f"| `{key}` | {_cell(why)} |")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="Write (or --check) docs/config_reference.md from rpl_jax/config.py.")
    p.add_argument("--check", action="store_true", help="exit 1 if the file differs from what would be written")
    p.add_argument("--output", default=OUTPUT, help="the file to write or check (default: %(default)s)")
    args = p.parse_args(argv)
    text = render()
    rel = os.path.relpath(args.output)
    if args.check:
        try:
            with open(args.output, encoding="utf-8") as f:
                current = f.read()
        except FileNotFoundError:
            print(f"{rel} is missing; run `{COMMAND}` to write it", file=sys.stderr)
            return 1
        if current == text:
            print(f"{rel} is current")
            return 0
        diff = list(difflib.unified_diff(current.splitlines(), text.splitlines(), f"{rel} (checked in)",
                                         f"{rel} (from rpl_jax/config.py)", lineterm="", n=0))
        shown = "\n".join(diff[:40]) + ("\n..." if len(diff) > 40 else "")
        print(f"{rel} is stale: it does not match the config schema in rpl_jax/config.py.\n"
              f"Run `{COMMAND}` and commit the result.\n{shown}", file=sys.stderr)
        return 1
    with open(args.output, "w", encoding="utf-8") as f:
        f.write(text)
    print(f"wrote {rel}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
