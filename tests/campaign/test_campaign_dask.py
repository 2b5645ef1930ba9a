"""Campaigns on Dask: an in-process local cluster, and a ``dask scheduler`` with two ``dask worker`` processes on
localhost driven through ``shaketable campaign --scheduler``; both give the results of a plain thread pool."""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
import time
import types
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner

from shaketable.campaign import parse_campaign_spec, run_campaign
from shaketable.campaign.executors import dask_executor
from shaketable.cli import main
from shaketable.errors import ShaketableError
from campaign_helper import SPEC, run_small

pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    return run_small(tmp_path_factory.mktemp("plain"), "plain", workers=2)


class _Sent:
    """A Dask client's executor that keeps what each submit sends (to see what travels with a chunk)."""

    def __init__(self, executor):
        self._executor, self._client, self.sent = executor, executor._client, []

    def submit(self, fn, *args):
        self.sent.append((fn.__name__, args))
        return self._executor.submit(fn, *args)


def test_an_in_process_local_cluster_gives_the_same_results_each_chunk_sending_where_its_runs_are(plain, tmp_path):
    from distributed import Future

    spec = parse_campaign_spec(SPEC, "small.toml")
    with dask_executor(workers=2, processes=False) as executor:
        sent = _Sent(executor)
        res = run_campaign(spec, tmp_path / "dask", executor=sent, chunk_size=3)
    pd.testing.assert_frame_equal(res.results, plain.results)
    chunks = [args[0] for name, args in sent.sent if name == "run_chunk"]
    assert len(chunks) == 2  # the runs, the spec and the references went once, scattered (while designing)
    for work in chunks:
        assert isinstance(work[0], Future)
        assert len(work[1]) == 1 and not isinstance(next(iter(work[1].values())), str)  # the design its runs use
        assert len(pickle.dumps(work[2:])) < 64, work[2:]  # two numbers, not its three RunTasks (579 bytes)


def test_an_unreachable_scheduler_is_a_one_line_error():
    with pytest.raises(ShaketableError, match="--scheduler tcp://127.0.0.1:9: cannot reach the Dask scheduler"):
        with dask_executor("tcp://127.0.0.1:9", timeout_s=1.0):
            pass


def _dask(*args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def _fake_report(calls: list):
    """A stand-in for shaketable.htmlreport that records what the command hands it (the interface of issue 15)."""
    module = types.ModuleType("shaketable.htmlreport")

    def write_campaign_report(path, runs, tables, *, title, criteria, spectra=None):
        calls.append({"path": path, "runs": runs, "tables": tables, "title": title, "criteria": criteria,
                      "spectra": spectra})
        Path(path).write_text("<html></html>")

    module.write_campaign_report = write_campaign_report
    return module


def test_a_dask_scheduler_and_two_worker_processes_on_localhost(plain, tmp_path, monkeypatch):
    from distributed import Client

    calls: list = []
    monkeypatch.setitem(sys.modules, "shaketable.htmlreport", _fake_report(calls))
    info = tmp_path / "scheduler.json"
    procs = [_dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(info))]
    try:
        deadline = time.monotonic() + 60
        while not info.is_file() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(info.read_text())["address"]
        procs += [_dask("worker", address, "--nthreads", "1", "--no-dashboard", "--name", f"w{k}") for k in (1, 2)]
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=120)
        spec_file = tmp_path / "small.toml"
        spec_file.write_text(SPEC)
        run = CliRunner().invoke(main, ["campaign", str(spec_file), "--out", str(tmp_path / "out"), "--scheduler",
                                        address, "--json"])
        assert run.exit_code == 0, run.output
        summary = json.loads(run.stdout)
        assert summary["ran"] == 6 and summary["status"] == {"ok": 6}
        pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "out" / "results.parquet"), plain.results)
        (call,) = calls
        assert call["path"] == tmp_path / "out" / "report.html" and str(call["path"]) in summary["files"]
        runs = call["runs"]
        assert {"run_id", "controller", "g_level", "record", "bench", "status", "nrmse"} <= set(runs.columns)
        assert runs["g_level"].dtype == float and runs["run_id"].map(type).eq(str).all()
        assert set(call["tables"]) == {"probability", "worst_case", "sensitivity", "instabilities"}
        assert {"controller", "g_level", "metric", "parameter", "spearman"} <= set(call["tables"]["sensitivity"])
        assert call["criteria"] == [{"metric": "nrmse", "op": "<=", "threshold": 0.75, "label": "nrmse <= 0.75"}]
        assert [set(s) for s in call["spectra"]] == [{"label", "period_s", "target", "achieved"}] * 2
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(timeout=30)


def test_the_shared_data_waits_for_a_worker_that_is_still_starting():
    """A batch queue's workers join the scheduler late: the chunks' shared data waits for one (Dask's scatter alone
    gives up after the client's timeout without a worker: 1 s here, the worker joining at 2 s)."""
    import threading

    from distributed import Client, LocalCluster

    from shaketable.campaign.executors import share

    with (LocalCluster(n_workers=0, processes=False, dashboard_address=":0") as cluster,
          Client(cluster, timeout="1s") as client):
        threading.Timer(2.0, cluster.scale, (1,)).start()
        future = share(client.get_executor(), {"runs": list(range(5))})
        assert client.gather(future) == {"runs": list(range(5))}


def test_ctrl_c_quiets_the_comms_errors_of_the_cluster_s_closing_then_restores_them(monkeypatch):
    """Issue 22/27: Ctrl-C cuts the cluster's connections as the interrupted command closes it, which Dask's comms and
    tornado log as errors (a traceback after the command's one line, in a full run of the suite): quieted while the
    cluster closes, their levels restored after; a cluster closed otherwise keeps them."""
    import logging

    from distributed import Client

    from shaketable.campaign.executors import TEARDOWN_LOGGERS

    ours, enabled_at_close = [], []  # the clients this test makes; the loggers' state as each of them closes
    real_init, real_close = Client.__init__, Client.close

    def init(self, *args, **kwargs):
        ours.append(self)
        real_init(self, *args, **kwargs)

    def close(self, *args, **kwargs):
        # an earlier test's client collected meanwhile also closes (Client.__del__): not counted
        if any(self is client for client in ours):
            enabled_at_close.append([logging.getLogger(n).isEnabledFor(logging.ERROR) for n in TEARDOWN_LOGGERS])
        return real_close(self, *args, **kwargs)

    monkeypatch.setattr(Client, "__init__", init)
    monkeypatch.setattr(Client, "close", close)
    before = [logging.getLogger(n).level for n in TEARDOWN_LOGGERS]
    with pytest.raises(KeyboardInterrupt):
        with dask_executor(workers=1, processes=False):
            raise KeyboardInterrupt
    with dask_executor(workers=1, processes=False):
        pass
    assert enabled_at_close[0] == [False, False] and enabled_at_close[-1] == [True, True]
    assert [logging.getLogger(n).level for n in TEARDOWN_LOGGERS] == before
