"""The implausible values of a fitted model as findings: what, how far, what it means, what to do.

``plausibility.flags`` says per parameter why a value is implausible; a
user needs more: which input is likely wrong and what to change. ``findings``
groups the flags of one fitted model (geometric, hybrid or auto: their
geometric part) into ``Finding``s, in order of what to fix first (``KINDS``):

- ``base``: the tracker over ``plausibility.MAX_BASE_DISTANCE_M`` from the
  robot: the positions' length unit is likely wrong;
- ``units``: several link lengths changed by one common factor: a units
  mix-up (or a robot of another size), which also moves the tool point;
- ``tool_offset``: a tool point coordinate changed beyond
  ``plausibility.MAX_LENGTH_CHANGE_M``: dataset.yaml's ``tool_offset_m`` is
  likely wrong; the fitted tool point (m, the flange frame: dataset.yaml's
  terms) is the value to copy there;
- ``link``: a length or angle of the chain changed beyond its limit: a wrong
  robot model (another arm or variant) or joint zero;
- ``compliance``, ``term``: an error term outside its physical range (a
  negative compliance: it absorbs another error; a joint-periodic sine and
  cosine are one finding);
- ``outliers``: the robust option flagged over ``MAX_OUTLIER_SHARE`` of the
  samples: a model error or bad data, not outliers.

``merge`` joins the findings of several models of one run (the same finding
of the geometric and the hybrid model is one line naming both).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from calib_lib.calibrate import plausibility, terms
from calib_lib.calibrate.measurement import unit

#: a robust fit that flags more than this share of its samples is not seeing outliers
#: (a tracker's dropouts and reflector hits are a few per cent) but a model error
MAX_OUTLIER_SHARE = 0.10
#: lengths scaled by a common factor within this relative spread: a units mix-up
COMMON_SCALE_SPREAD = 0.02
KINDS = ("base", "units", "tool_offset", "link", "compliance", "term", "outliers")
TOOL_NAMES = ("t_x", "t_y", "t_z")


@dataclass(frozen=True)
class Finding:
    """One implausible fitted value (or group of values) and what to do about it.

    ``fitted`` and ``nominal``: the values in ``unit`` (SI: m, rad, ...);
    ``nominal`` empty where there is none (base, error terms, outliers).
    """

    kind: str  # one of KINDS
    models: tuple[str, ...]  # the fitted models that show it
    parameters: tuple[str, ...]
    fitted: tuple[float, ...]
    nominal: tuple[float, ...]
    unit: str
    found: str  # what the fit says, with numbers
    meaning: str  # what it likely means
    action: str  # what to do

    def message(self) -> str:
        """One line: models, what was found, what it means, what to do."""
        return f"{', '.join(self.models)}: {self.found}: {self.meaning}; {self.action}"

    def to_dict(self) -> dict:
        """The fields (JSON types), with ``message``."""
        return {
            "kind": self.kind,
            "models": list(self.models),
            "parameters": list(self.parameters),
            "fitted": list(self.fitted),
            "nominal": list(self.nominal),
            "unit": self.unit,
            "found": self.found,
            "meaning": self.meaning,
            "action": self.action,
            "message": self.message(),
        }


def findings(model, label: str | None = None) -> list[Finding]:
    """The findings of a fitted model (geometric, hybrid, auto), in order of ``KINDS``;
    label: the model's name in them (default its method)."""
    geo = getattr(model, "geometric", model)
    label = label or model.method
    names = list(geo.names)
    nominal = geo.nominal_values()
    nominal[geo.measurement.n_chain :] = np.nan
    flags = plausibility.flags(names, geo.values, nominal, geo.std_errors)
    flagged = {n: (geo.values[k], nominal[k], flags[k]) for k, n in enumerate(names) if flags[k]}
    found = []
    tool = [n for n in TOOL_NAMES if n in flagged]
    if tool:
        found.append(_tool(label, geo))
    _, translation = geo.base_transform()
    if np.linalg.norm(translation) > plausibility.MAX_BASE_DISTANCE_M:
        found.append(_base(label, translation))
    links = {n: v for n, v in flagged.items() if n in names[: geo.measurement.n_chain - 3]}
    scaled = _common_scale(links)
    if scaled:
        found.append(_units(label, scaled, links))
    found += [_link(label, n, *v) for n, v in links.items() if n not in scaled]
    rest = {n: v for n, v in flagged.items() if n not in links and n not in tool}
    found += [_term(label, pair, rest) for pair in _pairs(rest)]
    if geo.robust:
        found += _outliers(label, geo)
    return sorted(found, key=lambda f: KINDS.index(f.kind))


def warning_lines(model, label: str | None = None) -> list[str]:
    """``warning:`` lines of a model's findings, as ``calib fit`` and ``calib compensate``
    print them; none for a nominal or MLS-SVR model, which fit no geometry."""
    if model.method not in ("geometric", "hybrid", "auto"):
        return []
    return [f"warning: {finding.message()}" for finding in findings(model, label)]


def merge(by_model: dict[str, list[Finding]]) -> list[Finding]:
    """The findings of several models, the same kind and parameters once (the first
    model's numbers, every model named), in order of ``KINDS``."""
    merged: dict[tuple, Finding] = {}
    for found in by_model.values():
        for f in found:
            key = (f.kind, f.parameters)
            if key in merged:
                merged[key] = replace(merged[key], models=merged[key].models + f.models)
            else:
                merged[key] = f
    return sorted(merged.values(), key=lambda f: KINDS.index(f.kind))


