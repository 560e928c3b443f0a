"""Config and sweep files, ``--set`` values and metrics CSVs as people write them: exponent
floats, repeated keys, other encodings, wrong types, over-long grid names, cut rows."""

import pytest
import yaml

from rpl_jax import config, plots, sweep


@pytest.mark.parametrize("text, want", [("5e-1", 0.5), ("1e3", 1000.0), ("-2E-4", -2e-4), ("1.0e3", 1000.0),
                                        ("+3e+2", 300.0), (".5e1", 5.0)])
def test_exponent_floats_read_as_floats(text, want):
    got = config.yaml_value(text, "--set x")
    assert isinstance(got, float) and got == want


def test_exponent_floats_in_files_and_overrides_validate(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("env: {name: FetchReach}\nalgo: {actor_lr: 5e-4}\n")
    cfg = config.load(str(path), ["algo.critic_lr=2e-3"], check_env=False)
    assert cfg.algo.actor_lr == 5e-4 and cfg.algo.critic_lr == 2e-3
    # A string of that form (an env name, say) is quoted on the way out and reads back as a string.
    assert config.yaml_value(config.safe_dump({"k": "5e-1"}), "x") == {"k": "5e-1"}
    assert config.from_dict(yaml.safe_load(config.dump(cfg)), check_env=False) == cfg


def test_integers_and_words_are_unchanged():
    assert config.yaml_value("1000", "x") == 1000 and isinstance(config.yaml_value("1000", "x"), int)
    assert config.yaml_value("e5", "x") == "e5" and config.yaml_value("1e", "x") == "1e"
    assert config.yaml_value("0x1e3", "x") == 0x1E3


def test_a_repeated_key_is_an_error_naming_both_lines(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("env: {name: FetchReach}\nalgo:\n  actor_lr: 1.0e-3\n  gamma: 0.98\n  actor_lr: 1.0e-4\n")
    with pytest.raises(ValueError, match=r"c\.yaml: duplicate key 'actor_lr' at line 5, column 3 \(first at line 3"):
        config.read_config(str(path))
    with pytest.raises(ValueError, match="--set env: .*duplicate key 'name'"):
        config.yaml_value("{name: a, name: b}", "--set env")
    # A merge key ('<<: *anchor') may be overridden: not a duplicate.
    path.write_text("base: &b {x: 1, y: 2}\nother:\n  <<: *b\n  x: 3\n")
    assert config.read_yaml(str(path))["other"] == {"x": 3, "y": 2}


def test_a_file_that_is_not_utf8_is_named(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("env: {name: FetchReach}\n# caf\u00e9\n".encode("latin-1"))
    with pytest.raises(ValueError, match=r"latin1\.yaml: not UTF-8 text \(byte 0xe9 at line 2"):
        config.read_config(str(path))
    path.write_bytes(b"\xef\xbb\xbfenv: {name: FetchReach}\n")  # a byte-order mark is fine
    assert config.read_yaml(str(path)) == {"env": {"name": "FetchReach"}}


def test_controller_params_that_is_not_a_mapping_is_a_config_error():
    with pytest.raises(ValueError) as e:
        config.from_dict({"env": {"name": "FetchPush", "controller": "imperfect", "controller_params": 3}})
    assert "env.controller_params" in str(e.value) and "expected dict" in str(e.value), e.value


def test_param_errors_of_a_non_mapping():
    import envs
    from rpl_jax.controller_params import param_errors

    ctrl = envs.make_controller("FetchPush", "imperfect")
    (error,) = param_errors(ctrl, [1, 2])
    assert "expected a mapping of parameter names to numbers, got list" in error and "tunable:" in error


def test_a_grid_point_whose_folder_name_is_too_long_is_refused(tmp_path):
    (tmp_path / "base.yaml").write_text("env: {name: FetchReach}\n")
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump({"base": "base.yaml", "grid": {"algo.actor_lr": [0.001, 0.002],
                                                                  "train.seed": [10**250]}}))
    with pytest.raises(ValueError, match="over the 255-byte limit of a file name"):
        sweep.load_sweep(str(path))
    assert sweep.folder_name_error("actor_lr=0.001") is None
    assert "may not" in sweep.folder_name_error("a\0b")


HEADER = "epoch,seed,env_steps,eval_success\n"


def test_read_metrics_skips_only_a_cut_last_row(tmp_path):
    path = tmp_path / "metrics.csv"
    path.write_text(HEADER + "0,0,100,0.5\n1,0,200,0.75\n2,0,3")  # killed while writing the last row
    got = plots.read_metrics(path)
    assert got["eval_success"].tolist() == [0.5, 0.75] and got["epoch"].tolist() == [0, 1]
    path.write_text(HEADER + "0,0,100,0.5\n1,0,200,0.75\n2,0,300,0.")  # a cut value that parses cannot be told from a real one
    assert plots.read_metrics(path)["eval_success"].tolist() == [0.5, 0.75, 0.0]


def test_read_metrics_names_a_bad_row(tmp_path):
    path = tmp_path / "metrics.csv"
    path.write_text(HEADER + "0,0,100\n1,0,200,0.75\n")
    with pytest.raises(ValueError, match=r"(?s)metrics\.csv: 1 bad row.*line 2: 3 fields, the header has 4 \(no 'eval_success'\)"):
        plots.read_metrics(path)
    path.write_text(HEADER + "0,0,100,high\n1,0,200,0.75\n")
    with pytest.raises(ValueError, match="line 2, column 'eval_success': 'high' is not a number"):
        plots.read_metrics(path)
    path.write_text(HEADER + "0,0,100,0.5,9\n1,0,200,0.75\n")
    with pytest.raises(ValueError, match="line 2: 5 fields, the header has 4"):
        plots.read_metrics(path)
    path.write_bytes(HEADER.encode() + b"0,0,100,0.5\xff\n")
    with pytest.raises(ValueError, match="not UTF-8"):
        plots.read_metrics(path)
