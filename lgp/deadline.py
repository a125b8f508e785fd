"""When a solver stops beginning new work: an allowance in this process's CPU seconds and a
wall-clock budget end, whichever comes first.

A skeleton's NLP gets ``nlp_time_per_step_s`` per step of *CPU* time, so what it finds does not
depend on how loaded the machine is (on two busy cores a wall-clock allowance cut the same solve
at a different seed, and the search returned a different plan); the planner's ``time_budget_s``
stays wall-clock, the time a user waits.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass


def cpu_s() -> float:
    """This process's CPU seconds so far (all threads; IPOPT's linear algebra runs on one)."""
    return time.process_time()


@dataclass(frozen=True)
class Deadline:
    """Ends in two clocks: ``cpu_end_s`` (a ``cpu_s()`` value) and ``wall_end_s`` (a
    ``time.perf_counter()`` value); infinite ends never pass."""

    cpu_end_s: float = math.inf
    wall_end_s: float = math.inf

    @classmethod
    def after(cls, cpu_allowance_s: float = math.inf, wall_end_s: float = math.inf) -> Deadline:
        """A deadline ``cpu_allowance_s`` CPU seconds from now, or at ``wall_end_s``."""
        return cls(cpu_s() + cpu_allowance_s, wall_end_s)

    def within(self, cpu_allowance_s: float) -> Deadline:
        """This deadline, shortened to at most ``cpu_allowance_s`` CPU seconds from now."""
        return Deadline(min(self.cpu_end_s, cpu_s() + cpu_allowance_s), self.wall_end_s)

    def passed(self) -> bool:
        """Whether either end is behind us."""
        return cpu_s() > self.cpu_end_s or time.perf_counter() > self.wall_end_s
