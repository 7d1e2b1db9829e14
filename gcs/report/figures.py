"""Figures like the paper's Sec. IV (Fig. 2 tracking errors, Fig. 3 responses, Fig. 4 3-D trajectories),
plus observer errors and loop timing. Each builder takes `RunData` and returns a matplotlib `Figure`;
nothing here reads or writes files. matplotlib is optional (`pip install -e .[plot]`) and is imported
only by `require_matplotlib`, with the Agg canvas so no display or pyplot state is involved.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from .run_data import AgentSeries, ReportError, RunData

if TYPE_CHECKING:
    from matplotlib.figure import Figure

INSTALL_HINT = "pip install -e '.[plot]'  (or: pip install 'matplotlib>=3.6')"
POSITION_LABELS = ("x", "y", "z")
ATTITUDE_LABELS = ("\\phi", "\\theta", "\\psi")
N_COLOURS = 10  # matplotlib's default cycle C0..C9


class PlotDependencyError(ReportError):
    """matplotlib is not installed."""


@dataclass(frozen=True)
class FigureStyle:
    width_in: float = 12.0
    height_in: float = 7.5
    dpi: int = 100
    max_points_per_line: int = 2000  # longer series are strided, so 1000-agent runs stay drawable
    max_legend_agents: int = 8  # above this, no per-agent legend
    shape_instants: int = 5  # formation polygons drawn in the 3-D figure
    log_floor_m: float = 1e-6  # observer errors are clipped to this on the log axis
    hist_bins: int = 50
    line_width: float = 1.0

    def __post_init__(self) -> None:
        for name in ("width_in", "height_in", "dpi", "max_points_per_line", "hist_bins", "line_width", "log_floor_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"FigureStyle.{name} must be > 0, got {getattr(self, name)!r}")
        if self.shape_instants < 1:
            raise ValueError(f"FigureStyle.shape_instants must be >= 1, got {self.shape_instants}")


def require_matplotlib() -> None:
    """Raise PlotDependencyError, with the install command, if matplotlib cannot be imported."""
    try:
        import matplotlib.backends.backend_agg  # noqa: F401
        import matplotlib.figure  # noqa: F401
    except ImportError as exc:
        raise PlotDependencyError(f"figures need matplotlib, which is not installed; install it with: {INSTALL_HINT}") from exc


def _figure(style: FigureStyle) -> "Figure":
    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(style.width_in, style.height_in), dpi=style.dpi, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _colour(k: int) -> str:
    return f"C{k % N_COLOURS}"


def _stride(n: int, style: FigureStyle) -> int:
    return max(1, math.ceil(n / style.max_points_per_line))


def _legend(fig: "Figure", ax: Any, run: RunData, style: FigureStyle) -> None:
    if len(run.agents) <= style.max_legend_agents:
        ax.legend(loc="best", fontsize="small")
    else:
        fig.text(0.01, 0.01, f"{len(run.agents)} agents, one line each", fontsize="small")


def _time_label(run: RunData) -> str:
    return "t since synchronised start (s)" if run.has_start else "t since first row (s), no synchronised start"


def _engaged(a: AgentSeries, style: FigureStyle) -> np.ndarray:
    """Indices of the engaged rows, strided for drawing."""
    idx = np.nonzero(a.engaged)[0]
    return idx[:: _stride(len(idx), style)]


def _all_rows(a: AgentSeries, style: FigureStyle) -> np.ndarray:
    return np.arange(0, len(a.t_s), _stride(len(a.t_s), style))


def tracking_errors_figure(run: RunData, style: FigureStyle = FigureStyle()) -> "Figure":
    """Fig. 2: components of p_i - f_i - p0(t) and eta_i - eta_d over the engaged rows."""
    fig = _figure(style)
    axes = fig.subplots(2, 3, sharex=True)
    for k, a in enumerate(run.agents):
        ix = _engaged(a, style)
        ep, ee = a.formation_error[ix], a.attitude_error[ix]
        for c in range(3):
            axes[0][c].plot(a.t_s[ix], ep[:, c], color=_colour(k), lw=style.line_width, label=f"agent {a.id}")
            axes[1][c].plot(a.t_s[ix], ee[:, c], color=_colour(k), lw=style.line_width, label=f"agent {a.id}")
    _label_position_attitude_grid(axes, run, "e_{{{}}}")
    _legend(fig, axes[0][0], run, style)
    fig.suptitle(f"{run.name}: formation tracking errors $p_i - f_i - p_0(t)$ and $\\eta_i - \\eta_d$ (cf. Fig. 2)")
    return fig


def _label_position_attitude_grid(axes, run: RunData, symbol: str) -> None:
    """Label a 2x3 grid: position components (m) on top, attitude components (rad) below."""
    for c in range(3):
        axes[0][c].set_ylabel(f"${symbol.format(POSITION_LABELS[c])}$ (m)")
        axes[1][c].set_ylabel(f"${symbol.format(ATTITUDE_LABELS[c])}$ (rad)")
        axes[1][c].set_xlabel(_time_label(run))
        for r in range(2):
            axes[r][c].grid(True, alpha=0.3)

def responses_figure(run: RunData, style: FigureStyle = FigureStyle()) -> "Figure":
    """Fig. 3: x, y, z and phi, theta, psi per agent over the whole record; dashed, while engaged: f_i + p0(t)
    and eta_d."""
    fig = _figure(style)
    axes = fig.subplots(2, 3, sharex=True)
    for k, a in enumerate(run.agents):
        ix = _all_rows(a, style)
        slot = (a.offset_m + a.p0)[ix]
        ref = np.where(a.engaged[ix, None], slot, np.nan)
        for c in range(3):
            axes[0][c].plot(a.t_s[ix], a.p[ix, c], color=_colour(k), lw=style.line_width, label=f"agent {a.id}")
            axes[0][c].plot(a.t_s[ix], ref[:, c], color=_colour(k), lw=style.line_width, ls="--", alpha=0.6)
            axes[1][c].plot(a.t_s[ix], a.eta[ix, c], color=_colour(k), lw=style.line_width, label=f"agent {a.id}")
            axes[1][c].plot(a.t_s[ix], a.eta_d[ix, c], color=_colour(k), lw=style.line_width, ls="--", alpha=0.6)
    _label_position_attitude_grid(axes, run, "{}")
    _legend(fig, axes[0][0], run, style)
    fig.suptitle(f"{run.name}: position and attitude responses; dashed: $f_i + p_0(t)$ and $\\eta_d$ (cf. Fig. 3)")
    return fig


def shape_instants(run: RunData, style: FigureStyle) -> np.ndarray:
    """Times (s) at which the formation polygon is drawn: evenly over the engaged flight."""
    engaged_t = [a.t_s[a.engaged] for a in run.agents if np.any(a.engaged)]
    if not engaged_t:
        return np.array([])
    lo = min(float(t[0]) for t in engaged_t)
    hi = max(float(t[-1]) for t in engaged_t)
    return np.linspace(lo, hi, style.shape_instants)


def positions_at(run: RunData, t: float) -> np.ndarray:
    """(N, 3) each agent's recorded position nearest in time to t (agents of a `gcs up` run tick apart)."""
    out = []
    for a in run.agents:
        j = int(np.clip(np.searchsorted(a.t_s, t), 0, len(a.t_s) - 1))
        if j > 0 and abs(a.t_s[j - 1] - t) < abs(a.t_s[j] - t):
            j -= 1
        out.append(a.p[j])
    return np.array(out).reshape(-1, 3)


