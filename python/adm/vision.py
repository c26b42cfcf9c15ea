"""Fitting the face model to landmarks (adm/vision/*.h, docs/vision.md), one image or many.

    r = adm.vision.fit("photo.jpg")                  # detect, then fit the PCA face
    r = adm.vision.fit("landmarks.json", model="hopper", free="pose,camera,expression")
    r.parameters, r.expression, r.pose, r.std, r.residuals
    lm = adm.vision.detect("photo.jpg")              # the 468 landmarks only
    df = adm.vision.fit_many(paths, client=None)     # a pandas DataFrame, one row per input, on Dask

The detector is the Node.js program `adm detect` runs (one child process per Python process,
started on first use and kept): $ADM_DETECTOR_DIR, else the share/adm/detector/ of the build
or install tree the package is in; Node.js is $ADM_NODE, else `node` on the PATH. A model is a variant name of adm.face ("pca", the default,
"canonical", "astronaut", "hopper"), an adm-model JSON file, an adm.Model, or a LandmarkModel.
"""

from __future__ import annotations

import os
import threading
import time
from typing import Any, Dict, Iterable, List, Optional, Union

from . import face as _face
from ._adm import Detector, FitResult, LandmarkModel, Landmarks, Model, Tracker, load_model
from ._adm import fit as _native_fit
from ._adm import synthesize as _native_synthesize

__all__ = [
    "Detector",
    "FitResult",
    "LandmarkModel",
    "Landmarks",
    "detect",
    "fit",
    "fit_many",
    "local_cluster",
    "landmark_model",
    "synthesize",
    "track",
    "tracker",
    "Tracker",
]

_PHOTO_SUFFIXES = (".png", ".jpg", ".jpeg")
_lock = threading.Lock()
_detector: Optional[Detector] = None
_landmark_models: Dict[str, LandmarkModel] = {}


def _detector_instance() -> Detector:
    global _detector
    with _lock:
        if _detector is None:
            directory = None if os.environ.get("ADM_DETECTOR_DIR") else _face._share("detector")
            _detector = Detector(directory=directory)
        return _detector


def detect(path: Union[str, os.PathLike]) -> Landmarks:
    """The 468 landmarks (pixels, with relative depth) of the largest face in a PNG or JPEG
    photo, by the detector `adm detect` uses (MediaPipe's face mesh under Node.js, offline).
    The first call starts the detector (a few seconds); later calls reuse it. ValueError when
    no face is found or the image is invalid; OSError when it cannot be read or Node.js fails.
    Releases the GIL (calls from several threads are serialised: one detector)."""
    return _detector_instance().detect(os.fspath(path))


def landmark_model(model: Union[str, os.PathLike, Model, LandmarkModel] = "pca") -> LandmarkModel:
    """The LandmarkModel for a face variant name, a model file (.json), an adm.Model or a
    LandmarkModel (returned as it is). Names and files are cached per process."""
    if isinstance(model, LandmarkModel):
        return model
    faces = _face.load()
    if isinstance(model, Model):
        return LandmarkModel(model, faces.native)
    key = os.fspath(model)
    with _lock:
        lm = _landmark_models.get(key)
    if lm is None:
        if key in _face.VARIANTS:
            m = faces.model(key)
        elif key.lower().endswith(".json"):
            m = load_model(key)
        else:
            raise ValueError(
                f"model {key!r}: expected a face variant ({', '.join(_face.VARIANTS)}), a model file (.json), "
                "an adm.Model or a LandmarkModel")
        lm = LandmarkModel(m, faces.native)
        with _lock:
            _landmark_models[key] = lm
    return lm


def _landmarks(source) -> Landmarks:
    if isinstance(source, Landmarks):
        return source
    if isinstance(source, (str, os.PathLike)):
        path = os.fspath(source)
        if path.lower().endswith(_PHOTO_SUFFIXES):
            return detect(path)
        return Landmarks.read(path)
    raise ValueError(
        f"landmarks: expected adm.vision.Landmarks, a landmarks file (.json) or a photo (.png, .jpg), "
        f"got {type(source).__name__} (for an array use Landmarks.from_array)")


