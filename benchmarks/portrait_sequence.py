#!/usr/bin/python3
"""A real, non-synthetic tracking sequence from a still portrait: a virtual camera moving over
the photo (pan, zoom, in-plane rotation), written as a folder of PNG frames for `adm track`.

    benchmarks/portrait_sequence.py data/face/photos/astronaut.png OUT_DIR [--frames 150]
    adm track OUT_DIR --model astronaut --out track
    benchmarks/portrait_sequence.py --score track/track.json

Frame i of N (t = i / N): the camera's view of the photo scaled by 1 + 0.25 sin(2 pi t), turned
by 8 sin(4 pi t) degrees about the photo's centre and panned by (40 sin(2 pi t), 25 sin(6 pi t))
pixels of the output, 640 x 480, bicubic. The face never changes, so the tracked expression
should stay constant: --score reports each muscle's mean and standard deviation over the
tracked frames, the frame-to-frame jitter (the s.d. of the differences over sqrt 2), and the
frames tracked. Needs Pillow (python3-pil, which Debian's python3-matplotlib brings).
"""
import argparse
import json
import math
import os
import sys


def make(photo, out, frames, width, height):
    from PIL import Image
    src = Image.open(photo).convert("RGB")
    os.makedirs(out, exist_ok=True)
    cx, cy = src.width / 2, src.height / 2
    base = min(width / src.width, height / src.height)  # the whole photo in view at t = 0
    for i in range(frames):
        t = i / frames
        s = base * (1 + 0.25 * math.sin(2 * math.pi * t))
        a = math.radians(8 * math.sin(4 * math.pi * t))
        px, py = 40 * math.sin(2 * math.pi * t), 25 * math.sin(6 * math.pi * t)
        # Output pixel o = s R (p - c) + (w/2 + px, h/2 + py); PIL wants the inverse map o -> p.
        c, sn = math.cos(a), math.sin(a)
        ox, oy = width / 2 + px, height / 2 + py
        # p = c + R^T (o - o0) / s
        m00, m01 = c / s, sn / s
        m10, m11 = -sn / s, c / s
        b0 = cx - (m00 * ox + m01 * oy)
        b1 = cy - (m10 * ox + m11 * oy)
        im = src.transform((width, height), Image.AFFINE, (m00, m01, b0, m10, m11, b1), resample=Image.BICUBIC,
                           fillcolor=(128, 128, 128))
        im.save(os.path.join(out, f"frame_{i:04d}.png"))
    print(f"wrote {frames} frames of {width} x {height} to {out}")


def score(track_path):
    track = json.load(open(track_path))
    frames = [f for f in track["frames"] if f["tracked"] and f["parameters"]]
    print(f"{len(frames)} of {len(track['frames'])} frames tracked")
    if len(frames) < 3:
        return
    names = sorted(frames[0]["parameters"].keys())
    for n in names:
        v = [f["parameters"][n] for f in frames]
        mean = sum(v) / len(v)
        sd = math.sqrt(sum((x - mean) ** 2 for x in v) / (len(v) - 1))
        d = [b - a for a, b in zip(v, v[1:])]
        jit = math.sqrt(sum(x * x for x in d) / len(d) / 2)
        print(f"  {n:18s} mean {mean:6.3f}  s.d. {sd:6.4f}  frame-to-frame jitter {jit:6.4f}")
    s = track.get("summary", {})
    if s:
        print(f"{s['frames_per_second']:.1f} frames/s, detector share {100 * s['detector_share']:.0f} %")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("photo", nargs="?")
    ap.add_argument("out", nargs="?")
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--score", metavar="TRACK_JSON")
    a = ap.parse_args()
    if a.score:
        score(a.score)
        return
    if not a.photo or not a.out:
        ap.error("give PHOTO OUT_DIR, or --score TRACK_JSON")
    w, h = (int(x) for x in a.size.split("x"))
    make(a.photo, a.out, a.frames, w, h)


if __name__ == "__main__":
    sys.exit(main())
