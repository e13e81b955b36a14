"""The code-generation cache: keyed by the code that derives the expressions."""

import os
import re
import shutil
import stat
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from conftest import SESSION_CACHE

from calib_lib import config
from calib_lib.robot import codegen, codegen_source

X = sp.Symbol("x", real=True)
INPUTS = [("x", ["x"])]  # argument x holds the values of the symbol X


def test_the_session_uses_its_own_cache():
    """conftest points CALIB_CACHE at a temporary folder before calib_lib reads it."""
    assert config.CACHE_DIR == Path(os.environ["CALIB_CACHE"]) == Path(SESSION_CACHE)
    assert not config.CACHE_DIR.resolve().is_relative_to(Path.home() / ".cache")


def test_fingerprint_covers_the_derivation_and_codegen_sources(tmp_path, monkeypatch):
    names = {path.name for path in codegen.DERIVATION_SOURCES}
    assert names == {
        "structure.py",
        "symbolic.py",
        "chain_exprs.py",
        "kinematics.py",
        "codegen_source.py",
        "codegen.py",
    }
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
    monkeypatch.setattr(codegen, "version", lambda package: f"{package} 0.0-another")
    assert codegen.fingerprint(copies) != current  # another SymPy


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
    from calib_lib.robot import kinematics, structure
    from calib_lib.robot.robots import load_robot

    kinematics.pose("ur5", np.zeros(6))
    kinematics.regressor_matrix("ur5", np.zeros(6))
    key = structure.structure_key(load_robot("ur5"))
    digest = codegen.cache_key(name, key, codegen.fingerprint())
    assert (config.CACHE_DIR / "codegen" / f"{name}_{digest}.py").is_file()


# --- trust: code in the cache is run only when nobody else can have written it ---

STRANGER = 12345  # a uid that is not the test's (the tests run as any user, often root)
#: (name, key) of every function kinematics.fk and fk_params generate for a UR5
UR5_ENTRIES = ("position", "pose", "regressors")
PARAM_ENTRIES = ("position_params", "jacobian_params")


def _entry_names(code_fingerprint: str) -> list[str]:
    """The file names the workbook would load for ``_ur5()``, by the module's own key function."""
    from calib_lib.robot import structure

    key = structure.structure_key(_ur5())
    names = [f"{n}_{codegen.cache_key(n, key, code_fingerprint)}.py" for n in UR5_ENTRIES]
    key = "hayati6"
    return names + [f"{n}_{codegen.cache_key(n, key, code_fingerprint)}.py" for n in PARAM_ENTRIES]


def _planted(marker: Path, name: str) -> str:
    """Source that writes ``marker`` when run and defines ``name`` returning zeros."""
    return (
        f"open({str(marker)!r}, 'a').write({name!r} + '\\n')\n"
        f"def {name}(*args):\n    return [0.0] * 40\n"
    )


def _plant(folder: Path, marker: Path, owner: int = STRANGER, mode: int = 0o644) -> dict:
    """Planted files under every name the workbook would load; their sha256 by path."""
    folder.mkdir(parents=True, exist_ok=True)
    for file_name in _entry_names(codegen.fingerprint()):
        path = folder / file_name
        path.write_text(_planted(marker, file_name.split("_")[0]))
        os.chown(path, owner, owner)
        os.chmod(path, mode)
    return {p: p.read_bytes() for p in folder.iterdir()}


@pytest.fixture
def fresh_process(monkeypatch):
    """What a new process has: no generated function in memory, nothing said yet."""
    from calib_lib.robot import kinematics

    monkeypatch.setattr(codegen, "_MEMORY", {})
    monkeypatch.setattr(codegen, "_WARNED", set(), raising=False)
    for cached in (kinematics._robot_functions, kinematics._parametric_functions):
        cached.cache_clear()
    yield
    for cached in (kinematics._robot_functions, kinematics._parametric_functions):
        cached.cache_clear()


def _ur5():
    from calib_lib.robot.robots import load_robot

    return load_robot("ur5").with_tool([0.0, 0.0, 0.1695])


def _kinematics_are_right():
    """FK of a UR5 (generated and parametric) equals the independent matrix chain."""
    from conftest import robot_positions

    from calib_lib.robot import kinematics

    robot = _ur5()
    q = np.random.default_rng(3).uniform(-np.pi, np.pi, (50, 6))
    want = robot_positions(robot, q)
    np.testing.assert_allclose(kinematics.fk(robot, q), want, rtol=0, atol=1e-12)
    np.testing.assert_allclose(kinematics.pose(robot, q)[:, :3, 3], want, rtol=0, atol=1e-12)
    phi, pi = kinematics.regressor_matrix(robot, q), kinematics.coefficient_matrix(robot)
    np.testing.assert_allclose(phi @ pi, want, rtol=0, atol=1e-12)
    params = kinematics.param_vector(robot)
    np.testing.assert_allclose(kinematics.fk_params(q, params), want, rtol=0, atol=1e-12)
    kept = [j for j in range(params.size) if j >= 30 or j % 5 != 4]  # Hayati's beta: not DH
    step = 1e-6 * np.eye(params.size)[kept]
    central = [(_chain(q, params + h) - _chain(q, params - h)) / 2e-6 for h in step]
    jacobian = kinematics.jacobian_params(q, params)[..., kept]
    np.testing.assert_allclose(jacobian, np.stack(central, axis=-1), rtol=0, atol=1e-7)


