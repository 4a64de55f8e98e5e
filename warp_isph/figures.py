"""Figures written to files: matplotlib on its Agg backend (no display needed), laid out, saved, closed.

Used for ``report.png``, ``rom.png`` and the sweep plots, and by the validation scripts and the
examples. Needs matplotlib (ImportError without).
"""

from __future__ import annotations

from pathlib import Path


def subplots(*args, **kwargs):
    """``matplotlib.pyplot.subplots(*args, **kwargs)`` on the Agg backend: (figure, axes)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(*args, **kwargs)


def save_figure(fig, path: str | Path, dpi: int = 120) -> Path:
    """Lay ``fig`` out (``tight_layout``), write it to ``path`` at ``dpi`` dots per inch and close
    it (its memory is freed); returns the path."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return Path(path)
