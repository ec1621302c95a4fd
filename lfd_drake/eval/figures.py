"""Figure helpers shared by scenario reports (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["COLORS", "colour", "covariance_ellipse", "new_figure", "save_figure"]

COLORS = ("tab:blue", "tab:red", "tab:green", "tab:orange", "tab:purple", "tab:brown",
          "tab:pink", "tab:gray", "tab:olive", "tab:cyan")


def colour(i: int) -> str:
    """Colour of state / joint ``i`` (cycles, so any number of states can be drawn)."""
    return COLORS[i % len(COLORS)]


def covariance_ellipse(ax, mu, cov, n_sigma: float = 2.0, **kw):
    """Adds the ``n_sigma`` ellipse of a 2-D Gaussian ``(mu, cov)`` to ``ax``; returns it.

    Keyword arguments go to :class:`matplotlib.patches.Ellipse` (``facecolor``, ``alpha``,
    ``label`` ...).
    """
    from matplotlib.patches import Ellipse

    vals, vecs = np.linalg.eigh(np.asarray(cov, dtype=float))
    vals = np.maximum(vals, 0.0)
    angle = np.degrees(np.arctan2(vecs[1, -1], vecs[0, -1]))
    patch = Ellipse(mu, 2 * n_sigma * np.sqrt(vals[-1]), 2 * n_sigma * np.sqrt(vals[0]),
                    angle=angle, **kw)
    ax.add_patch(patch)
    return patch


def new_figure(*args, **kwargs):
    """``plt.subplots`` on the Agg backend (headless)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(*args, **kwargs)


def save_figure(fig, path: str | Path, dpi: int = 110) -> str:
    """Saves and closes ``fig``; returns the file name (for ``Report.figures``)."""
    import matplotlib.pyplot as plt

    path = Path(path)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path.name
