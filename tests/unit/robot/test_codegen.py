"""The code-generation cache: keyed by the code that derives the expressions."""

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from conftest import SESSION_CACHE

from calib_lib import config
from calib_lib.robot import codegen

X = sp.Symbol("x", real=True)
INPUTS = [("x", [X])]


def test_the_session_uses_its_own_cache():
    """conftest points CALIB_CACHE at a temporary folder before calib_lib reads it."""
    assert config.CACHE_DIR == Path(os.environ["CALIB_CACHE"]) == Path(SESSION_CACHE)
    assert not config.CACHE_DIR.resolve().is_relative_to(Path.home() / ".cache")


def test_fingerprint_covers_the_derivation_and_codegen_sources(tmp_path, monkeypatch):
    names = {path.name for path in codegen.DERIVATION_SOURCES}
    assert names == {"symbolic.py", "kinematics.py", "codegen.py"}
    copies = [Path(shutil.copy(path, tmp_path)) for path in codegen.DERIVATION_SOURCES]
    current = codegen.fingerprint()
    assert codegen.fingerprint(copies) == current
    for copy in copies:
        original = copy.read_text()
        copy.write_text(original.replace("return", "return  ", 1))  # any edit of the code
        assert codegen.fingerprint(copies) != current, copy.name
        copy.write_text(original)
    assert codegen.fingerprint(copies) == current
    monkeypatch.setattr(codegen, "__version__", "0.0-another")
    assert codegen.fingerprint(copies) != current
    monkeypatch.undo()
    monkeypatch.setattr(sp, "__version__", "0.0-another")
    assert codegen.fingerprint(copies) != current


def _compile(build, code_fingerprint, monkeypatch):
    """compile_function of f(x) as if the running code had this fingerprint."""
    monkeypatch.setattr(codegen, "_current_fingerprint", lambda: code_fingerprint)
    monkeypatch.setattr(codegen, "_MEMORY", {})  # a new process: only the disk cache
    return codegen.compile_function("f", INPUTS, build, "structure-1")


def test_a_changed_derivation_does_not_serve_the_old_cached_function(tmp_path, monkeypatch):
    monkeypatch.setattr(config, "CACHE_DIR", tmp_path)
    x = np.array([[1.0], [2.5]])
    old = _compile(lambda: [2 * X], "old-code", monkeypatch)
    np.testing.assert_array_equal(old(x)[0], [2.0, 5.0])
    stale = tmp_path / "codegen" / f"f_{codegen.cache_key('f', 'structure-1', 'old-code')}.py"
    assert stale.is_file() and "2*x" in stale.read_text().replace(" ", "")

    def not_again():
        raise AssertionError("the cached function of the same code was not used")

    np.testing.assert_array_equal(_compile(not_again, "old-code", monkeypatch)(x)[0], [2.0, 5.0])
    new = _compile(lambda: [3 * X + 1], "new-code", monkeypatch)  # the derivation changed
    np.testing.assert_array_equal(new(x)[0], [4.0, 8.5])
    assert len(list((tmp_path / "codegen").glob("f_*.py"))) == 2
    assert not list((tmp_path / "codegen").glob(".tmp*"))  # written through calib_lib.files


def test_an_unwritable_cache_only_costs_the_regeneration(tmp_path, monkeypatch):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("")
    monkeypatch.setattr(config, "CACHE_DIR", blocker)
    f = _compile(lambda: [X**2], "any-code", monkeypatch)
    np.testing.assert_array_equal(f(np.array([[3.0]]))[0], [9.0])


@pytest.mark.parametrize("name", ["position", "pose", "regressors"])
def test_the_kinematics_cache_files_carry_the_current_fingerprint(name):
    """The real keys: what kinematics compiled is under the key of the running code."""
    from calib_lib.robot import kinematics, symbolic
    from calib_lib.robot.robots import load_robot

    kinematics.pose("ur5", np.zeros(6))
    kinematics.regressor_matrix("ur5", np.zeros(6))
    key = symbolic.structure_key(load_robot("ur5"))
    digest = codegen.cache_key(name, key, codegen.fingerprint())
    assert (config.CACHE_DIR / "codegen" / f"{name}_{digest}.py").is_file()
