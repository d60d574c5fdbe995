"""Long calls release the GIL and stop on Ctrl-C."""

import os
import signal
import subprocess
import sys
import threading
import time

import pytest

import koparka

from conftest import ROOT

CASE_A = ROOT / "scenes" / "krajewski2012_case_a.toml"
LONG = {"simulation.duration_s": 1.0}


def timed(f):
    start = time.perf_counter()
    f()
    return time.perf_counter() - start


def two_at_once(f):
    threads = [threading.Thread(target=f) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()


def one_process():
    code = f"import koparka; koparka.run({str(CASE_A)!r}, set={LONG!r})"
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="two runs at once need two cores")
def test_two_runs_on_two_threads_take_no_longer_than_one_and_a_half():
    # A run uses one core and holds no lock: two at once on two cores take about one's time.
    # The best of five tries, since the machine may be shared.
    run = lambda: koparka.run(CASE_A, set=LONG)  # noqa: E731
    run()
    ratios = []
    for _ in range(5):
        one = timed(run)
        ratios.append(timed(lambda: two_at_once(run)) / one)
        if ratios[-1] < 1.5:
            return
    # A machine busy with other work cannot give two cores at once: then two processes, which
    # share no lock at all, are no faster than two threads, and the threads are held to them.
    alone = timed(one_process)
    processes = timed(lambda: two_at_once(one_process)) / alone
    assert processes >= 1.5, f"two processes took {processes:.2f} × one, but two threads {min(ratios):.2f} × one: a lock?"
    assert min(ratios) < 1.15 * processes, (ratios, processes)


def interrupt_after(seconds):
    timer = threading.Timer(seconds, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    return timer


def test_ctrl_c_stops_a_run_and_leaves_no_recording(tmp_path):
    target = tmp_path / "a.mcap"
    whole = timed(lambda: koparka.run(CASE_A, set={"simulation.duration_s": 0.2}))
    timer = interrupt_after(0.3)
    start = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        koparka.run(CASE_A, set={"simulation.duration_s": 20.0}, record=target)
    took = time.perf_counter() - start
    timer.join()
    # Stopped soon after the signal, far before 20 s of simulated time (a hundred times 0.2 s).
    assert took < 0.3 + 10 * whole + 1.0, (took, whole)
    # As the command line killed by Ctrl-C: nothing incomplete under the target's name.
    assert not target.exists()
    assert [p for p in tmp_path.iterdir() if not p.name.startswith(".")] == []


def test_ctrl_c_stops_a_sweep_and_keeps_its_journal(tmp_path):
    timer = interrupt_after(0.5)
    with pytest.raises(KeyboardInterrupt):
        koparka.sweep(ROOT / "sweeps" / "case_a_workspace.toml", out=tmp_path, jobs=1)
    timer.join()
    assert (tmp_path / "results.journal").exists()
    assert not (tmp_path / "results.csv").exists()
