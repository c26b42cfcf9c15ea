#!/usr/bin/env python3
"""Fits the face model to a photo (the landmark detector first) or to a landmarks file, and
prints the expression, the pose and the fit's accuracy.

    PYTHONPATH=build/release/python /usr/bin/python3 examples/python/fit_photo.py data/face/photos/grace_hopper.jpg
    PYTHONPATH=build/release/python /usr/bin/python3 examples/python/fit_photo.py --landmarks landmarks.json
"""
import argparse
import math

import adm


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("photo", nargs="?", help="a PNG or JPEG portrait")
    ap.add_argument("--landmarks", help="an adm-landmarks file instead of a photo")
    ap.add_argument("--model", default="pca", help="canonical, astronaut, hopper, pca or a model file")
    ap.add_argument("--json", help="also write the fit as adm-fit JSON here")
    args = ap.parse_args()
    if (args.photo is None) == (args.landmarks is None):
        ap.error("give a photo or --landmarks FILE (one of them)")

    r = adm.vision.fit(args.photo or args.landmarks, model=args.model)
    pose = r.pose
    print(f"fit: {r.n_used} landmarks, RMS {r.rms:.2f} px, NME {100 * r.nme:.2f} % of the inter-ocular distance")
    print(f"pose: yaw {pose['yaw']:.1f}°, pitch {pose['pitch']:.1f}°, roll {pose['roll']:.1f}°; "
          f"focal {r.camera['focal']:.0f} px")
    print("expression:")
    for name, value in r.expression.items():
        sd = r.std[name]
        print(f"  {name:16s} {value:6.3f}" + ("" if math.isnan(sd) else f" ± {sd:.3f}"))
    if args.json:
        with open(args.json, "w") as f:
            f.write(r.to_json())


if __name__ == "__main__":
    main()
