"""The NLP's smooth robustness cost: ``-log Φ(m / σ_m)`` per margin, with σ_m from first-order sensitivity.

The Monte-Carlo indicator of :mod:`lgp.robustness` is not differentiable; inside an NLP each
margin ``m(θ)`` gets the surrogate ``-log Φ(m / σ_m)`` (:func:`surrogate_cost`), ``σ_m`` from the
perturbation sizes through central differences (:func:`margin_sigma`).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping

import casadi as ca
import numpy as np
from scipy.special import erf

from lgp.errors import ProblemError
from lgp.robustness import ParamKind, PerturbationSizes, nominal_array, parameter_std
from lgp.spatial import is_symbolic

_SWITCH_Z = -3.0
"""Below this z the surrogate uses the continued fraction of the Mills ratio."""
_CF_DEPTH = 40
"""Depth of the Laplace continued fraction (relative error < 1e-14 for z <= -3)."""
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


def _laplace_fraction(x):
    """``x + 1/(x + 2/(x + 3/(x + ...)))`` so that ``Φ(-x) = φ(x) / fraction`` for x > 0."""
    t = x
    for k in range(_CF_DEPTH, 0, -1):
        t = x + k / t
    return t


def surrogate_cost(margin, sigma):
    """Smooth surrogate ``-log Φ(margin / sigma)`` of one margin's failure cost (numpy or CasADi).

    ``Φ`` is the standard normal CDF. For ``z = m/σ >= -3`` it is computed as
    ``-log1p((erf(z/√2) - 1)/2)``; for ``z < -3`` (where ``1 + erf`` underflows) as
    ``z²/2 + log(2π)/2 + log(x + 1/(x + 2/(x + ...)))`` with ``x = -z`` (Laplace's continued
    fraction, 40 levels), which is accurate to ~1e-14 and finite for every finite z, so IPOPT
    can evaluate it far in the infeasible region. Each branch only sees z clamped to its own
    side, so values and derivatives stay finite. ``sigma`` [units of the margin] must be > 0.
    """
    if is_symbolic(margin, sigma):
        z = margin / sigma
        z_hi = ca.fmax(z, _SWITCH_Z)
        x_lo = -ca.fmin(z, _SWITCH_Z)
        upper = -ca.log1p(0.5 * (ca.erf(z_hi / math.sqrt(2.0)) - 1.0))
        lower = 0.5 * x_lo**2 + _HALF_LOG_2PI + ca.log(_laplace_fraction(x_lo))
        return ca.if_else(z >= _SWITCH_Z, upper, lower)
    sigma = np.asarray(sigma, dtype=float)
    if np.any(np.isnan(sigma)) or np.any(sigma <= 0.0):
        raise ProblemError(f"sigma must be > 0, got {sigma!r}")
    z = np.asarray(margin, dtype=float) / sigma
    z_hi = np.maximum(z, _SWITCH_Z)
    x_lo = -np.minimum(z, _SWITCH_Z)
    upper = -np.log1p(0.5 * (erf(z_hi / math.sqrt(2.0)) - 1.0))
    with np.errstate(invalid="ignore", over="ignore"):
        lower = 0.5 * x_lo**2 + _HALF_LOG_2PI + np.log(_laplace_fraction(x_lo))
    out = np.where(z >= _SWITCH_Z, upper, lower) + 0.0
    return float(out) if out.ndim == 0 else out


def margin_sigma(margin_fn_single: Callable[[dict[str, float | np.ndarray]], object],
                 nominal: Mapping[str, float | np.ndarray], kinds: Mapping[str, ParamKind],
                 sizes: PerturbationSizes, *, step_fraction: float = 1e-3):
    """First-order std of a margin: ``σ_m = sqrt(Σ_j (∂m/∂θ_j · std_j)²)``.

    ``margin_fn_single`` maps one (unbatched) parameter dict -- floats for scalar parameters,
    arrays otherwise -- to a margin (scalar or array of margins). The derivatives are central
    differences with step ``h_j = step_fraction · std_j`` for every parameter element with
    ``std_j > 0`` (see :func:`parameter_std`); clipping of the samples is ignored. Returns a
    float for a scalar margin, an array of the margin's shape otherwise (0 if nothing is
    perturbed).
    """
    if not (isinstance(step_fraction, numbers.Real) and 0.0 < step_fraction <= 1.0):
        raise ProblemError(f"step_fraction must be in (0, 1], got {step_fraction!r}")
    stds = parameter_std(nominal, kinds, sizes)
    base = {name: nominal_array(name, value) for name, value in nominal.items()}

    def evaluate(params):
        unbatched = {k: (float(v) if v.ndim == 0 else v) for k, v in params.items()}
        return np.asarray(margin_fn_single(unbatched), dtype=float)

    variance = np.zeros_like(evaluate(base))
    for name, std in stds.items():
        for idx in zip(*np.nonzero(np.atleast_1d(std)), strict=False):
            idx = idx if std.ndim else ()
            h = step_fraction * float(std[idx])
            plus, minus = dict(base), dict(base)
            plus[name] = base[name].copy()
            minus[name] = base[name].copy()
            plus[name][idx] += h
            minus[name][idx] -= h
            derivative = (evaluate(plus) - evaluate(minus)) / (2.0 * h)
            variance = variance + (derivative * std[idx]) ** 2
    sigma = np.sqrt(variance)
    return float(sigma) if sigma.ndim == 0 else sigma
