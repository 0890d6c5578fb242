"""Fuzzy planner of the desired variance (paper section IV.A, Figs. 2-8).

Fig. 2 situations on constructed contexts, the exact evaluation against scikit-fuzzy (the reference, a
test-only dependency), validation messages of the rule-base loader, bounds and timing.
"""

from __future__ import annotations

import copy
import re
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from vsrun.errors import PlannerError
from vsrun.planning.base import PlanningContext
from vsrun.planning.fuzzy import FuzzyPlanner, fuzzy_planner_from_config, overhead_direction
from vsrun.planning.rules import INPUT_NAMES, RuleBase

CONF = Path(__file__).resolve().parents[1] / "conf" / "fuzzy"
S_DES = 0.607  # variance feature at the goal, eq. (30)


def load(name: str) -> dict:
    return OmegaConf.to_container(OmegaConf.load(CONF / f"{name}.yaml"))


def make_context(
    *,
    lever=(0.0, 0.0, -0.04),  # J_P (L1J)^+ (unit relative variance decrease): P motion of a retraction
    to_obstacle=(0.0, 0.0, 0.09),  # O - P
    distance=0.04,
    link=3,
    link_direction=(1.0, 0.0, 0.0),
    joint_axis=(0.0, 1.0, 0.0),  # overhead direction x × y = +z (up)
    nu2=1.0,
    variance_index=(2,),
    fov_margin_px=100.0,
    camera_depth=0.25,
    seed=0,
) -> PlanningContext:
    """A context whose kept task moves P by exactly ``lever`` per unit relative variance decrease.

    L1J is random (full rank); J_P = lever ⊗ q_r / |q_r|² + R (I − q_r q_rᵀ / |q_r|²), q_r = (L1J)⁺ e_ret.
    """
    rng = np.random.default_rng(seed)
    k = 2 + len(variance_index)
    s1_des = np.zeros(k)
    s1_des[list(variance_index)] = S_DES / len(variance_index)
    L1J = rng.normal(size=(k, 7))
    e_ret = np.zeros(k)
    e_ret[list(variance_index)] = -s1_des[list(variance_index)]
    q_r = np.linalg.pinv(L1J) @ e_ret
    proj = np.eye(7) - np.outer(q_r, q_r) / (q_r @ q_r)
    J_P = np.outer(lever, q_r) / (q_r @ q_r) + rng.normal(size=(3, 7)) @ proj
    P = np.array([0.4, 0.0, 0.5])
    O = P + np.asarray(to_obstacle, dtype=float)
    return PlanningContext(
        t=0.0,
        dt=0.01,
        nu2=nu2,
        s1=s1_des.copy(),
        s1_des=s1_des,
        variance_index=variance_index,
        distance=distance,
        P=P,
        O=O,
        D=(P - O) / np.linalg.norm(P - O),
        obstacle_velocity=np.zeros(3),
        link=link,
        link_direction=np.asarray(link_direction, float),
        joint_axis=np.asarray(joint_axis, float),
        q=np.zeros(7),
        camera_depth=camera_depth,
        fov_margin_px=fov_margin_px,
        L1J=L1J,
        J_P=J_P,
    )


@pytest.fixture(scope="module")
def planner() -> FuzzyPlanner:
    return fuzzy_planner_from_config(load("on"))


def rate(planner: FuzzyPlanner, ctx: PlanningContext) -> float:
    """Relative rate of the desired variance actually applied (after bounds)."""
    res = planner.update(ctx)
    i = ctx.variance_index[0]
    assert np.array_equal(res.s1_des[:2], ctx.s1_des[:2]), "centroid desired values are held"
    return float(res.s1_des_dot[i] / res.s1_des[i])


# --- Fig. 2 -----------------------------------------------------------------------------------------------


