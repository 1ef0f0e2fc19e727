"""pytest-benchmark: a study's chunks per second, in-process against Dask, in the same run.

Opt-in (outside ``testpaths``): ``pytest benches/test_bench_study.py --benchmark-enable``.
Workload: 8 chunks of 10 frames each (the paper preset with 4 + 4 antennas and one building,
MUSIC and Algorithm 1, Algorithm 4 planned at each estimate), written to a fresh folder per
round. Executors: in-process; a LocalCluster of 2 processes (each Rust pool 1 thread, the
``--workers 2`` default on this 2-core machine); LocalClusters of 1 and 2 single-threaded workers
with single-threaded Rust (the spread of work over workers). Divide 8 by the median time for
chunks per second; the Dask overhead per chunk is (Dask time − in-process time) / 8 for the
same cores. The clusters are started once, outside the timed region.
"""

from __future__ import annotations

import itertools
import os

import pytest

from irslc.study import Study

distributed = pytest.importorskip("distributed")
pytest.importorskip("pyarrow")

STUDY = {
    "study": {"trials": 80, "chunk": 10, "seed": 5, "methods": ["proposed", "music"]},
    "scenario": {"n_tx": 4, "n_rx": 4, "n_scatterers": 1},
}
_count = itertools.count()


def _run(tmp_path, client):
    s = Study.from_dict(STUDY)
    return s.run(tmp_path / f"run{next(_count)}", client, quiet=True)


def _cluster(n: int, rayon: int):
    return distributed.LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
        env={"RAYON_NUM_THREADS": str(rayon)},
    )  # fmt: skip


def test_in_process(benchmark, tmp_path):
    df = benchmark.pedantic(_run, args=(tmp_path, None), rounds=3, iterations=1)
    assert len(df) == 160


@pytest.mark.parametrize("n, rayon", [(2, max(1, (os.cpu_count() or 2) // 2)), (1, 1), (2, 1)])
def test_local_cluster(benchmark, tmp_path, n, rayon):
    with _cluster(n, rayon) as cluster, distributed.Client(cluster) as client:
        _run(tmp_path, client)  # warm the workers' imports
        df = benchmark.pedantic(_run, args=(tmp_path, client), rounds=3, iterations=1)
    assert len(df) == 160
