"""
Isotropy analysis of ASOC robots (paper §IV, Figs. 3, 4, 6 and Table II).

The figures and the ``isotropy`` executable that draws them are
:mod:`asoc_ros.isotropy_figures`.

The metric.  The paper calls it "the ratio of the smallest to largest eigenvalues of the
Jacobian"; the Jacobian of a robot with 2N wheels is 2N x 3 and has no eigenvalues, so we
use the ratio of its smallest to largest **singular value** (the inverse condition
number, which is 1.0 exactly when the map is isotropic and 0.0 at a singularity).  The
Jacobian is the inverse kinematics ``M = blockdiag(J_n^-1) A`` that maps the body
twist ``(vx, vy, L_c * omega)`` to the 2N wheel forward speeds; its pseudo-inverse, the
forward map, has reciprocal singular values and so the same ratio.

The characteristic length.  Yaw rate is scaled by ``L_c = r`` (the body radius, the
radius of the circle the alpha axes sit on): then ``vx``, ``vy`` and ``r * omega`` are
all link speeds, and at ``l_split / l_offset = 2`` every module Jacobian is a scaled
rotation so ``M^T M = 2 N I`` for every alpha — isotropy 1.0 everywhere, the paper's
iso-height.  With this choice the metric depends on ``l_split / l_offset`` alone,
which is Fig. 4's observation.

Module level: each module's own 2 x 2 eq 7 / eq 9 Jacobian, whose flat-terrain
isotropy is ``min(2/rho, rho/2)`` with ``rho = l_split / l_offset`` for every alpha.

Rough terrain.  Terrain enters only through eq 9: the effective split
``l_split * cos(beta)`` and the projection ``cos(gamma)`` of each wheel's speed.  The
paper does not say how it drew terrain angles for Fig. 6 / Table II, so the candidate
models in :data:`TERRAIN_MODELS` are offered side by side; none is tuned to the paper.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Optional, Sequence

import numpy as np

#: The paper's Table II: (terrain angle max in deg, max isotropy, optimum ratio).
PAPER_TABLE_II = ((0.0, 1.000, 2.00), (15.0, 0.987, 2.05), (30.0, 0.950, 2.27),
                  (45.0, 0.895, 2.70))
#: The ratio grid Table II is searched on: 1.50 ... 4.00 in steps of 0.01 (holds 2.00).
TABLE_RATIOS = np.round(np.arange(150, 401) / 100.0, 2)
DEFAULT_SAMPLES = 4000
DEFAULT_SEED = 2008


# --------------------------------------------------------------------------- terrain


@dataclasses.dataclass(frozen=True)
class TerrainModel:
    """
    A distribution of terrain angles for terrain angles up to ``theta_max``.

    :ivar name: Key in :data:`TERRAIN_MODELS`.
    :ivar description: One line for reports.
    :ivar sample: ``sample(unit, theta_max) -> (beta (S, N), gamma (S, N, 2))`` mapping a
        fixed array of uniform [0, 1) variates ``unit`` of shape (S, N, 3) to
        angles, so one draw serves every theta (common random numbers: smooth
        curves and a stable argmax).
    """

    name: str
    description: str
    sample: Callable[[np.ndarray, float], tuple[np.ndarray, Optional[np.ndarray]]]


def _axle_roll(unit, theta):
    return theta * (2.0 * unit[..., 0] - 1.0), None


def _roll_and_pitch(unit, theta):
    return theta * (2.0 * unit[..., 0] - 1.0), theta * (2.0 * unit[..., 1:] - 1.0)


def _normal_cap(unit, theta):
    # Terrain normal uniform over the spherical cap of half-angle theta: cos(tilt) is
    # uniform on [cos theta, 1]; the slope splits into a roll about the offset link
    # (beta) and a pitch along the rolling direction (gamma, the same for both wheels).
    cos_tilt = 1.0 - unit[..., 0] * (1.0 - np.cos(theta))
    tan_tilt = np.sqrt(np.maximum(1.0 - cos_tilt ** 2, 0.0)) / cos_tilt
    azimuth = 2.0 * np.pi * unit[..., 1]
    beta = np.arctan(tan_tilt * np.cos(azimuth))
    gamma = np.arctan(tan_tilt * np.sin(azimuth))
    return beta, np.repeat(gamma[..., None], 2, axis=-1)


TERRAIN_MODELS = {
    model.name: model for model in (
        TerrainModel('axle_roll',
                     'beta ~ U[-theta, theta] per module, gamma = 0 (the Fig. 5 mechanism)',
                     _axle_roll),
        TerrainModel('roll_and_pitch',
                     'beta and each wheel gamma ~ U[-theta, theta], independent',
                     _roll_and_pitch),
        TerrainModel('normal_cap',
                     'plane normal uniform on the cap of half-angle theta -> beta, gamma',
                     _normal_cap),
    )
}
DEFAULT_MODEL = 'axle_roll'


# --------------------------------------------------------------------------- metric


def _ratio_axis(ratio, sample_ndim: int = 2) -> np.ndarray:
    """Return a (R,) ratio array as a leading axis in front of ``sample_ndim`` sample axes."""
    ratio = np.asarray(ratio, dtype=float)
    return ratio.reshape(ratio.shape + (1,) * sample_ndim) if ratio.ndim == 1 else ratio


def module_isotropy(ratio: float | np.ndarray, alpha: np.ndarray,
                    beta: Optional[np.ndarray] = None,
                    gamma: Optional[np.ndarray] = None) -> np.ndarray:
    """
    Isotropy of each module's own 2 x 2 Jacobian (eq 7 / eq 9), closed form.

    For ``[[a, b], [c, d]]`` the singular values are ``(E +- F) / 2`` with
    ``E = hypot(a + d, c - b)`` and ``F = hypot(a - d, b + c)``, so the ratio is
    ``|E - F| / (E + F)``: no square root of a near-zero difference, exact near 1.0.

    :param ratio: l_split / l_offset: a scalar, or shape (R,) for R ratios at once.
    :param alpha: Caster headings, any shape S.
    :param beta: Axle roll, shape S, or None.
    :param gamma: Wheel inclination, shape S + (2,), or None.

    :return: Isotropy in [0, 1], shape S, or (R,) + S for an array of ratios.
    """
    c, s = np.cos(alpha), np.sin(alpha)
    cos_b = 1.0 if beta is None else np.cos(beta)
    k = 1.0 / (_ratio_axis(ratio, alpha.ndim) * cos_b)
    g1, g2 = (1.0, 1.0) if gamma is None else (np.cos(gamma[..., 0]), np.cos(gamma[..., 1]))
    # Eq 9's matrix with its columns scaled by the wheel-speed projections.
    a, b = g1 * (0.5 * c - k * s), g2 * (0.5 * c + k * s)
    cc, d = g1 * (0.5 * s + k * c), g2 * (0.5 * s - k * c)
    e, f = np.hypot(a + d, cc - b), np.hypot(a - d, b + cc)
    return np.abs(e - f) / (e + f)


def _sym3_extreme_eigenvalues(a00, a01, a02, a11, a12, a22):
    """Largest and smallest eigenvalue of symmetric 3 x 3 matrices (trigonometric form)."""
    q = (a00 + a11 + a22) / 3.0
    p1 = a01 ** 2 + a02 ** 2 + a12 ** 2
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p = np.sqrt((b00 ** 2 + b11 ** 2 + b22 ** 2 + 2.0 * p1) / 6.0)
    safe = np.where(p > 1e-12 * np.abs(q), p, 1.0)
    det_b = (b00 * (b11 * b22 - a12 ** 2) - a01 * (a01 * b22 - a12 * a02)
             + a02 * (a01 * a12 - b11 * a02)) / safe ** 3
    phi = np.arccos(np.clip(det_b / 2.0, -1.0, 1.0)) / 3.0
    spread = np.where(p > 1e-12 * np.abs(q), 2.0 * p, 0.0)
    return q + spread * np.cos(phi), q + spread * np.cos(phi + 2.0 * np.pi / 3.0)


def _gram_polynomial(alpha, beta, gamma):
    """
    Per-sample 3 x 3 matrices H0, H1, H2 with ``M^T M = H0 + rho H1 + rho^2 H2``.

    Eq 9's inverse has rows ``p_1,2 = g +- (u/2) n`` (u = rho cos beta, g the caster
    heading, n its left normal), so with the eq 6 map ``A_n`` and wheel weights
    ``w_m = 1 / cos^2 gamma_m``:
    ``A^T P^T W P A = (w1+w2) a a^T + (u/2)(w1-w2)(a b^T + b a^T) + (u^2/4)(w1+w2) b b^T``
    where ``a = A^T g = (cos alpha, sin alpha, sin(alpha - zeta))`` and
    ``b = A^T n = (-sin alpha, cos alpha, cos(alpha - zeta))``.  The ratio then enters
    only as a polynomial, so a whole row of ratios costs a few multiply-adds per sample.

    :return: Three tuples of the six upper-triangle entries (00, 01, 02, 11, 12, 22), each
    :return: entry of shape (S,).
    """
    num_modules = alpha.shape[-1]
    zeta = 2.0 * np.pi * np.arange(num_modules) / num_modules
    a = (np.cos(alpha), np.sin(alpha), np.sin(alpha - zeta))
    b = (-a[1], a[0], np.cos(alpha - zeta))
    cos_b = 1.0 if beta is None else np.cos(beta)
    if gamma is None:
        w_sum, w_diff = 2.0, 0.0
    else:
        w1, w2 = 1.0 / np.cos(gamma[..., 0]) ** 2, 1.0 / np.cos(gamma[..., 1]) ** 2
        w_sum, w_diff = w1 + w2, w1 - w2
    pairs = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
    c1 = 0.5 * w_diff * cos_b
    c2 = 0.25 * w_sum * cos_b ** 2
    h0 = tuple((w_sum * a[i] * a[j]).sum(-1) for i, j in pairs)
    h1 = tuple(np.zeros(alpha.shape[:-1]) if gamma is None else
               (c1 * (a[i] * b[j] + b[i] * a[j])).sum(-1) for i, j in pairs)
    h2 = tuple((c2 * b[i] * b[j]).sum(-1) for i, j in pairs)
    return h0, h1, h2


def robot_isotropy(ratio, alpha: np.ndarray, beta: Optional[np.ndarray] = None,
                   gamma: Optional[np.ndarray] = None) -> np.ndarray:
    """
    Isotropy of the robot's inverse Jacobian (vx, vy, r*omega) -> 2N wheel speeds.

    Uses ``M^T M`` (3 x 3, see :func:`_gram_polynomial`) and its closed-form extreme
    eigenvalues, so no per-sample SVD; the tests check it against ``np.linalg.svd``.

    :param ratio: l_split / l_offset: a scalar, or shape (R,) to evaluate R ratios at once.
    :param alpha: Caster headings, shape (S, N); module n at zeta = 2 pi n / N.
    :param beta: Axle roll, shape (S, N), or None.
    :param gamma: Wheel inclination, shape (S, N, 2), or None.

    :return: Isotropy in [0, 1], shape (S,), or (R, S) for an array of ratios.
    """
    h0, h1, h2 = _gram_polynomial(alpha, beta, gamma)
    rho = _ratio_axis(ratio, 1)
    rho2 = rho * rho
    entries = [e0 + rho * e1 + rho2 * e2 for e0, e1, e2 in zip(h0, h1, h2)]
    lam_max, lam_min = _sym3_extreme_eigenvalues(*entries)
    return np.sqrt(np.clip(lam_min / lam_max, 0.0, 1.0))


def robot_jacobian(ratio: float, alpha: np.ndarray, beta: Optional[np.ndarray] = None,
                   gamma: Optional[np.ndarray] = None) -> np.ndarray:
    """
    Return the explicit (2N x 3) inverse Jacobian M, built with the kinematics core.

    The reference the closed form is tested against, and the benchmark's baseline.

    :param ratio: l_split / l_offset.
    :param alpha: Caster headings, shape (..., N).
    :param beta: Axle roll, shape (..., N), or None.
    :param gamma: Wheel inclination, shape (..., N, 2), or None.

    :return: Shape (..., 2N, 3); columns for unit vx, vy and r * omega.
    """
    from asoc_ros.module_kinematics import module_inverse  # only for this explicit reference
    n = alpha.shape[-1]
    zeta = 2.0 * np.pi * np.arange(n) / n
    cols = []
    for twist in np.eye(3):  # (vx, vy, r * omega): link velocity of module n
        link = np.stack([twist[0] - twist[2] * np.sin(zeta),
                         twist[1] + twist[2] * np.cos(zeta)], -1)
        wheels = module_inverse(alpha, np.broadcast_to(link, alpha.shape + (2,)), 1.0, ratio,
                                beta, gamma)
        cols.append(wheels.reshape(alpha.shape[:-1] + (2 * n,)))
    return np.stack(cols, -1)


# --------------------------------------------------------------------------- averages


def _unit_samples(samples: int, num_modules: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    alpha = rng.uniform(0.0, 2.0 * np.pi, (samples, num_modules))
    unit = rng.random((samples, num_modules, 3))
    return alpha, unit


def isotropy_grid(ratios: Sequence[float], thetas_deg: Sequence[float],
                  model: str = DEFAULT_MODEL, samples: int = DEFAULT_SAMPLES,
                  seed: int = DEFAULT_SEED, num_modules: int = 4,
                  level: str = 'robot', chunk: int = 1_000_000) -> np.ndarray:
    """
    Average isotropy over alpha (uniform per module) and terrain, for every cell.

    The same alpha and terrain variates are used for every cell (common random numbers).

    :param ratios: l_split / l_offset values.
    :param thetas_deg: Maximum terrain angles in degrees (0 = flat).
    :param model: Key of :data:`TERRAIN_MODELS`.
    :param samples: Configurations (alpha of every module, terrain) per cell.
    :param seed: RNG seed.
    :param num_modules: N.
    :param level: ``'robot'`` (vx, vy, r*omega) or ``'module'`` (each module's eq 7).
    :param chunk: Elements (ratios x samples x modules) per numpy call, bounding memory.

    :return: Shape (len(thetas_deg), len(ratios)).
    """
    if model not in TERRAIN_MODELS:
        raise ValueError(f'unknown terrain model {model!r}; choose from {sorted(TERRAIN_MODELS)}')
    if level not in ('robot', 'module'):
        raise ValueError(f"level must be 'robot' or 'module', got {level!r}")
    if samples < 1 or num_modules < 2:
        raise ValueError('samples must be >= 1 and num_modules >= 2')
    ratios = np.asarray(ratios, dtype=float)
    if np.any(~np.isfinite(ratios)) or np.any(ratios <= 0):
        raise ValueError('ratios must be finite and > 0')
    alpha, unit = _unit_samples(samples, num_modules, seed)
    sampler = TERRAIN_MODELS[model].sample
    out = np.zeros((len(thetas_deg), len(ratios)))
    # All ratios in one numpy call per sample chunk: (R, S_chunk, N) temporaries.
    step = max(1, chunk // (len(ratios) * num_modules))
    for i, theta in enumerate(np.radians(np.asarray(thetas_deg, dtype=float))):
        if not 0.0 <= theta < np.radians(80.0):
            raise ValueError('terrain angles must lie in [0, 80) degrees')
        for start in range(0, samples, step):
            a = alpha[start:start + step]
            beta, gamma = sampler(unit[start:start + step], theta) if theta > 0 else (None, None)
            if level == 'robot':
                values = robot_isotropy(ratios, a, beta, gamma)
            else:
                values = module_isotropy(ratios, a, beta, gamma)
            out[i] += values.reshape(len(ratios), -1).sum(axis=1)
    return out / (samples if level == 'robot' else samples * num_modules)


def table_two(model: str = DEFAULT_MODEL, samples: int = DEFAULT_SAMPLES,
              seed: int = DEFAULT_SEED, level: str = 'robot',
              thetas_deg: Sequence[float] = tuple(row[0] for row in PAPER_TABLE_II),
              ratios: np.ndarray = TABLE_RATIOS, num_modules: int = 4) -> list[dict]:
    """
    Table II: maximum average isotropy and the optimum ratio per terrain angle range.

    :return: ``[{"terrain_deg_max", "max_isotropy", "optimum_ratio"}, ...]``.
    """
    grid = isotropy_grid(ratios, thetas_deg, model, samples, seed, num_modules, level)
    best = grid.argmax(axis=1)
    return [{'terrain_deg_max': float(theta), 'max_isotropy': round(float(grid[i, best[i]]), 4),
             'optimum_ratio': round(float(ratios[best[i]]), 3)}
            for i, theta in enumerate(thetas_deg)]
