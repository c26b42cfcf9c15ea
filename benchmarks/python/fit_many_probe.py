"""Where fit_many's time goes on a LocalCluster (BENCHMARKS.md, "Python bindings"): for 1 and 2
single-threaded worker processes of adm.vision.local_cluster (or, --dask-defaults, a
LocalCluster with Dask's default settings), two runs over the same N synthetic landmark files on one
cluster (the first after a warm-up of 4 fits per worker), each split into submission, gathering
and the DataFrame, next to the fits' own summed wall time per worker; then, for 2 workers, the
CPU time each Python process of the machine spent during one run (the client, with the
scheduler inside it, and the workers).

    PYTHONPATH=build/release/python /usr/bin/python3 benchmarks/python/fit_many_probe.py -n 1200
"""
import argparse
import os
import tempfile
import time


def python_cpu_seconds():
    """{pid: (user + system CPU seconds, command line)} of every python process."""
    out = {}
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[-1].split()
            with open(f"/proc/{pid}/cmdline") as f:
                cmd = f.read().replace("\0", " ")[:80]
        except OSError:
            continue
        if "python" in cmd:
            out[int(pid)] = ((int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK"), cmd)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-n", type=int, default=1200, help="landmark files")
    ap.add_argument("--dask-defaults", action="store_true",
                    help="a LocalCluster with Dask's default settings instead of adm.vision.local_cluster")
    args = ap.parse_args()
    import distributed
    import pandas

    import adm
    from adm import vision

    with tempfile.TemporaryDirectory() as tmp:
        paths = []
        for seed in range(args.n):
            landmarks, _ = vision.synthesize("pca", seed=seed, noise=0.5)
            paths.append(os.path.join(tmp, f"case{seed:04d}.json"))
            landmarks.write(paths[-1])
        for workers in (1, 2):
            if args.dask_defaults:
                cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                                   dashboard_address=None)
                client = distributed.Client(cluster)
            else:  # fit_many's own cluster
                client = vision.local_cluster(workers)
                cluster = client.cluster
            try:
                client.wait_for_workers(workers)
                vision.fit_many(paths[: 4 * workers], client=client, chunk_size=1)  # as the throughput script
                for run in (1, 2):
                    before = python_cpu_seconds()
                    t0 = time.perf_counter()
                    size = max(1, -(-len(paths) // (16 * workers)))  # fit_many's default chunks
                    chunks = [paths[i:i + size] for i in range(0, len(paths), size)]
                    futures = client.map(vision._fit_rows, chunks, model="pca",
                                         free="pose,camera,expression,identity", options={},
                                         malloc_threshold=4 << 20, pure=False)  # fit_many's default
                    t1 = time.perf_counter()
                    rows = [r for chunk in client.gather(futures) for r in chunk]
                    t2 = time.perf_counter()
                    pandas.DataFrame(rows)
                    t3 = time.perf_counter()
                    after = python_cpu_seconds()
                    fits = sum(r["seconds"] for r in rows) / workers
                    print(f"{workers} worker(s), run {run}: submit {t1 - t0:.3f} s, gather {t2 - t1:.3f} s, "
                          f"DataFrame {t3 - t2:.3f} s, total {t3 - t0:.3f} s; the fits' wall time per worker "
                          f"{fits:.3f} s ({1e3 * fits * workers / len(rows):.2f} ms a fit)", flush=True)
                    if workers == 2 and run == 2:
                        for pid, (cpu, cmd) in sorted(after.items()):
                            if pid in before and cpu > before[pid][0]:
                                print(f"    process {pid}: {cpu - before[pid][0]:.2f} s of CPU  {cmd}")
            finally:
                client.close()
                cluster.close()


if __name__ == "__main__":
    main()
