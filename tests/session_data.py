"""Two measurement sessions of one true robot, the second in a moved tracker frame (issue 29).

Truth: a UR5 with random geometric errors and joint-periodic errors that the
geometric model has no term for (a hybrid's kernel takes them up). Session A
is measured in the truth's tracker frame; session B in a frame moved by
MOVED_T (2 m) and turned by MOVED_R (40 degrees).
"""

import dataclasses

import numpy as np
from beyond_data import true_robot

from calib_lib.io import StaticSamples
from calib_lib.robot.geometry import rotation_vector_matrix

NOISE = 15e-6  # m per axis
HARMONICS = ((2, 2, 3e-4, 0.4), (3, 1, 3e-4, 1.0))  # (joint, order, rad, phase): ~60 um
CENTRE = np.array([0.0, -1.2, 1.2, -1.5, -1.57, 0.0])  # rad, the work volume's centre
AXIS = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
MOVED_R = rotation_vector_matrix(np.radians(40.0) * AXIS)
MOVED_T = np.array([1.2, 1.6, 0.0])  # m, |t| = 2 m
KERNEL = {"gamma": 8.0, "lam": 4.0, "p": 0.5}  # what the hybrid's search chooses on session A


def truth():
    """(nominal robot, TrueModel with HARMONICS)."""
    robot, true_model = true_robot(0)
    return robot, dataclasses.replace(true_model, harmonics=HARMONICS)


def samples(true_model, rng, n, rotation=None, translation=None):
    """n poses about CENTRE measured with NOISE, then moved into another tracker frame
    (default: that of the truth)."""
    q = CENTRE + rng.uniform(-0.8, 0.8, (n, 6))
    xyz = true_model.predict(q) + NOISE * rng.standard_normal((n, 3))
    if rotation is not None:
        xyz = xyz @ rotation.T + translation
    return StaticSamples(q, xyz, np.arange(n))


def spread_rows(xyz, k):
    """k rows of xyz (N, 3), each the farthest from those chosen (the first: from the centre)."""
    rows = [int(np.argmax(np.linalg.norm(xyz - xyz.mean(axis=0), axis=1)))]
    while len(rows) < k:
        rows.append(int(np.argmax(np.min(np.linalg.norm(xyz[:, None] - xyz[rows], axis=2), 1))))
    return np.array(rows)