def _closed(points: np.ndarray) -> np.ndarray:
    return np.vstack([points, points[:1]]) if len(points) > 2 else points


def trajectory_3d_figure(run: RunData, style: FigureStyle = FigureStyle()) -> "Figure":
    """Fig. 4: 3-D paths, the leader's path, and the formation polygon (agents in id order) at a few instants."""
    fig = _figure(style)
    ax = fig.add_subplot(projection="3d")
    for k, a in enumerate(run.agents):
        ix = _all_rows(a, style)
        ax.plot(a.p[ix, 0], a.p[ix, 1], a.p[ix, 2], color=_colour(k), lw=style.line_width, label=f"agent {a.id}")
    ax.plot(run.leader_p[:, 0], run.leader_p[:, 1], run.leader_p[:, 2], color="k", ls="--", lw=style.line_width,
            label="leader $p_0(t)$")
    offsets = np.array([a.offset_m for a in run.agents]).reshape(-1, 3)
    for n, t in enumerate(shape_instants(run, style)):
        actual = _closed(positions_at(run, float(t)))
        p0 = run.leader_p[int(np.argmin(np.abs(run.leader_t_s - t)))]
        desired = _closed(offsets + p0)
        first = n == 0
        ax.plot(actual[:, 0], actual[:, 1], actual[:, 2], color="0.2", lw=2 * style.line_width, marker="o",
                markersize=3, label="formation shape" if first else None)
        ax.plot(desired[:, 0], desired[:, 1], desired[:, 2], color="0.5", lw=style.line_width, ls=":",
                label="desired $f_i + p_0$" if first else None)
        ax.scatter([p0[0]], [p0[1]], [p0[2]], color="k", marker="*", s=40)
        ax.text(p0[0], p0[1], p0[2], f" t={t:.1f}s", fontsize="x-small")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_zlabel("z up (m)")
    if len(run.agents) <= style.max_legend_agents:
        ax.legend(loc="upper left", fontsize="small")
    fig.suptitle(f"{run.name}: 3-D trajectories and formation shape (cf. Fig. 4)")
    return fig