def test_inputs_match_construction(planner):
    d, side, link, config = planner.inputs(make_context())
    assert (d, link) == (0.04, 3.0)
    assert side == pytest.approx(0.0, abs=1e-9)  # straight above
    assert config == pytest.approx(-1.0, abs=1e-3)  # retraction lowers the link by lever_scale


def test_obstacle_above_retraction_lowers_link_decreases_variance(planner):
    r = rate(planner, make_context())
    assert r < -0.5 * planner.params.gain  # VN: decrease the variance, the camera retracts


def test_obstacle_below_increases_variance(planner):
    assert rate(planner, make_context(to_obstacle=(0.0, 0.0, -0.09))) > 0.5 * planner.params.gain


def test_mirrored_posture_mirrors_decision(planner):
    # If retracting lifts the link, retracting would bring it to an obstacle above: approach instead.
    above_lifts = rate(planner, make_context(lever=(0.0, 0.0, 0.04)))
    below_lifts = rate(planner, make_context(lever=(0.0, 0.0, 0.04), to_obstacle=(0.0, 0.0, -0.09)))
    assert above_lifts > 0.0 > below_lifts
    assert above_lifts == pytest.approx(-rate(planner, make_context()), rel=1e-9)


@pytest.mark.parametrize(
    "situation",
    [
        {"distance": 0.4},  # far
        {"lever": (0.0, 0.0, 0.0)},  # the variance has no lever on the link
        {"lever": (0.04, 0.04, 0.0)},  # it moves the link only sideways
        {"link": 1},  # the base column
        {"to_obstacle": (0.0, 0.09, 0.0)},  # obstacle beside the link
        {"nu2": 0.0},  # no interaction
    ],
)
def test_no_change_when_variance_cannot_help(planner, situation):
    ctx = make_context(**situation)
    res = planner.update(ctx)
    np.testing.assert_allclose(res.s1_des, ctx.s1_des, atol=1e-12)
    np.testing.assert_allclose(res.s1_des_dot, 0.0, atol=1e-12)


def test_scaled_by_nu2(planner):
    assert rate(planner, make_context(nu2=0.5)) == pytest.approx(
        0.5 * rate(planner, make_context()), rel=1e-9
    )


def test_wrist_is_milder_than_arm(planner):
    assert rate(planner, make_context()) < rate(planner, make_context(link=7)) < 0.0


def test_sign_convention_of_overhead_direction_does_not_matter(planner):
    # Vertical link: h = z × (±y) is horizontal, so the up-convention cannot fix its sign.
    kw = dict(link_direction=(0.0, 0.0, 1.0), lever=(0.03, 0.0, 0.0), to_obstacle=(-0.09, 0.0, 0.0))
    h_plus, h_minus = (
        overhead_direction(np.array([0, 0, 1.0]), np.array([0, 1.0, 0])),
        overhead_direction(np.array([0, 0, 1.0]), np.array([0, -1.0, 0])),
    )
    assert np.allclose(h_plus, -np.array(h_minus))
    r_plus = rate(planner, make_context(joint_axis=(0.0, 1.0, 0.0), **kw))
    r_minus = rate(planner, make_context(joint_axis=(0.0, -1.0, 0.0), **kw))
    assert r_plus < 0.0 and r_plus == pytest.approx(r_minus, rel=1e-9)


@pytest.mark.parametrize("name", ["on", "aggressive"])
def test_rule_sets_are_symmetric_under_flipped_overhead(name):
    # Flipping h maps side -> 180° - side and config -> -config; the decision must not change.
    evaluator = fuzzy_planner_from_config(load(name)).evaluator
    x = random_inputs(evaluator.rule_base, 2000, seed=3)
    flipped = x * [1, -1, 1, -1] + [0, 180, 0, 0]
    np.testing.assert_allclose(evaluator(flipped), evaluator(x), atol=1e-9)


