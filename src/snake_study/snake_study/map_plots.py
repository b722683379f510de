"""Heat maps of the manipulability maps (Figs. 3-6), computed by :mod:`snake_model.maps`.

Log colour scale: sigma2 spans decades and is 0 at the singular postures
(straight body, single arc), so maps whose positive values span more than
:data:`LOG_SCALE_RATIO` are drawn on a log scale floored at
max(smallest positive value, max * 10**-LOG_FLOOR_DECADES); cells below the floor
(zeros included) take the floor colour and the colour bar gets a "min" arrow.


Matplotlib runs on the Agg backend (no display needed).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from snake_model.maps import PeakSummary

__all__ = ["LOG_FLOOR_DECADES", "LOG_SCALE_RATIO", "MEASURES_ORDER", "UNITS", "MapResult",
           "write_plots"]

#: On a log colour scale, values below max * 10**-LOG_FLOOR_DECADES (zeros included)
#: are drawn in the colour of that floor.
LOG_FLOOR_DECADES = 4.0
#: A map gets a log colour scale when its positive values span more than this ratio.
LOG_SCALE_RATIO = 100.0
#: Units of sigma2 of each measure, for the colour bars (matplotlib mathtext).
UNITS = {"ordinary": "m/s$^2$ per N m", "proposed": "m/s$^2$"}
#: Measures in the order of the columns of maps.png.
MEASURES_ORDER = ("ordinary", "proposed")


@dataclass(frozen=True)
class MapResult:
    """What the plots need for one (n_links, measure): aggregate S (len(a), len(T)),
    self-crossing cells (same shape, bool) and the peaks."""

    S: np.ndarray
    crossing: np.ndarray
    peak: PeakSummary


def _colour_norm(S: np.ndarray):
    """(norm, note, clipped) for a map S: linear, or log with an explicit floor.

    Log when the positive values span more than LOG_SCALE_RATIO; the floor is
    max(smallest positive value, max * 10**-LOG_FLOOR_DECADES), and cells below it
    (exact zeros of singular postures included) are drawn in the floor colour.
    """
    from matplotlib.colors import LogNorm, Normalize

    vmax = float(np.max(S))
    pos = S[S > 0]
    if vmax <= 0 or pos.size == 0:
        return Normalize(0.0, 1.0), "all values 0", False
    vmin_pos = float(pos.min())
    if vmax / vmin_pos <= LOG_SCALE_RATIO:
        return Normalize(0.0, vmax), "linear colour scale", False
    floor = max(vmin_pos, vmax * 10.0 ** (-LOG_FLOOR_DECADES))
    n_below = int(np.count_nonzero(S < floor))
    note = f"log scale, floor {floor:.2g}"
    if n_below:
        note += f" ({n_below} cells below it, zeros incl., drawn at floor)"
    return LogNorm(vmin=floor, vmax=vmax), note, n_below > 0


def _draw_map(fig, ax, res: MapResult, a, T, n_links, measure, info, normalised=False):
    from matplotlib.colors import LogNorm, Normalize

    S, peak = res.S, res.peak
    if normalised:
        row_max = S.max(axis=1, keepdims=True)
        S = np.divide(S, row_max, out=np.zeros_like(S), where=row_max > 0)
        norm, note, clipped = Normalize(0.0, 1.0), "each row divided by its max", False
        label = f"{info['aggregate']} sigma2 / its max over T at that a"
    else:
        norm, note, clipped = _colour_norm(S)
        label = f"{info['aggregate']} sigma2 [{UNITS[measure]}]"
    Sd = np.maximum(S, norm.vmin) if isinstance(norm, LogNorm) else S
    mesh = ax.pcolormesh(T, a, Sd, norm=norm, cmap="viridis", shading="nearest")
    cb = fig.colorbar(mesh, ax=ax, extend="min" if clipped else "neither")
    cb.set_label(label)
    if res.crossing.any():
        z = res.crossing.astype(float)
        ax.contourf(T, a, z, levels=[0.5, 1.5], colors="none", hatches=["///"])
        ax.contour(T, a, z, levels=[0.5], colors="w", linewidths=0.8)
        ax.fill_between([], [], facecolor="none", edgecolor="k", hatch="///",
                        label="body crosses itself at some phase")
    ok = np.isfinite(peak.T_per_a)
    ax.plot(peak.T_per_a[ok], a[ok], ".", color="orange", ms=3, label="best T for each a")
    ax.plot([peak.T_best], [peak.a_best], marker="*", color="red", ms=12, mec="k",
            ls="none", label=f"max {peak.value_best:.3g} at T={peak.T_best:.2f}")
    ax.axvline(peak.T_profile, color="red", ls=":", lw=1.2,
               label=f"a-averaged best T={peak.T_profile:.2f}")
    if T[0] <= n_links / 2 <= T[-1]:
        ax.axvline(n_links / 2, color="w", ls="--", lw=0.8,
                   label="T = n/2 (zigzag; mirror axis)")
    ax.set_xlabel("undulation period T [body waves over n links, dimensionless]")
    ax.set_ylabel("amplitude a [rad]")
    ax.set_title(f"{measure} manipulability, {n_links} links: {info['aggregate']} over "
                 f"{info['n_phases']} phases of eq. (21)\n|r_dot| = {info['speed']:g} m/s along "
                 f"e_1; {note}", fontsize=8)
    ax.legend(loc="lower right", fontsize=6, framealpha=0.7)


def write_plots(out_dir: Path, results: dict, a, T, info: dict) -> list[Path]:
    """Write one PNG per (n_links, measure), ``maps.png`` (all of them) and
    ``maps_normalised.png`` (each amplitude row divided by its maximum over T).

    ``results[(n_links, measure)]`` is a :class:`MapResult`; ``info`` holds
    ``aggregate``, ``n_phases`` and ``speed`` for the titles. Uses the Agg
    backend (no display). Returns the written paths.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    keys = sorted(results)
    for n, measure in keys:
        fig, ax = plt.subplots(figsize=(7.0, 5.0), layout="constrained")
        _draw_map(fig, ax, results[(n, measure)], a, T, n, measure, info)
        path = out_dir / f"map_{n}links_{measure}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    links = sorted({n for n, _ in keys})
    measures = [m for m in MEASURES_ORDER if any(k[1] == m for k in keys)]
    for name, normalised in (("maps.png", False), ("maps_normalised.png", True)):
        fig, axes = plt.subplots(len(links), len(measures), squeeze=False, layout="constrained",
                                 figsize=(6.5 * len(measures), 4.6 * len(links)))
        for r, n in enumerate(links):
            for c, measure in enumerate(measures):
                _draw_map(fig, axes[r][c], results[(n, measure)], a, T, n, measure, info,
                          normalised=normalised)
        what = "normalised per amplitude" if normalised else ""
        fig.suptitle(f"Manipulability sigma2 of serpenoid postures {what} (cf. Figs. 3-6); "
                     "hatched: body centreline crosses itself at some phase", fontsize=10)
        path = out_dir / name
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths
