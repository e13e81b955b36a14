"""Facts of the paper the workbook reproduces, with their source.

Khanesar et al., *Improving the Positional Accuracy of Industrial Robots by
Forward Kinematic Calibration Using Laser Tracker System*: a UR5 measured by a
Leica AT960, static points below 2 mm/s, MLS-SVR on the FK regressors.
"""

CITATION = (
    "Khanesar et al., Improving the Positional Accuracy of Industrial Robots by Forward "
    "Kinematic Calibration Using Laser Tracker System (Table 3: measured UR5, 209 points)"
)

STATIC_SPEED_MM_S = 2.0  # a sample is static below this tool speed (mm/s)

# Table 3 (um): measured UR5, 209 static points.
TABLE3 = {
    "calibrated": {
        "mae_um": {"x": 24.4, "y": 21.7, "z": 16.5, "mean": 20.9},
        "sigma_um": {"x": 32.0, "y": 28.6, "z": 23.7, "mean": 28.3},
    },
    "uncalibrated": {
        "mae_um": {"x": 94.6, "y": 67.9, "z": 53.3, "mean": 71.9},
        "sigma_um": {"x": 124.2, "y": 99.1, "z": 67.6, "mean": 99.8},
    },
}

ROBOTS = ("ur5", "ur5-paper")  # built-in models of the paper's robot (nominal, the paper's DH)
SEARCH = "shuffled"  # its hyperparameter search (the toolbox's GridMLSSVR)


def comparable(robot_name: str, search: str = SEARCH) -> bool:
    """Whether Table 3 of a robot and hyperparameter search compares like with like with the
    paper's: its robot (a UR5) and its protocol (shuffled search, scored on the fitted points)."""
    return robot_name in ROBOTS and search == SEARCH
