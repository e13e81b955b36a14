"""What every figure of the workbook shares: labelled axes, a small legend, a tight layout."""

from __future__ import annotations


def finish(fig, ax, xlabel: str, ylabel: str, title: str, grid: bool = False, legend=True):
    """Label the axes, title them, optionally grid (major and minor) and add a legend
    (``legend`` may be a ``loc`` string); returns the laid-out figure."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    if grid:
        ax.grid(True, which="both", alpha=0.3)
    if legend:
        ax.legend(fontsize=8, **({} if legend is True else {"loc": legend}))
    fig.tight_layout()
    return fig
