"""The layers of .importlinter hold: tasks below the learner, the learner below running,
running below the commands, and no import cycle between the modules of a package."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def lint(config: str) -> subprocess.CompletedProcess:
    code = textwrap.dedent("""
        import sys
        from importlinter.cli import lint_imports
        sys.exit(lint_imports(config_filename=sys.argv[1], no_cache=True))
    """)
    return subprocess.run([sys.executable, "-c", code, config], cwd=ROOT, capture_output=True, text=True)


def test_the_import_contracts_hold():
    result = lint(".importlinter")
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-2000:]
    assert "2 kept, 0 broken" in result.stdout, result.stdout[-2000:]


def test_the_contracts_catch_a_task_that_imports_the_learner(tmp_path):
    # The same contracts over a copy of the tree in which one task module imports the learner:
    # the check must fail, naming the import (a contract that cannot fail would pass here).
    import shutil

    for package in ("envs", "rpl_jax"):
        shutil.copytree(os.path.join(ROOT, package), tmp_path / package,
                        ignore=shutil.ignore_patterns("__pycache__", "assets"))
    shutil.copy(os.path.join(ROOT, ".importlinter"), tmp_path / ".importlinter")
    task = tmp_path / "envs" / "screw" / "controllers.py"
    task.write_text(task.read_text() + "\nfrom rpl_jax import train  # noqa: E402\n")
    code = textwrap.dedent("""
        import sys
        sys.path.insert(0, sys.argv[2])
        from importlinter.cli import lint_imports
        sys.exit(lint_imports(config_filename=sys.argv[1], no_cache=True))
    """)
    result = subprocess.run([sys.executable, "-c", code, ".importlinter", str(tmp_path)], cwd=tmp_path,
                            capture_output=True, text=True)
    assert result.returncode != 0, result.stdout[-2000:]
    assert "envs.screw.controllers -> rpl_jax.train" in result.stdout, result.stdout[-3000:]
