"""lgp: a force-aware logic-geometric planner for multi-stage forceful manipulation.

>>> from lgp import solve, PlannerConfig           # doctest: +SKIP
>>> from problems import bottle                    # doctest: +SKIP
>>> result = solve(bottle.problem(table_mu=0.2, arms=2), PlannerConfig(mode="best"))  # doctest: +SKIP
"""

from lgp.planner import PlannerConfig, PlanResult, SkeletonRecord, Step, solve

__all__ = ["PlanResult", "PlannerConfig", "SkeletonRecord", "Step", "solve"]
