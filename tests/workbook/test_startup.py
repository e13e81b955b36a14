"""Start-up: a notebook's step and a model method import only what they use.

Each probe runs in a fresh interpreter (the test process has imported everything)
and lists which of the heavy modules an import brought in.
"""

import json
import subprocess
import sys

import pytest

HEAVY = (
    "sympy",
    "sklearn",
    "scipy.stats",
    "scipy.signal",
    "matplotlib",
    "papermill",
    "calib_lib.calibrate.selection",
    "calib_lib.mlssvr",
)


def loaded_after(code: str) -> set[str]:
    """The modules of HEAVY in sys.modules after running code in a new interpreter."""
    probe = (
        f"import sys, json\n{code}\nprint(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return set(json.loads(out.stdout.splitlines()[-1]))


@pytest.mark.parametrize(
    ("step", "allowed"),
    [
        ("derive", {"sympy"}),
        ("synchronise", set()),  # scipy.signal only once a clock is fitted
        ("fit", set()),  # the MLS-SVR (scikit-learn) only once it is fitted
        ("figures", {"matplotlib"}),
        ("iso9283", {"matplotlib"}),
    ],
)
def test_a_step_imports_only_what_it_uses(step, allowed):
    assert loaded_after(f"import calib_lib.workbook.steps.{step}") == allowed


def test_the_steps_package_binds_functions_on_first_use():
    code = (
        "from calib_lib.workbook import steps\n"
        "names = ('beyond', 'derive', 'iso9283', 'synchronise', 'open_run')\n"
        "assert all(getattr(steps, n).__name__ == n for n in names)\n"
        "assert all(callable(getattr(steps, n)) for n in names)\n"
        "assert sorted(steps.__all__) == steps.__all__ and 'paper_figures' in steps.__all__"
    )
    assert loaded_after(code) >= {"matplotlib", "calib_lib.calibrate.selection"}  # beyond's
    with pytest.raises(AttributeError, match="has no attribute 'nope'"):
        from calib_lib.workbook import steps

        steps.nope  # noqa: B018


def test_a_geometric_model_needs_neither_scikit_learn_nor_the_selection():
    code = (
        "from calib_lib.calibrate import models\n"
        "assert models.METHODS['geometric'].__name__ == 'GeometricModel'\n"
        "assert list(models.METHODS) == ['nominal', 'mlssvr', 'geometric', 'hybrid', 'auto']\n"
        "assert models.predict_samples.__module__ == 'calib_lib.calibrate.models.base'"
    )
    assert loaded_after(code) == set()
    assert loaded_after("from calib_lib.calibrate import models; models.METHODS['auto']") >= {
        "sklearn",
        "calib_lib.calibrate.selection",
    }


def test_generated_code_loads_from_the_cache_without_sympy():
    code = (
        "import numpy as np\n"
        "from calib_lib.robot import kinematics\n"
        "q = np.zeros((2, 6))\n"
        "kinematics.fk('ur5', q), kinematics.regressor_matrix('ur5', q)\n"
        "kinematics.jacobian_params(q, kinematics.param_vector('ur5'))"
    )
    loaded_after(code)  # the first run may generate (the session's cache: conftest)
    assert loaded_after(code) == set()
