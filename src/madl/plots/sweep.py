"""Figures of sweeps (rows in, Figures out; nothing is solved here).

* one varied parameter (or several zipped): the MADL against the first
  parameter, one line per link model and criterion, each point marked by its
  binding actuator; a payload that is only a lower bound (a solve failed
  above it) as a hollow triangle off the line; other failed points as red
  crosses on the axis;
* two varied parameters (a grid): one heat map per link model and criterion,
  each cell labelled with the MADL and the binding actuator.

More than two gridded parameters get no figure (``sweep.csv`` holds them).
"""

from __future__ import annotations

import numpy as np

from madl.plots.robot import _subplots

__all__ = ["sweep_figures", "madl_curve_figure", "madl_heatmap_figure"]

_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


def _numeric(values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _case_label(row) -> str:
    return f"{row.link_model.value}, {row.criterion.value}"


def madl_curve_figure(rows, path: str, title: str = ""):
    """MADL [kg] against the parameter ``path``: a line per case, markers by binding actuator."""
    fig, ax = _subplots(figsize=(7, 4.5))
    cases = list(dict.fromkeys(_case_label(r) for r in rows))
    actuators = sorted({r.binding_actuator for r in rows if r.success and r.binding_actuator})
    marker = {a: _MARKERS[k % len(_MARKERS)] for k, a in enumerate(actuators)}
    xs_all = [r.params[path] for r in rows]
    numeric = _numeric(xs_all)
    order = sorted(set(xs_all), key=lambda v: (str(type(v)), v)) if not numeric else None
    pos = (lambda v: v) if numeric else (lambda v: order.index(v))
    colors = {c: f"C{k}" for k, c in enumerate(cases)}
    for case in cases:
        sel = sorted((r for r in rows if _case_label(r) == case and r.success and r.madl_kg is not None),
                     key=lambda r: pos(r.params[path]))
        if sel:
            ax.plot([pos(r.params[path]) for r in sel], [r.madl_kg for r in sel], "-", color=colors[case], label=case)
            for r in sel:
                ax.plot(pos(r.params[path]), r.madl_kg, marker.get(r.binding_actuator, "o"), color=colors[case],
                        ms=6, mfc="white" if r.status == "m_max" else colors[case])
        else:
            ax.plot([], [], "-", color=colors[case], label=f"{case} (no MADL found)")
        low = [r for r in rows if _case_label(r) == case and r.status == "failed_solve" and r.madl_kg is not None]
        if low:  # a solve failed above: the payload is only a lower bound of the MADL
            ax.plot([pos(r.params[path]) for r in low], [r.madl_kg for r in low], "^", color=colors[case], mfc="none",
                    ms=8, ls="none")
        bad = [r for r in rows if _case_label(r) == case and r.state == "failed" and r not in low]
        if bad:
            ax.plot([pos(r.params[path]) for r in bad], [0.0] * len(bad), "x", color="red", ms=8,
                    transform=ax.get_xaxis_transform(), clip_on=False)
    for a in actuators:
        ax.plot([], [], marker[a], color="gray", ls="none", label=f"binding: {a}")
    if any(r.status == "failed_solve" and r.madl_kg is not None for r in rows):
        ax.plot([], [], "^", color="gray", mfc="none", ls="none", label="lower bound (a solve failed above)")
    if any(r.state == "failed" and not (r.status == "failed_solve" and r.madl_kg is not None) for r in rows):
        ax.plot([], [], "x", color="red", ls="none", label="failed (see sweep.csv)")
    if numeric:
        vals = np.array([v for v in xs_all], dtype=float)
        if np.all(vals > 0) and vals.max() / vals.min() >= 20:
            ax.set_xscale("log")
    else:
        ax.set_xticks(range(len(order)), [str(v) for v in order])
    ax.set_xlabel(path)
    ax.set_ylabel("MADL [kg]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    return fig


def madl_heatmap_figure(rows, path_x: str, path_y: str, title: str = ""):
    """A heat map of the MADL [kg] over two parameters; cells labelled 'MADL / binding actuator'."""
    xs = sorted(set(r.params[path_x] for r in rows), key=lambda v: (str(type(v)), v))
    ys = sorted(set(r.params[path_y] for r in rows), key=lambda v: (str(type(v)), v))
    grid = np.full((len(ys), len(xs)), np.nan)
    fig, ax = _subplots(figsize=(1.2 * len(xs) + 3, 0.7 * len(ys) + 2.5))
    for r in rows:
        if r.success and r.madl_kg is not None:
            grid[ys.index(r.params[path_y]), xs.index(r.params[path_x])] = r.madl_kg
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
    mid = np.nanmean(grid) if np.isfinite(grid).any() else 0.0
    for r in rows:
        i, j = ys.index(r.params[path_y]), xs.index(r.params[path_x])
        if r.success and r.madl_kg is not None:
            text, color = f"{r.madl_kg:.3g}\n{r.binding_actuator or ''}", "w" if r.madl_kg < mid else "k"
        else:
            text, color = ("failed" if r.state == "failed" else "—"), "red"
        ax.text(j, i, text, ha="center", va="center", fontsize=7, color=color)
    fig.colorbar(im, ax=ax, label="MADL [kg]")
    ax.set_xticks(range(len(xs)), [f"{v:.4g}" if isinstance(v, float) else str(v) for v in xs], rotation=45)
    ax.set_yticks(range(len(ys)), [f"{v:.4g}" if isinstance(v, float) else str(v) for v in ys])
    ax.set_xlabel(path_x)
    ax.set_ylabel(path_y)
    if title:
        ax.set_title(title)
    return fig


def sweep_figures(definition, rows) -> dict:
    """stem -> Figure for a sweep's rows (an empty dict when no figure fits: three or more gridded parameters)."""
    paths = definition.param_paths
    rows = list(rows)
    name = definition.config_name
    if not rows:
        return {}
    if len(paths) == 1 or definition.zip:
        label = paths[0] if len(paths) == 1 else f"{paths[0]} (zipped with {', '.join(paths[1:])})"
        fig = madl_curve_figure(rows, paths[0], f"{name}: MADL against {label}")
        return {"madl": fig}
    if len(paths) == 2:
        out = {}
        for case in dict.fromkeys((r.link_model, r.criterion) for r in rows):
            sel = [r for r in rows if (r.link_model, r.criterion) == case]
            out[f"madl-{case[1].value}-{case[0].value}"] = madl_heatmap_figure(
                sel, paths[0], paths[1], f"{name}: {case[1].value} MADL, {case[0].value} links")
        return out
    return {}
