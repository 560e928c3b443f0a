"""Markdown tables and a plot from the benchmark JSON files; time-to-success from run dirs.

  python benchmarks/report.py                                  # everything under benchmarks/results/
  python benchmarks/report.py benchmarks/results/h100 --plot benchmarks/throughput_h100.png
  python benchmarks/report.py --time-to runs/push_rpl runs/push_scratch peer_sac.json

Throughput mode reads every ``*.json`` under the given files / folders and recognises the
formats of ``env_throughput.py`` (rows ``kind`` raw / raw_full_solver / env+controller), ``train_throughput.py``
(rows with ``utd`` and ``env_steps_per_second``), ``her_throughput.py`` (rows ``kind``
her_sample / her_sample_normalise / update) and ``peer_brax.py`` (``summary`` + ``evals``);
other JSON files are listed as skipped. It prints markdown tables (throughput against
num_envs: raw physics, env + controller, full training and the peer, with their ratios at
the same device, task, num_envs and solver settings; HER sampling; the update step) and writes a PNG of env
steps/s against num_envs (matplotlib: ``pip install '.[plot]'``; ``--plot ''`` skips it).

Solver settings (``physics``: substeps, timestep, Newton and line-search iterations) key every
ceiling, so a training row is divided only by ceilings of the physics it ran. ``env_throughput.py``
writes them in its meta; ``train_throughput.py`` in each row. For a training or peer file
without them they are inferred: the settings of the ceilings measured at the task's defaults
on the same device and task, with the file's ``env.overrides`` applied. When those
defaults are not one setting (files from before and after a default changed), the row gets
no ratio rather than a wrong one.

``--time-to`` mode reads run directories (their ``metrics.csv``, searched recursively, so a
sweep folder gives one line per run), ``metrics.csv`` files, or ``peer_brax.py`` JSON files,
and prints, for each threshold (default 0.9 and 0.95 eval success), the env steps (per seed)
and the cumulative wall-clock seconds at the first epoch that reaches it: the median over
seeds, "not reached" where the median seed did not reach it (a seed that never reached it
counts as infinitely late). ``wall_s`` in ``metrics.csv`` is the wall-clock of each whole
(vmapped, all seeds together) epoch call, so epoch 0 holds the compile; the column "excl.
compile" replaces epoch 0's time with the median of the later epochs. For a peer file the wall
clock is the time since brax's ``train()`` was called (its compiles included).

Exit status: 0, or 2 when nothing readable was found (or matplotlib is missing for the plot).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
from collections import defaultdict

from rpl_jax.config import MOVED

DEFAULT_RESULTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")
DEFAULT_PLOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "throughput_vs_num_envs.png")
HER_KINDS = ("her_sample", "her_sample_normalise", "update", "updates_cycle")
PHYSICS_KEYS = ("n_substeps", "timestep", "solver_iterations", "ls_iterations")  # env_throughput.PHYSICS_KEYS (no jax here)
UNKNOWN = "unknown"  # physics of a legacy row that its folder cannot settle: no ratio


# ---------------------------------------------------------------------------------------------
# Formatting
def fmt_int(x) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:,.0f}"


def fmt(x, digits: int = 2) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{digits}f}"


def table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def ratio(a, b):
    return a / b if a is not None and b else None


def short_device(name: str) -> str:
    name = str(name or "?")
    for key in ("H100", "H200", "A100", "L4", "T4", "V100"):
        if key in name:
            return key
    return name


# ---------------------------------------------------------------------------------------------
# Reading the throughput JSON files
def find_json(paths: list[str]) -> list[str]:
    out = []
    for p in paths:
        if os.path.isdir(p):
            for root, _, files in os.walk(p):
                out += [os.path.join(root, f) for f in sorted(files) if f.endswith(".json")]
        elif os.path.isfile(p):
            out.append(p)
        else:
            print(f"report: {p}: no such file or folder", file=sys.stderr)
    return sorted(set(out))


def classify(doc) -> str | None:
    if not isinstance(doc, dict):
        return None
    if "summary" in doc and "evals" in doc:
        return "peer"
    rows = doc.get("rows")
    if not isinstance(rows, list) or not rows or not all(isinstance(r, dict) for r in rows):
        return None
    kinds = {r.get("kind") for r in rows}
    if kinds <= {"raw", "raw_full_solver", "env+controller"}:
        return "env"
    if kinds <= set(HER_KINDS):
        return "her"
    if all("env_steps_per_second" in r and "utd" in r for r in rows):
        return "train"
    return None


def display_path(path: str) -> str:
    """``path`` relative to the working directory when inside it, else absolute."""
    rel = os.path.relpath(os.path.abspath(path))
    return os.path.abspath(path) if rel.startswith("..") else rel


def load(paths: list[str]):
    """``{"env": [...], "train": [...], "her": [...], "peer": [...]}`` rows (each tagged with
    ``device`` and ``source``), and the skipped files."""
    data = defaultdict(list)
    skipped = []
    for path in find_json(paths):
        try:
            with open(path) as f:
                doc = json.load(f)
        except (OSError, ValueError) as e:
            skipped.append((path, f"unreadable: {e}"))
            continue
        kind = classify(doc)
        source = display_path(path)
        if kind is None:
            skipped.append((path, "not a throughput benchmark file"))
            continue
        meta = doc.get("meta", {}) or {}
        device = short_device(meta.get("device"))
        if kind == "peer":
            s = doc["summary"]
            data["peer"].append(dict(s, device=device, source=source, evals=doc.get("evals", []),
                                     error=doc.get("error"), physics=None,
                                     env_overrides=dict(meta.get("env_overrides") or {})))
            continue
        for r in doc["rows"]:
            row = dict(r, device=device, source=source, meta=meta)
            if kind == "env":
                row["physics"] = physics_key(meta)
            elif kind == "train":
                row["physics"] = physics_key(r.get("physics") or {})
                given = parse_set(meta.get("set") or [])
                prefix = "env.overrides."
                row["env_overrides"] = {k[len(prefix):]: v for k, v in given.items() if k.startswith(prefix)}
                row.setdefault("eval_mode", given.get("train.eval.mode", "phase"))
            data[kind].append(row)
    settle_physics(data)
    return data, skipped


def physics_key(d: dict):
    """``(n_substeps, timestep, solver_iterations, ls_iterations)``, or None when ``d`` lacks one."""
    if not all(k in d for k in PHYSICS_KEYS):
        return None
    return tuple(float(d[k]) if k == "timestep" else int(d[k]) for k in PHYSICS_KEYS)


def _value(text: str):
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


def parse_set(entries: list[str]) -> dict:
    """A ``--set KEY=VALUE ...`` list as ``{KEY: value}`` (numbers parsed; the last one wins; a
    moved key, as a record may name it, at its place now: ``rpl_jax.config.MOVED``)."""
    out = {}
    for e in entries:
        key, sep, value = str(e).partition("=")
        if sep:
            out[MOVED.get(key.strip(), key)] = _value(value.strip())
    return out


def settle_physics(data) -> None:
    """Infers the physics of training and peer rows that do not record it (see the module
    docstring): the one setting of the default-settings ceilings of the device and task, with the
    row's overrides applied, else ``UNKNOWN``."""
    defaults = defaultdict(set)
    for r in data.get("env", []):
        if not r.get("overrides"):
            defaults[(r["device"], r.get("env", "?"))].add(r["physics"])
    for kind in ("train", "peer"):
        for r in data.get(kind, []):
            if r.get("physics") is not None:
                continue
            found = defaults.get((r["device"], r.get("env", "?")), set())
            if len(found) != 1:
                r["physics"] = UNKNOWN
                continue
            (base,) = found
            over = {k: v for k, v in r.get("env_overrides", {}).items() if k in PHYSICS_KEYS}
            if base is None:
                r["physics"] = None if not over else UNKNOWN
                continue
            settings = dict(zip(PHYSICS_KEYS, base), **over)
            r["physics"] = physics_key(settings)