def fit(landmarks, model="pca", free: str = "pose,camera,expression,identity", **options) -> FitResult:
    """Fits a face model to landmarks (vision::fit, docs/vision.md) and returns a FitResult.

    landmarks  adm.vision.Landmarks, an adm-landmarks file (.json), or a photo (.png, .jpg: the
               detector runs first)
    model      a face variant name (default "pca"), a model file, an adm.Model or a LandmarkModel
    free       the groups estimated, comma-separated: pose, camera, expression, identity (the
               others are held at their defaults or `fixed`)
    options    focal (known focal length, px), loss ("huber", "cauchy", "none"), solver ("auto",
               "ceres", "dense"), fixed ({name: value} held), sigma (landmark noise, px; 0:
               estimated), max_iterations, covariance (standard deviations), weights (one per
               landmark)

    The result: .parameters and .expression (dicts), .pose (dict: rotation, translation, yaw,
    pitch, roll, ...), .std (dict), .residuals (per landmark), .rms, .nme, .converged, .to_json().
    ValueError for bad landmarks or options (named); OSError for unreadable files. The fit
    itself releases the GIL."""
    return _native_fit(landmark_model(model), _landmarks(landmarks), free=free, **options)


def tracker(model="pca", **options) -> Tracker:
    """A Tracker (adm/vision/tracker.h) of a face model: its track(landmarks_or_None, time)
    returns a dict per frame. model as fit()'s; options: filter ("imm", "kalman", "one-euro",
    "none"), free, focal, identity_frames, expression_acceleration, angle_acceleration,
    translation_acceleration, expression_drift, angle_drift, translation_drift (the IMM filter's
    still model), warm_iterations, lost_factor, reset_seconds (docs/vision.md, "Tracking")."""
    return Tracker(landmark_model(model), **options)


def track(frames, times=None, model="pca", fps: float = 30.0, **options) -> List[Dict[str, Any]]:
    """Tracks a face through a sequence of frames and returns one dict per frame (Tracker.track's).

    frames   Landmarks, landmarks files, photos (the detector runs on each) or None (no face)
    times    their times in seconds (increasing); default i / fps
    options  as tracker()'s
    Each fit releases the GIL."""
    t = tracker(model, **options)
    out = []
    for i, f in enumerate(frames):
        at = float(times[i]) if times is not None else i / fps
        out.append(t.track(None if f is None else _landmarks(f), at))
    return out


def synthesize(model="pca", seed: int = 0, **options):
    """Synthetic landmarks with known truth (adm/vision/synthetic.h): returns (Landmarks, truth
    dict). options: width, height, noise (px), max_yaw, max_pitch, max_roll (degrees), min_iod,
    max_iod (px), identity_sd, random_expression, outlier_fraction, depth."""
    return _native_synthesize(landmark_model(model), seed, **options)


# ---- many fits on Dask -----------------------------------------------------------------------

def _fit_row(path, model: str, free: str, options: Dict[str, Any]) -> Dict[str, Any]:
    """One row of fit_many: runs in a Dask worker (the face models and the detector are made
    once per worker process and cached). Never raises: a failure is a row with its error."""
    row: Dict[str, Any] = {"path": os.fspath(path), "error": None}
    t0 = time.perf_counter()
    c0 = time.thread_time()
    try:
        r = fit(path, model=model, free=free, **options)
    except Exception as e:  # noqa: BLE001 (the batch goes on; the row says what failed)
        row["error"] = f"{type(e).__name__}: {e}"
        row["seconds"] = time.perf_counter() - t0
        return row
    pose = r.pose
    row.update(rms=r.rms, nme=r.nme, iod=r.iod, n_used=r.n_used, converged=r.converged, iterations=r.iterations,
               solver=r.solver, yaw=pose["yaw"], pitch=pose["pitch"], roll=pose["roll"],
               focal=r.camera["focal"], fit_seconds=r.seconds, seconds=time.perf_counter() - t0,
               cpu_seconds=time.thread_time() - c0)
    row.update(r.parameters)
    return row


