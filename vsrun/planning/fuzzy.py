"""Mamdani fuzzy planner of the desired variance during interaction (paper section IV.A, Figs. 2-8).

Four crisp inputs are computed from the vector joining the control point P to the obstacle O:

1. ``distance`` (m, Fig. 5): ctx.distance, the surface distance robot-obstacle.
2. ``side`` (deg, Figs. 3, 4, 6): angle between the link overhead direction h and P→O = O − P.
   h = link_direction × joint_axis (Fig. 3), the normal of the plane spanned by the link and its joint
   axis, with its sign chosen so that h points to the world's upper half space (h_z ≥ 0): 0° means the
   obstacle is above the link as drawn in Figs. 2 and 4, 180° below. When the link is parallel to its
   joint axis (LWR joints 1, 3, 5, 7 turn about their own link) the cross product vanishes and h is the
   world vertical made perpendicular to the link; if that vanishes too, side = 90° (neither).
3. ``link`` (index, as ctx.link: 0 base, 1..nq arm links, nq + 1 camera body): which link is exposed.
4. ``config`` (normalised, Fig. 7): how retracting the camera moves the exposed link in the current
   posture, c = clip(h · J_P (L̂1J)⁺ (−e_var) / lever_scale, −1, 1), where −e_var is a unit relative
   *decrease* of the desired variance (camera retraction, eq. 28). c > 0: retraction lifts the link (moves
   P along h), c < 0: it lowers it, c ≈ 0: the variance has no lever on the link.

Because side and config are both measured along the same h, flipping the sign convention of h flips
both, and a rule base symmetric under (above ↔ below, lifts ↔ lowers) gives the same decision: the
convention names terms, it does not change what the planner does.

Output: the relative rate of the desired variance, d ln(var_des)/dt = ν2 · gain · y, y the Mamdani output
(terms VN ... VP, Fig. 8): min implication, max aggregation, centroid defuzzification, evaluated exactly
(vectorised over rules and output samples, no decision-surface interpolation), so it matches
``skfuzzy.control`` with the same membership functions and rules (tests/test_fuzzy.py). The control
loop's one input row goes through a compiled kernel over the same precomputed tables (vsrun.jit).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from vsrun import jit
from vsrun.errors import PlannerError
from vsrun.planning.base import PlanningContext, PlanResult
from vsrun.planning.rules import RuleBase, check_keys, number, parse_rule_base, positive
from vsrun.planning.variance import VarianceBounds, integrate_variance, kept_task_motion, variance_direction

__all__ = [
    "MamdaniEvaluator",
    "FuzzyParams",
    "FuzzyPlanner",
    "overhead_direction",
    "fuzzy_planner_from_config",
]

_SHOULDER_SLOPE = 1e12  # slope standing for a vertical side of a trapezoid (a == b or c == d)
_TINY = np.finfo(float).tiny
_CHUNK = 128  # rows per batch in evaluate: keeps the (rows, terms, samples) aggregation in cache (4x faster)


class MamdaniEvaluator:
    """Exact, vectorised Mamdani inference of a :class:`RuleBase`.

    Inputs are clamped to their universes (scikit-fuzzy does the same through ``np.interp``). The output
    membership is sampled on ``resolution`` points and defuzzified with the exact centroid of its
    piecewise-linear interpolant (the formula of ``skfuzzy.defuzz(..., 'centroid')``). Points where no
    rule fires give 0 (no change), where scikit-fuzzy raises.
    """

    def __init__(self, rule_base: RuleBase, resolution: int = 401) -> None:
        self.rule_base = rule_base
        terms = [
            (i, var.name, name, mf)
            for i, var in enumerate(rule_base.inputs)
            for name, mf in var.terms.items()
        ]
        column = {(var, name): j for j, (_, var, name, _) in enumerate(terms)}
        self._input_of_term = np.array([i for i, *_ in terms])
        self._lo = np.array([var.universe[0] for var in rule_base.inputs])
        self._hi = np.array([var.universe[1] for var in rule_base.inputs])

        # Every trimf/trapmf as min(left ramp, right ramp) clipped to [0, 1], broadcast over (ramp, term):
        # ramp = (x - knot) * slope + offset; a vertical side (shoulder) is a huge slope with offset 1, so
        # that its membership is exactly 1 at the knot, as in skfuzzy.
        trap = np.array([mf.trapezoid if mf.kind != "gaussmf" else (0.0, 1.0, 1.0, 2.0) for *_, mf in terms])
        a, b, c, d = trap.T
        self._knots = np.stack([a, d])
        self._slopes = np.stack(
            [
                np.where(b > a, 1.0 / np.maximum(b - a, 1e-300), _SHOULDER_SLOPE),
                -np.where(d > c, 1.0 / np.maximum(d - c, 1e-300), _SHOULDER_SLOPE),
            ]
        )
        self._offsets = np.stack([np.where(b > a, 0.0, 1.0), np.where(d > c, 0.0, 1.0)])
        self._gauss = np.array([mf.kind == "gaussmf" for *_, mf in terms])
        self._mean = np.array([mf.params[0] if mf.kind == "gaussmf" else 0.0 for *_, mf in terms])
        self._inv_sigma = np.array([1.0 / mf.params[1] if mf.kind == "gaussmf" else 1.0 for *_, mf in terms])
        self._any_gauss = bool(self._gauss.any())

        # Rule antecedents as column indices; shorter rules repeat their first antecedent (AND = min).
        width = max(len(rule.antecedents) for rule in rule_base.rules)
        padded = [
            rule.antecedents + rule.antecedents[:1] * (width - len(rule.antecedents))
            for rule in rule_base.rules
        ]
        self._antecedents = np.array([[column[a] for a in antecedents] for antecedents in padded])
        out_terms = list(rule_base.output.terms)
        self._consequent = np.zeros((len(rule_base.rules), len(out_terms)))
        for r, rule in enumerate(rule_base.rules):
            self._consequent[r, out_terms.index(rule.consequent)] = 1.0

        lo, hi = rule_base.output.universe
        self.y = np.linspace(lo, hi, resolution)
        self._out_mf = np.array([mf(self.y) for mf in rule_base.output.terms.values()])
        # Centroid of the piecewise-linear aggregate: per segment ∫μ = Δ(μ0+μ1)/2 and
        # ∫yμ = Δ/6 (μ0 (2y0 + y1) + μ1 (y0 + 2y1)), folded into per-sample weights (columns: area, moment).
        y0, y1, step = self.y[:-1], self.y[1:], np.diff(self.y)
        self._weights = np.zeros((resolution, 2))
        self._weights[:-1] += np.stack([step / 2, step / 6 * (2 * y0 + y1)], axis=1)
        self._weights[1:] += np.stack([step / 2, step / 6 * (y0 + 2 * y1)], axis=1)

        # The same tables for _mamdani, packed into three contiguous arrays (fewer arguments, cheaper
        # dispatch): per term its input, the input's universe, both ramps and the Gaussian; per rule its
        # antecedent columns and consequent; the output memberships with the centroid weights below them.
        self._term_table = np.ascontiguousarray(np.column_stack([
            self._input_of_term, self._lo[self._input_of_term], self._hi[self._input_of_term], *self._knots,
            *self._slopes, *self._offsets, self._gauss, self._mean, self._inv_sigma]), dtype=np.float64)
        self._rule_table = np.ascontiguousarray(
            np.column_stack([self._antecedents, self._consequent.argmax(axis=1)]), dtype=np.int64)
        self._output_table = np.ascontiguousarray(np.vstack([self._out_mf, self._weights.T]), dtype=np.float64)

    def memberships(self, x: np.ndarray) -> np.ndarray:
        """(n, terms) memberships of the inputs x (n, 4), clamped to their universes."""
        # np.minimum/np.maximum rather than np.clip: a third of the cost on one input row.
        xt = np.minimum(np.maximum(x, self._lo), self._hi)[:, self._input_of_term]
        ramps = (xt[:, None, :] - self._knots) * self._slopes + self._offsets
        mu = np.minimum(np.maximum(ramps.min(axis=1), 0.0), 1.0)
        if self._any_gauss:
            mu = np.where(self._gauss, np.exp(-0.5 * ((xt - self._mean) * self._inv_sigma) ** 2), mu)
        return mu

    def _evaluate(self, x: np.ndarray) -> np.ndarray:
        strength = self.memberships(x)[:, self._antecedents].min(axis=2)  # (n, rules), AND = min
        cut = (strength[:, :, None] * self._consequent).max(axis=1)  # (n, output terms), OR = max
        aggregate = np.minimum(cut[:, :, None], self._out_mf).max(axis=1)  # min implication, max aggregation
        area, moment = (aggregate @ self._weights).T
        return moment / np.maximum(area, _TINY)  # no rule fired: moment = area = 0 -> 0

    def __call__(self, x: ArrayLike) -> np.ndarray | float:
        """Crisp output for inputs ``x`` (..., 4) (order: distance, side, link, config); a float for (4,)."""
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:  # the control loop's case, kept free of reshaping
            return _mamdani(self, x, self._term_table, self._rule_table, self._output_table)
        flat = x.reshape(-1, x.shape[-1])
        out = np.concatenate([self._evaluate(flat[i : i + _CHUNK]) for i in range(0, len(flat), _CHUNK)])
        return out.reshape(x.shape[:-1])


def _mamdani_numpy(evaluator, x, terms, rules, output):
    """The reference of :func:`_mamdani`: ``evaluator``'s numpy evaluation of the one row ``x``."""
    return evaluator._evaluate(x[None])[0]