def physics_label(p) -> str:
    """"4 / 8" (Newton / line-search iterations), with the substeps when not 20 x 2 ms."""
    if p is None or p == UNKNOWN:
        return "?"
    n, dt, it, ls = p
    step = "" if (n, round(dt, 6)) == (20, 0.002) else f", {n} x {dt * 1000:g} ms"
    return f"{it} / {ls}{step}"


# ---------------------------------------------------------------------------------------------
# Tables
def env_index(env_rows):
    """``(device, env, num_envs, physics) -> {"raw": row, "env+controller": row}`` (the fastest
    row of each kind when several files measured the same point)."""
    idx = defaultdict(dict)
    for r in env_rows:
        key = (r["device"], r.get("env", "?"), int(r["num_envs"]), r.get("physics"))
        old = idx[key].get(r["kind"])
        if old is None or r["steps_per_second"] > old["steps_per_second"]:
            idx[key][r["kind"]] = r
    return idx


def env_table(idx) -> str:
    rows = []
    for (device, env, n, physics), kinds in sorted(idx.items(), key=lambda kv: (kv[0][:3], str(kv[0][3]))):
        raw, full, ec = kinds.get("raw"), kinds.get("raw_full_solver"), kinds.get("env+controller")
        raw_s = raw["steps_per_second"] if raw else None
        full_s = full["steps_per_second"] if full else None
        ec_s = ec["steps_per_second"] if ec else None
        comp = f"{fmt(raw.get('compile_seconds') if raw else None, 1)} / {fmt(ec.get('compile_seconds') if ec else None, 1)}"
        src = ", ".join(sorted({k["source"] for k in kinds.values()}))
        rows.append([device, env, fmt_int(n), physics_label(physics), fmt_int(raw_s), fmt_int(full_s), fmt_int(ec_s),
                     fmt(ratio(ec_s, raw_s)), fmt(ratio(ec_s, full_s)), comp, src])
    return table(["device", "env", "num_envs", "solver iterations / ls", "raw physics steps/s", "raw, full solver steps/s",
                  "env + controller steps/s", "env/raw", "env/raw full solver", "compile s (raw / env)", "source"], rows)


