#!/usr/bin/python3
"""Scores an `adm track` run against the truth `adm animate --truth` wrote (docs/vision.md,
"Measuring tracking").

    benchmarks/track_study.py TRACK.json TRUTH.json [--baseline TRACK_NONE.json] [--runs TRACK2.json ...] [--json]

Metrics (the tracking issue's table):
  - muscle RMS: the expression parameters' RMS error over the frames where the face is in view
    and a filtered estimate exists;
  - pose error: the median and the RMS geodesic angle between the tracked and the true head
    rotation, degrees;
  - jitter: on the still segments of the truth (nothing changes for at least 10 frames), the
    standard deviation of each expression parameter about its segment mean, averaged; with
    --baseline (the same video tracked with --filter none) also the ratio baseline / filtered;
  - lag: the shift, in frames, in -8 .. 8, that minimises the RMS between the tracked
    expression and the truth shifted by it (positive: the track is late);
  - recovery: for each return of the face into view, the frames until a frame is tracked;
  - the per-frame work, fit + filter + adapt: its wall-clock median, 90th and 99th percentile
    and the frames over 5 ms, and the same of its CPU time (seconds.work_cpu, where recorded),
    which leaves out the time the process waited for a core; with --runs (other runs of the
    same video), also each frame's median over all the runs: a frame slow in one run only is
    the machine (a VM's host can take the core without the guest seeing it, in either
    clock), a frame slow in every run is the work.
Only the standard library and NumPy.
"""
import argparse
import json
import math
import sys

import numpy as np


def rotation(yaw, pitch, roll):
    """R = Rz(roll) Ry(yaw) Rx(pitch), degrees (adm/vision/camera.h)."""
    y, p, r = (math.radians(a) for a in (yaw, pitch, roll))
    rx = np.array([[1, 0, 0], [0, math.cos(p), -math.sin(p)], [0, math.sin(p), math.cos(p)]])
    ry = np.array([[math.cos(y), 0, math.sin(y)], [0, 1, 0], [-math.sin(y), 0, math.cos(y)]])
    rz = np.array([[math.cos(r), -math.sin(r), 0], [math.sin(r), math.cos(r), 0], [0, 0, 1]])
    return rz @ ry @ rx


def angle_between(a, b):
    c = (np.trace(a @ b.T) - 1) / 2
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def load(track_path, truth_path):
    track = json.load(open(track_path))
    truth = json.load(open(truth_path))
    if track.get("format") != "adm-track":
        sys.exit(f"{track_path}: not an adm-track file")
    by_index = {f["index"]: f for f in truth["frames"]}
    pairs = [(f, by_index[f["index"]]) for f in track["frames"] if f["index"] in by_index]
    if not pairs:
        sys.exit(f"{track_path} and {truth_path} share no frame")
    return track, truth, pairs


def expression_names(pairs):
    names = set(pairs[0][1]["parameters"].keys())
    for f, _ in pairs:
        if f["parameters"]:
            names &= set(f["parameters"].keys())
    return sorted(names)


def series(pairs, names):
    """Tracked and true expression, frames x parameters (NaN where there is no estimate)."""
    est = np.full((len(pairs), len(names)), np.nan)
    tru = np.zeros((len(pairs), len(names)))
    for i, (f, t) in enumerate(pairs):
        for k, n in enumerate(names):
            tru[i, k] = t["parameters"][n]
            if f["parameters"]:
                est[i, k] = f["parameters"][n]
    return est, tru


def still_segments(pairs, names, min_length=10):
    """Runs of frames over which the truth (expression and pose) does not change."""
    def key(t):
        p = t["pose"]
        return tuple(round(t["parameters"][n], 9) for n in names) + (
            round(p["yaw"], 6), round(p["pitch"], 6), round(p["roll"], 6), *(round(x, 6) for x in p["translation"]),
            t.get("in_frame", 1.0))
    segments, start = [], 0
    for i in range(1, len(pairs) + 1):
        if i == len(pairs) or key(pairs[i][1]) != key(pairs[start][1]):
            if i - start >= min_length and pairs[start][1].get("in_frame", 1.0) >= 1.0:
                segments.append((start, i))
            start = i
    return segments


def jitter(est, segments):
    sds = []
    for a, b in segments:
        block = est[a:b]
        ok = ~np.isnan(block).any(axis=1)
        if ok.sum() >= 5:
            sds.append(block[ok].std(axis=0))
    return float(np.mean(sds)) if sds else float("nan")


def work(frames):
    """Per frame: fit + filter + adapt by the wall clock, and its CPU time (None if absent)."""
    wall = [f["seconds"]["fit"] + f["seconds"]["filter"] + f["seconds"]["adapt"] for f in frames]
    cpu = [f["seconds"].get("work_cpu") for f in frames]
    return wall, (cpu if all(c is not None for c in cpu) else None)


