"""Project paths, from one place: never from the current directory.

papermill runs kernels in other working directories, so every module asks here.
The data that belong to the work are committed under ``data/`` (each folder
with its README: source, licence, citation). The environment variable
``CALIB_CACHE`` overrides the cache folder for generated kinematics code
(default: ``~/.cache/calib_lib``).
"""

import os
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parent.parent
DATA_DIR = PROJECT_ROOT / "data"
RAW_DIR = DATA_DIR / "raw"
REFERENCE_DIR = DATA_DIR / "reference"
REAL_UR5_DIR = RAW_DIR / "ur5-jacobi2025"  # the real UR5 dataset (Jacobi 2025)
FACTORY_CALIBRATIONS_DIR = REFERENCE_DIR / "ur-factory-calibrations"
MLSSVR_POLYMER_DIR = REFERENCE_DIR / "mlssvr-polymer"  # MLS-SVR toolbox outputs
REPORTS_DIR = PROJECT_ROOT / "reports"
NOTEBOOKS_DIR = PROJECT_ROOT / "notebooks"
CACHE_DIR = Path(os.environ.get("CALIB_CACHE", Path.home() / ".cache" / "calib_lib"))
