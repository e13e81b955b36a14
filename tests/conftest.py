"""Shared test helpers, and a private code-generation cache for the test session.

``CALIB_CACHE`` is set before anything imports ``calib_lib`` (whose config reads
it once), so the tests and the notebook kernels they start (which inherit the
environment) never read or write the user's cache.
"""

import os
import shutil
import sys
import tempfile

import numpy as np
import pytest

if "calib_lib" in sys.modules:
    raise RuntimeError("calib_lib was imported before tests/conftest.py set CALIB_CACHE")
SESSION_CACHE = tempfile.mkdtemp(prefix="calib-test-cache-")
os.environ["CALIB_CACHE"] = SESSION_CACHE


def pytest_unconfigure(config):
    shutil.rmtree(SESSION_CACHE, ignore_errors=True)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def chain_positions(d, a, alpha, theta, tool, q):
    """Independent reference FK: per-sample product of 4x4 DH matrices (m)."""
    q = np.atleast_2d(q)
    out = np.empty((len(q), 3))
    for k, joints in enumerate(q):
        T = np.eye(4)
        for i, qi in enumerate(joints):
            ct, st = np.cos(qi + theta[i]), np.sin(qi + theta[i])
            ca, sa = np.cos(alpha[i]), np.sin(alpha[i])
            T = T @ np.array(
                [
                    [ct, -st * ca, st * sa, a[i] * ct],
                    [st, ct * ca, -ct * sa, a[i] * st],
                    [0.0, sa, ca, d[i]],
                    [0.0, 0.0, 0.0, 1.0],
                ]
            )
        out[k] = (T @ np.append(tool, 1.0))[:3]
    return out


def robot_positions(robot, q):
    return chain_positions(robot.d, robot.a, robot.alpha, robot.theta_offset, robot.tool, q)
