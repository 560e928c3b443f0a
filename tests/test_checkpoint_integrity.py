"""A checkpoint whose array files changed after they were written is refused on resume, naming
the arrays, even where orbax decodes the changed bytes without complaint (a flipped bit inside
a chunk of weights restores as another weight)."""

import glob
import os
import shutil

import numpy as np
import pytest
import yaml

from rpl_jax import checkpoint
from rpl_jax.commands.main import main
from rpl_jax.testing import probe_cli


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    probe_cli.register()
    tmp = tmp_path_factory.mktemp("integrity")
    path = tmp / "tiny.yaml"
    cfg = probe_cli.tiny_config(epochs=1)
    cfg["algo"].update(hidden=256, depth=2)  # large kernels: a flip in their chunks restores silently
    path.write_text(yaml.safe_dump(cfg))
    out = tmp / "run"
    assert main(["train", str(path), "--out", str(out)]) == 0
    return out


def flip_silently(run_dir):
    """Flips one bit of an array file such that orbax still restores the state, with other
    values; returns the paths of the arrays that changed."""
    saved, meta = checkpoint.read_state(str(run_dir))
    assert checkpoint.changed_arrays(saved, meta["digests"]) == []
    files = sorted(glob.glob(os.path.join(str(run_dir), checkpoint.DIRNAME, "*", "state", "**", "d", "*"),
                   recursive=True), key=os.path.getsize, reverse=True)
    for name in files:
        data = bytearray(open(name, "rb").read())
        for frac in [k / 17 for k in range(1, 17)]:
            i = int(len(data) * frac)
            data[i] ^= 0x10
            open(name, "wb").write(bytes(data))
            try:
                state, _ = checkpoint.read_state(str(run_dir))
            except Exception:  # noqa: BLE001 - this flip broke decoding: orbax reports that itself
                state = None
            if state is not None:
                changed = checkpoint.changed_arrays(state, meta["digests"])
                if changed:
                    return changed
            data[i] ^= 0x10
            open(name, "wb").write(bytes(data))
    raise AssertionError("no silent flip found")


def test_a_flipped_bit_that_orbax_restores_is_refused(run, tmp_path, capsys):
    copy = tmp_path / "copy"
    shutil.copytree(run, copy)
    changed = flip_silently(copy)
    capsys.readouterr()
    assert main(["train", "--resume", str(copy)]) == 2
    err = capsys.readouterr().err
    assert "cannot be read" in err and "differ from what was written" in err and changed[0] in err, err
    # The untouched run resumes (one more epoch).
    assert main(["train", "--resume", str(run), "--set", "train.epochs=2"]) == 0


def test_digests_cover_every_array():
    nested = {"a": {"b": np.arange(6, dtype=np.float32).reshape(2, 3), "c": np.float32(1.5)}, "k": np.zeros((0,))}
    d = checkpoint.digests(nested)
    assert sorted(d) == ["a/b", "a/c", "k"]
    nested["a"]["b"][1, 2] = np.nextafter(np.float32(5), np.float32(6))  # one ulp
    assert checkpoint.changed_arrays(nested, d) == ["a/b"]
