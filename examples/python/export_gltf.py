#!/usr/bin/env python3
"""Adapts a face at an expression and exports it as glTF 2.0 (.glb) with the person's photo as
its texture; reads the file back to check it.

    PYTHONPATH=build/release/python /usr/bin/python3 examples/python/export_gltf.py --out hopper-smile.glb
"""
import argparse

import adm


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="face.glb", help=".glb (binary) or .gltf (JSON)")
    ap.add_argument("--person", default="hopper", choices=adm.face.VARIANTS)
    args = ap.parse_args()

    faces = adm.face.load()
    am = adm.AdaptiveModel(faces.model(args.person), faces.base_mesh(), strategy="contour", avg_error=1e-3,
                           max_level=6, parameters={"smile_left": 1.0, "smile_right": 1.0, "brow_raise_left": 0.6,
                                                    "brow_raise_right": 0.6})
    am.adapt()
    mesh = am.mesh()
    mesh.write(args.out, texture=faces.texture(args.person))
    back = adm.Mesh.read(args.out)
    print(f"wrote {args.out}: {back.n_vertices} vertices, {back.n_faces} triangles"
          f"{', textured' if faces.texture(args.person) else ''}")


if __name__ == "__main__":
    main()
