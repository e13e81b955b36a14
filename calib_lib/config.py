"""Project paths, from one place: never from the current directory.

papermill runs kernels in other working directories, so every module asks here.
Environment variables override the defaults:

- ``CALIB_SHARED``: folder with the shared paper, datasets and references
  (default: ``../shared`` beside the project root);
- ``CALIB_CACHE``: cache folder for generated kinematics code
  (default: ``~/.cache/calib_lib``).
"""

import os
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parent.parent
DATA_DIR = PROJECT_ROOT / "data"
RAW_DIR = DATA_DIR / "raw"
REPORTS_DIR = PROJECT_ROOT / "reports"
NOTEBOOKS_DIR = PROJECT_ROOT / "notebooks"
SHARED_DIR = Path(os.environ.get("CALIB_SHARED", PROJECT_ROOT.parent / "shared")).resolve()
CACHE_DIR = Path(os.environ.get("CALIB_CACHE", Path.home() / ".cache" / "calib_lib"))


def shared_path(*parts: str) -> Path | None:
    """Path inside the shared folder, or None when it does not exist."""
    path = SHARED_DIR.joinpath(*parts)
    return path if path.exists() else None
