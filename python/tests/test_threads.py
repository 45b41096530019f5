"""Long calls release the GIL (a Python thread keeps running beside them, and jobs on several
threads give what they give alone), and Ctrl-C interrupts them."""

import _thread
import threading
import time

import numpy as np
import pytest

import bimanual

# Samples of the robot's check that take ~0.5 s in a debug build (~0.06 s in release): long
# enough for a ticking thread to tick many times if the GIL is free.
CHECK_SAMPLES = 20000


class Ticker(threading.Thread):
    def __init__(self):
        super().__init__(daemon=True)
        self.ticks = 0
        self.running = True

    def run(self):
        while self.running:
            self.ticks += 1
            time.sleep(0.001)


def test_a_python_thread_keeps_running_during_a_long_call():
    robot = bimanual.Robot()
    ticker = Ticker()
    ticker.start()
    time.sleep(0.01)
    before = ticker.ticks
    t0 = time.perf_counter()
    robot.check(samples=CHECK_SAMPLES)
    elapsed = time.perf_counter() - t0
    during = ticker.ticks - before
    ticker.running = False
    ticker.join()
    # With the GIL held the ticker could not run at all during the call (a tick or two at
    # its ends); free, it ticks every millisecond or so — a fifth of that on a loaded machine.
    assert during >= max(10, 0.2 * elapsed / 0.001), (during, elapsed)


def test_jobs_on_threads_give_what_they_give_alone():
    alone = bimanual.retarget(robot="bundled:dual_panda").trajectory.positions
    results = [None] * 3

    def job(i):
        results[i] = bimanual.retarget(robot="bundled:dual_panda").trajectory.positions

    threads = [threading.Thread(target=job, args=(i,)) for i in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for r in results:
        np.testing.assert_array_equal(r, alone)


def test_ctrl_c_interrupts_a_long_call():
    robot = bimanual.Robot()
    t0 = time.perf_counter()
    robot.check(samples=CHECK_SAMPLES)
    one = time.perf_counter() - t0
    # A call ~10× as long, interrupted after a tenth of one check.
    timer = threading.Timer(0.1 * one, _thread.interrupt_main)
    timer.start()
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        robot.check(samples=10 * CHECK_SAMPLES)
    waited = time.perf_counter() - t0
    timer.join()
    # It returns within a few polls (50 ms each) of the signal, long before the call's end.
    assert waited < 0.1 * one + 3.0 * one, (waited, one)
