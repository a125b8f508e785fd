"""A solver deadline counts this process's CPU seconds, not the machine's load (``lgp.deadline``)."""

import time

from lgp.deadline import Deadline, cpu_s


def _busy(seconds: float) -> None:
    end = cpu_s() + seconds
    while cpu_s() < end:
        pass


def test_a_cpu_allowance_is_not_spent_while_the_process_waits():
    deadline = Deadline.after(0.05)
    time.sleep(0.15)   # what another process's load looks like from here: wall time, no CPU time
    assert not deadline.passed()
    _busy(0.06)
    assert deadline.passed()


def test_the_wall_clock_end_passes_while_waiting():
    deadline = Deadline.after(wall_end_s=time.perf_counter() + 0.05)
    assert not deadline.passed()
    time.sleep(0.08)
    assert deadline.passed()


def test_within_shortens_and_never_lengthens():
    long = Deadline.after(10.0)
    short = long.within(0.02)
    assert short.cpu_end_s < long.cpu_end_s and short.wall_end_s == long.wall_end_s
    assert Deadline.after(0.01).within(10.0).cpu_end_s < cpu_s() + 1.0
    _busy(0.03)
    assert short.passed() and not long.passed()
