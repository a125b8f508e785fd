"""Robustness of forceful actions: Monte-Carlo ``-log Pr[success]`` under perturbed physical parameters.

Paper Sec. IV-A.2: the cost of a forceful action is ``-log Pr[all its stability margins stay
>= 0]`` under random perturbations of the physical parameters (friction coefficients, task
wrench, contact-frame orientation, patch radius, grip force, weight position, masses). The
probability is estimated from seeded Monte-Carlo samples (:func:`monte_carlo`). Inside an NLP
the indicator is not differentiable, so each margin gets a smooth surrogate
(:mod:`lgp.robust_surrogate`); the reported cost is always the Monte-Carlo one.

This module is domain-free: a caller names its parameters, says how each is perturbed
(:class:`ParamKind`) and supplies a vectorised margin function.

Perturbation model (Gaussian; σ from :class:`PerturbationSizes`)
----------------------------------------------------------------
=================  ==========================================  ===========================
kind               sample                                       clipping
=================  ==========================================  ===========================
FRICTION           ``μ (1 + friction_rel ε)``                   ``>= 0``
WRENCH             ``w_i (1 + wrench_rel ε_i)`` per component   none
FRAME_ANGLE        ``θ + frame_angle_rad ε`` (each angle, rad)  none
RADIUS             ``r (1 + radius_rel ε)``                     ``>= 1e-6 r`` (stays > 0)
GRIP_FORCE         ``F (1 + grip_force_rel ε)``                 ``>= 0``
WEIGHT_POSITION    ``x + weight_position_m ε`` (each coord, m)  none
MASS               ``m (1 + mass_rel ε)``                       ``>= 0``
FIXED              ``θ`` (not perturbed)                        --
=================  ==========================================  ===========================

``ε`` are independent standard normals. The wrench is perturbed component-wise relative to
its nominal value (unit-consistent; direction errors come from FRAME_ANGLE parameters).
Each parameter draws from its own stream ``default_rng([seed, crc32(name)])``, so samples
are reproducible by seed and do not change when other parameters are added; ``stream`` k > 0
appends k, and the planner gives forceful action number ``step`` the stream ``step + 1``: the
actions' samples are independent, so multiplying their probabilities into ``Pr[plan]`` is exact
for the sampled model. FRAME_ANGLE parameters are the contact joints' frame rotations
(:func:`lgp.chain_inputs.random_variables`), one rotation vector per contact or grasp.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
import numbers
import zlib
from collections.abc import Callable, Mapping

import numpy as np

from lgp.errors import ConfigError, ProblemError


@dataclasses.dataclass(frozen=True)
class PerturbationSizes:
    """Standard deviations of the parameter perturbations and the Monte-Carlo settings.

    Relative sizes (``*_rel``) are fractions of the nominal value [-]; the others are
    absolute in the stated unit. All are >= 0 and finite.
    """

    friction_rel: float = 0.2
    """Relative std of friction coefficients [-] (chosen: friction coefficients between
    household surfaces are rarely known better than ±20 %)."""
    wrench_rel: float = 0.1
    """Relative std of each task-wrench component [-]."""
    frame_angle_rad: float = 0.05
    """Std of contact-frame orientation angles [rad]."""
    radius_rel: float = 0.1
    """Relative std of contact patch radii [-]."""
    grip_force_rel: float = 0.1
    """Relative std of grip forces [-]."""
    weight_position_m: float = 0.02
    """Std of weight (load) positions [m]."""
    mass_rel: float = 0.05
    """Relative std of masses [-]."""
    samples: int = 100
    """Monte-Carlo samples per action, >= 1."""
    seed: int = 0
    """Seed of the Monte-Carlo samples, >= 0."""

    def __post_init__(self):
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if field.name in ("samples", "seed"):
                low = 1 if field.name == "samples" else 0
                if (not isinstance(value, numbers.Integral) or isinstance(value, bool)
                        or value < low):
                    raise ConfigError(f"PerturbationSizes.{field.name} must be an integer >= {low}, "
                                      f"got {value!r}")
                continue
            if (isinstance(value, bool) or not isinstance(value, numbers.Real)
                    or not math.isfinite(value) or value < 0.0):
                raise ConfigError(f"PerturbationSizes.{field.name} must be a finite number >= 0, "
                                  f"got {value!r}")


class ParamKind(enum.Enum):
    """How a named parameter is perturbed (see the module table)."""

    FRICTION = "friction"
    WRENCH = "wrench"
    FRAME_ANGLE = "frame_angle"
    RADIUS = "radius"
    GRIP_FORCE = "grip_force"
    WEIGHT_POSITION = "weight_position"
    MASS = "mass"
    FIXED = "fixed"


# kind -> (PerturbationSizes field, relative?, lower clip as a fraction of |nominal| or None)
_KIND_RULES: dict[ParamKind, tuple[str | None, bool, float | None]] = {
    ParamKind.FRICTION: ("friction_rel", True, 0.0),
    ParamKind.WRENCH: ("wrench_rel", True, None),
    ParamKind.FRAME_ANGLE: ("frame_angle_rad", False, None),
    ParamKind.RADIUS: ("radius_rel", True, 1e-6),
    ParamKind.GRIP_FORCE: ("grip_force_rel", True, 0.0),
    ParamKind.WEIGHT_POSITION: ("weight_position_m", False, None),
    ParamKind.MASS: ("mass_rel", True, 0.0),
    ParamKind.FIXED: (None, False, None),
}


@dataclasses.dataclass(frozen=True)
class RobustnessEstimate:
    """Monte-Carlo estimate of one action's success probability.

    ``cost = -log(probability)``, ``math.inf`` when no sample succeeded (never clamped).
    ``violations`` counts, per margin label, the samples in which it was < 0 (or NaN);
    ``worst_label`` is the most often violated label (None if none was violated). For an
    array-valued margin function the labels are ``"margin[j]"`` (column j).
    """

    probability: float
    cost: float
    n_samples: int
    seed: int
    worst_label: str | None = None
    violations: Mapping[str, int] = dataclasses.field(default_factory=dict)


def _resolve_kinds(nominal: Mapping, kinds: Mapping) -> dict[str, ParamKind]:
    unknown = sorted(set(kinds) - set(nominal))
    if unknown:
        raise ProblemError(f"kinds names parameters without a nominal value: {unknown} "
                           f"(nominal has {sorted(nominal)})")
    resolved = {}
    for name in nominal:
        kind = kinds.get(name, ParamKind.FIXED)
        if not isinstance(kind, ParamKind):
            raise ProblemError(f"kinds[{name!r}] must be a ParamKind, got {kind!r}")
        resolved[name] = kind
    return resolved


def nominal_array(name: str, value) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ProblemError(f"nominal[{name!r}] must be finite, got {value!r}")
    return arr


def _std_of(arr: np.ndarray, kind: ParamKind, sizes: PerturbationSizes) -> np.ndarray:
    field, relative, _ = _KIND_RULES[kind]
    size = 0.0 if field is None else getattr(sizes, field)
    return size * np.abs(arr) if relative else np.full(arr.shape, float(size))


def parameter_std(nominal: Mapping[str, float | np.ndarray], kinds: Mapping[str, ParamKind],
                  sizes: PerturbationSizes) -> dict[str, np.ndarray]:
    """Standard deviation of every element of every parameter (same shapes as ``nominal``)."""
    resolved = _resolve_kinds(nominal, kinds)
    return {name: _std_of(nominal_array(name, value), resolved[name], sizes)
            for name, value in nominal.items()}


@functools.lru_cache(maxsize=4096)
def _seed_sequence(seed: int, name: str, stream: int = 0) -> np.random.SeedSequence:
    """The (immutable, never spawned) seed of one parameter's samples in ``stream``: entropy
    ``[seed, crc32(name)]`` for stream 0, ``[seed, crc32(name), stream]`` otherwise."""
    entropy = [seed, zlib.crc32(name.encode())] + ([stream] if stream else [])
    return np.random.SeedSequence(entropy)


def sample_parameters(nominal: Mapping[str, float | np.ndarray], kinds: Mapping[str, ParamKind],
                      sizes: PerturbationSizes, n: int | None = None,
                      seed: int | None = None, stream: int = 0) -> dict[str, np.ndarray]:
    """Perturbed samples of every parameter, each with a leading axis of length ``n``.

    ``n`` and ``seed`` default to ``sizes.samples`` and ``sizes.seed``. Parameters missing
    from ``kinds`` are FIXED. ``stream`` (an integer >= 0) selects independent samples for the
    same seed: the planner gives each forceful action of a plan its own stream, so the actions'
    successes are independent and ``Pr[plan]`` is their product. Returns
    ``{name: array (n, *shape(nominal[name]))}``.
    """
    if not isinstance(stream, numbers.Integral) or isinstance(stream, bool) or stream < 0:
        raise ProblemError(f"stream must be an integer >= 0, got {stream!r}")
    n = sizes.samples if n is None else n
    seed = sizes.seed if seed is None else seed
    if not isinstance(n, numbers.Integral) or isinstance(n, bool) or n < 1:
        raise ProblemError(f"n must be an integer >= 1, got {n!r}")
    if not isinstance(seed, numbers.Integral) or isinstance(seed, bool) or seed < 0:
        raise ProblemError(f"seed must be an integer >= 0, got {seed!r}")
    resolved = _resolve_kinds(nominal, kinds)
    samples = {}
    for name, value in nominal.items():
        arr = nominal_array(name, value)
        kind = resolved[name]
        std = _std_of(arr, kind, sizes)
        if not np.any(std):
            samples[name] = np.broadcast_to(arr, (n,) + arr.shape).copy()
            continue
        rng = np.random.Generator(np.random.PCG64(_seed_sequence(int(seed), name, int(stream))))
        draw = arr + std * rng.standard_normal((n,) + arr.shape)
        floor = _KIND_RULES[kind][2]
        if floor is not None:
            draw = np.maximum(draw, floor * np.abs(arr))
        samples[name] = draw
    return samples


def rotation_from_angles(angles_rad) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` of rotation vectors ``(..., 3)`` [rad] (Rodrigues).

    Turns sampled FRAME_ANGLE parameters (small rotation vectors) into the rotation that
    perturbs a contact frame. numpy only (Monte-Carlo); exact for any angle.
    """
    v = np.asarray(angles_rad, dtype=float)
    theta = np.linalg.norm(v, axis=-1)[..., None, None]
    K = np.zeros(v.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    small = theta < 1e-8
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    return np.eye(3) + a * K + b * (K @ K)


def _margin_table(margins, n: int) -> dict[str, np.ndarray]:
    """Normalise a margin function's output to ``{label: (n, m_label) array}``."""
    if isinstance(margins, Mapping):
        items = margins.items()
    else:
        arr = np.asarray(margins, dtype=float)
        arr = arr.reshape(n, -1) if arr.ndim >= 1 and arr.shape[0] == n else arr
        if arr.ndim != 2 or arr.shape[0] != n:
            raise ProblemError(f"margin_fn must return an (n, m) array with n = {n}, "
                               f"got shape {np.shape(margins)}")
        items = [(f"margin[{j}]", arr[:, j]) for j in range(arr.shape[1])]
    table = {}
    for label, value in items:
        column = np.asarray(value, dtype=float)
        if column.ndim < 1 or column.shape[0] != n:
            raise ProblemError(f"margin {label!r} must have leading axis n = {n}, "
                               f"got shape {column.shape}")
        table[str(label)] = column.reshape(n, -1)
    return table


def monte_carlo(margin_fn: Callable[[dict[str, np.ndarray]], object],
                nominal: Mapping[str, float | np.ndarray], kinds: Mapping[str, ParamKind],
                sizes: PerturbationSizes, *, n: int | None = None,
                seed: int | None = None, stream: int = 0) -> RobustnessEstimate:
    """Estimate Pr[every margin >= 0] from perturbed samples.

    ``margin_fn`` maps the dict of batched parameters (see :func:`sample_parameters`, which
    ``stream`` is passed to) to an
    ``(n, m)`` array of margins or to a dict ``label -> (n,)`` (or ``(n, m_label)``) arrays.
    A sample succeeds iff all its margins are >= 0 (NaN counts as a violation).
    """
    n = sizes.samples if n is None else n
    seed = sizes.seed if seed is None else seed
    params = sample_parameters(nominal, kinds, sizes, n=n, seed=seed, stream=stream)
    table = _margin_table(margin_fn(params), n)
    success = np.ones(n, dtype=bool)
    violations = {}
    for label, arr in table.items():
        ok = np.all(arr >= 0.0, axis=1)
        violations[label] = int(n - np.count_nonzero(ok))
        success &= ok
    probability = float(np.count_nonzero(success)) / n
    cost = math.inf if probability == 0.0 else -math.log(probability) + 0.0
    worst = max(violations, key=violations.get) if violations and max(violations.values()) else None
    return RobustnessEstimate(probability=probability, cost=cost, n_samples=n, seed=int(seed),
                              worst_label=worst, violations=violations)
