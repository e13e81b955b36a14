"""Every path of a run's output folder ``<out>/<name>/``, and the writers the steps use.

Layout (what each step writes):

- ``static/``: the static dataset synchronised from a recording (step 01);
- ``models/<method>.json``, ``tables/hyperparameters.csv``,
  ``tables/coefficients.csv`` (step 02);
- ``figures/fig06.png`` .. ``fig11.png``, ``table3.csv``, ``table3.md``,
  ``heldout/<model>.csv`` (held-out predictions, m, NaN where a row was never
  held out) with ``heldout/<model>.folds.json`` (step 03; step 04 adds its models);
- ``beyond/``: ``figures/``, ``tables/``, ``exports/``, ``planning/`` (step 04);
- ``iso9283.csv``, ``iso9283.md``, ``iso9283.png`` (step 05, ISO 9283 tests);
- ``metrics.json`` (``calib_lib.workbook.metrics_file``), ``notebooks/``,
  ``report.html`` (the pipeline);
- beside each result a later step reuses (``static/``, ``models/<method>.json``
  of step 02, ``heldout/<model>.csv``): its cache key ``<stem>.key.json``
  (``calib_lib.workbook.cache``).

Every writer here goes through ``calib_lib.files`` and writes only below ``root``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from calib_lib.files import atomic_target, write_text


@dataclass(frozen=True)
class RunFolder:
    """The output folder of one run on one dataset (it need not exist yet)."""

    root: Path

    def __post_init__(self):
        object.__setattr__(self, "root", Path(self.root))

    def _inside(self, *parts: str) -> Path:
        path = self.root.joinpath(*parts)
        if not path.resolve().is_relative_to(self.root.resolve()):
            raise ValueError(f"{path}: outside the run folder {self.root}")
        return path

    @property
    def static(self) -> Path:
        return self._inside("static")

    @property
    def metrics(self) -> Path:
        return self._inside("metrics.json")

    @property
    def notebooks(self) -> Path:
        return self._inside("notebooks")

    @property
    def report(self) -> Path:
        return self._inside("report.html")

    def model(self, method: str) -> Path:
        return self._inside("models", f"{method}.json")

    def table3(self, suffix: str) -> Path:
        """``table3.csv`` or ``table3.md`` (suffix "csv" or "md")."""
        return self._inside(f"table3.{suffix}")

    def table(self, name: str) -> Path:
        """Step 02's tables ``tables/<name>``."""
        return self._inside("tables", name)

    def figure(self, name: str) -> Path:
        return self._inside("figures", name)

    def heldout(self, name: str) -> Path:
        """Held-out predictions ``heldout/<model>.csv`` and their ``<model>.folds.json``."""
        return self._inside("heldout", name if name.endswith(".json") else f"{name}.csv")

    def beyond(self, *parts: str) -> Path:
        """Step 04's outputs: ``beyond/figures/..``, ``beyond/tables/..``, ``beyond/exports``."""
        return self._inside("beyond", *parts)

    def iso9283(self, suffix: str) -> Path:
        """``iso9283.csv``, ``.md`` or ``.png`` of an ISO 9283 test (step 05)."""
        return self._inside(f"iso9283.{suffix}")

    def relative(self, path) -> str:
        """A path of this run as the report shows it: relative to the run folder."""
        return str(Path(path).relative_to(self.root))


def save_figure(fig, path: Path, dpi: int = 120) -> Path:
    """A matplotlib figure as PNG, written safely; the figure is closed (a notebook shows
    it with ``display(fig)`` where it belongs, not at the end of the step's cell)."""
    import matplotlib.pyplot as plt

    with atomic_target(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)
    return path


def save_csv(frame, path: Path, **options) -> Path:
    """A DataFrame as CSV (``DataFrame.to_csv`` options), written safely."""
    return write_text(path, frame.to_csv(**options))
