"""Shared test helpers, and a private code-generation cache for the test session.

``CALIB_CACHE`` is set before anything imports ``calib_lib`` (whose config reads
it once), so the tests and the notebook kernels they start (which inherit the
environment) never read or write the user's cache.

The numeric kernels are pinned the same way, before anything imports numpy: on
x86_64, numpy's AVX-512 loops (its sin, cos, exp differ in the last bits) and
OpenBLAS's AVX-512 kernels are switched off, so every x86_64 host computes what
an AVX2 host computes, and the committed expected results (tests/data/expected,
tests/data/bad) compare across machines at 1e-9. Without it an AVX-512 host
moved the default run's clock drift by 1.3e-3 relative and the simulator's
positions in their last written digit.
"""

import os
import platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

if "numpy" in sys.modules:
    raise RuntimeError("numpy was imported before tests/conftest.py pinned its kernels")
if platform.machine() == "x86_64":
    os.environ["NPY_DISABLE_CPU_FEATURES"] = "X86_V4 AVX512_ICL AVX512_SPR"
    os.environ["OPENBLAS_CORETYPE"] = "Haswell"
if "calib_lib" in sys.modules:
    raise RuntimeError("calib_lib was imported before tests/conftest.py set CALIB_CACHE")
SESSION_CACHE = tempfile.mkdtemp(prefix="calib-test-cache-")
os.environ["CALIB_CACHE"] = SESSION_CACHE
# folds in this process, where a test's monkeypatches hold (calib_lib.parallel); the tests
# of the worker processes (test_parallel.py, the default run) set it to 2 themselves
os.environ.setdefault("CALIB_WORKERS", "1")

import numpy as np  # noqa: E402 (after the pinning above)
import pytest  # noqa: E402


def pytest_unconfigure(config):
    shutil.rmtree(SESSION_CACHE, ignore_errors=True)


E2E = Path(__file__).resolve().parent / "e2e"
SHARED = {"quick_calib_run": "quick-run", "iso9283_simulated": "iso9283"}  # fixture: xdist group


def _xdist_group(item) -> str | None:
    """The users of a session fixture of SHARED, or of a module-scoped fixture of one module,
    share a worker under ``--dist loadgroup``: each such fixture is computed once."""
    names = getattr(item, "fixturenames", ())
    for fixture, group in SHARED.items():
        if fixture in names:
            return group
    info = getattr(item, "_fixtureinfo", None)
    defs = info.name2fixturedefs.values() if info else ()
    if any(d[-1].scope in ("module", "class") for d in defs if d):
        return item.nodeid.split("::")[0]
    return None


@pytest.hookimpl(tryfirst=True)  # before -m deselects by marker and xdist groups
def pytest_collection_modifyitems(config, items):
    """Every test under tests/e2e/ is marked ``e2e`` (``make test-fast`` leaves them out);
    tests that share an expensive fixture get one xdist group (_xdist_group)."""
    for item in items:
        if E2E in item.path.resolve().parents:
            item.add_marker(pytest.mark.e2e)
        group = _xdist_group(item)
        if group and not item.get_closest_marker("xdist_group"):
            item.add_marker(pytest.mark.xdist_group(group))


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def chain_positions(d, a, alpha, theta, tool, q):
    """Independent reference FK: per-sample product of 4x4 DH matrices (m)."""
    from chain_data import dh_poses

    return dh_poses(q, theta, d, a, alpha, tool)[:, :3, 3]


def robot_positions(robot, q):
    return chain_positions(robot.d, robot.a, robot.alpha, robot.theta_offset, robot.tool, q)


@pytest.fixture(scope="session")
def quick_dataset(tmp_path_factory):
    """The quick simulated recording (seed 11) that the end-to-end runs share."""
    from calib_lib.simulate import simulate, write_recording

    return write_recording(simulate("quick", seed=11), tmp_path_factory.mktemp("raw"))


@pytest.fixture(scope="session")
def quick_calib_run(quick_dataset, tmp_path_factory):
    """``calib run quick_dataset --cv 5`` without the two simulated studies (the pose-count
    study and the ablation: the default run covers them) in a child process with a umask,
    once per umask in a session: umask -> (reports folder, exit status, stdout, stderr).
    Its users form one xdist group (SHARED): one worker runs them all."""
    done = {}

    def run(umask: int):
        if umask not in done:
            out = tmp_path_factory.mktemp(f"umask{umask:03o}") / "reports"
            child = subprocess.run(
                [sys.executable, "-m", "calib_lib.workbook.cli", "run", str(quick_dataset)]
                + ["--out", str(out), "--cv", "5", "--pose-counts", "", "--no-ablation"],
                capture_output=True,
                text=True,
                umask=umask,
                timeout=1800,  # a hang guard only
            )
            done[umask] = (out, child.returncode, child.stdout, child.stderr)
        return done[umask]

    return run


@pytest.fixture(scope="session")
def iso9283_simulated(tmp_path_factory):
    """The simulated ISO test (seed 0) and a geometric model calibrated on the factory
    scenario of the same seed and tracker frame, through the command line."""
    from calib_lib.workbook import cli

    out = tmp_path_factory.mktemp("iso")
    for args in (
        ["simulate", "--scenario", "iso9283", "--out", str(out)],
        ["simulate", "--scenario", "factory", "--tracker-frame", "aligned", "--out", str(out)],
        ["fit", str(out / "sim-factory-seed0"), "--method", "geometric"],
    ):
        if args[0] == "fit":
            args += ["--out", str(out / "geometric.json")]
        assert cli.main(args) == 0
    return out
