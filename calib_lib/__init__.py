"""FK calibration workbook: calibrate robot forward kinematics from laser-tracker data.

The main entries, at the top level (each module is imported on first use, so
``import calib_lib`` stays fast and imports neither SymPy nor papermill):

- ``load_robot(name_or_path, calibration=None)``: a built-in robot or a robot YAML;
- ``fk(robot, q)``: tool positions (N, 3) in m for joint angles (N, 6) in rad;
- ``regressor_matrix(robot, q)``: the FK regressors Phi (N, 40 for a UR5);
- ``derive(robot)``: the SymPy derivation of the FK and its regressors;
- ``MLSSVR``: multi-output LS-SVR, a scikit-learn estimator;
- ``load_dataset(folder)``: a dataset folder (``dataset.yaml``);
- ``fit(method, samples, robot, **options)``: a calibration model of static
  samples, of one of the methods of ``METHODS`` (method name -> model class,
  from ``calib_lib.calibrate.models``, the one place that knows them);
- ``RunSettings``: every parameter of a pipeline run.
"""

from importlib.metadata import PackageNotFoundError, version

from calib_lib.lazy import entries

try:
    __version__ = version("calib_lib")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

_ENTRIES = {
    "load_robot": "calib_lib.robot.robots",
    "fk": "calib_lib.robot.kinematics",
    "regressor_matrix": "calib_lib.robot.kinematics",
    "derive": "calib_lib.robot.symbolic",
    "MLSSVR": "calib_lib.mlssvr",
    "load_dataset": "calib_lib.io",
    "fit": "calib_lib.calibrate.models",
    "METHODS": "calib_lib.calibrate.models",
    "RunSettings": "calib_lib.workbook.settings",
}
__all__ = ["__version__", *_ENTRIES]


__getattr__, __dir__ = entries(__name__, _ENTRIES)
