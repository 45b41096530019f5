"""Long calls release the GIL (a Python thread keeps running beside them, and jobs on several
threads give what they give alone), and Ctrl-C interrupts them and cancels their job."""

import _thread
import threading
import time

import numpy as np
import pytest

import bimanual
from conftest import shared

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


def test_ctrl_c_interrupts_a_long_call_and_cancels_its_job():
    """Ctrl-C raises KeyboardInterrupt within a few polls (50 ms each), and the job stops at
    its next tracked step: the process uses no more CPU for it (without the cancellation the
    placement search would go on for many seconds on all cores)."""
    demo = shared("kinect/msrc12_kinect1/P1_1_1_p21.csv")
    toml = shared("urdf/example_robot_data/baxter/baxter.toml")  # its search takes ~11 s in release
    timer = threading.Timer(0.5, _thread.interrupt_main)
    timer.start()
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        bimanual.retarget(demo, robot=toml)
    waited = time.perf_counter() - t0
    timer.join()
    assert waited < 1.5, waited
    # The worker notices at its next tracked step or approach seed (milliseconds); before the
    # approach and the search's candidates looked, it went on for ~0.7 s on both cores.
    time.sleep(0.2)
    cpu = time.process_time()
    time.sleep(1.0)
    used = time.process_time() - cpu
    # A worker still searching would use ~1 s of CPU per second per core here.
    assert used < 0.3, f"{used} s of CPU in 1 s after the interrupt"