def score(track_path, truth_path, baseline_path=None, runs=()):
    track, truth, pairs = load(track_path, truth_path)
    names = expression_names(pairs)
    est, tru = series(pairs, names)
    in_view = np.array([t.get("in_frame", 1.0) >= 1.0 for _, t in pairs])
    have = ~np.isnan(est).any(axis=1)
    use = in_view & have
    out = {"frames": len(pairs), "tracked": int(sum(f["tracked"] for f, _ in pairs)), "parameters": names}
    err = est[use] - tru[use]
    out["muscle_rms"] = float(np.sqrt(np.mean(err ** 2))) if use.any() else float("nan")
    out["muscle_rms_per_parameter"] = {n: float(np.sqrt(np.mean(err[:, k] ** 2))) for k, n in enumerate(names)}
    angles = []
    for (f, t), u in zip(pairs, use):
        if u:
            p = f["pose"]
            angles.append(angle_between(rotation(p["yaw"], p["pitch"], p["roll"]), np.array(t["pose"]["rotation"])))
    out["pose_error_median_deg"] = float(np.median(angles)) if angles else float("nan")
    out["pose_error_rms_deg"] = float(np.sqrt(np.mean(np.square(angles)))) if angles else float("nan")
    segments = still_segments(pairs, names)
    out["still_segments"] = len(segments)
    out["jitter"] = jitter(est, segments)
    if baseline_path:
        _, _, base_pairs = load(baseline_path, truth_path)
        base_est, _ = series(base_pairs, names)
        out["jitter_unfiltered"] = jitter(base_est, still_segments(base_pairs, names))
        out["jitter_ratio"] = out["jitter_unfiltered"] / out["jitter"] if out["jitter"] > 0 else float("nan")
    best = None
    for s in range(-8, 9):
        a = est[max(s, 0):len(est) + min(s, 0)]
        b = tru[max(-s, 0):len(tru) + min(-s, 0)]
        m = ~np.isnan(a).any(axis=1) & ~np.isnan(b).any(axis=1)
        if m.sum() < 10:
            continue
        rms = float(np.sqrt(np.mean((a[m] - b[m]) ** 2)))
        if best is None or rms < best[1]:
            best = (s, rms)
    out["lag_frames"] = best[0] if best else None
    recoveries = []
    for i in range(1, len(pairs)):
        if in_view[i] and not in_view[i - 1]:
            j = i
            while j < len(pairs) and not pairs[j][0]["tracked"]:
                j += 1
            recoveries.append(j - i if j < len(pairs) else None)
    out["recovery_frames"] = recoveries
    def spread(values):
        v = np.array(values) * 1e3
        return {"median_ms": float(np.median(v)), "p90_ms": float(np.percentile(v, 90)),
                "p99_ms": float(np.percentile(v, 99)), "max_ms": float(v.max()), "over_5ms": int((v > 5).sum())}
    frames = track["frames"]
    if frames and "seconds" in frames[0]:
        wall, cpu = work(frames)
        out["work_wall"] = spread(wall)
        if cpu is not None:
            out["work_cpu"] = spread(cpu)
        if runs:
            walls = [wall]
            for path in runs:
                other = json.load(open(path))["frames"]
                if [f["index"] for f in other] != [f["index"] for f in frames]:
                    sys.exit(f"{path}: not a run of the same frames as {track_path}")
                walls.append(work(other)[0])
            out["runs"] = len(walls)
            out["work_wall_median_of_runs"] = spread(np.median(np.array(walls), axis=0))
            slow = np.median(np.array(walls), axis=0) > 0.005
            out["frames_over_5ms_in_the_median"] = [frames[i]["index"] for i in np.flatnonzero(slow)]
    s = track.get("summary", {})
    out["frames_per_second"] = s.get("frames_per_second")
    out["seconds_median"] = s.get("seconds_median")
    out["detector_share"] = s.get("detector_share")
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("track")
    ap.add_argument("truth")
    ap.add_argument("--baseline", help="the same video tracked with --filter none")
    ap.add_argument("--runs", nargs="+", default=[], help="other runs of the same video, for the per-frame median")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    out = score(a.track, a.truth, a.baseline, a.runs)
    if a.json:
        print(json.dumps(out, indent=2))
        return
    print(f"{out['frames']} frames, {out['tracked']} tracked")
    print(f"muscle RMS {out['muscle_rms']:.3f}  (" +
          ", ".join(f"{n} {v:.3f}" for n, v in out["muscle_rms_per_parameter"].items()) + ")")
    print(f"pose error: median {out['pose_error_median_deg']:.2f}°, RMS {out['pose_error_rms_deg']:.2f}°")
    line = f"jitter on {out['still_segments']} still segments: {out['jitter']:.4f}"
    if "jitter_ratio" in out:
        line += f" (unfiltered {out['jitter_unfiltered']:.4f}: {out['jitter_ratio']:.2f}x lower)"
    print(line)
    print(f"lag {out['lag_frames']} frames; recovery after the face returns: {out['recovery_frames']} frames")
    for key, what in (("work_wall", "wall-clock"), ("work_cpu", "CPU time"),
                      ("work_wall_median_of_runs", f"each frame's median over {out.get('runs')} runs")):
        if key in out:
            w = out[key]
            print(f"fit + filter + adapt, {what}: median {w['median_ms']:.2f} ms, p90 {w['p90_ms']:.2f}, "
                  f"p99 {w['p99_ms']:.2f}, max {w['max_ms']:.2f}; over 5 ms: {w['over_5ms']} of {out['frames']} frames")
    if "frames_over_5ms_in_the_median" in out:
        print(f"frames over 5 ms in the median of the runs: {out['frames_over_5ms_in_the_median']}")
    if out["seconds_median"]:
        sm = out["seconds_median"]
        print(f"{out['frames_per_second']:.1f} frames/s; median ms: " +
              ", ".join(f"{k} {1e3 * v:.2f}" for k, v in sm.items()) +
              f"; detector share {100 * out['detector_share']:.0f} %")


if __name__ == "__main__":
    main()
