"""benchmarks/trace_summary.py: the busy time of a trace line counts nested events once, and a
real CPU trace of a jitted function is summarised with its calls."""

import os
import sys

import jax
import jax.numpy as jnp
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "benchmarks"))
import trace_summary  # noqa: E402


def test_union_counts_nested_and_overlapping_intervals_once():
    assert trace_summary.union_ns([]) == 0
    assert trace_summary.union_ns([(0, 10), (2, 5)]) == 10  # nested
    assert trace_summary.union_ns([(0, 10), (5, 15), (20, 30)]) == 25  # overlap, then a gap
    assert trace_summary.union_ns([(20, 30), (0, 10), (10, 12)]) == 22  # unsorted, touching


def test_line_summary_ranks_names_by_total_time():
    events = [("a", 0, 10), ("b", 0, 4), ("a", 20, 10), ("c", 40, 1)]
    line = trace_summary.summarise_line(events, top=2)
    assert line["events"] == 4 and line["span_s"] == pytest.approx(41e-9)
    assert line["busy_s"] == pytest.approx(21e-9)  # [0,10] holds b, then [20,30], [40,41]
    assert [t["name"] for t in line["top"]] == ["a", "b"]
    assert line["top"][0]["count"] == 2 and line["top"][0]["mean_us"] == pytest.approx(0.01)


def test_a_cpu_trace_of_three_calls(tmp_path):
    @jax.jit
    def traced_matmul(x):
        return jnp.tanh(x @ x).sum()

    x = jnp.ones((64, 64))
    traced_matmul(x).block_until_ready()  # compile outside the capture
    with jax.profiler.trace(str(tmp_path)):
        for _ in range(3):
            traced_matmul(x).block_until_ready()
    summary = trace_summary.summarise(str(tmp_path), top=50)
    calls = [t for lines in summary["planes"].values() for line in lines.values() for t in line["top"]
             if t["name"] == "PjitFunction(traced_matmul)"]
    # jax records each call as one or two nested PjitFunction events (version-dependent)
    assert calls and calls[0]["count"] in (3, 6)
    for lines in summary["planes"].values():
        for line in lines.values():
            assert 0 <= line["busy_s"] <= line["span_s"] + 1e-12


def test_no_trace_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="no \\*.xplane.pb under"):
        trace_summary.summarise(str(tmp_path))
