"""adm.vision.fit_many on a Dask LocalCluster of 2 worker processes over 24 inputs: one row per
input in order, the fits those of adm.vision.fit, and failed inputs as rows with their error."""

import numpy as np
import pytest

import adm

distributed = pytest.importorskip("distributed")  # python3-distributed (scripts/setup): never missing in CI
import pandas  # noqa: E402


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("landmarks")
    paths = []
    for seed in range(22):
        landmarks, _ = adm.vision.synthesize("pca", seed=seed, noise=0.5)
        p = d / f"case{seed:02d}.json"
        landmarks.write(p)
        paths.append(str(p))
    bad = d / "malformed.json"
    bad.write_text("{ not json")
    paths.insert(5, str(bad))
    paths.insert(11, str(d / "missing.json"))
    return paths


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_fit_many_on_two_workers(inputs, client):
    assert len(client.nthreads()) == 2
    df = adm.vision.fit_many(inputs, client=client, chunk_size=3)
    assert isinstance(df, pandas.DataFrame) and len(df) == len(inputs) == 24
    assert list(df["path"]) == inputs  # in order
    failed = df[df["error"].notna()]
    assert list(failed.index) == [5, 11]
    assert "malformed.json" in failed.loc[5, "error"] and failed.loc[5, "error"].startswith("InvalidInput")
    assert failed.loc[11, "error"].startswith("IOError")
    ok = df[df["error"].isna()]
    assert ok["converged"].all() and (ok["rms"] < 2).all()
    # The same numbers as a fit in this process.
    r = adm.vision.fit(inputs[0])
    assert ok.loc[0, "rms"] == pytest.approx(r.rms, rel=1e-12)
    for name, value in r.parameters.items():
        assert ok.loc[0, name] == pytest.approx(value, abs=1e-12)


def test_rows_without_pandas_and_by_address(inputs, client):
    rows = adm.vision.fit_many(inputs[:4], client=client.scheduler.address, as_dataframe=False)
    assert [row["path"] for row in rows] == inputs[:4]
    assert all(isinstance(row, dict) for row in rows) and rows[0]["error"] is None
    assert np.isfinite(rows[0]["nme"])


def test_local_cluster_and_the_workers_allocator(inputs):
    """local_cluster starts its workers under THROUGHPUT_CONFIG, and fit_many sets their glibc
    thresholds. Dask starts workers with MALLOC_TRIM_THRESHOLD_=65536, which turns off glibc's
    adaptive mmap threshold: a block over 128 KiB is mapped afresh each time and its pages fault
    in again. With fit_many's 4 MiB a freed 1 MiB block is reused from the heap, and a fit
    reuses its work space."""
    landmarks = [p for p in inputs if p.endswith(".json") and "case" in p][:8]

    def faults_of_a_reused_block():
        import ctypes
        import resource

        libc = ctypes.CDLL(None)
        libc.malloc.restype = ctypes.c_void_p
        libc.malloc.argtypes = [ctypes.c_size_t]
        libc.free.argtypes = [ctypes.c_void_p]

        def touch():
            p = libc.malloc(1 << 20)
            ctypes.memset(p, 1, 1 << 20)
            libc.free(p)

        touch()
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        touch()
        return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before

    def faults_per_fit():
        import resource

        import adm as worker_adm

        worker_adm.vision.fit(landmarks[0])  # the models are built, the heap has grown
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        for p in landmarks:
            worker_adm.vision.fit(p)
        return (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / len(landmarks)

    def trims():
        import os

        return os.environ.get("MALLOC_TRIM_THRESHOLD_")

    with pytest.raises(ValueError, match="n_workers 0"):
        adm.vision.local_cluster(0)
    c = adm.vision.local_cluster(1)
    try:
        wanted = dict(adm.vision.THROUGHPUT_CONFIG)

        def settings():
            import dask

            return {k: dask.config.get(k) for k in wanted}

        assert list(c.run(settings).values()) == [wanted]
        (dask_trims,) = c.run(trims).values()
        (before,) = c.run(faults_of_a_reused_block).values()
        rows = adm.vision.fit_many(landmarks, client=c, as_dataframe=False)
        assert all(r["error"] is None for r in rows)
        (after,) = c.run(faults_of_a_reused_block).values()
        assert after < 16, f"a reused 1 MiB block faulted {after} pages in after fit_many set the thresholds"
        if dask_trims:  # Dask's default (distributed.yaml): the block was mapped afresh
            assert before >= 200, before
        (per_fit,) = c.run(faults_per_fit).values()
        assert per_fit < 10, f"{per_fit} page faults per fit after fit_many set the thresholds"
        with pytest.raises(ValueError, match="malloc_threshold"):
            adm.vision.fit_many(landmarks, client=c, malloc_threshold=64 << 20)
    finally:
        c.close()
        c.cluster.close()