def _lookup(idx, row, kind):
    """The ceiling ``kind`` at ``row``'s device, task, num_envs and physics (None if unmeasured)."""
    if row.get("physics") == UNKNOWN:
        return None
    key = (row["device"], row.get("env"), int(row.get("num_envs", 0)), row.get("physics"))
    r = idx.get(key, {}).get(kind)
    return r["steps_per_second"] if r else None


def train_label(r) -> str:
    """``ddpg residual``, with ``, ride`` for the riding evaluation (``train.eval.mode``)."""
    mode = r.get("eval_mode", "phase")
    return f"{r.get('algo', '?')}{' residual' if r.get('residual') else ''}{'' if mode == 'phase' else f', {mode}'}"


def train_table(train_rows, idx) -> str:
    rows = []
    for r in sorted(train_rows, key=lambda r: (r["device"], r.get("env", ""), r.get("algo", ""), r["num_envs"])):
        s = r["env_steps_per_second"]
        raw, full, ec = (_lookup(idx, r, k) for k in ("raw", "raw_full_solver", "env+controller"))
        label = train_label(r)
        rows.append([r["device"], r.get("env", "?"), label, fmt_int(r["num_envs"]), physics_label(r.get("physics")),
                     fmt(r.get("utd"), 1),
                     fmt_int(r.get("batch_size")), fmt_int(s), fmt(ratio(s, ec)), fmt(ratio(s, raw)), fmt(ratio(s, full)),
                     fmt(r.get("first_epoch_seconds_with_compile"), 1), fmt(r.get("eval_success")), r["source"]])
    return table(["device", "env", "learner", "num_envs", "solver iterations / ls", "UTD", "batch", "training env steps/s",
                  "/ env+controller", "/ raw", "/ raw full solver", "first epoch s (with compile)", "eval success",
                  "source"], rows)


def peer_table(peer_rows, idx) -> str:
    rows = []
    for r in sorted(peer_rows, key=lambda r: (r["device"], r.get("env", ""), r.get("algo", ""), r.get("num_envs", 0))):
        s = r.get("env_steps_per_second")
        n = r.get("num_envs", 0)
        raw, ec = _lookup(idx, r, "raw"), _lookup(idx, r, "env+controller")
        status = r.get("stopped", "?") + (" (error)" if r.get("error") else "")
        rows.append([r["device"], r.get("env", "?"), r.get("algo", "?"), fmt_int(n), fmt(r.get("utd"), 1),
                     fmt_int(s), fmt(ratio(s, ec)), fmt(ratio(s, raw)), fmt_int(r.get("env_steps")),
                     fmt(r.get("total_wall_s"), 0), fmt(r.get("final_eval_success")),
                     fmt(r.get("best_eval_success")), status, r["source"]])
    return table(["device", "env", "peer", "num_envs", "UTD", "training env steps/s (steady)", "/ env+controller",
                  "/ raw", "env steps run", "wall s", "final eval success", "best eval success", "stopped",
                  "source"], rows)


def kernels_per_iteration(row) -> float | None:
    """Kernels per iteration of a traced row: the busiest device line's events over ``inner``
    (``her_throughput.py --trace``); None without a device trace."""
    planes = (row.get("trace_summary") or {}).get("planes", {})
    counts = [line["events"] for name, lines in planes.items() if name.startswith("/device:") for line in lines.values()]
    return max(counts) / row["inner"] if counts and row.get("inner") else None


