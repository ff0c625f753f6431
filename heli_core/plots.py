"""Plotly figures in the paper's layout (Figs. 4-7): outputs against references, tracking
errors, control signals; several runs overlaid (e.g. fuzzy vs PID).

Each run keeps one colour in every panel, the reference keeps its own style (thin, black,
dotted), and every trace is thinned to at most ``max_points`` samples (a 20 s run at 1 ms has
20 001 per signal, which made a file of 12-15 MB; a screen shows a few thousand at most).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from .simulate import SimulationResult

MAX_TRACE_POINTS = 2000  # samples per trace in a figure (the first and last always kept)
RUN_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf")
REFERENCE_LINE = {"color": "black", "width": 1, "dash": "dot"}

_ROWS = (
    ("Outputs", (("eps", "eps_d", "roll eps [rad]"), ("psi", "psi_d", "yaw psi [rad]"),
                 ("theta", "theta_d", "pitch theta [rad]"))),
    ("Tracking errors", (("e_eps", None, "roll error [rad]"), ("e_psi", None, "yaw error [rad]"),
                         ("e_theta", None, "pitch error [rad]"))),
    ("Control signals", (("v1", None, "v1 (roll) [N]"), ("v2", None, "v2 (yaw) [N]"),
                         ("u2", None, "u2 (pitch) [N]"))),
)


def thinning_indices(n: int, max_points: int = MAX_TRACE_POINTS) -> np.ndarray:
    """Indices of at most `max_points` evenly strided samples of n, the last one included."""
    if max_points < 2:
        raise ValueError(f"max_points: must be at least 2, got {max_points}")
    if n <= max_points:
        return np.arange(n)
    stride = -(-(n - 1) // (max_points - 1))  # ceil: (max_points - 1) strides cover n - 1
    idx = np.arange(0, n, stride)
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def response_figure(results: Sequence[SimulationResult], names: Sequence[str] | None = None,
                    title: str = "", max_points: int = MAX_TRACE_POINTS) -> go.Figure:
    """A 3x3 grid: rows outputs / errors / controls, columns roll / yaw / pitch."""
    names = list(names or [f"{r.controller} ({r.scenario})" for r in results])
    titles = [label for _, cols in _ROWS for _, _, label in cols]
    fig = make_subplots(rows=3, cols=3, subplot_titles=titles, shared_xaxes=True,
                        vertical_spacing=0.08, horizontal_spacing=0.06)
    for k, (res, name) in enumerate(zip(results, names)):
        keep = thinning_indices(len(res.time), max_points)
        line = {"color": RUN_COLOURS[k % len(RUN_COLOURS)], "width": 1.5}
        status = "diverged" if res.diverged else f"RMSE {res.rmse:.4f}"
        for row, (_, cols) in enumerate(_ROWS, start=1):
            for col, (key, ref, _) in enumerate(cols, start=1):
                fig.add_trace(go.Scatter(x=res.time[keep], y=res.series[key][keep], name=f"{name} ({status})",
                                         legendgroup=name, showlegend=(row == 1 and col == 1), line=line),
                              row=row, col=col)
                if ref and k == 0:
                    fig.add_trace(go.Scatter(x=res.time[keep], y=res.series[ref][keep], name="reference",
                                             legendgroup="reference", showlegend=(col == 1), line=REFERENCE_LINE),
                                  row=row, col=col)
    for col in (1, 2, 3):
        fig.update_xaxes(title_text="t [s]", row=3, col=col)
    fig.update_layout(title=title, height=900, legend={"orientation": "h", "y": -0.08})
    return fig
