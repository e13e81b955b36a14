"""Symbolic forward kinematics and regressors from a DH table (SymPy).

The paper's Section 2.1: link transforms (1), their product (2), the tool
position (3)-(5), and the regressors (9)-(11): per axis, every distinct
product of joint sines and cosines that the position contains is one
regressor, and the constant 1 is appended. Trigonometric symbols are
``c_i = cos(q_i + theta_i)`` and ``s_i = sin(q_i + theta_i)`` with theta_i the
joint's DH offset; lengths that are zero in the table are zero here, the
others are symbols (d_i, a_i, t_x, t_y, t_z for the tool point), so each
regressor's coefficient is a readable expression in the robot's lengths.

The paper's printed equations are transcribed term by term in PAPER_POSITION
and PAPER_REGRESSORS; ``errata()`` lists every difference from the derivation.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import sympy as sp

from calib_lib.robot.robots import Robot, load_robot
from calib_lib.robot.structure import (
    AXES,
    EXACT_BASE,
    QUARTER_TURNS,
    base_entries,
    length_values,
    quarter_turns,
)


def link_transform(c, s, d, a, calpha, salpha) -> sp.Matrix:
    """Eq. (1): Rz(q) Tz(d) Tx(a) Rx(alpha) with c = cos q, s = sin q."""
    return sp.Matrix(
        [
            [c, -calpha * s, salpha * s, a * c],
            [s, calpha * c, -salpha * c, a * s],
            [0, salpha, calpha, d],
            [0, 0, 0, 1],
        ]
    )


@dataclass(frozen=True)
class Derivation:
    """The symbolic kinematics of one robot.

    Attributes:
        robot: the robot model it was derived from.
        q: joint symbols q1..qn (rad).
        c, s: cosine and sine symbols of q_i + theta_i.
        values: value of every length or twist symbol (m, or unitless).
        transforms: link transforms (1), in c, s and the length symbols.
        pose: the base transform, their product (2) and the tool point, a 4x4 matrix.
        position: expanded x, y, z of the tool point (3)-(5), in m.
        regressors: per axis, the regressor monomials, constant 1 last.
        coefficients: per axis, the coefficient of each regressor.
    """

    robot: Robot
    q: tuple
    c: tuple
    s: tuple
    values: dict
    transforms: tuple
    pose: sp.Matrix
    position: tuple
    regressors: dict
    coefficients: dict

    def regressor_names(self) -> list[str]:
        """Column names of Phi: axis and monomial, e.g. ``x:c1*c2``."""
        return [f"{axis}:{m}" for axis in AXES for m in self.regressors[axis]]

    def coefficient_values(self) -> dict[str, list[float]]:
        """Numeric coefficient of every regressor, per axis (m)."""
        return {
            axis: [float(sp.sympify(e).subs(self.values)) for e in self.coefficients[axis]]
            for axis in AXES
        }


def _sort_key(monomial):
    """Regressors by degree, then alphabetically."""
    degree = sum(exp for _, exp in (f.as_base_exp() for f in sp.Mul.make_args(monomial)))
    degree = degree if monomial != 1 else 99
    return (degree, sp.default_sort_key(monomial))


def _collect(expr, gens, expanded: bool = False) -> dict:
    """Monomial -> coefficient of a polynomial in the trigonometric symbols.

    Each term of the expanded sum splits into its factors among ``gens`` (the
    monomial) and the rest (its share of the coefficient); the monomials come
    in the order of their exponent tuples, highest first, as ``Poly.terms``.
    ``expanded``: expr is already a sum of products (``sp.expand``).
    """
    index = {g: k for k, g in enumerate(gens)}
    shares: dict[tuple, list] = {}
    for term in sp.Add.make_args(expr if expanded else sp.expand(expr)):
        powers, rest = [0] * len(gens), []
        for factor in sp.Mul.make_args(term):
            base, exp = factor.as_base_exp()
            if base in index:
                powers[index[base]] += int(exp)
            else:
                rest.append(factor)
        shares.setdefault(tuple(powers), []).append(sp.Mul(*rest))
    terms = {}
    for powers in sorted(shares, reverse=True):
        coeff = sp.Add(*shares[powers])
        if coeff == 0:
            continue
        monomial = sp.Mul(*[g**k for g, k in zip(gens, powers, strict=True)])
        terms[monomial] = sp.factor_terms(coeff)
    return terms


@lru_cache(maxsize=32)
def derive(robot: Robot | str) -> Derivation:
    """Derive FK and regressors of a robot (name, path or Robot)."""
    robot = load_robot(robot)
    n = robot.n_joints
    q = sp.symbols(f"q1:{n + 1}", real=True)
    c = sp.symbols(f"c1:{n + 1}", real=True)
    s = sp.symbols(f"s1:{n + 1}", real=True)
    values = {sp.Symbol(name, real=True): v for name, v in length_values(robot).items()}
    symbol = {str(sym): sym for sym in values}

    def length(name):
        return symbol.get(name, sp.Integer(0))

    transforms = []
    for i in range(n):
        k = quarter_turns(robot.alpha[i])
        ca, sa = (
            QUARTER_TURNS[k]
            if k is not None
            else (length(f"calpha{i + 1}"), length(f"salpha{i + 1}"))
        )
        transforms.append(
            link_transform(c[i], s[i], length(f"d{i + 1}"), length(f"a{i + 1}"), ca, sa)
        )
    tool = [length(f"t_{axis}") for axis in AXES]
    pose = sp.eye(4)
    if robot.has_base:
        for (r, col), value in base_entries(robot).items():
            pose[r, col] = (
                sp.Integer(int(value)) if value in EXACT_BASE else symbol[f"b{r + 1}{col + 1}"]
            )
    for transform in transforms:
        pose = pose * transform
    tool_frame = sp.eye(4)
    tool_frame[:3, 3] = sp.Matrix(tool)
    pose = pose * tool_frame
    position = tuple(sp.expand(pose[i, 3]) for i in range(3))
    gens = (*c, *s)
    regressors, coefficients = {}, {}
    for axis, expr in zip(AXES, position, strict=True):
        terms = _collect(expr, gens, expanded=True)
        constant = terms.pop(sp.Integer(1), sp.Integer(0))
        monomials = sorted(terms, key=_sort_key)
        regressors[axis] = [*monomials, sp.Integer(1)]
        coefficients[axis] = [terms[m] for m in monomials] + [constant]
    return Derivation(
        robot, q, c, s, values, tuple(transforms), pose, position, regressors, coefficients
    )


# --- the paper's printed equations, transcribed term by term ----------------
# Khanesar et al., Section 2.1, for the UR5 of Table 1 (c_i = cos q_i,
# s_i = sin q_i). Kept as printed, typos included; ``errata()`` compares them
# with the derivation of the ``ur5-paper`` model.

PAPER_POSITION = {
    "x": (
        "d4*s1",
        "a2*c1*c2",
        "d6*c5*s1",
        "a3*c1*c2*c3",
        "-a3*c1*s2*s3",
        "d5*c1*c2*c3*s4",
        "d5*c1*c2*s3*c4",
        "d5*c1*s2*c3*c4",
        "-d5*c1*s2*s3*s4",
        "-d6*c1*c2*c3*c4*s5",
        "d6*c1*c2*s3*s4*s5",
        "d6*c1*s2*c3*s4*s5",
        "d6*c1*s2*s3*c4*s5",
    ),
    "y": (
        "a2*s1*c2",
        "-d6*c1*c5",
        "-d4*c1",
        "a3*s1*c2*c3",
        "-a3*s1*s2*s3",
        "d5*s1*c2*c3*s4",
        "d5*s1*c2*s3*c4",
        "d5*s1*s2*c3*c4",
        "-d5*s1*s2*s3*s4",
        "-d6*s1*c2*c3*c4*s5",
        "d6*s1*c2*s3*s4*s5",
        "d6*s1*s2*c3*s4*s5",
        "d6*s1*s2*s3*c4*s5",
    ),
    "z": (
        "d1",
        "a2*s2",
        "a3*c2*s3",
        "a3*s2*c3",
        "-d5*c2*c3*c4",
        "-d5*c2*s3*s4",
        "d5*c2*s3*s4",
        "d5*s2*c3*s4",
        "d5*s2*s3*c4",
        "-d6*c2*c3*s4*s5",
        "-d6*c2*s3*c4*s5",
        "-d6*s2*c3*c4*s5",
        "d6*s2*s3*s4*s5",
    ),
}
PAPER_EQUATION = {"x": "(3)", "y": "(4)", "z": "(5)"}

PAPER_REGRESSORS = {
    "x": (
        "s1*c5",
        "s1",
        "c1*c2*s3*c4",
        "c1*c2*c3*c4*s5",
        "c1*c2*s3*s4*s5",
        "c1*c2*c3*s4",
        "c1*c2*c3",
        "c1*c2",
        "c1*s2*s3*c4*s5",
        "c1*s2*c3*c4",
        "c1*s2*s3*s4",
        "c1*s2*s3",
        "c1*s2*c3*s4*s5",
        "1",
    ),
    "y": (
        "c1*c5",
        "c1",
        "s1*c2*s3*c4",
        "s1*c2*c3*c4*s5",
        "s1*c2*s3*s4*s5",
        "s1*c2*c3*s4",
        "s1*c2*c3",
        "s1*c2",
        "s1*s2*s3*c4*s5",
        "s1*s2*c3*c4",
        "s1*s2*s3*s4",
        "s1*s2*s3",
        "s1*s2*c3*s4*s5",
        "1",
    ),
    "z": (
        "s2*s3*s4*s5",
        "s2*s3*c4",
        "s2*c3*c4*s5",
        "s2*c3*s4",
        "s2*c3",
        "s2",
        "c2*s3*c4*s5",
        "c2*s3*s4*c2*s3",
        "c2*c3*s4*s5",
        "c2*c3*c4",
        "1",
    ),
}
PAPER_REGRESSOR_EQUATION = {"x": "(9)", "y": "(10)", "z": "(11)"}


@dataclass(frozen=True)
class Erratum:
    """One difference between a printed equation and the derivation."""

    equation: str
    printed: str
    derived: str
    note: str


def _sympify(text: str, deriv: Derivation):
    names = {str(sym): sym for sym in (*deriv.c, *deriv.s, *deriv.values)}
    return sp.sympify(text, locals=names)


def _position_errata(axis: str, deriv: Derivation) -> list[Erratum]:
    gens = (*deriv.c, *deriv.s)
    derived = _collect(deriv.position[AXES.index(axis)], gens)
    printed: dict = {}
    for term in PAPER_POSITION[axis]:
        for monomial, coeff in _collect(_sympify(term, deriv), gens).items():
            printed.setdefault(monomial, []).append((coeff, term))
    eq = f"eq. {PAPER_EQUATION[axis]}"
    found = []
    for monomial, entries in printed.items():
        total = sp.expand(sum(c for c, _ in entries))
        truth = derived.get(monomial, sp.Integer(0))
        if sp.expand(total - truth) == 0:
            continue
        text = " ".join(
            ("+ " if not t.startswith("-") else "- ") + t.lstrip("-") for _, t in entries
        )
        if len(entries) > 1 and total == 0:
            note = "a pair of terms with opposite signs cancels; the derivation keeps one"
        elif truth == 0:
            note = "term not in the derivation"
        else:
            note = "wrong coefficient or sign"
        found.append(Erratum(eq, text, f"{truth}*{monomial}", note))
    for monomial in derived.keys() - printed.keys():
        found.append(
            Erratum(
                eq,
                "(absent)",
                f"{derived[monomial]}*{monomial}",
                "term missing from the printed equation",
            )
        )
    return found


def _regressor_errata(axis: str, deriv: Derivation) -> list[Erratum]:
    derived = list(deriv.regressors[axis])
    eq = f"eq. {PAPER_REGRESSOR_EQUATION[axis]}"
    found, covered = [], set()
    printed = [_sympify(text, deriv) for text in PAPER_REGRESSORS[axis]]
    for text, entry in zip(PAPER_REGRESSORS[axis], printed, strict=True):
        if entry in derived:
            if entry in covered:
                found.append(Erratum(eq, text, str(entry), "regressor listed twice"))
            covered.add(entry)
            continue
        pairs = [
            (m1, m2)
            for i, m1 in enumerate(derived)
            for m2 in derived[i:]
            if sp.expand(m1 * m2 - entry) == 0 and 1 not in (m1, m2)
        ]
        if pairs:
            m1, m2 = pairs[0]
            covered.update(pairs[0])
            found.append(Erratum(eq, text, f"{m1}, {m2}", "two regressors run together"))
        else:
            found.append(Erratum(eq, text, "(absent)", "not a regressor of the derivation"))
    for monomial in derived:
        if monomial not in covered:
            found.append(Erratum(eq, "(absent)", str(monomial), "regressor missing"))
    return found


def errata() -> list[Erratum]:
    """Every difference of eq. (3)-(5) and (9)-(11) from the ``ur5-paper`` derivation."""
    deriv = derive("ur5-paper")
    found = []
    for axis in AXES:
        found += _position_errata(axis, deriv)
    for axis in AXES:
        found += _regressor_errata(axis, deriv)
    return found
