"""A small JSON summary of a JAX profiler trace: where the device's time went, by op name.

  python benchmarks/trace_summary.py TRACE_DIR --top 30 --out summary.json

A trace folder (``jax.profiler.trace(DIR)``) holds one ``*.xplane.pb`` per capture; the newest
is read with ``jax.profiler.ProfileData``. For every plane (``/device:GPU:0``, ``/host:CPU``, ...)
and every line of it that has events (a GPU stream, "XLA Ops", a host thread), the summary gives:

- ``events``: how many; ``span_s``: first start to last end; ``busy_s``: the union of the
  events' intervals (nested or overlapping events count once), so ``busy_s / span_s`` is how
  much of the window that line was doing something; ``mean_event_us``;
- ``top``: the ``--top`` names with the most total time (``total_s``, ``count``, ``mean_us``).

Device streams full of microsecond kernels with a low busy share mean the work is bound by
launches and the chain between them, not by arithmetic. The full trace is often too large to
copy back from a remote GPU machine; this summary is small (``epoch_breakdown.py --trace``
writes it into its JSON).
"""

from __future__ import annotations

import argparse
import collections
import glob
import json
import os


def union_ns(intervals: list[tuple[float, float]]) -> float:
    """Total length of the union of ``(start, end)`` intervals (nested or overlapping parts once)."""
    total, cur_start, cur_end = 0.0, None, None
    for start, end in sorted(intervals):
        if cur_end is None or start > cur_end:
            if cur_end is not None:
                total += cur_end - cur_start
            cur_start, cur_end = start, end
        else:
            cur_end = max(cur_end, end)
    if cur_end is not None:
        total += cur_end - cur_start
    return total


def newest_xplane(trace_dir: str) -> str:
    paths = glob.glob(os.path.join(trace_dir, "**", "*.xplane.pb"), recursive=True)
    if not paths:
        raise FileNotFoundError(f"no *.xplane.pb under {trace_dir!r}: is it a jax.profiler.trace folder?")
    return max(paths, key=os.path.getmtime)


def summarise_line(events, top: int) -> dict:
    """The figures of one trace line from its ``(name, start_ns, duration_ns)`` events."""
    by_name: dict[str, list] = collections.defaultdict(lambda: [0, 0.0])  # name -> [count, total ns]
    intervals = []
    for name, start, duration in events:
        entry = by_name[name]
        entry[0] += 1
        entry[1] += duration
        intervals.append((start, start + duration))
    span = max(e for _, e in intervals) - min(s for s, _ in intervals)
    ranked = sorted(by_name.items(), key=lambda kv: -kv[1][1])[:top]
    return {
        "events": len(intervals),
        "span_s": span * 1e-9,
        "busy_s": union_ns(intervals) * 1e-9,
        "mean_event_us": sum(t for _, t in by_name.values()) / len(intervals) * 1e-3,
        "top": [{"name": n, "count": c, "total_s": t * 1e-9, "mean_us": t / c * 1e-3} for n, (c, t) in ranked],
    }


def summarise(trace_dir: str, top: int = 30) -> dict:
    """The summary (see the module docstring) of the newest capture under ``trace_dir``."""
    from jax.profiler import ProfileData

    path = newest_xplane(trace_dir)
    data = ProfileData.from_file(path)
    planes = {}
    for plane in data.planes:
        lines = {}
        for line in plane.lines:
            events = [(ev.name, ev.start_ns, ev.duration_ns) for ev in line.events]
            if events:
                lines[line.name] = summarise_line(events, top)
        if lines:
            planes[plane.name] = lines
    return {"xplane": path, "planes": planes}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("trace_dir")
    p.add_argument("--top", type=int, default=30, help="names kept per line (default 30)")
    p.add_argument("--out", default=None, help="JSON path (default: print)")
    args = p.parse_args(argv)
    if args.top < 1:
        p.error(f"--top must be >= 1, got {args.top}")
    summary = summarise(args.trace_dir, args.top)
    text = json.dumps(summary, indent=1)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
    else:
        print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
