"""The one-screen summary at the top of report.html, computed from a finished run folder.

``summarise`` reads metrics.json (``metrics_file.read``), the saved held-out
predictions ``heldout/<model>.csv`` with their folds, the saved models
``models/<model>.json`` and ``beyond/``, and the run's static samples:

- per model: training statistics (the saved model on the points it was
  fitted to) and held-out statistics with their spread across folds
  (``evaluate.heldout_spread``);
- the recommended model (``evaluate.recommendation``: the lowest held-out
  mean 3D error as reported, a tie to the simpler model);
- warnings: first the implausible fitted values (metrics.json's
  ``plausibility``: a wrong tool offset, robot model, units), then a model
  whose held-out mean 3D error after calibration exceeds the nominal model's
  before (``after_above_before``, also ISO 9283's AP), the MLS-SVR's regressor
  rank below its regressors (or its skip), held-out error above
  ``HELDOUT_RATIO`` times training, poses the run predicts for (compensation
  targets) outside the measured joint ranges.

``html`` lays it out (every user-supplied string escaped, every path relative
to the report's folder) with the interactive 3D view of the error vectors.
Errors in um.
"""

from __future__ import annotations

import html as markup
import json
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from calib_lib.calibrate import models
from calib_lib.calibrate.export_notes import holdout_note
from calib_lib.calibrate.models.specs import LABELS
from calib_lib.evaluate import coverage, heldout_spread, metrics, recommendation, validation
from calib_lib.io import StaticSamples
from calib_lib.plots.error_vectors_3d import error_vectors
from calib_lib.workbook import metrics_file
from calib_lib.workbook.folder import RunFolder

HELDOUT_RATIO = 3.0  # a held-out mean 3D error above this times training is a warning


@dataclass(frozen=True)
class ModelRow:
    """One model of the summary table (um); training is None without a saved model."""

    label: str
    heldout: dict  # metrics.error_stats of the held-out samples and heldout_spread.spread
    training: dict | None  # metrics.error_stats, or None
    model_file: str  # relative path, or ""


@dataclass(frozen=True)
class Summary:
    """What the summary says about one run."""

    dataset: str
    data: str  # simulated | measured
    robot: str
    citation: str
    protocol: str
    protocol_text: str  # what the protocol holds out (``validation.describe``)
    n_samples: int
    rows: list[ModelRow]
    recommended: str
    exports: list[str]  # relative paths of the exported files
    warnings: list[str] = field(default_factory=list)
    heldout_predictions: dict = field(default_factory=dict)  # label -> (N, 3) m
    measured: np.ndarray | None = None  # (N, 3) m


def _labels(folder: RunFolder) -> list[str]:
    """Models with held-out predictions, in the comparison's order."""
    found = [p.stem for p in sorted(folder.heldout("x").parent.glob("*.csv"))]
    order = {label: i for i, label in enumerate(LABELS)}
    return sorted(found, key=lambda label: (order.get(label, len(order)), label))


def _folds(folder: RunFolder, label: str) -> list[np.ndarray]:
    return [
        np.asarray(f, dtype=int)
        for f in json.loads(folder.heldout(f"{label}.folds.json").read_text())
    ]


def summarise(folder: RunFolder, samples: StaticSamples, robot, fitting_rows) -> Summary:
    """The summary of a finished run folder; samples: its static samples, robot: theirs."""
    content = metrics_file.read(folder.metrics)
    train = samples.subset(np.asarray(fitting_rows))
    rows, predictions = [], {}
    for label in _labels(folder):
        predicted = pd.read_csv(folder.heldout(label)).to_numpy(dtype=float)
        predictions[label] = predicted
        tested = np.isfinite(predicted).all(axis=1)
        heldout = metrics.error_stats(predicted[tested], samples.xyz[tested])
        heldout |= heldout_spread.spread(predicted, samples.xyz, _folds(folder, label))
        path = folder.model(label)
        training = None
        if path.is_file():
            training = metrics.error_stats(
                models.predict_samples(models.load(path), train), train.xyz
            )
        rows.append(ModelRow(label, heldout, training, folder.relative(path) if training else ""))
    recommended = recommendation.recommended({row.label: row.heldout for row in rows})
    exports = [
        folder.relative(p) for p in sorted(folder.beyond("exports").glob("*")) if p.is_file()
    ]
    return Summary(
        dataset=str(content.get("dataset", "")),
        data=str(content.get("data", "")),
        robot=str(content.get("robot", "")),
        citation=str(content.get("citation") or ""),
        protocol=str(content.get("holdout_protocol", "")),
        protocol_text=validation.describe(
            str(content.get("holdout_protocol", "")), content.get("holdout_folds")
        ),
        n_samples=len(samples),
        rows=rows,
        recommended=recommended,
        exports=exports,
        warnings=warnings(folder, content, rows, train, robot),
        heldout_predictions=predictions,
        measured=samples.xyz,
    )


