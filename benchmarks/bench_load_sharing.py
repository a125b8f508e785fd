"""Time grasp_support_margin on 10^4 random wrenches (upright bottle, side grasps of random yaw).

Run: ``python benchmarks/bench_load_sharing.py`` (prints the best of 3 wall-clock times).
"""

import time

import numpy as np

from lgp import spatial
from lgp.mechanics import load_sharing


def main(n: int = 10_000) -> float:
    rng = np.random.default_rng(0)
    side = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]).T
    T_obj_grasp = spatial.pose_from_rotation_translation(spatial.rotation_z(rng.uniform(-3, 3, n)) @ side,
                                                         np.array([0.0, 0.0, 0.1]))
    wrench = rng.uniform(-1, 1, (n, 6)) * np.array([20, 20, 40, 2, 2, 1.5])
    wrench[:, 2] += 20.0
    best = np.inf
    for _ in range(3):
        start = time.perf_counter()
        load_sharing.grasp_support_margin(wrench, T_obj_grasp, np.eye(4), 0.5, 0.0085, 40.0, 0.07, 0.4, 0.04)
        best = min(best, time.perf_counter() - start)
    return best


if __name__ == "__main__":
    print(f"grasp_support_margin, 10^4 wrenches: {main() * 1e3:.0f} ms")
