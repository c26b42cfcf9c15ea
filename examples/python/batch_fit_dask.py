#!/usr/bin/env python3
"""Fits many landmark files (or photos) on a Dask cluster with adm.vision.fit_many and writes
one CSV row per input. Without inputs it makes --synthetic N landmark files first.

    # a LocalCluster on this machine, 2 workers:
    PYTHONPATH=build/release/python /usr/bin/python3 examples/python/batch_fit_dask.py --synthetic 40 --workers 2
    # a running cluster (dask-scheduler on HOST, dask-worker tcp://HOST:8786 on each machine, each
    # with adm importable and the inputs at the same paths):
    PYTHONPATH=build/release/python /usr/bin/python3 examples/python/batch_fit_dask.py --scheduler tcp://HOST:8786 /data/*.json
"""
import argparse
import os
import tempfile
import time

import distributed

import adm


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("inputs", nargs="*", help="landmark files (.json) or photos (.png, .jpg)")
    ap.add_argument("--synthetic", type=int, default=0, help="make this many synthetic landmark files")
    ap.add_argument("--scheduler", help="a Dask scheduler's address (default: a LocalCluster)")
    ap.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes")
    ap.add_argument("--csv", default="fits.csv", help="the table to write")
    args = ap.parse_args()

    inputs = [os.path.abspath(p) for p in args.inputs]
    tmp = tempfile.TemporaryDirectory()
    for seed in range(args.synthetic):
        landmarks, _ = adm.vision.synthesize("pca", seed=seed, noise=0.5)
        inputs.append(os.path.join(tmp.name, f"synthetic{seed:04d}.json"))
        landmarks.write(inputs[-1])
    if not inputs:
        ap.error("no inputs: give files or --synthetic N")

    if args.scheduler:
        client, cluster = distributed.Client(args.scheduler), None
    else:
        client = adm.vision.local_cluster(args.workers)  # a LocalCluster set up for many short tasks
        cluster = client.cluster
    workers = len(client.nthreads())
    try:
        t0 = time.perf_counter()
        df = adm.vision.fit_many(inputs, client=client)
        seconds = time.perf_counter() - t0
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    failed = df["error"].notna().sum()
    print(f"{len(df)} inputs on {workers} workers in {seconds:.2f} s "
          f"({len(df) / seconds:.1f} fits/s, first use included), {failed} failed")
    ok = df[df["error"].isna()]
    if len(ok):
        print(f"median RMS {ok['rms'].median():.2f} px, median NME {100 * ok['nme'].median():.2f} %")
    df.to_csv(args.csv, index=False)
    print(f"wrote {args.csv}")


if __name__ == "__main__":
    main()
