#!/usr/bin/env python3
"""Adapts Grace Hopper's face with the jaw open and a smile, and plots the adapted mesh in (u,v)
with matplotlib (Agg: no display needed), coloured by each triangle's refinement.

    PYTHONPATH=build/release/python /usr/bin/python3 examples/python/adapt_face.py --out face-uv.png
"""
import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import adm  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="face-uv.png", help="the PNG to write")
    ap.add_argument("--person", default="hopper", choices=adm.face.VARIANTS)
    ap.add_argument("--avg-error", type=float, default=1e-3, help="contour error, fraction of the diagonal")
    args = ap.parse_args()

    faces = adm.face.load()
    model = faces.model(args.person)
    am = adm.AdaptiveModel(model, faces.base_mesh(), strategy="contour", avg_error=args.avg_error, max_level=6)
    am.adapt()
    stats = am.set_parameters({"jaw_open": 0.7, "smile_left": 0.8, "smile_right": 0.8})
    V, F, uv = am.arrays()
    print(f"{args.person}: {len(F)} triangles, {len(V)} vertices "
          f"({stats['splits']} splits, {stats['welds']} welds for the new expression)")

    # Each triangle's area in (u,v): small triangles are where the surface needed detail.
    a, b, c = uv[F[:, 0]], uv[F[:, 1]], uv[F[:, 2]]
    area = 0.5 * np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    fig, ax = plt.subplots(figsize=(6, 6), dpi=120)
    ax.tripcolor(uv[:, 0], uv[:, 1], F, facecolors=np.log10(area), cmap="viridis", edgecolors="k", linewidth=0.1)
    ax.set_aspect("equal")
    ax.set_xlabel("u")
    ax.set_ylabel("v")
    ax.set_title(f"{args.person}, jaw 0.7 and a smile: {len(F)} triangles (contour error)")
    fig.savefig(args.out, bbox_inches="tight")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
