"""Long calls release the GIL, so threads run in parallel (ctest runs this file alone: python.gil,
RUN_SERIAL, with OMP_NUM_THREADS=1 so that one adaptation keeps to one core).

Two checks. The first does not depend on the machine's load: while a thread is inside
adapt(), the main thread keeps running Python code (with the GIL held it could not run at all).
The second is the speed-up itself on this 2-core machine: two threads adapting two models take
well under the time of the two adaptations one after the other (the bound is loose and the
measurement is repeated, up to a minute, since other builds share the cores: one run below the
bound passes)."""

import threading
import time

import pytest

import adm
from conftest import BUMPS


def _model():
    return adm.load_model(BUMPS)


def _adaptive(model):
    # Fine enough to take a few tenths of a second (0.3 s on the 2-core VM; 1.2e-4 took 0.05 s once
    # the contour criterion sampled only the centroids); threads=1: the criterion's own re-evaluation
    # stays on one core.
    return adm.AdaptiveModel(model, strategy="contour", avg_error=1.5e-5, threads=1, max_faces=0)


def test_the_main_thread_runs_while_adapt_works():
    am = _adaptive(_model())
    done = threading.Event()
    result = {}

    def work():
        result["stats"] = am.adapt()
        done.set()

    t = threading.Thread(target=work)
    ticks = 0
    t.start()
    start = time.perf_counter()
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    elapsed = time.perf_counter() - start
    t.join()
    assert result["stats"]["splits"] > 0
    assert elapsed > 0.05, "the adaptation was too short to tell"
    # With the GIL held the loop would not advance until adapt() returned.
    # Here it advances every millisecond or so (at least a tenth of that on a loaded machine).
    assert ticks >= max(10, 0.1 * elapsed / 0.001), (ticks, elapsed)


def _timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def test_two_threads_adapt_in_parallel():
    model = _model()
    ratios = []
    deadline = time.perf_counter() + 60
    while time.perf_counter() < deadline and len(ratios) < 30:
        a, b = _adaptive(model), _adaptive(model)
        serial = _timed(lambda: (a.adapt(), b.adapt()))
        c, d = _adaptive(model), _adaptive(model)
        threads = [threading.Thread(target=x.adapt) for x in (c, d)]
        parallel = _timed(lambda: ([t.start() for t in threads], [t.join() for t in threads]))
        assert c.n_faces == d.n_faces == a.n_faces  # the same work
        ratios.append(parallel / serial)
        # Two in parallel against two in a row: 0.5 ideally, 1.0 if the GIL serialised them.
        # < 0.8 is "< 1.6x the wall time of one".
        if parallel < 0.8 * serial:
            return
    pytest.fail(f"two threads never ran in parallel: parallel / serial = {ratios}")
