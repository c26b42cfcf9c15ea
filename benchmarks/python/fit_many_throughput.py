#!/usr/bin/env python3
"""Throughput of adm.vision.fit_many on a Dask LocalCluster of 1 and of 2 worker processes
(one thread each) on this machine (BENCHMARKS.md, "Python bindings").

N synthetic landmark files (the PCA face, random pose, identity and expression, 0.5 px noise) are
written once. For each worker count a cluster is started and warmed up (each worker builds the
face models once, which is not part of the throughput), then fit_many runs over the N files;
the runs of 1 and 2 workers alternate, --repeats times, and the medians are reported; for two
kinds of cluster, alternated: adm.vision.local_cluster (fit_many's own, under
adm.vision.THROUGHPUT_CONFIG) and a LocalCluster with Dask's default settings.

    PYTHONPATH=build/release/python /usr/bin/python3 benchmarks/python/fit_many_throughput.py -n 2400 --repeats 5
"""
import argparse
import json
import os
import statistics
import tempfile
import time

import distributed

import adm


def run(paths, workers, kind):
    if kind == "throughput":  # fit_many's own cluster: adm.vision.THROUGHPUT_CONFIG
        client = adm.vision.local_cluster(workers)
        cluster = client.cluster
    else:  # Dask's defaults
        cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                           dashboard_address=None)
        client = distributed.Client(cluster)
    try:
        client.wait_for_workers(workers)
        adm.vision.fit_many(paths[: 4 * workers], client=client, chunk_size=1)  # warm every worker
        t0 = time.perf_counter()
        df = adm.vision.fit_many(paths, client=client)
        seconds = time.perf_counter() - t0
        assert df["error"].isna().all(), df[df["error"].notna()]
        return len(paths) / seconds, float(df["cpu_seconds"].median()), float(df["seconds"].median())
    finally:
        client.close()
        cluster.close()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-n", type=int, default=2400, help="landmark files")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--cluster", choices=("both", "throughput", "default"), default="both",
                    help="adm.vision.local_cluster (THROUGHPUT_CONFIG), a LocalCluster with Dask's defaults, "
                         "or both (alternated)")
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args()
    kinds = ("throughput", "default") if args.cluster == "both" else (args.cluster,)
    with tempfile.TemporaryDirectory() as tmp:
        paths = []
        for seed in range(args.n):
            landmarks, _ = adm.vision.synthesize("pca", seed=seed, noise=0.5)
            paths.append(os.path.join(tmp, f"case{seed:04d}.json"))
            landmarks.write(paths[-1])
        rates = {k: {1: [], 2: []} for k in kinds}
        cpu = {k: {1: [], 2: []} for k in kinds}
        wall = {k: {1: [], 2: []} for k in kinds}
        loads = []
        for _ in range(args.repeats):
            for kind in kinds:
                for workers in (1, 2):
                    rate, c, w = run(paths, workers, kind)
                    rates[kind][workers].append(rate)
                    cpu[kind][workers].append(c)
                    wall[kind][workers].append(w)
                    loads.append(os.getloadavg()[0])
                    print(f"  {kind} cluster, {workers} worker(s): {rate:.1f} fits/s; per fit in a worker: "
                          f"{1e3 * w:.2f} ms wall, {1e3 * c:.2f} ms CPU (load {loads[-1]:.1f})", flush=True)
    out = {"n": args.n, "cpus": os.cpu_count(), "load_1min": loads}
    for kind in kinds:
        med = {w: statistics.median(r) for w, r in rates[kind].items()}
        pairs = [b / a for a, b in zip(rates[kind][1], rates[kind][2])]
        out[kind] = {"fits_per_second": rates[kind], "median": med, "speedup": med[2] / med[1], "pairs": pairs,
                     "cpu_ms_per_fit": {w: 1e3 * statistics.median(c) for w, c in cpu[kind].items()},
                     "wall_ms_per_fit_in_worker": {w: 1e3 * statistics.median(c) for w, c in wall[kind].items()}}
        o = out[kind]
        print(f"{kind} cluster, {args.n} fits: median {med[1]:.1f} fits/s on 1 worker, {med[2]:.1f} on 2: "
              f"{o['speedup']:.2f}x (pairs {', '.join(f'{p:.2f}' for p in pairs)}); CPU per fit "
              f"{o['cpu_ms_per_fit'][1]:.2f} ms (1 worker), {o['cpu_ms_per_fit'][2]:.2f} ms (2)")
    print(f"median load {statistics.median(loads):.1f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
