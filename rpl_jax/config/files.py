"""Config files: YAML read strictly (exponent floats, no repeated keys), ``base:`` chains,
the ``accelerator:`` block, ``--set SECTION.KEY=VALUE`` overrides and YAML dumps; :func:`load`
reads a file into a validated :class:`~rpl_jax.config.schema.Config`."""

from __future__ import annotations

import dataclasses
import io
import os
import re
from typing import Any, Callable, Iterable

import yaml

from envs.validation import shown
from rpl_jax.config.checks import from_dict
from rpl_jax.config.schema import Config, EnvConfig, nested_copy, with_moved_keys


# YAML 1.1 (PyYAML) reads a number with an exponent but no dot, or an unsigned exponent
# ("5e-1", "1e3", "1.0e3"), as a string; YAML 1.2 and Python read it as a float. The project's
# loader reads it as a float wherever a config value is read (files, --set, sweep grids, the
# accelerator block), and its dumper quotes a string of that form so that it reads back as one.
_EXP_FLOAT = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")
_MERGE_TAG = "tag:yaml.org,2002:merge"


class DuplicateKeyError(yaml.constructor.ConstructorError):
    """A mapping names one key twice (PyYAML would keep the last value silently)."""

    def __init__(self, key: Any, first: yaml.Mark, again: yaml.Mark):
        super().__init__(None, None, f"duplicate key {shown(key)}", again)
        self.key, self.first, self.again = key, (first.line + 1, first.column + 1), (again.line + 1, again.column + 1)


class Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that reads exponent floats such as ``5e-1`` as floats and refuses
    a mapping that repeats a key (:class:`DuplicateKeyError`)."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            first: dict = {}
            for key_node, _ in node.value:
                if key_node.tag == _MERGE_TAG:  # '<<: *base' keys may be overridden: not duplicates
                    continue
                try:
                    key = self.construct_object(key_node, deep=True)
                    hash(key)
                except (TypeError, yaml.YAMLError):
                    continue  # an unhashable key: the base class reports it
                if key in first:
                    raise DuplicateKeyError(key, first[key], key_node.start_mark)
                first[key] = key_node.start_mark
        return super().construct_mapping(node, deep=deep)


class Dumper(yaml.SafeDumper):
    """``yaml.SafeDumper`` whose plain scalars read back through :class:`Loader` unchanged."""


for _cls in (Loader, Dumper):
    _cls.add_implicit_resolver("tag:yaml.org,2002:float", _EXP_FLOAT, list("-+0123456789."))


def safe_dump(data: Any, **kwargs) -> str:
    """``yaml.safe_dump`` with :class:`Dumper` (what :func:`yaml_value` / :func:`read_yaml` read back)."""
    return yaml.dump(data, Dumper=Dumper, **kwargs)


def _duplicate(e: DuplicateKeyError) -> str:
    return (f"duplicate key {shown(e.key)} at line {e.again[0]}, column {e.again[1]} (first at line {e.first[0]}, "
            f"column {e.first[1]}); a key may appear once per mapping")


def yaml_value(text: str, what: str) -> Any:
    """``text`` parsed as YAML by :class:`Loader` (a ``--set`` value, an inline mapping); a
    syntax error or a repeated key is a ``ValueError`` naming ``what`` and the text."""
    try:
        return yaml.load(text, Loader=Loader)
    except DuplicateKeyError as e:
        raise ValueError(f"{what}: {shown(text)}: {_duplicate(e)}") from None
    except yaml.YAMLError as e:
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise ValueError(f"{what}: {shown(text)} is not valid YAML ({problem})") from None
    except RecursionError:
        raise ValueError(f"{what}: {shown(text)} is nested too deeply to read") from None


