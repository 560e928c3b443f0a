"""benchmarks/report.py throughput tables: the full-solver raw ceiling beside the raw one."""

import importlib.util
import json
import os

HERE = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location("report", os.path.join(HERE, "..", "benchmarks", "report.py"))
report = importlib.util.module_from_spec(spec)
spec.loader.exec_module(report)


def _write(path, doc):
    path.write_text(json.dumps(doc))
    return str(path)


def test_env_and_training_rows_are_divided_by_both_ceilings(tmp_path):
    env_rows = [
        {"kind": "raw", "num_envs": 4096, "steps_per_second": 200000.0, "env": "FetchPush", "compile_seconds": 8.0},
        {"kind": "raw_full_solver", "num_envs": 4096, "steps_per_second": 125000.0, "env": "FetchPush"},
        {"kind": "env+controller", "num_envs": 4096, "steps_per_second": 100000.0, "env": "FetchPush"},
    ]
    _write(tmp_path / "env.json", {"meta": {"device": "NVIDIA H200"}, "rows": env_rows})
    train = {"algo": "ddpg", "env": "FetchPush", "residual": True, "num_envs": 4096, "utd": 10.0,
             "env_steps_per_second": 50000.0, "batch_size": 1024}
    _write(tmp_path / "train.json", {"meta": {"device": "NVIDIA H200"}, "rows": [train]})
    data, skipped = report.load([str(tmp_path)])
    assert not skipped and len(data["env"]) == 3 and len(data["train"]) == 1
    idx = report.env_index(data["env"])
    env_line = [line for line in report.env_table(idx).splitlines() if "4,096" in line][0]
    cells = [c.strip() for c in env_line.strip("|").split("|")]
    # raw, raw full solver, env + controller, env/raw, env/raw full solver
    assert cells[3:8] == ["200,000", "125,000", "100,000", "0.50", "0.80"]
    train_line = [line for line in report.train_table(data["train"], idx).splitlines() if "4,096" in line][0]
    cells = [c.strip() for c in train_line.strip("|").split("|")]
    # / env+controller, / raw, / raw full solver
    assert cells[7:10] == ["0.50", "0.25", "0.40"]


def test_a_file_without_the_full_solver_row_still_reads(tmp_path):
    rows = [{"kind": "raw", "num_envs": 1024, "steps_per_second": 60000.0, "env": "FetchPush"},
            {"kind": "env+controller", "num_envs": 1024, "steps_per_second": 30000.0, "env": "FetchPush"}]
    _write(tmp_path / "old.json", {"meta": {"device": "NVIDIA H100 80GB HBM3"}, "rows": rows})
    data, _ = report.load([str(tmp_path)])
    line = [line for line in report.env_table(report.env_index(data["env"])).splitlines() if "1,024" in line][0]
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[3:8] == ["60,000", "-", "30,000", "0.50", "-"]