def her_tables(her_rows) -> str:
    out = []
    samples = [r for r in her_rows if r["kind"] == "her_sample"]
    if samples:
        rows = [[r["device"], r.get("strategy", "?"), fmt_int(r["buffer_transitions"]), fmt_int(r["batch_size"]),
                 fmt_int(r["transitions_per_second"]), fmt(r["per_iteration_us"], 1), fmt(r.get("compile_seconds"), 1),
                 r["source"]]
                for r in sorted(samples, key=lambda r: (r["device"], r["buffer_transitions"], r["batch_size"]))]
        out.append("### HER sampling (`rpl_jax.her.sample`, jitted, inside a scan)\n\n" + table(
            ["device", "strategy", "buffer transitions", "batch", "relabelled transitions/s", "us per sample",
             "compile s", "source"], rows))
    upd = defaultdict(dict)
    for r in her_rows:
        if r["kind"] in ("her_sample_normalise", "update", "updates_cycle"):
            upd[(r["device"], r["source"], r["buffer_transitions"], r["batch_size"])][r["kind"]] = r
    if upd:
        # The plain sample at the same point, when measured.
        plain = {(r["device"], r["source"], r["buffer_transitions"], r["batch_size"]): r for r in samples}
        rows = []
        for key, kinds in sorted(upd.items()):
            device, source, buf, b = key
            u, sn, s = kinds.get("update"), kinds.get("her_sample_normalise"), plain.get(key)
            c = kinds.get("updates_cycle")
            kernels = [kernels_per_iteration(r) if r else None for r in (u, c)]
            rows.append([device, u.get("algo", "?") if u else "?", fmt_int(buf), fmt_int(b),
                         fmt(s["per_iteration_us"], 1) if s else "-", fmt(sn["per_iteration_us"], 1) if sn else "-",
                         fmt(u["per_iteration_us"], 1) if u else "-", fmt_int(u["updates_per_second"]) if u else "-",
                         fmt_int(u["transitions_per_second"]) if u else "-",
                         f"{fmt(c['per_iteration_us'], 1)} ({c.get('sample_chunk', '?')})" if c else "-",
                         " / ".join(fmt(k, 1) for k in kernels) if any(k is not None for k in kernels) else "-",
                         fmt(u.get("compile_seconds"), 1) if u else "-", source])
        out.append("### Update step (`rpl_jax.train.update`: HER sample + normalise + learner update)\n\n" + table(
            ["device", "learner", "buffer transitions", "batch", "sample us", "sample + normalise us", "update us",
             "updates/s", "transitions/s", "cycle us per update (chunk)", "kernels per update (update / cycle)",
             "compile s (update)", "source"], rows))
    return "\n\n".join(out)