def read_text(path: str, advice: str, encoding: str = "utf-8") -> str:
    """The text of the file ``path``; a file that cannot be read, or is not UTF-8 (naming the
    first bad byte, its line and offset, then ``advice``), is a ``ValueError`` naming it."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise ValueError(f"cannot read {path}: {e.strerror}") from None
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as e:
        line = data[:e.start].count(b"\n") + 1
        raise ValueError(f"{path}: not UTF-8 text (byte 0x{data[e.start]:02x} at line {line}, byte offset "
                         f"{e.start}){advice}") from None


def read_yaml(path: str) -> Any:
    """A YAML file's content (read by :class:`Loader`); a missing or unreadable file, one that
    is not UTF-8, a YAML syntax error or a repeated mapping key is a ``ValueError`` naming
    the file."""
    text = read_text(path, "; save the file as UTF-8", encoding="utf-8-sig")
    stream = io.StringIO(text)
    stream.name = path  # YAML's error marks name the file
    try:
        return yaml.load(stream, Loader=Loader)
    except DuplicateKeyError as e:
        raise ValueError(f"{path}: {_duplicate(e)}") from None
    except yaml.YAMLError as e:
        raise ValueError(f"{path} is not valid YAML: {e}") from None
    except RecursionError:
        raise ValueError(f"{path}: nested too deeply to read (is it a config file?)") from None


# Optional top-level block of a config file: ``SECTION.KEY: value`` overrides applied when
# JAX runs on an accelerator (GPU/TPU), so one file is sized for a CPU and for a GPU.
ACCELERATOR = "accelerator"


# Optional top-level key of a config file: the path (relative to the file) of a config it
# extends. The file's own sections and ``accelerator:`` entries win key by key over the base's;
# the merged ``accelerator:`` block then applies on an accelerator as for any file.
BASE = "base"


def _merge(base: dict, child: dict) -> dict:
    """``child`` over ``base``: mappings (sections, ``accelerator:``, ``env.overrides``...)
    merge key by key, anything else is replaced."""
    out = dict(base)
    for k, v in child.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def read_config(path: str, _chain: tuple[str, ...] = ()) -> dict:
    """A config file's content with its ``base:`` chain merged in (no validation yet)."""
    real = os.path.realpath(path)
    if real in _chain:
        cycle = " -> ".join(list(_chain[_chain.index(real):]) + [real])
        raise ValueError(f"{path}: base: configs extend each other in a cycle: {cycle}")
    raw = read_yaml(path)
    if raw is None:
        raise ValueError(f"{path}: the config file is empty (a config names at least its env; see configs/)")
    if not isinstance(raw, dict):
        raise ValueError(f"{path}: a config must be a mapping, got {type(raw).__name__}")
    if BASE not in raw:
        return raw
    raw = dict(raw)
    base = raw.pop(BASE)
    if not isinstance(base, str) or not base:
        raise ValueError(f"{path}: base: expected the path of a config file (relative to {path}), got {shown(base)}")
    return _merge(read_config(os.path.join(os.path.dirname(path), base), _chain + (real,)), raw)


def apply_overrides(raw: dict, overrides: Iterable[str]) -> dict:
    """``["algo.actor_lr=3e-4", "env.overrides.reward_type=dense"]`` applied to a nested
    mapping (values parsed as YAML). Returns a new mapping."""
    raw = to_nested(raw)
    errors = []
    for item in overrides:
        path, sep, text = item.partition("=")
        keys = [k.strip() for k in path.split(".")]  # ' train . epochs' is train.epochs
        if not sep or len(keys) < 2 or not all(keys):
            errors.append(f"--set {shown(item)}: expected SECTION.KEY=VALUE")
            continue
        node = raw
        for k in keys[:-1]:
            child = node.get(k)
            if child is None:
                child = node[k] = {}
            if not isinstance(child, dict):
                errors.append(f"--set {shown(item)}: {k} is not a mapping")
                break
            node = child
        else:
            try:
                node[keys[-1]] = yaml_value(text, f"--set {path.strip()}")
            except ValueError as e:
                errors.append(str(e))
    if errors:
        raise ValueError(f"{len(errors)} override error(s):\n  " + "\n  ".join(errors))
    return raw


