#!/usr/bin/env python3
"""The cost of calling AdaptiveModel.set_parameters from Python against the same C++ call, on
the face (BENCHMARKS.md, "Python bindings").

Grace Hopper's face over its base mesh, contour error 1e-3, max level 6; a cycle of expressions
(each re-adapts the mesh). Every block runs the whole cycle once, timing each call: a Python
block (am.set_parameters(q) in a Python loop, with an array q, or with a dict of the changed
parameters) and a C++ block (adm._adm._time_set_parameters: AdaptiveModel::set_parameters on
each row in a C++ loop, each call timed there), alternated, so drift and other jobs on this
shared machine hit all of them. Reported: the median per call of each, and their ratios.

    PYTHONPATH=build/release/python /usr/bin/python3 benchmarks/python/set_parameters_overhead.py --blocks 15
"""
import argparse
import json
import statistics
import time

import numpy as np

import adm
from adm import _adm


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--blocks", type=int, default=15, help="alternated blocks of each kind")
    ap.add_argument("--cycle", type=int, default=20, help="expressions per cycle")
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args()

    faces = adm.face.load()
    model = faces.model("hopper")
    am = adm.AdaptiveModel(model, faces.base_mesh(), strategy="contour", avg_error=1e-3, max_level=6)
    am.adapt()
    names = model.parameter_names
    rng = np.random.default_rng(1)
    Q = np.tile(model.defaults(), (args.cycle, 1))
    for row in Q:  # a random expression: each muscle uniform in its range
        for k, p in enumerate(model.parameters):
            row[k] = rng.uniform(p.min, p.max)
    dicts = [{n: float(row[k]) for k, n in enumerate(names)} for row in Q]
    am.set_parameters(Q[-1])  # every block starts from the cycle's last q

    py_array, py_dict, cpp = [], [], []
    faces_seen = []
    for _ in range(args.blocks):
        for q in Q:
            t0 = time.perf_counter()
            am.set_parameters(q)
            py_array.append(time.perf_counter() - t0)
        faces_seen.append(am.n_faces)
        cpp.extend(_adm._time_set_parameters(am, Q).tolist())
        faces_seen.append(am.n_faces)
        for d in dicts:
            t0 = time.perf_counter()
            am.set_parameters(d)
            py_dict.append(time.perf_counter() - t0)
        faces_seen.append(am.n_faces)
    assert len(set(faces_seen)) == 1, "the blocks did not do the same work"

    med = {k: statistics.median(v) for k, v in (("python_array", py_array), ("python_dict", py_dict), ("cpp", cpp))}
    out = {
        "faces_after_cycle": faces_seen[0],
        "calls_each": len(cpp),
        "median_seconds": med,
        "ratio_python_array_to_cpp": med["python_array"] / med["cpp"],
        "ratio_python_dict_to_cpp": med["python_dict"] / med["cpp"],
        "total_ratio_python_array_to_cpp": sum(py_array) / sum(cpp),
    }
    print(f"face (hopper), {faces_seen[0]} faces after the cycle, {len(cpp)} calls of each kind")
    for k, v in med.items():
        print(f"  {k:13s} median {1e3 * v:8.3f} ms per call")
    print(f"  Python (array) / C++: {out['ratio_python_array_to_cpp']:.4f} (medians), "
          f"{out['total_ratio_python_array_to_cpp']:.4f} (totals); Python (dict) / C++: "
          f"{out['ratio_python_dict_to_cpp']:.4f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