def observer_error_figure(run: RunData, style: FigureStyle = FigureStyle()) -> "Figure":
    """||phat_i - f_i - p0(t)|| over the engaged rows, linear and log."""
    fig = _figure(style)
    lin, log = fig.subplots(2, 1, sharex=True)
    for k, a in enumerate(run.agents):
        ix = _engaged(a, style)
        err = a.observer_error[ix]
        lin.plot(a.t_s[ix], err, color=_colour(k), lw=style.line_width, label=f"agent {a.id}")
        log.semilogy(a.t_s[ix], np.maximum(err, style.log_floor_m), color=_colour(k), lw=style.line_width)
    lin.set_ylabel("$\\|\\hat p_i - f_i - p_0\\|$ (m)")
    log.set_ylabel("same, log scale (m)")
    log.set_xlabel(_time_label(run))
    for ax in (lin, log):
        ax.grid(True, alpha=0.3)
    _legend(fig, lin, run, style)
    fig.suptitle(f"{run.name}: distributed observer errors (eq. 8)")
    return fig


def _finite(parts: list[np.ndarray]) -> np.ndarray:
    x = np.concatenate(parts) if parts else np.array([])
    return x[np.isfinite(x)]


def loop_timing_figure(run: RunData, style: FigureStyle = FigureStyle()) -> "Figure":
    """Control loop period and state age: over time per agent, and pooled histograms with p50 / p99."""
    fig = _figure(style)
    axes = fig.subplots(2, 2)
    for row, (field, label) in enumerate((("period_ms", "loop period (ms)"), ("state_age_ms", "state age (ms)"))):
        series, hist = axes[row]
        for k, a in enumerate(run.agents):
            ix = _all_rows(a, style)
            series.plot(a.t_s[ix], getattr(a, field)[ix], color=_colour(k), lw=style.line_width, label=f"agent {a.id}")
        values = _finite([getattr(a, field) for a in run.agents])
        if len(values):
            hist.hist(values, bins=style.hist_bins, color="0.4")
            for q, ls in ((50, "-"), (99, "--")):
                v = float(np.percentile(values, q))
                hist.axvline(v, color="C3", ls=ls, label=f"p{q} = {v:.2f} ms")
        if field == "period_ms":
            series.axhline(run.nominal_period_ms, color="k", ls=":", label=f"nominal {run.nominal_period_ms:.1f} ms")
        series.set_ylabel(label)
        series.set_xlabel(_time_label(run))
        hist.set_xlabel(label)
        hist.set_ylabel("ticks (all agents)")
        hist.legend(loc="best", fontsize="small")
        for ax in (series, hist):
            ax.grid(True, alpha=0.3)
    _legend(fig, axes[0][0], run, style)
    fig.suptitle(f"{run.name}: control loop timing")
    return fig


@dataclass(frozen=True)
class FigureSpec:
    filename: str
    caption: str
    build: Callable[[RunData, FigureStyle], "Figure"]


FIGURES: tuple[FigureSpec, ...] = (
    FigureSpec("fig2_tracking_errors.png", "Fig. 2: position and attitude formation tracking errors", tracking_errors_figure),
    FigureSpec("fig3_responses.png", "Fig. 3: position and attitude responses", responses_figure),
    FigureSpec("fig4_trajectories_3d.png", "Fig. 4: 3-D trajectories with the formation shape", trajectory_3d_figure),
    FigureSpec("observer_errors.png", "Distributed observer errors", observer_error_figure),
    FigureSpec("loop_timing.png", "Control loop period and state age", loop_timing_figure),
)
