"""Schema and validation of the fuzzy planner's rule base (paper section IV.A, Figs. 5-8).

The paper prints the shape of its membership functions only as figures (Fig. 5 distance, Fig. 6
above/below, Fig. 7 configuration, Fig. 8 output VN...VP) and no rule table. The rule base is therefore
data, read from the Hydra group ``conf/fuzzy/``: plain dicts, validated here so that a typo in a rule or
a malformed membership function fails at load time with one line that names the key, e.g.
``fuzzy.rules[3].if.side: unknown term 'abov' (terms: above, below)``.

Schema (all keys required)::

    inputs:                      # exactly the planner's four inputs, see INPUT_NAMES
      distance: {universe: [lo, hi], terms: {near: {trapmf: [a, b, c, d]}, ...}}
      ...
    output: {universe: [lo, hi], terms: {VN: {trimf: [a, b, c]}, ...}}
    rules:
      - {if: {distance: near, side: above, config: lowers}, then: VN}

Membership kinds follow scikit-fuzzy: ``trimf [a, b, c]`` (a <= b <= c, a < c), ``trapmf [a, b, c, d]``
(a <= b <= c <= d, a < d), ``gaussmf [mean, sigma]`` (sigma > 0).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from vsrun.errors import PlannerError

__all__ = [
    "INPUT_NAMES",
    "MembershipFunction",
    "FuzzyVariable",
    "Rule",
    "RuleBase",
    "parse_rule_base",
    "check_keys",
    "number",
    "positive",
]

# The four inputs of section IV.A, in the order the planner computes them (see fuzzy.FuzzyPlanner.inputs).
INPUT_NAMES: tuple[str, ...] = ("distance", "side", "link", "config")

MfKind = Literal["trimf", "trapmf", "gaussmf"]
_ARITY: dict[str, int] = {"trimf": 3, "trapmf": 4, "gaussmf": 2}


@dataclass(frozen=True, slots=True)
class MembershipFunction:
    """One term's membership function, with scikit-fuzzy's parameter conventions."""

    kind: MfKind
    params: tuple[float, ...]

    @property
    def trapezoid(self) -> tuple[float, float, float, float]:
        """(a, b, c, d) of a trimf/trapmf (a trimf is a trapezoid with b == c)."""
        p = self.params
        return (p[0], p[1], p[1], p[2]) if self.kind == "trimf" else (p[0], p[1], p[2], p[3])

    @property
    def core(self) -> tuple[float, float]:
        """Interval where the membership is 1."""
        if self.kind == "gaussmf":
            return (self.params[0], self.params[0])
        _, b, c, _ = self.trapezoid
        return (b, c)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Membership of ``x`` (same values as ``skfuzzy.trimf/trapmf/gaussmf``)."""
        x = np.asarray(x, dtype=float)
        if self.kind == "gaussmf":
            mean, sigma = self.params
            return np.exp(-0.5 * ((x - mean) / sigma) ** 2)
        a, b, c, d = self.trapezoid
        # A vertical side (a == b or c == d) is a shoulder: membership 1 from that point on, as in skfuzzy.
        left = np.where(x >= a, 1.0, 0.0) if b == a else (x - a) / (b - a)
        right = np.where(x <= d, 1.0, 0.0) if d == c else (d - x) / (d - c)
        return np.clip(np.minimum(left, right), 0.0, 1.0)


@dataclass(frozen=True, slots=True)
class FuzzyVariable:
    name: str
    universe: tuple[float, float]
    terms: dict[str, MembershipFunction]  # insertion order is the order of the config


@dataclass(frozen=True, slots=True)
class Rule:
    """IF all antecedents (variable is term) THEN output is consequent (Mamdani, AND = min)."""

    antecedents: tuple[tuple[str, str], ...]
    consequent: str


@dataclass(frozen=True, slots=True)
class RuleBase:
    inputs: tuple[FuzzyVariable, ...]  # in INPUT_NAMES order
    output: FuzzyVariable
    rules: tuple[Rule, ...]

    def input(self, name: str) -> FuzzyVariable:
        return self.inputs[INPUT_NAMES.index(name)]


def _fail(key: str, message: str) -> PlannerError:
    return PlannerError(f"{key}: {message}")


def check_keys(node: Any, key: str, required: Sequence[str], optional: Sequence[str] = ()) -> Mapping:
    """``node`` must be a mapping with all ``required`` keys and nothing outside required + optional."""
    if not isinstance(node, Mapping):
        raise _fail(key, f"expected a mapping, got {type(node).__name__}")
    allowed = (*required, *optional)
    for k in node:
        if k not in allowed:
            raise _fail(f"{key}.{k}", f"unknown key (keys: {', '.join(allowed)})")
    for k in required:
        if k not in node:
            raise _fail(f"{key}.{k}", "missing")
    return node


