"""One step function per notebook: each computes its results, writes them into the run
folder and returns what the notebook displays.

- ``derive`` (00): the symbolic FK and regressors, and their numeric check;
- ``synchronise`` (01): clock offset and drift, static points of a recording;
- ``fit_paper_models`` (02): nominal and MLS-SVR, the paper's calibration;
- ``paper_figures`` (03): Figures 6-11, Table 3 and the held-out check;
- ``beyond`` (04): geometric and hybrid models, identifiability, comparison,
  compensation, pose-count study;
- ``iso9283`` (05, ISO 9283 test datasets only): pose accuracy and repeatability.

``open_run(dataset, output_dir)`` turns a notebook's parameters into the
dataset and its ``RunFolder``.
"""

from calib_lib.workbook.steps.beyond import beyond
from calib_lib.workbook.steps.derive import derive
from calib_lib.workbook.steps.figures import paper_figures
from calib_lib.workbook.steps.fit import fit_paper_models
from calib_lib.workbook.steps.inputs import default_iso_test, open_run
from calib_lib.workbook.steps.iso9283 import iso9283
from calib_lib.workbook.steps.synchronise import synchronise, synchronise_into

__all__ = [
    "beyond",
    "default_iso_test",
    "derive",
    "fit_paper_models",
    "iso9283",
    "open_run",
    "paper_figures",
    "synchronise",
    "synchronise_into",
]
