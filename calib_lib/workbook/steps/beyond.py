"""Step 04: the models beyond the paper, their identifiability, held-out comparison,
exports, compensation and the simulated pose-count study (``steps.studies``)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from calib_lib import io, parallel, progress
from calib_lib.calibrate import export_notes, exports, identifiability, models, planning
from calib_lib.calibrate import plausibility_findings as plausible
from calib_lib.calibrate.models import specs
from calib_lib.evaluate import ablation as term_ablation
from calib_lib.evaluate import full_pose, model_comparison, noise_floor, recommendation, validation
from calib_lib.files import write_text
from calib_lib.io.truth import read_truth
from calib_lib.plots import identifiability as identifiability_plots
from calib_lib.robot import chain_ik, gravity
from calib_lib.workbook import metrics_file
from calib_lib.workbook.folder import RunFolder, save_csv, save_figure
from calib_lib.workbook.settings import RunSettings
from calib_lib.workbook.steps import inputs, studies
from calib_lib.workbook.steps.fit import paper_models

GEOMETRIC_LABELS = ("geometric", "geometric+compliance", "geometric+robust", "hybrid", "auto")
# comparison label -> the ablation row of the same fits on the same folds (GeometricModel.fit
# with the same options: geometric + compliance is the geometric+compliance label)
ABLATION_ROWS = {
    "auto": "auto",
    "geometric": "geometric",
    "geometric+compliance": "geometric + compliance",
}


@dataclass(frozen=True)
class Identifiability:
    """The identifiability of this dataset's poses beside planned programs."""

    programs: pd.DataFrame  # rank, condition, O1-O4 per program
    fixed: pd.DataFrame  # parameters fixed at nominal, with the reason
    analysis: object  # identifiability analysis of the identifiable part
    directions: list  # unidentifiable directions of all parameters
    figures: dict
    full_pose: full_pose.FullPoseGain | None = None  # with a 6-DoF probe's orientation
    program_files: tuple[str, ...] = ()  # the planned program's files in beyond/planning/


@dataclass(frozen=True)
class Beyond:
    """What notebook 04 shows. Statistics in um."""

    dataset: io.Dataset
    protocol: str
    truth: str  # the truth file beside the dataset, or "" for measured data
    n_train: int
    n_groups: int
    geometric: object
    auto: object  # the AutoModel: its terms and the evidence of each choice
    ablation: pd.DataFrame | None  # held-out error of each term family added and removed
    kernel_note: str  # the hybrid's search extended past its grid or approximated, or ""
    compliance: dict  # name -> value (rad/(N m)) of the compliance option: c2, c3 of a UR
    robust_outliers: int
    exports: dict
    parameters: pd.DataFrame
    identifiability: Identifiability
    comparison: dict
    models_table: pd.DataFrame
    compensation: pd.DataFrame | None  # simulated: errors reached (um) per model
    compensation_note: str
    pose_counts: pd.DataFrame | None  # None: not run, or not of this data (studies)
    figures: dict
    skipped: str  # why MLS-SVR is not in the comparison, or ""
    flags: list = field(default_factory=list)  # plausibility_findings.Finding, merged
    export_notes: tuple[str, ...] = ()  # what the exports hold, lose and flag (exports)
    pose_study: tuple[str, str] = ("", "")  # the pose-count study's robot and scenario

    def pose_count_text(self) -> str:
        """The pose-count study's heading and description (Markdown)."""
        return studies.pose_count_text(*self.pose_study)

    def noise_floor_text(self) -> str:
        """What the noise floor is, in Markdown, for simulated data (a truth file); else ""."""
        if "noise_floor" not in self.comparison:
            return ""
        return (
            "The noise floor (simulated data) is the true model's error on the same held-out "
            f"measurements ({self.truth}: true parameters and tracker transform): no model can "
            "beat it on average."
        )

    def best_model(self) -> str:
        """The recommended model of the comparison (``evaluate.recommendation``)."""
        return recommendation.recommended(
            {k: v["holdout"] for k, v in self.comparison.items() if k != "noise_floor"}
        )

    def floor_ratio(self) -> float | None:
        """Geometric held-out MAE over the noise floor's (simulated data), else None."""
        if "noise_floor" not in self.comparison:
            return None
        mae = {k: self.comparison[k]["holdout"]["mae_um"]["mean"] for k in self.comparison}
        return mae["geometric"] / mae["noise_floor"]

    def fit_summary(self, relative) -> str:
        """The geometric fit, its options and exports in lines; ``relative`` names a path."""
        geometric = self.geometric
        compliance = ", ".join(f"{name} = {value:.3g}" for name, value in self.compliance.items())
        lines = [
            f"{int(geometric.free.sum())} of {len(geometric.free)} parameters identified; "
            f"residual sigma {geometric.sigma_m * 1e6:.1f} um per axis",
            f"compliance option: {compliance or 'no joint under gravity'} rad/(N m)",
            f"  gravity model: {gravity.model_description(geometric.robot)}",
            *(f"warning: {finding.message()}" for finding in self.flags),
            f"robust option (soft-L1): {self.robust_outliers} samples flagged as outliers",
            "exports: " + ", ".join(relative(p) for p in self.exports.values()),
            *self.export_notes,
        ]
        return "\n".join(lines)

    def comparison_summary(self) -> str:
        """The protocol, the noise-floor ratio, what was skipped or extended, the recommended
        model."""
        ratio = self.floor_ratio()
        best = self.best_model()
        lines = [
            f"held-out protocol {self.protocol}: {validation.describe(self.protocol)}",
            f"geometric held-out MAE / noise floor MAE = {ratio:.3f}" if ratio is not None else "",
            self.skipped,
            self.kernel_note,
            f"recommended model: {best}, held-out mean 3D error "
            f"{self.comparison[best]['holdout']['mean3d_um']:.1f} um (the lowest; ties to the "
            "simpler model)",
        ]
        return "\n".join(line for line in lines if line)

    def auto_summary(self) -> str:
        """The terms the auto method chose, and whether the ablation ran."""
        terms = self.auto.terms
        lines = [f"auto chose: {terms.label()}"]
        if terms.harmonics:
            pairs = ", ".join(f"{j}/{k}" for j, k in terms.harmonics)
            lines.append(f"joint-periodic (joint, order): {pairs}")
        if self.ablation is None:
            lines.append("ablation skipped (ablation = False)")
        return "\n".join(lines)


