"""Timing of the CasADi kinematics and of the IPOPT IK (not a test).

    python benchmarks/bench_kinematics.py [--poses 20] [--seed 0]

Prints the median time per call of the TCP pose and Jacobian functions (µs), and the IK solve
of one arm to seeded reachable poses (random q within the limits -> Pinocchio FK -> target),
from ``q_home``: median / mean / max time (ms), IPOPT iterations, successes.
"""

from __future__ import annotations

import argparse
import time

import casadi as ca
import numpy as np
import pinocchio as pin

from lgp.kinematics import ArmKinematics
from lgp.nlp.ik import build_ik, solve_ik
from robots.cell import ARM_BASE_POSES, Q_HOME, make_arm


def _median_us(function, inputs, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        for x in inputs:
            start = time.perf_counter()
            function(x)
            times.append(time.perf_counter() - start)
    return 1e6 * float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    start = time.perf_counter()
    arm = make_arm("arm0", ARM_BASE_POSES[0])
    make_time = time.perf_counter() - start
    kin = ArmKinematics(arm.model)
    rng = np.random.default_rng(args.seed)
    lower, upper = arm.model.lowerPositionLimit, arm.model.upperPositionLimit
    qs = [rng.uniform(lower, upper) for _ in range(200)]

    pose = kin.pose_function(arm.tcp_frame)
    jacobian = kin.jacobian_function(arm.tcp_frame)
    both = ca.Function("pose_jacobian", [kin.q], [kin.frame_pose_expr(arm.tcp_frame), jacobian(kin.q)])
    print(f"make_arm (load + sphere fit): {1e3 * make_time:.0f} ms")
    print(f"pose function:            {_median_us(pose, qs, 5):7.1f} µs/call (Python call, DM output)")
    print(f"jacobian function:        {_median_us(jacobian, qs, 5):7.1f} µs/call")
    print(f"pose + jacobian function: {_median_us(both, qs, 5):7.1f} µs/call")
    batch = both.map(len(qs))
    q_batch = np.column_stack(qs)
    batch_us = _median_us(batch, [q_batch], 20) / len(qs)
    print(f"pose + jacobian, batched: {batch_us:7.2f} µs/evaluation (map over {len(qs)}: the C cost)")
    model, data = arm.model, arm.model.createData()
    frame_id = model.getFrameId(arm.tcp_frame)

    def pinocchio_pose_jacobian(q):
        pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL_WORLD_ALIGNED)
        pin.updateFramePlacement(model, data, frame_id)

    print(f"pinocchio (reference):    {_median_us(pinocchio_pose_jacobian, qs, 5):7.1f} µs/call")

    start = time.perf_counter()
    problem = build_ik(kin, arm.tcp_frame, lower, upper)
    print(f"build_ik: {1e3 * (time.perf_counter() - start):.1f} ms")
    times, iterations, attempts, successes = [], [], [], 0
    for _ in range(args.poses):
        q_target = rng.uniform(lower, upper)
        pin.framesForwardKinematics(model, data, q_target)
        solution = solve_ik(problem, data.oMf[frame_id].homogeneous, Q_HOME)
        times.append(solution.solve_time_s)
        iterations.append(solution.iterations)
        attempts.append(solution.attempts)
        successes += solution.success
    times_ms = 1e3 * np.asarray(times)
    print(f"IK to {args.poses} reachable poses from q_home: median {np.median(times_ms):.2f} ms, "
          f"mean {times_ms.mean():.2f} ms, max {times_ms.max():.1f} ms; "
          f"median {np.median(iterations):.0f} iterations; {successes}/{args.poses} succeeded; "
          f"{sum(a > 1 for a in attempts)} needed a restart")


if __name__ == "__main__":
    main()
