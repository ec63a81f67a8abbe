"""The Dask executor (the ``[cluster]`` extra) gives the local pool's results for the same
seeds, on a LocalCluster of 2 single-threaded worker processes."""

from __future__ import annotations

import csv
import importlib.util
from pathlib import Path

import pytest

from aerial_vantage.experiment.batch import plan_batch, run_batch
from aerial_vantage.experiment.executors import DaskExecutor, LocalExecutor
from aerial_vantage.experiment.jobs import is_timing_column

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("distributed") is None,
    reason="dask.distributed is not installed (pip install -e '.[cluster]')",
)


def comparable_rows(path: Path) -> dict:
    with path.open(newline="") as fh:
        return {
            (r["world"], r["tracker"], r["seed"]): {
                k: v for k, v in r.items() if not is_timing_column(k)
            }
            for r in csv.DictReader(fh)
        }


def test_dask_local_cluster_matches_the_local_pool(tmp_path: Path) -> None:
    plan = plan_batch(["two_buildings"], ["servo"], [0, 1], steps=10)
    dask = DaskExecutor(2)
    try:
        assert dask.workers == 2 and "LocalCluster" in dask.description
        report = run_batch(plan, tmp_path / "dask", dask, progress=False)
    finally:
        dask.close()
    assert (report.ran, report.errors) == (2, 0)
    local = LocalExecutor(2)
    try:
        run_batch(plan, tmp_path / "local", local, progress=False)
    finally:
        local.close()
    a, b = (
        comparable_rows(tmp_path / "dask" / "results.csv"),
        comparable_rows(tmp_path / "local" / "results.csv"),
    )
    assert len(a) == 2 and a == b
    assert all(r["status"] == "ok" and r["steps"] == "10" for r in a.values())
