"""hexgait sweep (issue 5 point 5): local processes, a real Dask LocalCluster, files, errors.

The report must not depend on where or how the work ran: the Python core (``reproduce``), local
processes on the fast path, in-process with any batching, and a two-worker LocalCluster all give
the same object.  Paper section 5's experiment summarised per speed (DESIGN 3 for the bound).
"""

import csv
import json
import socket
import time

import pytest

from gait_controller.analysis import sweep
from hexgait import cli
from gait_controller.analysis.reproduce import reproduce

SPEEDS = [0.5, 0.25]  # speeds where paper mode converges quickly: the core reference stays cheap
SEEDS = 3


@pytest.fixture(scope="module")
def core_report():
    """The reference: hexgait reproduce's report from the Python core, in this process."""
    return reproduce(SPEEDS, SEEDS, "paper", workers=1, progress=False, fast=False)


@pytest.fixture(scope="module")
def local_result():
    return sweep.run_sweep(SPEEDS, SEEDS, "paper", workers=2, progress=False)


def test_local_processes_equal_the_core(core_report, local_result):
    assert local_result.report == core_report
    assert local_result.learner.startswith("C fast path")
    assert [(r["v_d"], r["seed"]) for r in local_result.runs] == [(v, s) for v in SPEEDS for s in range(SEEDS)]


def test_report_does_not_depend_on_batching_or_learner(local_result):
    for kw in ({"workers": 1, "batch_size": 1}, {"workers": 1, "batch_size": 4}):
        res = sweep.run_sweep(SPEEDS, SEEDS, "paper", progress=False, **kw)
        assert res.report == local_result.report, kw
        assert res.runs == local_result.runs, kw
    core = sweep.run_sweep([SPEEDS[0]], 2, "paper", progress=False, workers=1, fast=False)
    assert core.runs == local_result.runs[:2]
    assert "Python core (fast path switched off)" in core.learner


def test_dask_local_cluster_equals_local_processes(local_result):
    pytest.importorskip("dask.distributed")
    res = sweep.run_sweep(SPEEDS, SEEDS, "paper", dask="local", workers=2, progress=False, batch_size=2)
    assert res.engine == "Dask LocalCluster"
    assert res.batches == 3
    assert res.report == local_result.report
    assert res.runs == local_result.runs
    assert res.learner.startswith("C fast path")  # the workers built/loaded the kernel themselves


def test_dask_scheduler_address_from_a_real_cluster(local_result):
    """--dask tcp://host:port: the path a user takes to a cluster, here a LocalCluster's scheduler."""
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        res = sweep.run_sweep(SPEEDS, SEEDS, "paper", dask=cl.scheduler_address, progress=False)
    assert res.engine == f"Dask scheduler {cl.scheduler_address}"
    assert res.report == local_result.report


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_unreachable_scheduler_fails_fast_and_clearly():
    pytest.importorskip("dask.distributed")
    addr = f"tcp://127.0.0.1:{_free_port()}"  # nobody listens there
    t0 = time.monotonic()
    with pytest.raises(sweep.SweepError, match=r"cannot reach the Dask scheduler at tcp://127\.0\.0\.1:\d+ within 1\.5 s"):
        sweep.run_sweep([0.9], 1, dask=addr, connect_timeout=1.5, progress=False)
    assert time.monotonic() - t0 < 15


@pytest.mark.parametrize("addr,msg", [("nonsense", "has no port"), ("http://x:1:2", "not a scheduler address"),
                                      ("tcp://host:99999", "not a scheduler address"), ("tcp://", "not a scheduler")])
def test_bad_scheduler_addresses(addr, msg):
    with pytest.raises(sweep.SweepError, match=msg):
        sweep.check_dask_address(addr)


def test_scheduler_address_forms():
    assert sweep.check_dask_address("local") == "local"
    assert sweep.check_dask_address("10.1.2.3:8786") == "tcp://10.1.2.3:8786"
    assert sweep.check_dask_address("tls://sched.example:8786") == "tls://sched.example:8786"


def test_failed_batch_is_named_and_finished_runs_are_kept(monkeypatch, tmp_path, capsys):
    real = sweep.run_batch
    calls = []

    def flaky(batch, fast=True):
        calls.append(batch)
        if len(calls) == 3:
            raise RuntimeError("worker lost")
        return real(batch, fast)

    monkeypatch.setattr(sweep, "run_batch", flaky)
    out = tmp_path / "s"
    rc = cli.main(["sweep", "--vd", "0.9,0.5", "--seeds", "2", "--workers", "1", "--batch-size", "1", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert "batch 3 of 4 (v_d = 0.5, seed 0" in err and "worker lost" in err and "2 finished runs kept" in err
    rows = list(csv.DictReader(open(out / "runs.csv")))
    assert [(r["v_d"], r["seed"]) for r in rows] == [("0.9", "0"), ("0.9", "1")]


# -- the command line -------------------------------------------------------------------------
def test_cli_json_files_and_plot(tmp_path, capsys, local_result):
    out = tmp_path / "sw"
    rc = cli.main(["sweep", "--vd", "0.5,0.25", "--seeds", str(SEEDS), "--out", str(out), "--json"])
    cap = capsys.readouterr()
    assert rc == 0
    report = json.loads(cap.out)
    assert report == json.loads(json.dumps(local_result.report))  # the object of `reproduce --json`
    assert set(report) == {"mode", "speeds"}
    assert json.loads((out / "sweep.json").read_text()) == report
    assert "sweep paper" in cap.err  # tqdm on stderr
    runs = list(csv.DictReader(open(out / "runs.csv")))
    assert len(runs) == 2 * SEEDS and runs[0]["v_d"] == "0.5" and runs[-1]["seed"] == str(SEEDS - 1)
    summary = list(csv.DictReader(open(out / "summary.csv")))
    assert [float(r["v_d"]) for r in summary] == SPEEDS
    assert float(summary[0]["legs_down_bound"]) == 4.0 and summary[0]["paper_steps"] == ""
    assert float(summary[1]["legs_down_optimal"]) == pytest.approx(4.8)  # gait_controller.policy.optimal at 0.25
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_table(tmp_path, capsys):
    rc = cli.main(["sweep", "--vd", "0.9", "--seeds", "2", "--out", str(tmp_path)])
    text = capsys.readouterr().out
    assert rc == 0
    assert text.startswith("hexgait sweep, paper mode") and " 0.90     2 " in text and "C fast path" in text
    row = next(csv.DictReader(open(tmp_path / "summary.csv")))
    assert float(row["paper_steps"]) == 147 and float(row["legs_down_bound"]) == 3.0  # paper section 5


@pytest.mark.parametrize("argv,msg", [
    (["--vd", "0.1:0.5:0.15"], "not start plus a whole number of steps"),
    (["--vd", "0.5:0.1:0.1"], "below start"),
    (["--vd", "0.1:0.5:0"], "step must be positive"),
    (["--vd", "0:0.5:0.1"], "speeds must lie in (0, 1]"),
    (["--vd", "0.2,0.2"], "names a speed twice"),
    (["--vd", "fast"], "cannot read speeds"),
    (["--seeds", "0"], "--seeds must be positive"),
    (["--mode", "fancy"], "unknown learner mode 'fancy'"),
    (["--dask", "nonsense"], "has no port"),
    (["--workers", "0"], "--workers must be positive"),
])
def test_cli_refuses_bad_arguments(argv, msg, capsys, tmp_path):
    rc = cli.main(["sweep", "--seeds", "1", "--out", str(tmp_path), *argv])
    err = capsys.readouterr().err
    assert rc == 2 and msg in err and "Traceback" not in err