def test_overhead_direction_points_up_and_falls_back():
    assert overhead_direction(np.array([1.0, 0, 0]), np.array([0, -1.0, 0])) == pytest.approx((0, 0, 1))
    # Link along its own joint axis (LWR joints 1, 3, 5, 7): vertical made perpendicular to the link.
    l = np.array([1.0, 0.0, 1.0]) / np.sqrt(2)
    assert overhead_direction(l, l) == pytest.approx((-(0.5**0.5), 0, 0.5**0.5))
    assert overhead_direction(np.array([0, 0, 1.0]), np.array([0, 0, 1.0])) is None


# --- integration and bounds -------------------------------------------------------------------------------


def test_two_variance_features_keep_their_ratio(planner):
    ctx = make_context(variance_index=(2, 3))
    ctx.s1_des[2:] = (0.4, 0.2)
    res = planner.update(ctx)
    assert res.s1_des[2] < 0.4 and res.s1_des[2] / res.s1_des[3] == pytest.approx(2.0, rel=1e-12)
    np.testing.assert_allclose(res.s1_des_dot[2:] / res.s1_des[2:], res.s1_des_dot[2] / res.s1_des[2])


def test_no_increase_when_fov_margin_small(planner):
    below = dict(to_obstacle=(0.0, 0.0, -0.09))
    assert rate(planner, make_context(fov_margin_px=10.0, **below)) == 0.0
    assert rate(planner, make_context(fov_margin_px=10.0)) < 0.0  # retracting is still allowed


def test_depth_range(planner):
    assert rate(planner, make_context(camera_depth=0.65)) == 0.0  # beyond z_max: no retraction
    assert rate(planner, make_context(camera_depth=0.10, to_obstacle=(0, 0, -0.09))) == 0.0  # below z_min
    # Close to z_max the step is clipped so that the depth implied by the desired variance lands on it.
    ctx = make_context(camera_depth=0.5999)
    res = planner.update(ctx)
    z_des = ctx.camera_depth * np.sqrt(ctx.s1[2] / res.s1_des[2])
    assert z_des == pytest.approx(planner.params.bounds.z_max, rel=1e-12)


def test_bad_dt_rejected(planner):
    ctx = make_context()
    ctx.dt = 0.0
    with pytest.raises(PlannerError, match="dt must be > 0"):
        planner.update(ctx)


# --- reference: scikit-fuzzy ------------------------------------------------------------------------------

TOLERANCE = 2e-4  # |ours - skfuzzy| on the output universe [-1, 1]; measured max 4e-5 over 400 inputs


def skfuzzy_reference(rule_base: RuleBase, y: np.ndarray):
    """The same MFs and rules as a ``skfuzzy.control`` system (inputs sampled with every breakpoint)."""
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl

    def universe(var):
        knots = [p for mf in var.terms.values() if mf.kind != "gaussmf" for p in mf.params]
        grid = np.union1d(np.linspace(*var.universe, 4001), knots)
        return grid[(grid >= var.universe[0]) & (grid <= var.universe[1])]

    def add_terms(node, var):
        for name, mf in var.terms.items():
            f = getattr(fuzz, mf.kind)
            node[name] = (
                f(node.universe, *mf.params) if mf.kind == "gaussmf" else f(node.universe, list(mf.params))
            )

    inputs = {}
    for var in rule_base.inputs:
        inputs[var.name] = ctrl.Antecedent(universe(var), var.name)
        add_terms(inputs[var.name], var)
    out = ctrl.Consequent(y, "output", defuzzify_method="centroid")
    add_terms(out, rule_base.output)
    rules = []
    for rule in rule_base.rules:
        terms = [inputs[v][t] for v, t in rule.antecedents]
        antecedent = terms[0]
        for term in terms[1:]:
            antecedent = antecedent & term
        rules.append(ctrl.Rule(antecedent, out[rule.consequent]))
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))


