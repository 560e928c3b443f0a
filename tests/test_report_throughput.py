"""benchmarks/report.py throughput tables: the full-solver raw ceiling beside the raw one, and
each training row divided by the ceiling of the solver settings it ran."""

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
    assert cells[4:9] == ["200,000", "125,000", "100,000", "0.50", "0.80"]
    train_line = [line for line in report.train_table(data["train"], idx).splitlines() if "4,096" in line][0]
    cells = [c.strip() for c in train_line.strip("|").split("|")]
    # / env+controller, / raw, / raw full solver
    assert cells[8:11] == ["0.50", "0.25", "0.40"]


def test_a_file_without_the_full_solver_row_still_reads(tmp_path):
    rows = [{"kind": "raw", "num_envs": 1024, "steps_per_second": 60000.0, "env": "FetchPush"},
            {"kind": "env+controller", "num_envs": 1024, "steps_per_second": 30000.0, "env": "FetchPush"}]
    _write(tmp_path / "old.json", {"meta": {"device": "NVIDIA H100 80GB HBM3"}, "rows": rows})
    data, _ = report.load([str(tmp_path)])
    line = [line for line in report.env_table(report.env_index(data["env"])).splitlines() if "1,024" in line][0]
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[4:9] == ["60,000", "-", "30,000", "0.50", "-"]


PHYSICS8 = {"n_substeps": 20, "timestep": 0.002, "solver_iterations": 4, "ls_iterations": 8}
PHYSICS4 = dict(PHYSICS8, ls_iterations=4)


def _ceiling(tmp_path, name, physics, overrides, raw, full, ec):
    rows = [dict(kind=k, num_envs=4096, steps_per_second=v, env="FetchPush", overrides=overrides)
            for k, v in (("raw", raw), ("raw_full_solver", full), ("env+controller", ec))]
    _write(tmp_path / name, {"meta": dict(physics, device="NVIDIA H200"), "rows": rows})


def _train_cells(data, idx, source_end):
    line = [ln for ln in report.train_table(data["train"], idx).splitlines() if source_end in ln][0]
    return [c.strip() for c in line.strip("|").split("|")]


def test_training_is_divided_by_the_ceiling_of_its_own_line_search(tmp_path):
    # The faster ls-4 ceiling must not become the ls-8 training row's ceiling (the fastest row
    # of a point wins only among files of the same solver settings).
    _ceiling(tmp_path, "env8.json", PHYSICS8, {}, 200000.0, 125000.0, 120000.0)
    _ceiling(tmp_path, "env4.json", PHYSICS4, {"ls_iterations": 4}, 230000.0, 156000.0, 150000.0)
    base = {"algo": "ddpg", "env": "FetchPush", "residual": True, "num_envs": 4096, "utd": 10.0, "batch_size": 1024}
    _write(tmp_path / "t8.json", {"meta": {"device": "NVIDIA H200"},
                                  "rows": [dict(base, env_steps_per_second=80000.0, physics=PHYSICS8)]})
    _write(tmp_path / "t4.json", {"meta": {"device": "NVIDIA H200"},
                                  "rows": [dict(base, env_steps_per_second=92000.0, physics=PHYSICS4)]})
    # An older file without ``physics``: its ls-4 override applied to the default ceilings' 8.
    _write(tmp_path / "t4_legacy.json", {"meta": {"device": "NVIDIA H200",
                                                  "set": ["train.eval.mode=ride", "env.overrides.ls_iterations=4"]},
                                         "rows": [dict(base, env_steps_per_second=92000.0)]})
    data, skipped = report.load([str(tmp_path)])
    assert not skipped
    idx = report.env_index(data["env"])
    assert len(idx) == 2
    # solver label, then / env+controller, / raw, / raw full solver
    assert [_train_cells(data, idx, "t8.json")[i] for i in (4, 8, 9, 10)] == ["4 / 8", "0.67", "0.40", "0.64"]
    assert [_train_cells(data, idx, "t4.json")[i] for i in (4, 8, 9, 10)] == ["4 / 4", "0.61", "0.40", "0.59"]
    assert [_train_cells(data, idx, "t4_legacy.json")[i] for i in (2, 4, 8, 9, 10)] == [
        "ddpg residual, ride", "4 / 4", "0.61", "0.40", "0.59"]
    assert _train_cells(data, idx, "t4.json")[2] == "ddpg residual"


def test_a_legacy_row_gets_no_ratio_when_the_defaults_changed(tmp_path):
    # Default-settings ceilings at ls 8 and ls 4 (before and after a default changed): an older
    # training file without ``physics`` cannot say which it ran, so it gets no ratio.
    _ceiling(tmp_path, "old.json", PHYSICS8, {}, 200000.0, 125000.0, 120000.0)
    _ceiling(tmp_path, "new.json", PHYSICS4, {}, 230000.0, 156000.0, 150000.0)
    row = {"algo": "ddpg", "env": "FetchPush", "residual": True, "num_envs": 4096, "utd": 10.0,
           "batch_size": 1024, "env_steps_per_second": 80000.0}
    _write(tmp_path / "t.json", {"meta": {"device": "NVIDIA H200"}, "rows": [row]})
    data, _ = report.load([str(tmp_path)])
    cells = _train_cells(data, report.env_index(data["env"]), "t.json")
    assert [cells[i] for i in (4, 8, 9, 10)] == ["?", "-", "-", "-"]


def test_update_table_shows_the_chunked_cycle_and_kernels_per_update(tmp_path):
    base = {"device": "NVIDIA H100", "buffer_transitions": 2600000, "batch_size": 1024, "inner": 2000}

    def summary(events):  # a trace with a busy compute stream and a quieter copy stream
        return {"planes": {"/device:GPU:0": {"Stream #1(Compute)": {"events": events},
                                              "Stream #2(MemcpyD2H)": {"events": 10}},
                           "/host:CPU": {"python": {"events": 10 ** 6}}}}

    rows = [dict(base, kind="her_sample", per_iteration_us=28.0, transitions_per_second=3.6e7, strategy="future"),
            dict(base, kind="her_sample_normalise", per_iteration_us=30.0, transitions_per_second=3.4e7),
            dict(base, kind="update", algo="ddpg", per_iteration_us=272.0, updates_per_second=3676.0,
                 transitions_per_second=3.76e6, trace_summary=summary(180_000)),
            dict(base, kind="updates_cycle", algo="ddpg", per_iteration_us=240.0, updates_per_second=4166.0,
                 transitions_per_second=4.27e6, sample_chunk=50, trace_summary=summary(150_000))]
    _write(tmp_path / "her.json", {"meta": {"device": "NVIDIA H100 80GB HBM3"}, "rows": rows})
    data, skipped = report.load([str(tmp_path)])
    assert not skipped and len(data["her"]) == 4
    line = [line for line in report.her_tables(data["her"]).splitlines() if "272" in line][0]
    cells = [c.strip() for c in line.strip("|").split("|")]
    # update us, updates/s, transitions/s, cycle us (chunk), kernels per update (update / cycle)
    assert cells[6:11] == ["272.0", "3,676", "3,760,000", "240.0 (50)", "90.0 / 75.0"]