def implausible(fitted: dict) -> list:
    """The fitted models' plausibility findings, merged (``plausibility_findings.merge``)."""
    return plausible.merge({label: plausible.findings(fitted[label], label) for label in fitted})


def fit_geometric_models(train, robot, seed: int) -> dict:
    """{label: model} of the comparison's geometric labels, and the robust option."""
    fitted = {}
    for label in progress.each(GEOMETRIC_LABELS, "geometric models fitted"):
        method, options = specs.label_options(label, seed)
        fitted[label] = models.fit(method, train, robot, **options)
    return fitted


def identifiability_study(robot, train, folder: RunFolder, settings: RunSettings):
    """This dataset's poses against random and planned tool-down and general programs."""
    n_plan = int(np.clip(len(np.unique(train.group)), 30, 60))  # poses of the programs
    tool_down = planning.candidate_poses(robot, settings.candidates, settings.seed, "tool-down")
    general = planning.candidate_poses(robot, settings.candidates, settings.seed, "general")
    plan_general = planning.plan(robot, general, n_plan)
    programs = {
        "this dataset": train.q,
        f"random tool-down ({n_plan})": tool_down[:n_plan],
        f"planned tool-down ({n_plan})": planning.plan(robot, tool_down, n_plan).q,
        f"random general ({n_plan})": general[:n_plan],
        f"planned general ({n_plan})": plan_general.q,
    }
    table = planning.program_table(robot, programs)
    save_csv(table, folder.beyond("tables", "identifiability.csv"))
    write_text(folder.beyond("planning", "program.csv"), planning.joint_csv(plan_general.q))
    program_files = ("program.csv",)
    if chain_ik.is_ur_type(robot):  # URScript: a UR controller's program
        script = planning.urscript(robot, plan_general.q)
        write_text(folder.beyond("planning", "program.script"), script)
        program_files += ("program.script",)
    selection, analysis, analysis_all = planning.assess(robot, train.q)
    curves = {name: planning.assess(robot, q)[2].singular_values for name, q in programs.items()}
    figure = identifiability_plots.singular_values(curves, identifiability.DEFAULT_TOL)
    save_figure(figure, folder.beyond("figures", "identifiability_singular_values.png"))
    fixed = pd.DataFrame({"fixed because": selection.reasons})
    figures = {"singular_values": figure}
    gain = None
    if train.channels.orientation is not None:
        gain = full_pose.gain(train, robot)
        save_csv(gain.table, folder.beyond("tables", "full_pose_standard_errors.csv"))
    directions = analysis_all.directions[:8]
    result = Identifiability(table, fixed, analysis, directions, figures, gain, program_files)
    return result, selection


def _full_pose_ranks(gain) -> dict:
    """The identifiable ranks of this dataset with and without its probe orientation."""
    if gain is None:
        return {}
    return {
        "rank_positions": gain.rank_positions,
        "parameters_positions": gain.n_positions,
        "rank_full_pose": gain.rank_full_pose,
        "parameters_full_pose": gain.n_full_pose,
    }


def beyond(data: io.Dataset, folder: RunFolder, settings: RunSettings) -> Beyond:
    """Everything of notebook 04; writes models/, beyond/ and its metrics.json sections.

    Its held-out folds (ablation, hybrid) share one pool of worker processes."""
    with parallel.shared_pool():
        return _beyond(data, folder, settings)