def random_inputs(rule_base: RuleBase, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    cols = []
    for var in rule_base.inputs:
        lo, hi = var.universe
        cols.append(rng.integers(int(lo), int(hi) + 1, n) if var.name == "link" else rng.uniform(lo, hi, n))
    return np.stack(cols, axis=1).astype(float)


def with_gaussians() -> dict:
    cfg = load("on")
    cfg["inputs"]["side"]["terms"] = {"above": {"gaussmf": [0.0, 45.0]}, "below": {"gaussmf": [180.0, 45.0]}}
    return cfg


@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # inside skfuzzy (np.maximum with out as 3rd arg)
@pytest.mark.parametrize(
    "cfg", [load("on"), load("aggressive"), with_gaussians()], ids=["on", "aggressive", "gauss"]
)
def test_matches_scikit_fuzzy(cfg):
    """The exact vectorised evaluation vs skfuzzy.control on random inputs.

    The only modelled difference: skfuzzy inserts the cut points of every clipped output term into the
    output universe, we sample it on 401 fixed points; the centroids then differ by O(step²) (≤ 4e-5).
    """
    planner = fuzzy_planner_from_config(cfg)
    sim = skfuzzy_reference(planner.rule_base, planner.evaluator.y)
    x = random_inputs(planner.rule_base, 150, seed=1)
    ours = planner.evaluator(x)
    ref = np.empty(len(x))
    for i, row in enumerate(x):
        sim.inputs(dict(zip(INPUT_NAMES, row, strict=True)))
        sim.compute()
        ref[i] = sim.output["output"]
    assert np.max(np.abs(ours - ref)) < TOLERANCE
    assert np.ptp(ours) > 1.0  # the sample exercises the whole output range, not only zeros


def test_batch_equals_single(planner):
    x = random_inputs(planner.rule_base, 300, seed=2)
    batch = planner.evaluator(x)  # crosses the internal chunk size
    np.testing.assert_allclose(batch, [planner.evaluator(row) for row in x], rtol=0, atol=1e-14)
    assert planner.evaluator(x.reshape(3, 100, 4)).shape == (3, 100)


@pytest.mark.parametrize("cfg", [load("on"), load("aggressive"), with_gaussians()], ids=["on", "aggressive", "gauss"])
def test_compiled_kernel_equals_numpy(cfg):
    """One input row (the control loop's case) goes through _mamdani_kernel: equal to the vectorised numpy
    evaluation to 1e-12 of the output range; the centroid sums differ only in summation order. Inputs
    beyond the universes (clamped) included."""
    from vsrun import jit
    from vsrun.planning import fuzzy

    if jit.kernel_of(fuzzy._mamdani) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    planner = fuzzy_planner_from_config(cfg)
    x = random_inputs(planner.rule_base, 400, seed=3)
    x[::7] *= 1.3  # some rows outside the universes
    compiled = np.array([planner.evaluator(row) for row in x])
    with jit.disabled():
        reference = np.array([planner.evaluator(row) for row in x])
    np.testing.assert_allclose(compiled, reference, rtol=1e-12, atol=2e-12)
    assert np.ptp(reference) > 1.0


# --- validation ------------------------------------------------------------------------------------------


def _set(cfg: dict, path: str, value) -> dict:
    cfg = copy.deepcopy(cfg)
    *parents, last = re.findall(r"[^.\[\]]+", path)
    node = cfg
    for p in parents:
        node = node[int(p)] if p.isdigit() else node[p]
    if value is _DELETE:
        del node[int(last) if last.isdigit() else last]
    else:
        node[int(last) if last.isdigit() else last] = value
    return cfg


_DELETE = object()

INVALID = [
    ("rules.3.if.side", "abov", "fuzzy.rules[3].if.side: unknown term 'abov' (terms: above, below)"),
    ("rules.0.if", {"speed": "fast"}, "fuzzy.rules[0].if.speed: unknown input variable (inputs: distance,"),
    ("rules.0.then", "VVN", "fuzzy.rules[0].then: unknown output term 'VVN' (terms: VN, N, Z, P, VP)"),
    ("rules.0.when", {}, "fuzzy.rules[0].when: unknown key (keys: if, then)"),
    ("rules.1", {"if": {"distance": "far"}, "then": "VN"}, "fuzzy.rules[1]: same conditions as rules[0]"),
    ("rules", [], "fuzzy.rules: expected a non-empty list"),
    ("inputs.distance.terms.Near", {"trimf": [0.0, 0.1, 0.2]}, "fuzzy.inputs.distance.terms.Near: duplicate"),
    (
        "inputs.distance.terms.close",
        {"trapmf": [0.0, 0.0, 0.05, 0.12]},
        "fuzzy.inputs.distance.terms.close: same membership function as 'near'",
    ),
    ("inputs.distance.universe", [0.5, 0.0], "fuzzy.inputs.distance.universe: empty or inverted universe"),
    ("inputs.side.universe", [90.0, 90.0], "fuzzy.inputs.side.universe: empty or inverted universe"),
    (
        "inputs.distance.terms.medium",
        {"trimf": [0.3, 0.1, 0.5]},
        "fuzzy.inputs.distance.terms.medium.trimf: parameters must be non-decreasing",
    ),
    (
        "inputs.distance.terms.medium",
        {"trimf": [0.1, 0.2]},
        "fuzzy.inputs.distance.terms.medium.trimf: expected a list of 3",
    ),
    (
        "inputs.distance.terms.medium",
        {"trimf": [0.1, "x", 0.3]},
        "fuzzy.inputs.distance.terms.medium.trimf[1]: expected a finite",
    ),
    (
        "inputs.distance.terms.medium",
        {"gaussmf": [0.1, 0.0]},
        "fuzzy.inputs.distance.terms.medium.gaussmf: sigma must be > 0",
    ),
    (
        "inputs.distance.terms.medium",
        {"sigmf": [0.1, 2.0]},
        "fuzzy.inputs.distance.terms.medium: unknown membership kind 'sigmf'",
    ),
    (
        "inputs.distance.terms.medium",
        {"trimf": [0.6, 0.7, 0.8]},
        "fuzzy.inputs.distance.terms.medium.trimf: peak [0.7, 0.7] outside",
    ),
    (
        "inputs.config.terms",
        {True: {"trimf": [-1, 0, 1]}},
        "fuzzy.inputs.config.terms: names must be non-empty strings, got True",
    ),
    ("inputs.link", _DELETE, "fuzzy.inputs.link: missing"),
    (
        "inputs.speed",
        {"universe": [0, 1], "terms": {}},
        "fuzzy.inputs.speed: unknown key (keys: distance, side, link, config)",
    ),
    ("gian", 0.3, "fuzzy.gian: unknown key"),
    ("gain", -1.0, "fuzzy.gain: must be > 0, got -1"),
    ("output_resolution", 5, "fuzzy.output_resolution: expected an integer >= 11"),
    ("bounds.z_max", 0.1, "fuzzy.bounds.z_max: must be > z_min (0.12), got 0.1"),
    ("enabled", "yes", "fuzzy.enabled: expected true or false"),
]


@pytest.mark.parametrize(("path", "value", "message"), INVALID, ids=[p for p, *_ in INVALID])
def test_invalid_rule_base_rejected(path, value, message):
    with pytest.raises(PlannerError) as err:
        fuzzy_planner_from_config(_set(load("on"), path, value))
    text = str(err.value)
    assert text.startswith(message) and "\n" not in text


def test_off_is_disabled():
    with pytest.raises(PlannerError, match=r"^fuzzy.enabled: false"):
        fuzzy_planner_from_config(load("off"))


def test_every_rule_set_loads_from_omegaconf():
    for path in CONF.glob("*.yaml"):
        if path.stem != "off":
            assert isinstance(fuzzy_planner_from_config(load(path.stem)), FuzzyPlanner)
