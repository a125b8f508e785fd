"""Force choices and Monte-Carlo scoring of a skeleton: pre-check grid, robust choice, -log Pr per step."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lgp import robustness
from lgp.chain_inputs import ChainInputs, chain_inputs, nominal_choices, random_variables, with_sample
from lgp.logic import Skeleton
from lgp.nlp import keyframes
from lgp.plan_result import Step
from lgp.planner_config import PlannerConfig
from lgp.precheck import GRID_POINTS, check_action
from lgp.problem import Problem
from lgp.robust_surrogate import margin_sigma


def force_choices(problem: Problem, skeleton: Skeleton, config: PlannerConfig):
    """Per forceful step, the force parameters to fix, or a pruning reason."""
    choices = {}
    for step, (act, state) in enumerate(zip(skeleton.actions, skeleton.states, strict=False)):
        sem = problem.semantics(act, state)
        if not sem.forceful:
            continue
        check = check_action(step, act.label, sem)
        if not check.feasible:
            return {}, check.reason()
        choices[step] = check.best_params
        if config.robust and check.best_params:
            choices[step] = _robust_choice(sem, check.best_params, config, step)
    return choices, ""


def surrogate_sigmas(problem: Problem, skeleton: Skeleton, choices: dict, config: PlannerConfig) -> dict:
    """Per forceful step, the first-order std of each kinematics-free margin at the chosen
    force parameters (for the NLP's smooth robustness cost)."""
    out = {}
    for step, (act, state) in enumerate(zip(skeleton.actions, skeleton.states, strict=False)):
        sem = problem.semantics(act, state)
        if not sem.forceful:
            continue
        nominal = chain_inputs(sem, {**nominal_choices(sem), **choices.get(step, {})})
        sigmas = {}
        for chain in sem.chains:
            for joint in chain.joints:
                if joint.needs_kinematics or not joint.symbolic:
                    continue
                label = f"{chain.name}: {joint.label}"

                def single(sample, chain=chain, label=label, nominal=nominal):
                    return chain.margins(with_sample(nominal, sample), with_kinematics=False)[label]
                sigma = np.asarray(margin_sigma(single, *random_variables(nominal, sem.chains, sem.kinds),
                                                           config.perturbations))
                sigmas[label] = float(np.max(sigma))
        out[step] = sigmas
    return out


ROBUST_GRID_POINTS = GRID_POINTS // 2 + 1
"""Grid points per force parameter of the robust choice (41 over [0, 40] N: 1 N steps)."""
ROBUST_SWEEPS = 2
"""Coordinate sweeps of the robust choice over the force parameters (one suffices for one)."""


def _robust_choice(sem, nominal_choice: dict, config: PlannerConfig, step: int) -> dict:
    """The force parameters with the lowest kinematics-free Monte-Carlo cost, from the
    pre-check's choice: a grid over each force parameter in turn, the others held, for
    ``ROBUST_SWEEPS`` sweeps (the NLP then refines every parameter together)."""
    force = [p for p in sem.params if p.affects_force]
    choice = dict(nominal_choice)
    fixed = {q.name: q.initial for q in sem.params if not q.affects_force}

    def cost(candidate):
        return _monte_carlo(sem, chain_inputs(sem, {**fixed, **candidate}), config, False, step).cost
    best_cost = cost(choice)
    for _ in range(ROBUST_SWEEPS if len(force) > 1 else 1):
        for p in force:
            for value in np.linspace(p.lower, p.upper, ROBUST_GRID_POINTS):
                candidate = {**choice, p.name: float(value)}
                c = cost(candidate)
                if c < best_cost - 1e-12:
                    choice, best_cost = candidate, c
    return choice


def _monte_carlo(sem, inputs: ChainInputs, config: PlannerConfig, with_kinematics: bool, step: int):
    """Monte-Carlo estimate of one forceful action at ``inputs`` (``step`` selects its
    independent stream)."""
    def margin_fn(sample):
        sampled, out = with_sample(inputs, sample, config.perturbations.samples), {}
        for chain in sem.chains:
            out.update(chain.margins(sampled, with_kinematics=with_kinematics))
        return out
    return robustness.monte_carlo(margin_fn, *random_variables(inputs, sem.chains, sem.kinds), config.perturbations,
                                  seed=config.seed, stream=step + 1)


@dataclass(frozen=True)
class Scored:
    """A solved skeleton's steps (nominal margins, wrenches, Monte-Carlo cost per forceful step),
    its total cost -log Pr[success] and Pr, and per forceful step the numeric ChainInputs."""

    steps: tuple[Step, ...]
    cost: float
    probability: float
    step_inputs: dict


def score(problem, skeleton, nlp, solution, choices, config) -> Scored:
    """Steps with nominal margins and the Monte-Carlo cost of every forceful action."""
    steps, total_cost, total_probability, step_inputs = [], 0.0, 1.0, {}
    value_of = keyframes.evaluator(   # every step's chain inputs and object poses, by one CasADi Function
        nlp.x(), solution.x, [v for inputs in nlp.chain_inputs.values() for v in inputs.leaves()]
        + [T for poses in nlp.step_object_poses.values() for T in poses.values()])
    for step, (act, state) in enumerate(zip(skeleton.actions, skeleton.states, strict=False)):
        sem = problem.semantics(act, state)
        params = dict(choices.get(step, {}))   # fixed force choices, unless the NLP chose them
        params.update({keyframes.variable_step(k)[0]: v for k, v in solution.params.items()
                       if keyframes.variable_step(k)[1] == step and not k.startswith(keyframes.AUX_PREFIX)})
        configs = {arm: q for (s, arm), q in solution.configurations.items() if s == step}
        margins, wrenches, probability, cost, loads, exerted = {}, {}, None, None, {}, {}
        if sem.forceful:
            inputs = _evaluated(nlp.chain_inputs[step], value_of).with_choices(params)
            step_inputs[step] = inputs
            for chain in sem.chains:
                chain_margins = {k: float(np.min(v)) for k, v in chain.margins(inputs).items()}
                margins.update(chain_margins)
                joint_wrenches = chain.joint_wrenches(inputs)
                wrenches.update({f"{chain.name}: {k}": np.asarray(w, dtype=float).ravel()
                                 for k, w in joint_wrenches.items()})
                if chain.carries is not None:
                    loads[chain.carries] = min(chain_margins.values())
                if chain.driven_by is not None and chain.drive_sign > 0:   # the arm's own chain
                    robot = [j for j in chain.joints if j.needs_kinematics and j.label in joint_wrenches]
                    if robot:
                        exerted[chain.driven_by] = np.asarray(joint_wrenches[robot[-1].label], dtype=float).ravel()
            estimate = _monte_carlo(sem, inputs, config, with_kinematics=True, step=step)
            probability, cost = estimate.probability, estimate.cost
            total_cost += cost
            total_probability *= probability
        poses = {obj: value_of(T) for obj, T in nlp.step_object_poses.get(step, {}).items()}
        grasps = {arm: travel for s, arm, _, travel in nlp.grasps if s == step}
        releases = tuple(arm for s, kind, _, arm, _ in nlp.object_events if s == step and kind == "detach")
        steps.append(Step(step, act.label, params, configs, margins, wrenches=wrenches, object_poses=poses,
                          probability=probability, cost=cost, load_margins=loads, arm_wrenches=exerted,
                          grasps=grasps, releases=releases))
    return Scored(tuple(steps), total_cost, total_probability, step_inputs)


def _evaluated(inputs: ChainInputs, value_of) -> ChainInputs:
    """``inputs`` with every CasADi expression replaced by ``value_of(expr)`` (its value at the NLP
    solution, ``keyframes.evaluator``; columns become 1-D arrays or scalars, matrices stay 2-D)."""
    import casadi as ca

    def numeric(v):
        if isinstance(v, ca.SX | ca.MX):
            v = value_of(v)
            return v.squeeze() if v.shape[1] == 1 else v
        return np.array(v) if isinstance(v, ca.DM) else v
    return inputs.mapped(numeric)


def force_values(problem: Problem, skeleton: Skeleton, solution) -> dict:
    """The NLP's force parameters, ``"<name>_s<step>" -> value``."""
    out = {}
    for step, (act, state) in enumerate(zip(skeleton.actions, skeleton.states, strict=False)):
        for p in problem.semantics(act, state).params:
            key = f"{p.name}_s{step}"
            if p.affects_force and key in solution.params:
                out[key] = float(solution.params[key])
    return out