def _beyond(data: io.Dataset, folder: RunFolder, settings: RunSettings) -> Beyond:
    static, samples = inputs.static_samples(data, folder, settings)
    robot = static.robot
    rows = inputs.fitting_rows(samples)
    train = samples.subset(rows)
    truth = read_truth(data.folder)
    true_model = noise_floor.from_truth(truth) if truth else None
    protocol = inputs.protocol_of(data, samples, settings)
    fitted = {"nominal": paper_models(data, folder, settings)["nominal"]}
    fitted |= fit_geometric_models(train, robot, settings.seed)
    geometric = fitted["geometric"]
    for name in ("geometric", "geometric+compliance", "hybrid", "auto"):
        models.save(fitted[name], folder.model(name))
    parameters = geometric.parameters()
    save_csv(parameters, folder.beyond("tables", "geometric_parameters.csv"))
    figures = {"standard_errors": identifiability_plots.standard_errors(parameters)}
    save_figure(
        figures["standard_errors"], folder.beyond("figures", "identifiability_standard_errors.png")
    )
    ident, selection = identifiability_study(robot, train, folder, settings)
    folds = validation.folds_for(samples, protocol, k=settings.cv, seed=settings.seed)
    skipped = inputs.mlssvr_skip_reason(robot, train)
    labels = [label for label in specs.LABELS if not (skipped and label == "mlssvr")]
    ablation = None
    if settings.ablation:  # three of its rows are the comparison's held-out fits
        ablation, predicted = term_ablation.ablation(samples, robot, folds, settings.seed)
        save_csv(ablation, folder.beyond("tables", "ablation.csv"))
        for label, row in ABLATION_ROWS.items():
            key = inputs.heldout_key(label, samples, robot, folds, settings)
            inputs.save_heldout(label, predicted[row], folds, folder, key)
    with threadpool_limits(1, user_api="blas"):  # many small fits: threads only compete
        heldout = {
            label: inputs.heldout_predictions(label, samples, robot, folds, folder, settings)
            for label in labels
        }
    comparison = model_comparison.compare(
        samples,
        robot,
        folds,
        labels,
        settings.cv,
        settings.seed,
        fitting_rows=rows,
        true_model=true_model,
        fitted={k: v for k, v in fitted.items() if k != "mlssvr"},
        heldout=heldout,
    )
    models_table = model_comparison.table(comparison)
    save_csv(models_table, folder.beyond("tables", "models.csv"))
    selection_steps = pd.DataFrame(fitted["auto"].selection.steps)
    save_csv(selection_steps, folder.beyond("tables", "auto_selection.csv"), index=False)
    holdout = {k: v["holdout"] for k, v in comparison.items() if k != "noise_floor"}
    best = recommendation.recommended(holdout)
    extra_terms = export_notes.beyond_chain(fitted[best]) if best in studies.COMPENSABLE[1:] else []
    notes = export_notes.export_notes(geometric, "geometric", holdout, best, extra_terms)
    export_files = exports.write_all(geometric, folder.beyond("exports"), notes)
    comp_table = comp_figure = comp_summary = None
    if true_model is None:
        comp_note = studies.measured_compensation(robot, fitted, holdout, folder, settings, train.q)
    else:
        comp_table, comp_note, comp_figure, comp_summary = studies.compensation_study(
            robot, fitted, true_model, folder, settings, train.q
        )
        figures["compensation"] = comp_figure
    pose_robot, counts = studies.pose_count_robot(data, settings), None
    if pose_robot:
        counts = studies.pose_count_study(settings, folder, figures)
    extra = {
        "geometric_compliance_holdout": comparison["geometric+compliance"]["holdout"],
        "identifiability": {
            "rank": ident.analysis.rank,
            "condition": ident.analysis.condition,
            "observability": ident.analysis.indices,
            "fixed": selection.fixed_names,
        }
        | _full_pose_ranks(ident.full_pose),
        "compensation": comp_summary,
        "auto": {
            "terms": fitted["auto"].terms.to_dict(),
            "label": fitted["auto"].terms.label(),
            "ablation": None if ablation is None else ablation.reset_index().to_dict("records"),
        },
    }
    if true_model is not None:
        extra["noise_floor_holdout"] = comparison["noise_floor"]["holdout"]
    flags = implausible({k: v for k, v in fitted.items() if k != "nominal"})
    metrics_file.update(
        folder.metrics,
        holdout={label: comparison[label]["holdout"] for label in ("geometric", "hybrid", "auto")},
        beyond=extra,
        plausibility=[finding.to_dict() for finding in flags],
    )
    return Beyond(
        data,
        protocol,
        truth.path.name if truth else "",
        len(train),
        len(np.unique(train.group)),
        geometric,
        fitted["auto"],
        ablation,
        f"hybrid: {fitted['hybrid'].search.note()}" if fitted["hybrid"].search.note() else "",
        fitted["geometric+compliance"].named_compliances(),
        len(fitted["geometric+robust"].outliers),
        export_files,
        parameters,
        ident,
        comparison,
        models_table,
        comp_table,
        comp_note,
        counts,
        figures,
        skipped,
        flags,
        tuple(n for n in notes if n),
        (pose_robot or "", settings.pose_scenario),
    )
