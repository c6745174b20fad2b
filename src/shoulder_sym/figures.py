"""Shared figure helpers (optional extra ``plot``: ``pip install 'shoulder-sym[plot]'``).

matplotlib is imported lazily and drawn with the Agg canvas (no pyplot, no global backend
change); every figure module of the package draws through :func:`new_figure`.
"""

from __future__ import annotations

INSTALL_HINT = "pip install 'shoulder-sym[plot]'"
#: Resolution of every PNG the package writes (dots per inch).
DPI = 100


def available() -> bool:
    """True when matplotlib can be imported."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


def new_figure(w: float, h: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig
