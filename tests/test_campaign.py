"""The campaign engine (cosim/campaign.py) on a real Dask cluster: the same results as the local
pool for a seed, a killed worker loses nothing, a bad scheduler address is one line.

The cluster is a ``distributed.LocalCluster`` with two worker processes (one thread each),
started here; a ``SchedulerPlugin`` counts the tasks the cluster really finished (NOTES: count
``finish == "memory"`` transitions), so a test cannot pass by running everything locally.
Small campaigns only (a few pulse samples); the throughput is a benchmark
(benchmarks/bench_campaign.py).
"""

from __future__ import annotations

import dataclasses
import os
import signal

import distributed
import pytest
from distributed.diagnostics.plugin import SchedulerPlugin

from pneucascade.config import load_config
from pneucascade.cosim import robustness as rb

from conftest import CONFIGS, run_cli

RODLESS = CONFIGS / "paper_rodless.toml"


class _Count(SchedulerPlugin):
    name = "pneucascade-count"

    def __init__(self) -> None:
        self.finished: dict[str, int] = {}

    def transition(self, key, start, finish, *args, **kwargs) -> None:
        if finish == "memory" and str(key).startswith("pneucascade-"):
            self.finished[str(key)] = self.finished.get(str(key), 0) + 1


@pytest.fixture(scope="module")
def cluster():
    cl = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40)
    plugin = _Count()
    cl.scheduler.add_plugin(plugin)
    try:
        yield cl, plugin
    finally:
        cl.close()


@pytest.fixture(scope="module")
def cfg():
    return load_config(RODLESS)


def _rows(res: rb.RobustnessResult) -> list[dict]:
    return [r.to_json() for r in res.results]


@pytest.fixture(scope="module")
def local(cfg):
    return rb.run_robustness(cfg, 12, seed=7, jobs=1)


def test_dask_gives_the_local_results(cfg, cluster, local):
    cl, plugin = cluster
    before = sum(plugin.finished.values())
    seen = []
    res = rb.run_robustness(cfg, 12, seed=7, scheduler=cl.scheduler_address, progress=lambda d, t: seen.append((d, t)))
    assert sum(plugin.finished.values()) > before          # the cluster ran the chunks
    assert res.backend == cl.scheduler_address and res.jobs == 2
    assert _rows(res) == _rows(local)                        # every field of every sample, bit for bit
    assert [d for d, _ in seen] == list(range(1, 13)) and {t for _, t in seen} == {12}   # the progress bar's feed
    assert len({r.precision_deg for r in res.results}) == 12   # 12 different testbeds, not one repeated


def test_a_killed_worker_loses_no_result(cfg, cluster, local):
    cl, _ = cluster
    client = distributed.Client(cl.scheduler_address, set_as_default=False)
    try:
        pids = client.run(os.getpid)
    finally:
        client.close()
    assert len(pids) == 2
    victim = sorted(pids.values())[0]
    killed_at = []

    def kill_once(done: int, total: int) -> None:
        if not killed_at and done >= 2:
            os.kill(victim, signal.SIGKILL)
            killed_at.append(done)

    res = rb.run_robustness(cfg, 24, seed=7, scheduler=cl.scheduler_address, progress=kill_once)
    assert killed_at and killed_at[0] < 24                   # killed mid-campaign
    with pytest.raises(ProcessLookupError):
        os.kill(victim, 0)                                    # that process is gone
    assert len(res.results) == 24
    assert [r.sample.index for r in res.results] == list(range(24))
    assert _rows(res)[:12] == _rows(local)                   # the same seed: the first 12 samples agree
    # and the rest agree with a local run of the same 24
    assert _rows(res) == _rows(rb.run_robustness(cfg, 24, seed=7, jobs=1))


def test_local_pool_gives_the_serial_results(cfg, local):
    pooled = rb.run_robustness(cfg, 12, seed=7, jobs=2)
    assert _rows(pooled) == _rows(local)
    assert dataclasses.replace(pooled, wall_seconds=0, jobs=1) == dataclasses.replace(local, wall_seconds=0)


@pytest.mark.parametrize("address, fragment", [("nohost", "HOST:PORT"), ("127.0.0.1:1", "cannot connect")])
def test_bad_scheduler_is_one_line(address, fragment, monkeypatch):
    monkeypatch.setenv("PNEUCASCADE_CONNECT_TIMEOUT_S", "2")
    proc = run_cli("robustness", str(RODLESS), "--samples", "2", "--scheduler", address)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--scheduler" in lines[0] and fragment in lines[0], proc.stderr


def test_tune_on_dask_writes_the_local_rows(cluster, tmp_path):
    from pneucascade.cosim.space import load_space
    from pneucascade.cosim.tune import run_tune

    cl, plugin = cluster
    cfg = load_config(RODLESS)
    space_path = tmp_path / "space.toml"
    space_path.write_text('[space]\n"controller.gpc.lambda" = { low = 1e-9, high = 1e-6, scale = "log" }\n')
    space = load_space(space_path, cfg)
    before = sum(plugin.finished.values())
    run_tune(cfg, space, tmp_path / "dask", samples=1, budget=2, seed=3, scheduler=cl.scheduler_address)
    assert sum(plugin.finished.values()) >= before + 2          # one task per candidate, on the cluster
    run_tune(cfg, space, tmp_path / "local", samples=1, budget=2, seed=3, jobs=1)
    for name in ("results.csv", "pareto.csv", "best.toml", "campaign.json"):
        a, b = (tmp_path / d / name for d in ("dask", "local"))
        assert sorted(a.read_text().splitlines()) == sorted(b.read_text().splitlines()), name