def warnings(folder: RunFolder, content: dict, rows: list[ModelRow], train, robot) -> list[str]:
    """The summary's warnings, as plain text: ``first_warnings``, then the rest."""
    found = first_warnings(content)
    skipped = (content.get("hyperparameters") or {}).get("skipped")
    if skipped:
        found.append(str(skipped))
    else:
        rank, count = coverage.regressor_rank(robot, train.q)
        if rank < count:
            found.append(
                f"MLS-SVR: its regressors have rank {rank} of {count} on these poses "
                f"(distinct regressor functions, unit-scaled, tolerance {coverage.RANK_TOL:g}); "
                "its coefficients along the other directions come from the regularisation, "
                "not from the measurements."
            )
    for row in rows:
        if row.training and row.heldout["mean3d_um"] > HELDOUT_RATIO * row.training["mean3d_um"]:
            found.append(
                f"{row.label}: held-out mean 3D error {row.heldout['mean3d_um']:.1f} um is "
                f"{row.heldout['mean3d_um'] / row.training['mean3d_um']:.1f} times its training "
                f"error {row.training['mean3d_um']:.1f} um: it fits the measured points far "
                "better than it predicts new ones."
            )
    targets = folder.beyond("tables", "compensated_joints.csv")
    if targets.is_file():
        q = pd.read_csv(targets).to_numpy(dtype=float)
        outside = coverage.outside_measured(train.q, q)
        if outside.any():
            found.append(
                f"{int(outside.sum())} of {len(q)} compensation targets "
                f"({folder.relative(targets)}) have a joint angle outside the measured range: "
                "the models extrapolate there."
            )
    return found


def first_warnings(content: dict) -> list[str]:
    """The warnings that matter most, of a metrics.json: its plausibility findings' messages,
    then ``after_above_before`` (``calib run`` prints them on stderr)."""
    found = [str(finding["message"]) for finding in content.get("plausibility") or []]
    return found + after_above_before(content)


def after_above_before(content: dict) -> list[str]:
    """The models of a metrics.json whose held-out mean 3D error (um) exceeds the nominal
    model's, and an ISO 9283 test whose mean AP_p over the poses (mm) after calibration
    exceeds the one before."""
    found = []
    errors = metrics_file.compared(content)
    if "nominal" in errors:
        before = errors["nominal"]["mean3d_um"]
        for label, stats in errors.items():
            if label != "nominal" and stats["mean3d_um"] > before:
                found.append(
                    f"{label}: held-out mean 3D error after calibration "
                    f"{stats['mean3d_um']:.1f} um, above the nominal model's {before:.1f} um "
                    "before: the calibration makes the predictions worse (a wrong tool offset or "
                    "robot model, too few or badly spread poses, or another tracker set-up)."
                )
    rows = pd.DataFrame(content.get("iso9283") or [], columns=["stage", "pose", "AP_p"])
    ap = rows.groupby("stage")["AP_p"]
    if {"before", "after"} <= set(rows["stage"]) and ap.mean()["after"] > ap.mean()["before"]:
        found.append(
            f"ISO 9283: mean AP_p after calibration {ap.mean()['after']:.4f} mm, above "
            f"{ap.mean()['before']:.4f} mm before: was the tracker moved after the calibration "
            "(calib register fits the model to a new set-up)?"
        )
    return found


def _within_error(summary: Summary, best: ModelRow) -> list[str]:
    """Other models whose held-out mean 3D error is within best's fold standard error."""
    se = best.heldout["fold_se_um"]
    if se is None:
        return []
    limit = best.heldout["mean3d_um"] + se
    return [r.label for r in summary.rows if r is not best and r.heldout["mean3d_um"] <= limit]


def _number(value) -> str:
    return "–" if value is None else f"{value:.1f}"


def _link(path: str) -> str:
    escaped = markup.escape(path, quote=True)
    return f'<a href="{escaped}"><code>{escaped}</code></a>'