@jit.kernel("float64(float64[::1], float64[:, ::1], int64[:, ::1], float64[:, ::1])", reference=_mamdani_numpy,
            context=True)
def _mamdani(x, terms, rules, output):
    """MamdaniEvaluator._evaluate of one input row x (4,) over the evaluator's packed tables, in loops:
    the same operations in the same order, except the centroid sums (sequential here, BLAS there).

    Columns of ``terms``: 0 input index, 1-2 its universe, 3-4 knots a, d, 5-6 slopes, 7-8 offsets of the
    left and right ramps, 9 gaussmf flag, 10 mean, 11 1/σ. ``rules``: antecedent columns, then the
    consequent. ``output``: one row per output term, then the area and moment weights."""
    n_terms = terms.shape[0]
    mu = np.empty(n_terms)
    for j in range(n_terms):
        xt = min(max(x[int(terms[j, 0])], terms[j, 1]), terms[j, 2])
        if terms[j, 9] != 0.0:  # gaussmf
            z = (xt - terms[j, 10]) * terms[j, 11]
            mu[j] = np.exp(-0.5 * (z * z))
        else:  # min(left ramp, right ramp) clipped to [0, 1]
            left = (xt - terms[j, 3]) * terms[j, 5] + terms[j, 7]
            right = (xt - terms[j, 4]) * terms[j, 6] + terms[j, 8]
            mu[j] = min(max(min(left, right), 0.0), 1.0)
    n_out = output.shape[0] - 2
    cut = np.zeros(n_out)  # OR = max over the rules of each output term
    width = rules.shape[1] - 1
    for r in range(rules.shape[0]):
        strength = mu[rules[r, 0]]
        for a in range(1, width):  # AND = min
            strength = min(strength, mu[rules[r, a]])
        t = rules[r, width]
        cut[t] = max(cut[t], strength)
    n_samples = output.shape[1]
    aggregate = np.zeros(n_samples)  # min implication, max aggregation (branch-free inner loops)
    for t in range(n_out):
        c = cut[t]
        if c > 0.0:
            for i in range(n_samples):
                aggregate[i] = max(aggregate[i], min(c, output[t, i]))
    area, moment = 0.0, 0.0
    for i in range(n_samples):
        area += aggregate[i] * output[n_out, i]
        moment += aggregate[i] * output[n_out + 1, i]
    return moment / max(area, _TINY)