def to_nested(cfg: Config | dict) -> dict:
    """A deep copy as plain nested dicts (for YAML dumps and overrides)."""
    if isinstance(cfg, Config):
        return dataclasses.asdict(cfg)
    return nested_copy(cfg)


def load(path: str | None, overrides: Iterable[str] = (), *, check_env: bool = True,
         check_task: Callable[[EnvConfig], str | None] | None = None, backend: str | None = None,
         saved: bool = False) -> Config:
    """Reads a YAML file (or defaults when ``path`` is None) with its ``base:`` chain,
    applies overrides, validates (see :func:`from_dict` and :func:`resolve`). ``saved``: the
    file is a resolved config a run wrote (its ``config.yaml``), whose moved keys read at their
    place now (:func:`~rpl_jax.config.schema.with_moved_keys`)."""
    raw = {} if path is None else read_config(path)
    if saved:
        raw = with_moved_keys(raw)
    return resolve(raw, overrides, check_env=check_env, check_task=check_task, backend=backend)


def resolve(raw: dict, overrides: Iterable[str] = (), *, check_env: bool = True,
            check_task: Callable[[EnvConfig], str | None] | None = None, backend: str | None = None) -> Config:
    """The :class:`Config` of a config file's content ``raw``: the ``accelerator:`` block
    applied when JAX runs on an accelerator, then ``overrides`` (``KEY=VALUE``, they win).
    ``backend`` ("cpu", "gpu", ...) names the platform instead of asking JAX's default
    backend, which starts one (a multi-host run validates its config before joining)."""
    raw = dict(raw)
    accel = raw.pop(ACCELERATOR, None)
    overrides = list(overrides)
    if accel is None:
        return from_dict(apply_overrides(raw, overrides), check_env=check_env, check_task=check_task)
    if not isinstance(accel, dict) or not all(isinstance(k, str) for k in accel):
        raise ValueError(f"{ACCELERATOR}: expected a mapping of SECTION.KEY: value, got {shown(accel)}")
    accel_overrides = [f"{k}={safe_dump(v, default_flow_style=True).strip().removesuffix('...').strip()}"
                       for k, v in accel.items()]
    # Both variants are validated wherever the file is loaded; the user's --set wins in both.
    on_accel = from_dict(apply_overrides(raw, accel_overrides + overrides), check_env=check_env, check_task=check_task)
    on_cpu = from_dict(apply_overrides(raw, overrides), check_env=check_env, check_task=check_task)
    if backend is None:
        backend = default_backend()
    return on_cpu if backend == "cpu" else on_accel


def _accelerator_plugin_installed() -> bool:
    """Whether a JAX accelerator backend could be loaded: a PJRT plugin (the ``jax_plugins``
    namespace package or entry point group, as jax finds them: CUDA, ROCm, Metal...) or libtpu.
    Found by name, without importing anything."""
    import importlib.metadata
    import importlib.util

    if importlib.util.find_spec("libtpu") is not None:
        return True
    try:
        if importlib.util.find_spec("jax_plugins") is not None:
            return True
    except (ImportError, ValueError):
        pass
    return bool(importlib.metadata.entry_points(group="jax_plugins"))


def default_backend() -> str:
    """``jax.default_backend()``, without importing jax (about 1 s) where the answer can only be
    "cpu": ``JAX_PLATFORMS`` names the CPU first, or no accelerator plugin is installed
    (:func:`_accelerator_plugin_installed`). A process that already imported jax asks it."""
    import sys

    if "jax" not in sys.modules:
        platforms = os.environ.get("JAX_PLATFORMS", "").strip()
        if platforms.split(",")[0].strip().lower() == "cpu" or not (platforms or _accelerator_plugin_installed()):
            return "cpu"
    import jax

    return jax.default_backend()


def dump(cfg: Config) -> str:
    """The resolved config as YAML."""
    return safe_dump(to_nested(cfg), sort_keys=False)