def _table(summary: Summary) -> str:
    head = (
        "<tr><th rowspan=2>model</th><th colspan=3>training (saved model, fitted points)</th>"
        "<th colspan=4>held-out</th></tr><tr><th>MAE</th><th>mean 3D</th><th>max</th>"
        "<th>MAE</th><th>mean 3D</th><th>&plusmn; fold sd / se</th><th>max</th></tr>"
    )
    body = []
    for row in summary.rows:
        t, h = row.training, row.heldout
        spread = (
            "one fold"
            if h["fold_sd_um"] is None
            else f"{h['fold_sd_um']:.1f} / {h['fold_se_um']:.1f} ({h['folds']} folds)"
        )
        css = ' class="recommended"' if row.label == summary.recommended else ""
        body.append(
            f"<tr{css}><td class=text>{markup.escape(row.label)}</td>"
            f"<td>{_number(t and t['mae_um']['mean'])}</td><td>{_number(t and t['mean3d_um'])}</td>"
            f"<td>{_number(t and t['max_um'])}</td><td>{h['mae_um']['mean']:.1f}</td>"
            f"<td>{h['mean3d_um']:.1f}</td><td>{spread}</td><td>{h['max_um']:.1f}</td></tr>"
        )
    return f"<table class=summary-table><thead>{head}</thead><tbody>{''.join(body)}</tbody></table>"


STYLE = """
#summary { font-family: system-ui, sans-serif; max-width: 70em; margin: 1em auto; padding: 0 1em; }
#summary table { border-collapse: collapse; margin: 0.5em 0; }
#summary th, #summary td { border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: right; }
#summary td.text { text-align: left; }
#summary tr.recommended td { background: #e6f4ea; font-weight: bold; }
#summary .warnings li { color: #8a4b00; }
#summary .data { font-size: 1.1em; }
.math-display { overflow-x: auto; margin: 0.5em 0; }
"""


def html(summary: Summary, dataset_folder: str) -> str:
    """The summary as an HTML section (its 3D view's plotly library inlined once).

    dataset_folder: the dataset's folder relative to the report's folder.
    """
    e = markup.escape
    kind = "SIMULATED data (not a measurement)" if summary.data == "simulated" else "MEASURED data"
    recommended = next(r for r in summary.rows if r.label == summary.recommended)
    saved = (
        f"saved as {_link(recommended.model_file)} (for <code>calib predict</code>)"
        if recommended.model_file
        else "not saved as a model file"
    )
    exports = ", ".join(_link(p) for p in summary.exports) or "none"
    held = {row.label: row.heldout for row in summary.rows}
    exports += f": {e(holdout_note('geometric', held, summary.recommended))}"
    close = _within_error(summary, recommended)
    if close:
        saved += (
            f". {e(', '.join(close))} within one fold standard error of it: the choice "
            "between them is not settled by these data"
        )
    warnings = "".join(f"<li>{e(w)}</li>" for w in summary.warnings) or "<li>none</li>"
    figure = error_vectors(
        summary.measured,
        {
            label: summary.heldout_predictions[label]
            for label in dict.fromkeys(["nominal", summary.recommended])
            if label in summary.heldout_predictions
        },
        f"{summary.dataset}: nominal and {summary.recommended}",
    )
    source = f" Source: {e(summary.citation)}" if summary.citation else ""
    view = figure.to_html(full_html=False, include_plotlyjs=True, default_width="100%")
    return f"""<style>{STYLE}</style>
<section id="summary">
<h1>FK calibration report: {e(summary.dataset)}</h1>
<p class="data"><strong>Data: {kind}</strong>, dataset <code>{e(summary.dataset)}</code>
(folder {_link(dataset_folder)}), robot <code>{e(summary.robot)}</code>,
{summary.n_samples} static samples.{source}</p>
<h2>Every model, training and held out (um)</h2>
<p>Held-out protocol <code>{e(summary.protocol)}</code>: {e(summary.protocol_text)}.
The spread is the standard deviation of the per-fold mean 3D errors and its
standard error (sd / sqrt(folds)). MAE: mean of the x, y, z mean absolute errors.</p>
{_table(summary)}
<p><strong>Recommended: {e(summary.recommended)}</strong> (lowest held-out mean 3D error,
{recommended.heldout["mean3d_um"]:.1f} um), {saved}. Exported:
{exports}.</p>
<h2>Warnings</h2>
<ul class="warnings">{warnings}</ul>
<h2>Measured poses and their held-out errors</h2>
{view}
</section>
"""