def _mm(values) -> str:
    return "(" + ", ".join(f"{1e3 * v:.2f}" for v in values) + ") mm"


def _tool(label: str, geo) -> Finding:
    fitted, declared = geo.chain[-3:], np.asarray(geo.robot.tool, dtype=float)
    copy = ", ".join(f"{v:.6f}" for v in fitted)
    return Finding(
        "tool_offset",
        (label,),
        TOOL_NAMES,
        tuple(map(float, fitted)),
        tuple(map(float, declared)),
        "m",
        f"tool offset fitted at {_mm(fitted)}, declared {_mm(declared)} (change "
        f"{_mm(fitted - declared)}, over {plausibility.MAX_LENGTH_CHANGE_M * 1e3:g} mm)",
        "the tool offset in dataset.yaml (tool_offset_m) is likely wrong (the nominal "
        "model's errors include it)",
        f"put tool_offset_m: [{copy}] (the fitted tool point, m, flange frame) in "
        "dataset.yaml, or measure the tool again, and run again",
    )


def _base(label: str, translation) -> Finding:
    distance = float(np.linalg.norm(translation))
    return Finding(
        "base",
        (label,),
        ("base_x", "base_y", "base_z"),
        tuple(map(float, translation)),
        (),
        "m",
        f"the robot base lies {distance:.1f} m from the tracker (over "
        f"{plausibility.MAX_BASE_DISTANCE_M:g} m, beyond any laser tracker's range)",
        "a units mix-up of the measured positions (mm read as m?)",
        "check poses.length_unit in dataset.yaml against the tracker's export",
    )


def _common_scale(links: dict) -> list[str]:
    """The flagged lengths (of nominal over 50 mm) that all scale by one factor, if 2+."""
    lengths = {
        n: value / nom for n, (value, nom, _) in links.items() if unit(n) == "m" and abs(nom) > 0.05
    }
    if len(lengths) < 2:
        return []
    ratios = np.array(list(lengths.values()))
    if np.ptp(ratios) > COMMON_SCALE_SPREAD * abs(ratios.mean()):
        return []
    return list(lengths)


def _units(label: str, scaled: list[str], links: dict) -> Finding:
    fitted = tuple(float(links[n][0]) for n in scaled)
    nominal = tuple(float(links[n][1]) for n in scaled)
    factor = np.mean(np.divide(fitted, nominal))
    return Finding(
        "units",
        (label,),
        tuple(scaled),
        fitted,
        nominal,
        "m",
        f"{', '.join(scaled)} all scaled by {factor:.4f}",
        "a units mix-up (a length unit of the positions, 25.4 for inches) or a robot of "
        "another size than dataset.yaml's robot",
        "check poses.length_unit and robot in dataset.yaml",
    )


def _link(label: str, name: str, value: float, nominal: float, flag: str) -> Finding:
    return Finding(
        "link",
        (label,),
        (name,),
        (float(value),),
        (float(nominal),),
        unit(name),
        f"{name} {flag}",
        "a wrong robot model (another arm or variant than dataset.yaml's robot), a wrong "
        "joint zero or angle unit, or a wrong tool offset absorbed by the chain",
        "check robot and poses.angle_unit in dataset.yaml against the measured arm",
    )


def _pairs(flagged: dict) -> list[tuple[str, ...]]:
    """The flagged error terms, a joint-periodic sine and cosine (``h{j}_{k}s``, ``c``) as one."""
    out = []
    for name in flagged:
        if name.startswith("h") and name.endswith("c") and name[:-1] + "s" in flagged:
            continue
        partner = name[:-1] + "c"
        both = name.startswith("h") and name.endswith("s") and partner in flagged
        out.append((name, partner) if both else (name,))
    return out


def _term(label: str, names: tuple[str, ...], flagged: dict) -> Finding:
    """A compliance or error term (a sine-cosine pair: one amplitude) out of range."""
    values = tuple(float(flagged[n][0]) for n in names)
    shown = ", ".join(f"{n} = {v:.3g}" for n, v in zip(names, values, strict=True))
    compliance = terms.is_compliance(names[0])
    return Finding(
        "compliance" if compliance else "term",
        (label,),
        names,
        values,
        (),
        unit(names[0]),
        f"{shown} {unit(names[0])}: {flagged[names[0]][2]}",
        "the compliance absorbs an error it does not model (a wrong payload, mounting, tool or "
        "robot model)"
        if compliance
        else "the term absorbs an error it does not model, or its input column is wrong",
        "fit without this term, or find the error it absorbs",
    )


def _outliers(label: str, geo) -> list[Finding]:
    total = geo.n_fitted + len(geo.outliers)
    share = len(geo.outliers) / total
    if share <= MAX_OUTLIER_SHARE:
        return []
    return [
        Finding(
            "outliers",
            (label,),
            (),
            (float(share),),
            (),
            "1",
            f"{len(geo.outliers)} of {total} samples ({100 * share:.0f} %) flagged as outliers "
            f"by the robust option (over {100 * MAX_OUTLIER_SHARE:g} %)",
            "not outliers: the model does not fit these data (a wrong tool offset or robot "
            "model) or the data are bad (synchronisation, another tracker set-up)",
            "fix the other warnings first; do not trust the robust fit until it flags a few "
            "per cent",
        )
    ]
