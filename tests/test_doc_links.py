"""Every repository path the user-facing documents name exists: the README, RESULTS.md,
NOTES.md, docs/ and pretrained/README.md (backticked paths and markdown links)."""

import glob
import os
import re

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOCS = ["README.md", "benchmarks/RESULTS.md", "benchmarks/NOTES.md", "pretrained/README.md",
        *sorted(os.path.relpath(p, ROOT) for p in glob.glob(os.path.join(ROOT, "docs", "*.md")))]
TOP = ("rpl_jax/", "envs/", "configs/", "benchmarks/", "docs/", "tests/", "tools/", "pretrained/", ".ci/")
PATH = re.compile(r"(?<![\w./-])((?:%s)[\w./*{},<>-]*)" % "|".join(re.escape(t) for t in TOP))
LINK = re.compile(r"\]\(([^)#\s]+)\)")


def _placeholder(path):
    """A pattern or a path with a name to fill in (RUN, TASK_NAME, seed_S, ...), not a file."""
    if re.search(r"-v\d+$", path):  # a registered env id (rpl_jax/FetchPush-v0), not a file
        return True
    return any(c in path for c in "*{}<>") or re.search(r"[A-Z]{2,}|seed_S\b|_N\b|\bN/", path) is not None


def _exists(path):
    """A file or folder, or an output stem whose files exist (``--out plots/x`` writes x.png)."""
    full = os.path.join(ROOT, path)
    return os.path.exists(full) or bool(glob.glob(glob.escape(full) + ".*"))


def _mentions(doc):
    text = open(os.path.join(ROOT, doc)).read()
    for span in re.findall(r"`([^`]+)`", text):  # inline code, commands included
        for m in PATH.finditer(span):
            yield m.group(1).rstrip(".,:;")
    for m in LINK.finditer(text):
        target = m.group(1)
        if not re.match(r"[a-z]+://", target):
            yield os.path.normpath(os.path.join(os.path.dirname(doc), target))


@pytest.mark.parametrize("doc", [d for d in DOCS if os.path.exists(os.path.join(ROOT, d))])
def test_every_named_path_exists(doc):
    missing = sorted({p for p in _mentions(doc) if not _placeholder(p) and not _exists(p)})
    assert not missing, f"{doc} names paths that do not exist: {missing}"


def test_the_checker_finds_a_missing_path(tmp_path):
    doc = tmp_path / "x.md"
    doc.write_text("see `configs/nowhere.yaml` and [a plot](plots/none.png), not `configs/TASK/*.yaml`\n")
    found = set(_mentions(str(doc)))
    assert "configs/nowhere.yaml" in found
    assert not _placeholder("configs/nowhere.yaml") and _placeholder("configs/TASK/*.yaml")