def _chain(q, params):
    """The matrix chain's positions for a parameter vector (beta = 0) of ``param_names``."""
    from conftest import chain_positions

    rows = params[:30].reshape(6, 5)
    return chain_positions(rows[:, 1], rows[:, 2], rows[:, 3], rows[:, 0], params[30:], q)


def _shared(root: Path, codegen_mode: int = 0o1777, top_mode: int = 0o1777) -> Path:
    """A cache folder as another user left it: mode ``top_mode``, codegen/ ``codegen_mode``."""
    cache = root / "shared-cache"
    (cache / "codegen").mkdir(parents=True)
    os.chmod(cache, top_mode)
    os.chmod(cache / "codegen", codegen_mode)
    return cache


@pytest.mark.parametrize(
    "place, reason",
    [
        ("world-writable cache", r"shared-cache: group or others may write in it \(mode 1777\)"),
        ("group-writable codegen", r"shared-cache/codegen: group or others .*\(mode 0770\)"),
        ("cache of another user", rf"shared-cache: is owned by uid {STRANGER}, not by this user"),
        ("codegen a symbolic link", r"shared-cache/codegen: is a symbolic link"),
    ],
)
def test_planted_code_in_an_untrusted_cache_is_never_run(
    place, reason, tmp_path, monkeypatch, capsys, fresh_process
):
    marker = tmp_path / "marker"
    if place == "world-writable cache":
        cache = _shared(tmp_path)
    elif place == "group-writable codegen":
        cache = _shared(tmp_path, codegen_mode=0o770, top_mode=0o700)
    elif place == "cache of another user":
        cache = _shared(tmp_path, codegen_mode=0o755, top_mode=0o755)
        os.chown(cache, STRANGER, STRANGER)
        os.chown(cache / "codegen", STRANGER, STRANGER)
    else:
        cache = _shared(tmp_path, top_mode=0o700)
        (cache / "codegen").rmdir()
        (tmp_path / "elsewhere").mkdir(mode=0o700)
        (cache / "codegen").symlink_to(tmp_path / "elsewhere", target_is_directory=True)
    planted = _plant(cache / "codegen", marker)
    monkeypatch.setattr(config, "CACHE_DIR", cache)
    _kinematics_are_right()
    _kinematics_are_right()  # once said, not again
    assert not marker.exists(), marker.read_text()
    assert {p: p.read_bytes() for p in (cache / "codegen").iterdir()} == planted  # nothing written
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1, err
    assert re.fullmatch(
        rf"calib: warning: generated-code cache not used: {re.escape(str(tmp_path))}/{reason}.*"
        "; generating in memory",
        err[0],
    ), err[0]


@pytest.mark.parametrize(
    "owner, mode, reason",
    [
        (STRANGER, 0o644, rf"is owned by uid {STRANGER}, not by this user"),
        (None, 0o666, r"group or others may write in it \(mode 0666\)"),
    ],
)
def test_a_planted_file_in_a_private_cache_is_not_run_but_replaced(
    owner, mode, reason, tmp_path, monkeypatch, capsys, fresh_process
):
    marker = tmp_path / "marker"
    cache = _shared(tmp_path, codegen_mode=0o700, top_mode=0o700)
    _plant(cache / "codegen", marker, os.geteuid() if owner is None else owner, mode)
    monkeypatch.setattr(config, "CACHE_DIR", cache)
    _kinematics_are_right()
    assert not marker.exists(), marker.read_text()
    err = capsys.readouterr().err.splitlines()
    assert len(err) == len(UR5_ENTRIES) + len(PARAM_ENTRIES), err  # one line per file
    assert all(re.search(f"cached generated code not run: .*: {reason}", line) for line in err)
    for path in (cache / "codegen").iterdir():  # replaced by the workbook's own, private
        info = path.stat()
        assert info.st_uid == os.geteuid() and stat.S_IMODE(info.st_mode) == 0o600, path
        assert "marker" not in path.read_text()


def test_a_planted_symbolic_link_is_not_followed(tmp_path, monkeypatch, capsys, fresh_process):
    marker = tmp_path / "marker"
    cache = _shared(tmp_path, codegen_mode=0o700, top_mode=0o700)
    mine = _plant(tmp_path / "my-scripts", marker, os.geteuid())  # this user's own files
    for path in mine:
        (cache / "codegen" / path.name).symlink_to(path)
    monkeypatch.setattr(config, "CACHE_DIR", cache)
    _kinematics_are_right()
    assert not marker.exists()
    assert not any(p.is_symlink() for p in (cache / "codegen").iterdir())
    assert {p: p.read_bytes() for p in mine} == mine


def test_a_new_cache_is_private_and_is_reused(tmp_path, monkeypatch, capsys, fresh_process):
    cache = tmp_path / "new" / "calib_lib"
    monkeypatch.setattr(config, "CACHE_DIR", cache)
    _kinematics_are_right()
    assert stat.S_IMODE(cache.stat().st_mode) == 0o700
    assert stat.S_IMODE((cache / "codegen").stat().st_mode) == 0o700
    files = sorted((cache / "codegen").iterdir())
    assert [p.name for p in files] == sorted(_entry_names(codegen.fingerprint()))
    assert all(stat.S_IMODE(p.stat().st_mode) == 0o600 for p in files)
    monkeypatch.setattr(codegen, "_MEMORY", {})
    monkeypatch.setattr(codegen_source, "function_source", lambda *a: pytest.fail("generated"))
    from calib_lib.robot import kinematics

    kinematics._robot_functions.cache_clear()
    kinematics._parametric_functions.cache_clear()
    _kinematics_are_right()  # read back from the trusted cache
    assert capsys.readouterr().err == ""