@dataclass(frozen=True, slots=True)
class FuzzyParams:
    """Integration of the planner output (config keys of the same names).

    gain: 1/s, relative rate of the desired variance for output 1.
    nu2_min: below this ν2 the planner changes nothing (no interaction).
    lever_scale: m of P motion per unit relative variance decrease that maps to config = ±1.
    damping: λ of the damped (L̂1J)⁺ used for the config input.
    output_resolution: samples of the output universe for defuzzification.
    """

    gain: float = 0.3
    nu2_min: float = 1e-3
    lever_scale: float = 0.04
    damping: float = 1e-3
    output_resolution: int = 401
    bounds: VarianceBounds = VarianceBounds()


def overhead_direction(
    link_direction: np.ndarray, joint_axis: np.ndarray
) -> tuple[float, float, float] | None:
    """Unit link overhead direction h (Fig. 3) with h_z ≥ 0, or None if undefined (see module docstring)."""
    lx, ly, lz = np.asarray(link_direction, dtype=float).tolist()
    ax, ay, az = np.asarray(joint_axis, dtype=float).tolist()
    # Plain float arithmetic: np.cross on 3-vectors costs more than the whole fuzzy evaluation.
    hx, hy, hz = ly * az - lz * ay, lz * ax - lx * az, lx * ay - ly * ax
    norm = math.sqrt(hx * hx + hy * hy + hz * hz)
    if norm < 1e-3:  # link (nearly) along its joint axis: use the vertical made perpendicular to the link
        hx, hy, hz = -lz * lx, -lz * ly, 1.0 - lz * lz
        norm = math.sqrt(hx * hx + hy * hy + hz * hz)
        if norm < 1e-3:
            return None
    sign = -1.0 if hz < 0.0 else 1.0
    return (sign * hx / norm, sign * hy / norm, sign * hz / norm)


