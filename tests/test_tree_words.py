"""Tracked files speak to a user, not about how the project was developed.

Every text file that git tracks is searched for phrases that date a statement to the work that
produced it rather than say what is true now: numbered work sessions and issues, numbered work
runs ("in run N", "(run N"), the internal labels of the source reports (cite those by authors
or title: Chen, Dai and Kövecses' pusher paper, the Twist-RL report, the Residual Policy
Learning report), and words about how machines were obtained. File names are checked for work
rounds and runs (a suffix like ``_s`` or ``_run`` with a number). A failure lists every hit as
``path:line: text`` so each can be rephrased: keep the fact, drop the history (a measurement
says where it was made, e.g. "measured on a 2-core CPU", not when).

This file is searched too: its examples are written with a ``~`` inside each phrase, taken out
before they are checked, so that it does not hold the phrases it forbids.
Outside a git checkout (an unpacked sdist) there is no list of tracked files; the test skips.
"""

from __future__ import annotations

import os
import re
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# Binary and image files are not read (SVG is text, but an image: its labels are the plot's).
SKIP_SUFFIXES = (".png", ".jpg", ".jpeg", ".gif", ".svg", ".webp", ".ico", ".pdf", ".npz", ".npy", ".gz", ".tgz",
                 ".zip", ".whl", ".msgpack", ".pkl", ".stl", ".obj")

_N = r"\d+(?:-\d+)?"  # a number, or a range of numbers ("3-4")
CONTENT = {
    "numbered work session": rf"\bsessions?[\s-]+{_N}",
    "numbered issue": r"\bissues?\s+#?\d+|\bissue-\d+|\bissue\s+#\d+",
    "source report's internal label": r"\bseed\s+00\d\b",
    # A numbered run of the work, not a count of things to run ("run 5 seeds" is fine).
    "numbered work run": (rf"\b(?:in|from|of|since|until|before|after|than)\s+runs?\s+{_N}\b"
                          rf"|\(runs?\s+{_N}\b"
                          rf"|\bruns?\s+{_N}(?:'s\b|[):;,]|\.(?!\d)|\s+(?:had|was|ran|did|saw|showed)\b|$)"),
    "how a machine was obtained": r"\bdevice\s+calls?\b|\blent\b|\bwhen\s+a\s+GPU\s+was\s+available\b",
    "the project's brief": r"\bproject\s+brief\b",
    "an early-version remark": r"\bfirst\s+version\b",
    "file name of a work round or run": r"\b\w+_s\d+\.(?:png|svg|json|jsonl|csv|yaml|log|txt)\b|\b\w+_run\d+\b",
}
CONTENT_RE = [(what, re.compile(p, re.IGNORECASE)) for what, p in CONTENT.items()]
# On a path: "_s24." / "_s24_" (a work round), "_run4" (a run), a leading "s15_" and "issue4".
NAME_RE = re.compile(r"_s\d+[._]|_run\d+|(?:^|/)s\d+_|issue-?\d", re.IGNORECASE)


def tracked_files() -> list[str]:
    try:
        done = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, timeout=30)
    except (OSError, subprocess.SubprocessError) as e:
        pytest.skip(f"git is not available ({e}); the tracked files cannot be listed")
    if done.returncode != 0:
        pytest.skip(f"{ROOT} is not a git checkout; the tracked files cannot be listed")
    return sorted(p for p in done.stdout.decode("utf-8", "surrogateescape").split("\0") if p)


def text_lines(path: str) -> list[str] | None:
    """The file's lines, or None for a binary, image, missing or non-UTF-8 file."""
    if path.lower().endswith(SKIP_SUFFIXES):
        return None
    try:
        with open(os.path.join(ROOT, path), "rb") as f:
            data = f.read()
    except OSError:  # tracked but deleted in the working tree
        return None
    if b"\0" in data[:8192]:
        return None
    try:
        return data.decode("utf-8").splitlines()
    except UnicodeDecodeError:
        return None


def hits(path: str, lines: list[str]) -> list[str]:
    out = []
    for n, line in enumerate(lines, 1):
        for what, rx in CONTENT_RE:
            for m in rx.finditer(line):
                out.append(f"{path}:{n}: {what}: {m.group(0)!r} in {line.strip()[:140]!r}")
    return out


def report(found: list[str], title: str) -> str:
    per_file: dict[str, int] = {}
    for h in found:
        per_file[h.split(":", 1)[0]] = per_file.get(h.split(":", 1)[0], 0) + 1
    counts = ", ".join(f"{p} ({n})" for p, n in sorted(per_file.items()))
    return f"{len(found)} {title} in {len(per_file)} file(s): {counts}\n" + "\n".join(found)


def test_no_development_history_in_tracked_text():
    found = []
    for path in tracked_files():
        lines = text_lines(path)
        if lines is not None:
            found += hits(path, lines)
    assert not found, report(found, "development-history phrase(s)")


def test_no_work_rounds_in_tracked_file_names():
    found = [f"{p}:0: file name: {NAME_RE.search(p).group(0)!r}" for p in tracked_files() if NAME_RE.search(p)]
    assert not found, report(found, "file name(s) of work rounds or runs")


def _spelled(texts: list[str]) -> list[str]:
    """The examples below with their ``~`` taken out (see the module docstring)."""
    return [t.replace("~", "") for t in texts]


@pytest.mark.parametrize("text", _spelled([
    "measured in ses~sion 16 on the CPU", "Ses~sion 27's trace", "ses~sions 27-28's code", "iss~ue 6",
    "iss~ue #8", "the iss~ue-2 runs", "se~ed 000 figure 2b", "in r~un 4,", "(r~un 1)", "FetchPush r~un 4: wide",
    "r~uns 3-4's losses", "r~un 2 had", "one job per devi~ce call", "on a le~nt GPU", "the proj~ect brief",
    "the fir~st version of", "push_success_h200_~s24.png", "push_success_~run1",
]))
def test_patterns_catch(text):
    assert hits("x", [text]), text


@pytest.mark.parametrize("text", _spelled([
    "r~un 5 seeds", "r~uns 3 epochs of 2 seeds", "a pytest ses~sion fixture", "once per test ses~sion",
    "seed 0's actor", "the 5-seed run", "rpl-jax train ... --seeds 5", "iss~ues a warning", "the run's axis",
    "each r~un 2.5 min", "a run of 16 epochs", "sessionless", "prevalent", "se~ed 0010", "runs/push_rpl",
]))
def test_patterns_spare(text):
    assert not hits("x", [text]), hits("x", [text])
