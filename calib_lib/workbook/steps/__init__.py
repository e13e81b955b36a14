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

from calib_lib.lazy import entries

#: public name -> the step module that holds it: a notebook imports only its own
#: step (and what that step needs) when it first uses the name
_MODULES = {
    "beyond": "beyond",
    "default_iso_test": "inputs",
    "derive": "derive",
    "fit_paper_models": "fit",
    "iso9283": "iso9283",
    "open_run": "inputs",
    "paper_figures": "figures",
    "synchronise": "synchronise",
    "synchronise_into": "synchronise",
}
__all__ = sorted(_MODULES)
__getattr__, __dir__ = entries(__name__, {n: f"{__name__}.{m}" for n, m in _MODULES.items()})