class FuzzyPlanner:
    """The planner of section IV.A (implements :class:`vsrun.planning.base.Planner`).

    Stateless: the controller's desired value (ctx.s1_des) is the integrator state, so ``reset`` has
    nothing to clear.
    """

    name = "fuzzy"

    def __init__(self, rule_base: RuleBase, params: FuzzyParams = FuzzyParams()) -> None:
        self.rule_base = rule_base
        self.params = params
        self.evaluator = MamdaniEvaluator(rule_base, params.output_resolution)

    def reset(self, s1_des: np.ndarray) -> None:
        del s1_des  # stateless, see the class docstring

    def inputs(self, ctx: PlanningContext) -> np.ndarray:
        """The four crisp inputs (distance, side in degrees, link, config) of the module docstring."""
        h = overhead_direction(ctx.link_direction, ctx.joint_axis)
        side, config = 90.0, 0.0
        if h is not None:
            hx, hy, hz = h
            rx, ry, rz = (ctx.O - ctx.P).tolist()
            along = hx * rx + hy * ry + hz * rz
            across = math.sqrt(max(rx * rx + ry * ry + rz * rz - along * along, 0.0))
            if along != 0.0 or across != 0.0:
                side = math.degrees(math.atan2(across, along))
            # P's motion for a unit *decrease* (−e_var) is −v(e_var), exactly: the solve is linear and IEEE
            # rounding is symmetric under negation, so the sign goes on the lever instead of an array
            vx, vy, vz = kept_task_motion(ctx, variance_direction(ctx), self.params.damping).tolist()
            lever = -(hx * vx + hy * vy + hz * vz) / self.params.lever_scale
            config = min(max(lever, -1.0), 1.0)
        return np.array([ctx.distance, side, float(ctx.link), config])

    def update(self, ctx: PlanningContext) -> PlanResult:
        if ctx.nu2 < self.params.nu2_min:
            return integrate_variance(ctx, 0.0, self.params.bounds)
        rate = ctx.nu2 * self.params.gain * float(self.evaluator(self.inputs(ctx)))
        return integrate_variance(ctx, rate, self.params.bounds)


_KEYS = (
    "enabled",
    "gain",
    "nu2_min",
    "lever_scale",
    "damping",
    "output_resolution",
    "bounds",
    "inputs",
    "output",
    "rules",
)


def fuzzy_planner_from_config(cfg: Mapping, key: str = "fuzzy") -> FuzzyPlanner:
    """Build the planner from a ``conf/fuzzy/*.yaml`` node as plain containers (dicts, lists, numbers).

    Raises :class:`PlannerError` with one line naming the offending key; ``enabled: false`` (``off.yaml``)
    is an error here because a disabled fuzzy planner is the hold planner's job.
    """
    if not isinstance(cfg, Mapping):
        raise PlannerError(f"{key}: expected a mapping, got {type(cfg).__name__}")
    if cfg.get("enabled") is False:
        raise PlannerError(f"{key}.enabled: false, the fuzzy planner is disabled by this config (use hold)")
    check_keys(cfg, key, _KEYS)
    if cfg["enabled"] is not True:
        raise PlannerError(f"{key}.enabled: expected true or false, got {cfg['enabled']!r}")
    resolution = cfg["output_resolution"]
    if isinstance(resolution, bool) or not isinstance(resolution, int) or resolution < 11:
        raise PlannerError(f"{key}.output_resolution: expected an integer >= 11, got {resolution!r}")
    nu2_min = number(cfg["nu2_min"], f"{key}.nu2_min")
    if not 0.0 <= nu2_min < 1.0:
        raise PlannerError(f"{key}.nu2_min: must be in [0, 1), got {nu2_min:g}")
    params = FuzzyParams(
        gain=positive(cfg["gain"], f"{key}.gain"),
        nu2_min=nu2_min,
        lever_scale=positive(cfg["lever_scale"], f"{key}.lever_scale"),
        damping=positive(cfg["damping"], f"{key}.damping"),
        output_resolution=resolution,
        bounds=VarianceBounds.from_config(cfg["bounds"], f"{key}.bounds"),
    )
    return FuzzyPlanner(parse_rule_base(cfg, key), params)