# ---------------------------------------------------------------------------------------------
# Plot
def plot(data, idx, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series = defaultdict(list)
    for (device, env, n, physics), kinds in idx.items():
        for kind, r in kinds.items():
            label = {"raw": "raw physics", "raw_full_solver": "raw physics, full solver"}.get(kind, "env + controller")
            series[(device, env, label, physics_label(physics))].append((n, r["steps_per_second"]))
    for r in data.get("train", []):
        series[(r["device"], r.get("env", "?"), f"training {train_label(r)}", physics_label(r.get("physics")))].append(
            (r["num_envs"], r["env_steps_per_second"], r.get("utd")))
    for r in data.get("peer", []):
        if r.get("env_steps_per_second"):
            series[(r["device"], r.get("env", "?"), f"peer {r.get('algo', '?')}", physics_label(r.get("physics")))].append(
                (r["num_envs"], r["env_steps_per_second"], r.get("utd")))
    if not series:
        raise ValueError("no throughput rows to plot")
    fig, ax = plt.subplots(figsize=(7.5, 5))
    styles = {"raw physics": "o-", "raw physics, full solver": "o:", "env + controller": "s-"}
    for (device, env, label, solver), pts in sorted(series.items()):
        best, utd = {}, {}
        for n, s, *rest in pts:
            if s > best.get(n, 0.0):
                best[n], utd[n] = s, (rest[0] if rest else None)
        xs = sorted(best)
        ax.plot(xs, [best[x] for x in xs], styles.get(label, "^--"), label=f"{device} {env} [{solver}]: {label}")
        for x in xs:  # training rows: the UTD each point ran (it falls with num_envs at fixed updates)
            if utd[x] is not None:
                ax.annotate(f"UTD {fmt(utd[x], 1)}", (x, best[x]), textcoords="offset points", xytext=(4, -10), fontsize=6)
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel("num_envs")
    ax.set_ylabel("env (control) steps per second")
    ax.set_title("Throughput against num_envs")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def throughput_report(args) -> int:
    paths = args.paths or [DEFAULT_RESULTS]
    data, skipped = load(paths)
    if not any(data.values()):
        print(f"report: no benchmark JSON found under {', '.join(paths)}", file=sys.stderr)
        for path, why in skipped:
            print(f"  skipped {path}: {why}", file=sys.stderr)
        return 2
    idx = env_index(data.get("env", []))
    parts = [f"## Throughput against num_envs (from {', '.join(paths)})"]
    if idx:
        parts.append("### Raw physics and env + controller (control steps/s)\n\n" + env_table(idx))
    if data.get("train"):
        parts.append("### Full training (collection, replay, HER, updates, evaluation)\n\n" + train_table(data["train"], idx))
    if data.get("peer"):
        parts.append("### Peer: brax's trainers on our task\n\n" + peer_table(data["peer"], idx))
    if data.get("her"):
        parts.append(her_tables(data["her"]))
    if skipped:
        parts.append("Skipped: " + "; ".join(f"`{p}` ({why})" for p, why in skipped))
    text = "\n\n".join(parts) + "\n"
    print(text)
    if args.md:
        with open(args.md, "w") as f:
            f.write(text)
    if args.plot:
        try:
            plot(data, idx, args.plot)
        except ImportError:
            print("report: matplotlib is missing: pip install '.[plot]' (or pass --plot '')", file=sys.stderr)
            return 2
        except ValueError as e:
            print(f"report: no plot: {e}", file=sys.stderr)
        else:
            print(f"plot: {args.plot}")
    return 0


# ---------------------------------------------------------------------------------------------
# Time to success
def read_metrics_csv(path: str) -> dict[int, list[dict]]:
    """``{seed: rows sorted by epoch}`` with floats for epoch, env_steps, wall_s, eval_success."""
    seeds = defaultdict(list)
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        need = {"seed", "wall_s", "env_steps", "epoch", "eval_success"}
        missing = need - set(reader.fieldnames or [])
        if missing:
            raise ValueError(f"{path}: missing column(s) {', '.join(sorted(missing))}")
        for r in reader:
            seeds[int(float(r["seed"]))].append({k: float(r[k]) for k in need})
    return {s: sorted(rows, key=lambda r: r["epoch"]) for s, rows in seeds.items()}


def _median(xs: list[float]) -> float:
    xs = sorted(xs)
    if not xs:
        return math.inf
    m = len(xs) // 2
    return xs[m] if len(xs) % 2 else (xs[m - 1] + xs[m]) / 2


def first_index(successes: list[float], thr: float, window: int = 1) -> int | None:
    """Index of the first evaluation where the mean of the last ``window`` evaluations is
    >= thr (NaN entries, epochs skipped by ``train.eval.every``, do not count); None when
    never. ``window`` 1 is the first single evaluation reaching it (noisy with few episodes)."""
    recent: list[float] = []
    for i, s in enumerate(successes):
        if math.isnan(s):
            continue
        recent = (recent + [s])[-window:]
        if len(recent) == window and sum(recent) / window >= thr:
            return i
    return None


def first_hits(rows: list[dict], thr: float, window: int = 1) -> tuple[float, float, float]:
    """(env_steps, cumulative wall s, cumulative wall s with epoch 0 at the later median) at
    the epoch :func:`first_index` finds; infinities when never."""
    i = first_index([r["eval_success"] for r in rows], thr, window)
    if i is None:
        return math.inf, math.inf, math.inf
    later = [r["wall_s"] for r in rows if r["epoch"] >= 1]
    steady0 = _median(later) if later else rows[0]["wall_s"]
    upto = rows[:i + 1]
    cum = sum(r["wall_s"] for r in upto)
    cum_x = sum(steady0 if r["epoch"] == 0 else r["wall_s"] for r in upto)
    return rows[i]["env_steps"], cum, cum_x


def time_to_rows(path: str, thresholds: list[float], window: int = 1) -> list[dict]:
    """One dict per (run, threshold)."""
    out = []
    if path.endswith(".json"):
        with open(path) as f:
            doc = json.load(f)
        if classify(doc) != "peer":
            raise ValueError("not a peer_brax.py result")
        evals = [e for e in doc["evals"] if e.get("eval_success") is not None]
        for thr in thresholds:
            i = first_index([e["eval_success"] for e in evals], thr, window)
            hit = None if i is None else evals[i]
            out.append({"run": display_path(path), "seeds": 1, "threshold": thr, "reached": int(hit is not None),
                        "env_steps": hit["env_steps"] if hit else math.inf,
                        "wall_s": hit["wall_s"] if hit else math.inf, "wall_s_excl_compile": None,
                        "best": max((e["eval_success"] for e in evals), default=None)})
        return out
    seeds = read_metrics_csv(path)
    for thr in thresholds:
        hits = [first_hits(rows, thr, window) for rows in seeds.values()]
        reached = sum(math.isfinite(h[0]) for h in hits)
        run = os.path.dirname(path) if os.path.basename(path) == "metrics.csv" else path
        out.append({"run": display_path(run),
                    "seeds": len(hits), "threshold": thr, "reached": reached,
                    "env_steps": _median([h[0] for h in hits]), "wall_s": _median([h[1] for h in hits]),
                    "wall_s_excl_compile": _median([h[2] for h in hits]),
                    # NaN where train.eval.every skipped the evaluation
                    "best": max((r["eval_success"] for rows in seeds.values() for r in rows
                                 if not math.isnan(r["eval_success"])), default=math.nan)})
    return out


def find_runs(paths: list[str]) -> list[str]:
    runs = []
    for p in paths:
        if os.path.isdir(p):
            found = [os.path.join(root, "metrics.csv") for root, _, files in os.walk(p) if "metrics.csv" in files]
            if not found:
                print(f"report: {p}: no metrics.csv inside", file=sys.stderr)
            runs += sorted(found)
        elif os.path.isfile(p):
            runs.append(p)
        else:
            print(f"report: {p}: no such file or folder", file=sys.stderr)
    return runs


def time_to_report(args) -> int:
    runs = find_runs(args.time_to)
    rows, errors = [], []
    for path in runs:
        try:
            rows += time_to_rows(path, args.thresholds, args.window)
        except (OSError, ValueError, KeyError) as e:
            errors.append(f"{path}: {e}")
    for e in errors:
        print(f"report: {e}", file=sys.stderr)
    if not rows:
        print("report: no readable run", file=sys.stderr)
        return 2

    def cell(x, f):
        if x is None:
            return "-"
        return "not reached" if not math.isfinite(x) else f(x)

    body = [[r["run"], fmt(r["threshold"]), f"{r['reached']}/{r['seeds']}", cell(r["env_steps"], fmt_int),
             cell(r["wall_s"], lambda v: fmt(v, 1)), cell(r["wall_s_excl_compile"], lambda v: fmt(v, 1)),
             fmt(r["best"])] for r in rows]
    what = "the first epoch reaching it" if args.window == 1 else f"the first epoch whose last {args.window} evaluations average it"
    text = (f"## Time to eval success (median over seeds of {what})\n\n" + table(
        ["run", "eval success >=", "seeds reached", "env steps (per seed)", "wall s (cumulative, with compile)",
         "wall s (excl. compile)", "best eval success"], body) + "\n")
    print(text)
    if args.md:
        with open(args.md, "w") as f:
            f.write(text)
    if args.json:
        clean = [{k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in r.items()} for r in rows]
        print(json.dumps({"time_to": clean}))
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("paths", nargs="*", help=f"JSON files or folders (default {DEFAULT_RESULTS})")
    p.add_argument("--plot", default=DEFAULT_PLOT, help="PNG path of the throughput plot ('' for none)")
    p.add_argument("--md", default=None, help="also write the markdown here")
    p.add_argument("--time-to", nargs="+", metavar="RUN", default=None,
                   help="run dirs / metrics.csv / peer JSON files: time to the success thresholds")
    p.add_argument("--thresholds", type=float, nargs="+", default=[0.9, 0.95])
    p.add_argument("--window", type=int, default=1,
                   help="--time-to: compare the mean of the last N evaluations (epochs, or a peer's evaluations)")
    p.add_argument("--json", action="store_true", help="--time-to: also print one JSON line")
    args = p.parse_args(argv)
    if args.window < 1:
        p.error(f"--window must be a positive integer, got {args.window}")
    if args.time_to:
        if args.paths:
            p.error("--time-to takes its runs as its own arguments; drop the positional paths")
        return time_to_report(args)
    return throughput_report(args)


if __name__ == "__main__":
    sys.exit(main())
