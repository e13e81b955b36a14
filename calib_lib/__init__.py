"""FK calibration workbook: calibrate robot forward kinematics from laser-tracker data."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("calib_lib")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"
