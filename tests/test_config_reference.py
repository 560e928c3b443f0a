"""docs/config_reference.md is what tools/config_reference.py writes from the config schema
(rpl_jax/config/schema.py), and it documents every key of every config section."""

import dataclasses
import importlib.util
import os
import re

from rpl_jax import config

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOC = os.path.join(ROOT, "docs", "config_reference.md")
_spec = importlib.util.spec_from_file_location("config_reference", os.path.join(ROOT, "tools", "config_reference.py"))
reference = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(reference)


def _doc() -> str:
    with open(DOC, encoding="utf-8") as f:
        return f.read()


def test_the_checked_in_reference_is_current():
    assert _doc() == reference.render(), (
        "docs/config_reference.md is stale: run `python tools/config_reference.py` and commit the result")


def test_every_field_of_every_section_has_a_row_in_its_section():
    text = _doc()
    for name, cls in config.SECTIONS.items():
        match = re.search(rf"^## `{name}`\n(.*?)(?=^## |\Z)", text, re.M | re.S)
        assert match, f"docs/config_reference.md has no '## `{name}`' section"
        rows = re.findall(r"^\| `([a-z_]+\.[a-z_0-9.]+)` \|", match.group(1), re.M)
        documented = [key for key in rows if key.split(".")[0] == name]
        keys = [key for key, _ in config.leaf_fields(cls, name)]
        assert documented == keys, f"{name}: keys {keys}, rows {documented}"
    assert "| `train.eval.mode` |" in text


def test_every_removed_and_moved_key_has_a_row():
    text = _doc()
    for key in config.RETIRED:
        assert f"| `{key}` |" in text, key
    for key, new in config.MOVED.items():
        assert f"| `{key}` | `{new}` |" in text, key


def test_check_exits_1_on_a_stale_file_and_0_on_a_current_one(tmp_path, capsys):
    out = str(tmp_path / "config_reference.md")
    assert reference.main(["--check", "--output", out]) == 1
    assert "missing" in capsys.readouterr().err
    assert reference.main(["--output", out]) == 0
    assert reference.main(["--check", "--output", out]) == 0
    with open(out, "a", encoding="utf-8") as f:
        f.write("an edit by hand\n")
    assert reference.main(["--check", "--output", out]) == 1
    err = capsys.readouterr().err
    assert "is stale" in err and "python tools/config_reference.py" in err and "-an edit by hand" in err


def test_a_field_without_a_docstring_is_an_error():
    @dataclasses.dataclass(frozen=True)
    class AlgoConfig:  # a new field: the schema's AlgoConfig has no docstring for it
        brand_new_key: int = 1

    try:
        reference.field_docs(AlgoConfig)
    except ValueError as e:
        assert "brand_new_key" in str(e) and "docstring" in str(e)
    else:
        raise AssertionError("a field without a docstring was accepted")
