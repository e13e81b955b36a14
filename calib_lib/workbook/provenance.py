"""Where a result comes from: workbook version and commit, packages, parameters, inputs.

Every report and metrics.json carries this under ``provenance``, so that a
number can be traced to the code, the settings and the exact bytes of every
input file (sha256). The notebooks of a run read the inputs again; the run
hashes them once more before it publishes and when a step fails
(``unchanged_inputs``), so that a file replaced while it ran stops it, named,
instead of giving a report whose results come from other bytes than its
provenance names (or an error the new bytes caused).
"""

from __future__ import annotations

import hashlib
import platform
import subprocess
from contextlib import contextmanager
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from calib_lib import __version__, config
from calib_lib.errors import DatasetError

PACKAGES = (
    "numpy",
    "scipy",
    "pandas",
    "matplotlib",
    "sympy",
    "scikit-learn",
    "papermill",
    "nbconvert",
    "rosbags",
    "pyyaml",
)


def file_sha256(path) -> str:
    """sha256 of a file's bytes (hex)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def input_hashes(dataset) -> dict[str, str]:
    """sha256 of every file a dataset was read from, by path relative to its folder."""
    hashes = {}
    for path in sorted(set(dataset.input_files)):
        for file in sorted(Path(path).rglob("*")) if Path(path).is_dir() else [Path(path)]:
            if file.is_file():
                try:
                    name = str(file.resolve().relative_to(dataset.folder.resolve()))
                except ValueError:
                    name = str(file.resolve())
                hashes[name] = file_sha256(file)
    return hashes


def check_unchanged(dataset, hashes: dict[str, str]) -> None:
    """DatasetError naming the first input file whose sha256 is no longer the one in
    ``hashes`` (``input_hashes`` of the same dataset, taken earlier), or that appeared or
    went away since."""
    now = input_hashes(dataset)
    for name in sorted(set(hashes) | set(now)):
        if hashes.get(name) != now.get(name):
            before, after = (h[:12] if h else "no file" for h in (hashes.get(name), now.get(name)))
            raise DatasetError(
                dataset.folder / name,
                f"changed while the run read it (sha256 {before}... at its start, {after}... "
                "at its end): its results would not be those of the recorded input; run again",
            )


@contextmanager
def unchanged_inputs(dataset, hashes: dict[str, str]):
    """``check_unchanged`` when the block ends, and when it fails: then a changed input,
    not the failure it caused (a notebook that read other bytes), is the error."""
    try:
        yield
    except Exception:
        check_unchanged(dataset, hashes)
        raise
    check_unchanged(dataset, hashes)


def package_versions() -> dict[str, str]:
    """Versions of Python and the main packages."""
    versions = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def git_commit() -> dict:
    """The workbook's git commit and whether its tracked files had changes (or None)."""

    def git(*args):
        return subprocess.run(
            ["git", "-C", str(config.PROJECT_ROOT), *args],
            capture_output=True,
            text=True,
            timeout=10,
        )

    try:
        head = git("rev-parse", "HEAD")
        if head.returncode != 0:
            return {"commit": None, "dirty": None}
        dirty = (
            git(
                "status", "--porcelain", "--untracked-files=no", "--", "calib_lib", "notebooks"
            ).stdout.strip()
            != ""
        )
        return {"commit": head.stdout.strip(), "dirty": dirty}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


def record(dataset, parameters: dict) -> dict:
    """The provenance of one run on one dataset."""
    return {
        "workbook_version": __version__,
        "git": git_commit(),
        "packages": package_versions(),
        "parameters": dict(parameters),
        "inputs_sha256": input_hashes(dataset),
    }