_malloc_lock = threading.Lock()
_malloc_set: Optional[int] = None


def _set_malloc_thresholds(threshold: int) -> bool:
    """Sets glibc's trim and mmap thresholds of this process to `threshold` bytes (once per
    process; a later call with another value sets them again). Returns False where the C
    library has no mallopt (not glibc), and leaves the process as it was.

    Why fit_many does this in its workers: Dask's nanny starts every worker with
    MALLOC_TRIM_THRESHOLD_=65536 (distributed.yaml, nanny.pre-spawn-environ), so that freed
    memory goes back to the OS at once. Setting any threshold turns off glibc's adaptive mmap
    threshold, so every block over 128 KiB is a fresh mmap and is unmapped when freed. A fit
    frees and allocates about 370 KB of such blocks (the solver's Jacobians and work space), so
    each fit page-faults 90 zeroed pages back in and takes 1.6 times as long (2.7 instead of
    1.7 ms, a third of it in the kernel: benchmarks/python/fit_many_probe.py). A threshold of a
    few MiB keeps that memory in the heap between fits, and returns anything above it."""
    global _malloc_set
    with _malloc_lock:
        if _malloc_set == threshold:
            return True
        import ctypes
        try:
            libc = ctypes.CDLL(None)
            mallopt = libc.mallopt
        except (OSError, AttributeError):
            return False
        mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
        mallopt.restype = ctypes.c_int
        m_trim_threshold, m_mmap_threshold = -1, -3  # <malloc.h>
        if not (mallopt(m_trim_threshold, threshold) and mallopt(m_mmap_threshold, threshold)):
            return False
        _malloc_set = threshold
        return True


def _fit_rows(paths: List[str], model: str, free: str, options: Dict[str, Any],
              malloc_threshold: Optional[int] = None) -> List[Dict[str, Any]]:
    """A chunk of fit_many's rows (one Dask task)."""
    if malloc_threshold:
        _set_malloc_thresholds(malloc_threshold)
    return [_fit_row(p, model, free, options) for p in paths]


#: The Dask settings local_cluster() starts its processes with: the settings a batch of
#: millisecond tasks gains from on a small machine, where every wake-up of a cluster process
#: takes a core from a fit. Measured on 2 cores (BENCHMARKS.md, "Python bindings"): 1.77x from 1
#: to 2 workers with Dask's defaults, 1.87x with these.
THROUGHPUT_CONFIG: Dict[str, Any] = {
    "distributed.worker.profile.enabled": False,  # the statistical profiler samples every 10 ms
    "distributed.admin.tick.interval": "100ms",  # each process's event-loop watchdog (20 ms)
    "distributed.worker.memory.monitor-interval": "1s",  # the workers' memory polling (100 ms)
}


def local_cluster(n_workers: Optional[int] = None, **kwargs):
    """A distributed.Client of a new LocalCluster for fit_many on this machine: n_workers
    single-threaded worker processes (default: one per core), no dashboard, started under
    THROUGHPUT_CONFIG (dask.config.set while the cluster and the client are made; their
    processes keep it). kwargs go to LocalCluster (they override threads_per_worker,
    processes, dashboard_address). Close it with client.close() and client.cluster.close(), or
    use it in a `with` block (closes the client; then close client.cluster)."""
    import dask
    import distributed  # python3-distributed

    if n_workers is not None and n_workers < 1:
        raise ValueError(f"n_workers {n_workers}: expected at least 1")
    args = dict(n_workers=n_workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                dashboard_address=None)
    args.update(kwargs)
    with dask.config.set(THROUGHPUT_CONFIG):
        cluster = distributed.LocalCluster(**args)
        try:
            return distributed.Client(cluster)
        except BaseException:
            cluster.close()
            raise


