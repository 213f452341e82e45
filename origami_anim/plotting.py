"""Figures for reports, benchmarks and experiments, drawn without pyplot.

`matplotlib.figure.Figure` needs no backend, so drawing here never changes the backend of a
program that calls the library (pyplot's `matplotlib.use("Agg")` would). PNGs are written with no
timestamp or software version in their metadata, so the same data gives the same bytes.
"""
from __future__ import annotations

from pathlib import Path

from origami_anim.io.atomic import atomic_path

REPRODUCIBLE_METADATA = {"png": {"Software": None}, "svg": {"Date": None, "Creator": None},
                         "pdf": {"CreationDate": None, "ModDate": None, "Producer": None, "Creator": None}}


def new_figure(nrows: int = 1, ncols: int = 1, **kwargs):
    """A backend-free figure and its axes, as `pyplot.subplots` would return them."""
    from matplotlib.figure import Figure

    layout = kwargs.pop("layout", "constrained")
    fig = Figure(figsize=kwargs.pop("figsize", (8, 5.5)), layout=layout)
    return fig, fig.subplots(nrows, ncols, **kwargs)


def save_figure(fig, path, dpi: int = 110) -> Path:
    """Write the figure atomically; the format is the path's suffix (png when it has none)."""
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=fmt, dpi=dpi, metadata=REPRODUCIBLE_METADATA.get(fmt))
    return path
