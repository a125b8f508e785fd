"""Benchmark: Monte-Carlo robustness cost of one grasp-twist action (100 samples).

Chains of the action (bottle domain, DESIGN defaults): the robot grasps the cap and pushes
10 N down while twisting 0.3 N·m.

* lumped parallel-jaw grasp on the cap (finger μ 0.5, pad radius 0.0085 m, grip 50 N);
* bottle base on the table, a push contact (table μ 0.6, base radius 0.04 m, bottle 0.3 kg);
* the Panda's seven joint torques, ``τ = g(q) + J(q)ᵀ w`` with J and g evaluated once at a
  fixed q through the CasADi kinematics (the NLP's q is fixed during robustness evaluation).

Perturbed: both friction coefficients, the task wrench, the grasp-frame orientation (three
small angles), the pad and base radii, the grip force and the bottle mass.

Run: ``python benchmarks/bench_robustness.py`` (prints the median time per action).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from lgp import spatial
from lgp.kinematics import ArmKinematics
from lgp.mechanics import limit_surface, torque
from lgp.robustness import ParamKind, PerturbationSizes, monte_carlo, rotation_from_angles
from robots.panda import TCP_FRAME, load_panda

G = 9.81
REPEATS = 200


def build_action():
    model, _ = load_panda()
    kin = ArmKinematics(model)
    q = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    jacobian = np.array(kin.jacobian_function(TCP_FRAME)(q))        # 6 x 7, world-aligned
    gravity = np.array(kin.gravity_function()(q)).ravel()           # 7
    limits = np.asarray(model.effortLimit, dtype=float)
    # grasp frame: z along the finger closing axis (world x), wrench re-expressed in it
    R_grasp_world = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])

    nominal = {
        "task_wrench": np.array([0.0, 0.0, -25.0, 0.0, 0.0, 0.3]),   # 10 N + 15 N extra, on the lid
        "grasp_angles": np.zeros(3),
        "finger_mu": 0.5, "pad_radius": 0.0085, "grip_force": 50.0,
        "table_mu": 0.6, "base_radius": 0.04, "bottle_mass": 0.3,
    }
    kinds = {
        "task_wrench": ParamKind.WRENCH, "grasp_angles": ParamKind.FRAME_ANGLE,
        "finger_mu": ParamKind.FRICTION, "pad_radius": ParamKind.RADIUS,
        "grip_force": ParamKind.GRIP_FORCE, "table_mu": ParamKind.FRICTION,
        "base_radius": ParamKind.RADIUS, "bottle_mass": ParamKind.MASS,
    }

    def margins(p):
        w = p["task_wrench"]                                            # (n, 6)
        R = rotation_from_angles(p["grasp_angles"]) @ R_grasp_world
        w_grasp = spatial.rotate_wrench(R, w)
        grasp = limit_surface.grasp_margin(w_grasp, p["finger_mu"], p["pad_radius"], p["grip_force"])
        # base contact frame: z down into the table, which receives the bottle's push
        w_base = w * np.array([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])      # rotate by π about x
        w_base[:, 2] += p["bottle_mass"] * G
        base = limit_surface.push_margin(w_base, p["table_mu"], p["base_radius"])
        tau = torque.joint_torques(gravity, jacobian, w)
        joints = torque.torque_margin(tau, limits)
        return {"grasp": grasp, "base": base, "joints": joints}

    return margins, nominal, kinds


def main() -> None:
    margins, nominal, kinds = build_action()
    sizes = PerturbationSizes(samples=100, seed=0)
    estimate = monte_carlo(margins, nominal, kinds, sizes)
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        monte_carlo(margins, nominal, kinds, sizes)
        times.append(time.perf_counter() - start)
    median_ms = 1e3 * statistics.median(times)
    print(f"grasp-twist action, {sizes.samples} samples: Pr = {estimate.probability:.2f}, "
          f"cost = {estimate.cost:.3f}, worst = {estimate.worst_label}")
    print(f"median time per action over {REPEATS} repeats: {median_ms:.3f} ms (target <= 1 ms)")


if __name__ == "__main__":
    main()