def fit_many(paths: Iterable[Union[str, os.PathLike]], client=None, model: str = "pca",
             free: str = "pose,camera,expression,identity", chunk_size: Optional[int] = None,
             as_dataframe: bool = True, malloc_threshold: Optional[int] = 4 << 20, **options):
    """Fits every input (landmark files or photos) on a Dask cluster and returns one row per
    input, in order: a pandas DataFrame (a list of dicts when pandas is missing or
    as_dataframe=False). Columns: path, error (None, or "ExceptionType: message" for an input
    that failed, whose other columns are then missing), rms, nme, iod, n_used, converged,
    iterations, solver, yaw, pitch, roll, focal, fit_seconds (the solver's), seconds (the row's
    wall time in its worker, reading the input included), cpu_seconds (its CPU time), and one
    column per model parameter.

    client  a distributed.Client; or a scheduler address ("tcp://host:8786"), connected to for
            this call; or None: the current default client if there is one, else a temporary
            local_cluster() (one single-threaded worker process per core), closed afterwards.
    model   a face variant name or a model file (.json) that every worker can read (paths are
            resolved by the workers: give absolute paths on a multi-machine cluster, and install
            adm on every machine)
    chunk_size  inputs per Dask task (default: about 16 tasks per worker thread, so that no
            worker waits long for the last one): a fit of landmarks takes milliseconds, less
            than the scheduler's cost of a task, so inputs go to the workers in chunks; a
            photo's detection takes about a second, so chunk_size=1 balances photos best.
    malloc_threshold  bytes, up to 32 MiB (default 4 MiB; None or 0: leave the workers as they are): each
            worker process, on its first task, sets glibc's trim and mmap thresholds to this.
            Dask starts its workers with MALLOC_TRIM_THRESHOLD_=65536, which makes every fit
            map and unmap its solver's work space (about 370 KB) and take 1.6 times as long;
            with 4 MiB a worker keeps at most that much freed memory in its heap. The setting
            stays for the worker process's life.
    options as fit().

    Each worker builds the face models once (a few seconds) and keeps them for its next fits."""
    import distributed  # python3-distributed

    if malloc_threshold is not None and not 0 <= malloc_threshold <= 32 << 20:
        raise ValueError(f"malloc_threshold {malloc_threshold}: expected 0 to 32 MiB (glibc's largest mmap "
                         f"threshold), or None")
    items = [os.fspath(p) for p in paths]
    model = os.fspath(model)
    own_cluster = None
    own_client = None
    if client is None:
        try:
            client = distributed.default_client()
        except ValueError:
            client = own_client = local_cluster()
            own_cluster = client.cluster
    elif isinstance(client, str):
        client = own_client = distributed.Client(client)
    try:
        if chunk_size is None:
            threads = sum(client.nthreads().values()) or 1
            chunk_size = max(1, -(-len(items) // (16 * threads)))
        if chunk_size < 1:
            raise ValueError(f"chunk_size {chunk_size}: expected at least 1")
        chunks = [items[i:i + chunk_size] for i in range(0, len(items), chunk_size)]
        futures = client.map(_fit_rows, chunks, model=model, free=free, options=options,
                             malloc_threshold=malloc_threshold, pure=False)
        rows: List[Dict[str, Any]] = []
        try:  # one round trip for all the chunks (_fit_rows never raises)
            for part in client.gather(futures):
                rows.extend(part)
        except Exception:  # noqa: BLE001 (a worker died: the rows of its chunks say so)
            rows = []
            for chunk, fut in zip(chunks, futures):
                try:
                    rows.extend(fut.result())
                except Exception as e:  # noqa: BLE001
                    rows.extend({"path": p, "error": f"{type(e).__name__}: {e}"} for p in chunk)
    finally:
        if own_client is not None:
            own_client.close()
        if own_cluster is not None:
            own_cluster.close()
    if not as_dataframe:
        return rows
    try:
        import pandas
    except ImportError:
        return rows
    return pandas.DataFrame(rows)