def number(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _fail(key, f"expected a finite number, got {value!r}")
    return float(value)


def positive(value: Any, key: str) -> float:
    x = number(value, key)
    if x <= 0.0:
        raise _fail(key, f"must be > 0, got {x:g}")
    return x


def _numbers(value: Any, key: str, n: int) -> tuple[float, ...]:
    if isinstance(value, str | bytes) or not isinstance(value, Sequence) or len(value) != n:
        raise _fail(key, f"expected a list of {n} numbers, got {value!r}")
    return tuple(number(v, f"{key}[{i}]") for i, v in enumerate(value))


def _name(value: Any, key: str) -> str:
    if not isinstance(value, str) or not value.strip():
        # YAML 1.1 (and OmegaConf) read unquoted on/off/yes/no as booleans and null as None.
        raise _fail(key, f"names must be non-empty strings, got {value!r} (quote on/off/yes/no/null)")
    return value


def _membership(spec: Any, key: str, universe: tuple[float, float]) -> MembershipFunction:
    if not isinstance(spec, Mapping) or len(spec) != 1:
        raise _fail(key, f"expected one of {{trimf|trapmf|gaussmf: [params]}}, got {spec!r}")
    ((kind, raw),) = spec.items()
    if kind not in _ARITY:
        raise _fail(key, f"unknown membership kind {kind!r} (kinds: {', '.join(_ARITY)})")
    params = _numbers(raw, f"{key}.{kind}", _ARITY[kind])
    if kind == "gaussmf":
        if params[1] <= 0.0:
            raise _fail(f"{key}.{kind}", f"sigma must be > 0, got {params[1]:g}")
    else:
        if any(p > q for p, q in zip(params, params[1:], strict=False)) or params[0] == params[-1]:
            raise _fail(
                f"{key}.{kind}", f"parameters must be non-decreasing with a < last, got {list(params)}"
            )
    mf = MembershipFunction(kind, params)
    lo, hi = mf.core
    if hi < universe[0] or lo > universe[1]:
        raise _fail(f"{key}.{kind}", f"peak [{lo:g}, {hi:g}] outside the universe {list(universe)}")
    return mf


def _variable(node: Any, key: str, name: str) -> FuzzyVariable:
    check_keys(node, key, ("universe", "terms"))
    universe = _numbers(node["universe"], f"{key}.universe", 2)
    if not universe[0] < universe[1]:
        raise _fail(f"{key}.universe", f"empty or inverted universe {list(universe)}")
    terms_node = node["terms"]
    if not isinstance(terms_node, Mapping) or not terms_node:
        raise _fail(f"{key}.terms", "expected a non-empty mapping of term name -> membership function")
    terms: dict[str, MembershipFunction] = {}
    folded: dict[str, str] = {}
    for raw_name, spec in terms_node.items():
        term = _name(raw_name, f"{key}.terms")
        tkey = f"{key}.terms.{term}"
        # Names differing only in case would make rules ambiguous to a reader.
        if term.casefold() in folded:
            raise _fail(tkey, f"duplicate term name (already defined as '{folded[term.casefold()]}')")
        folded[term.casefold()] = term
        mf = _membership(spec, tkey, universe)
        for other, other_mf in terms.items():
            if other_mf == mf:
                raise _fail(tkey, f"same membership function as '{other}' (terms must not overlap fully)")
        terms[term] = mf
    return FuzzyVariable(name, universe, terms)


def _rules(
    node: Any, key: str, inputs: Mapping[str, FuzzyVariable], output: FuzzyVariable
) -> tuple[Rule, ...]:
    if isinstance(node, str | bytes) or not isinstance(node, Sequence) or not node:
        raise _fail(key, "expected a non-empty list of {if: {variable: term, ...}, then: term}")
    rules: list[Rule] = []
    seen: dict[frozenset, int] = {}
    for i, raw in enumerate(node):
        rkey = f"{key}[{i}]"
        check_keys(raw, rkey, ("if", "then"))
        cond = raw["if"]
        if not isinstance(cond, Mapping) or not cond:
            raise _fail(f"{rkey}.if", "expected a non-empty mapping of input variable -> term")
        antecedents = []
        for var, term in cond.items():
            if var not in inputs:
                raise _fail(f"{rkey}.if.{var}", f"unknown input variable (inputs: {', '.join(inputs)})")
            terms = inputs[var].terms
            if term not in terms:
                raise _fail(f"{rkey}.if.{var}", f"unknown term {term!r} (terms: {', '.join(terms)})")
            antecedents.append((var, term))
        then = raw["then"]
        if then not in output.terms:
            raise _fail(f"{rkey}.then", f"unknown output term {then!r} (terms: {', '.join(output.terms)})")
        signature = frozenset(antecedents)
        if signature in seen:
            raise _fail(rkey, f"same conditions as rules[{seen[signature]}]")
        seen[signature] = i
        rules.append(Rule(tuple(antecedents), then))
    return tuple(rules)


def parse_rule_base(cfg: Mapping, key: str = "fuzzy") -> RuleBase:
    """Validate the ``inputs``, ``output`` and ``rules`` keys of ``cfg`` (other keys are the caller's)."""
    inputs_node = cfg["inputs"]
    check_keys(inputs_node, f"{key}.inputs", INPUT_NAMES)
    inputs = {name: _variable(inputs_node[name], f"{key}.inputs.{name}", name) for name in INPUT_NAMES}
    output = _variable(cfg["output"], f"{key}.output", "output")
    rules = _rules(cfg["rules"], f"{key}.rules", inputs, output)
    return RuleBase(tuple(inputs.values()), output, rules)
