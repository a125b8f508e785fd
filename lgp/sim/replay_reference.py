"""Joint references of the replay, sampled on the simulation's grid (index = control step)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lgp.sim.control import JointSample, MinimumJerk


@dataclass(eq=False)
class SampledReference:
    """A joint reference sampled on the simulation's grid (index = control step)."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    @classmethod
    def from_trajectory(cls, traj, dt: float) -> SampledReference:
        t = np.arange(int(math.ceil(traj.duration_s / dt)) + 1) * dt
        s = traj.sample(t)
        return cls(s.q, s.qd, s.qdd)

    @classmethod
    def from_min_jerk(cls, q0, q1, duration_s: float, dt: float) -> SampledReference:
        ref = MinimumJerk(np.asarray(q0, float), np.asarray(q1, float), duration_s)
        rows = [ref.sample(k * dt) for k in range(int(math.ceil(duration_s / dt)) + 1)]
        return cls(np.stack([r.q for r in rows]), np.stack([r.qd for r in rows]), np.stack([r.qdd for r in rows]))

    @classmethod
    def hold(cls, q) -> SampledReference:
        q = np.asarray(q, float)[None, :]
        return cls(q, np.zeros_like(q), np.zeros_like(q))

    def at(self, k: int) -> JointSample:
        k = min(k, len(self.q) - 1)
        return JointSample(self.q[k], self.qd[k] if k < len(self.q) - 1 else self.qd[k] * 0.0,
                           self.qdd[k] if k < len(self.q) - 1 else self.qdd[k] * 0.0)


@dataclass(eq=False)
class ShiftedReference:
    """A sampled reference read from control step ``offset`` on."""

    ref: SampledReference
    offset: int

    def at(self, k: int) -> JointSample:
        return self.ref.at(k + self.offset)

