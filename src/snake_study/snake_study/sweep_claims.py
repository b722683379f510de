"""Where the paper's claims hold over a sweep: ``DIR/claims.md`` and ``DIR/claims.png``.

The claims of Section 4 (Figs. 8-11), proposed measure against the ordinary one at the same
point, each over a window w of the run:

* winding: the winding amplitude is >= 5x larger with the proposed measure,
  W_p >= 5 W_o (``winding_amplitude_m``);
* side force: mean ||f|| is >= 2x smaller, F_o >= 2 F_p (``mean_side_force_N``);
* torque: mean ||tau|| is within 2x, 1/2 <= T_p / T_o <= 2 (``mean_torque_Nm``).

Windows: the second half of a 30 s run (15-30 s, the paper's figures) and of a 60 s run
(30-60 s), i.e. the ``run30s.*`` and ``run60s.*`` columns of results.csv
(:mod:`snake_study.sweep_task`); a window longer than the sweep's runs is reported as not
available. A point counts when both its rows are in results.csv; a run whose simulation
failed (its ``error`` cell) makes every claim fail there.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from .sweep_results import RESULTS_FILE, read_results
from .sweep_spec import SweepPoint, SweepSpec
from .sweep_task import window_column

__all__ = [
    "CLAIMS",
    "ClaimResult",
    "claim_ratios",
    "evaluate_claims",
    "write_claims",
]

#: (name, text, test of the ratio) of each claim; the ratio is (winding p/o, force o/p, tau p/o).
CLAIMS = (
    ("winding", "winding >= 5x larger with proposed (W_p / W_o >= 5)", lambda r: r >= 5.0),
    ("side_force", "mean ‖f‖ >= 2x smaller with proposed (F_o / F_p >= 2)", lambda r: r >= 2.0),
    ("torque", "mean ‖τ‖ within 2x (1/2 <= T_p / T_o <= 2)", lambda r: 0.5 <= r <= 2.0),
)
WINDOW_TEXT = {30.0: "15-30 s of a 30 s run (the paper's window)",
               60.0: "30-60 s of a 60 s run"}


def _ratio(a: float, b: float) -> float:
    if b == 0.0:
        return math.inf if a > 0.0 else math.nan
    return a / b


def claim_ratios(prop: Mapping[str, str], ordi: Mapping[str, str],
                 window_s: float) -> tuple[float, float, float] | None:
    """(W_p / W_o, F_o / F_p, T_p / T_o) over the window of a ``window_s`` run from two
    results.csv rows, or None when a row has an error or lacks the window."""
    if prop.get("error") or ordi.get("error"):
        return None
    try:
        w = [float(r[window_column(window_s, "winding_amplitude_m")]) for r in (prop, ordi)]
        f = [float(r[window_column(window_s, "mean_side_force_N")]) for r in (prop, ordi)]
        t = [float(r[window_column(window_s, "mean_torque_Nm")]) for r in (prop, ordi)]
    except (KeyError, ValueError):
        return None
    return _ratio(w[0], w[1]), _ratio(f[1], f[0]), _ratio(t[0], t[1])


@dataclass(frozen=True)
class ClaimResult:
    """The claims over one window.

    Attributes:
        window_s: the run duration whose second half is the window [s].
        points: the points with both runs present, in sweep order.
        ratios: per point, (W_p / W_o, F_o / F_p, T_p / T_o), or None (a run failed).
        holds: per claim name (and "all"), per point, whether it holds.
    """

    window_s: float
    points: tuple[SweepPoint, ...]
    ratios: tuple[tuple[float, float, float] | None, ...]
    holds: dict[str, tuple[bool, ...]]


def evaluate_claims(spec: SweepSpec, rows: Sequence[Mapping[str, str]],
                    window_s: float) -> ClaimResult:
    """The claims at every point of ``spec`` that has a proposed and an ordinary row."""
    by = {(r.get("point"), r.get("controller")): r for r in rows}
    points, ratios = [], []
    for p in spec.points:
        prop, ordi = by.get((p.point_id, "proposed")), by.get((p.point_id, "ordinary"))
        if prop is None or ordi is None:
            continue
        points.append(p)
        ratios.append(claim_ratios(prop, ordi, window_s))
    holds: dict[str, tuple[bool, ...]] = {}
    for name, _, test in CLAIMS:
        i = [c[0] for c in CLAIMS].index(name)
        holds[name] = tuple(r is not None and bool(test(r[i])) for r in ratios)
    holds["all"] = tuple(all(holds[c[0]][j] for c in CLAIMS) for j in range(len(points)))
    return ClaimResult(window_s, tuple(points), tuple(ratios), holds)


def _fmt(x: float) -> str:
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf"
    return f"{x:.2f}"


def _levels(spec: SweepSpec, res: ClaimResult, name: str) -> list[str]:
    """Per swept key and value: at how many of its points the claim holds."""
    lines = []
    for key in spec.keys:
        cells: dict[str, list[bool]] = {}
        for p, h in zip(res.points, res.holds[name], strict=True):
            cells.setdefault(p.cells()[list(p.values).index(key)], []).append(h)
        if len(cells) < 2:
            continue
        parts = [f"{v}: {sum(hs)}/{len(hs)}" for v, hs in cells.items()]
        lines.append(f"`{key}` " + ", ".join(parts))
    return lines


def _window_section(spec: SweepSpec, res: ClaimResult) -> list[str]:
    n = len(res.points)
    text = WINDOW_TEXT.get(res.window_s, f"second half of a {res.window_s:g} s run")
    out = [f"## Window: {text}", ""]
    failed = sum(r is None for r in res.ratios)
    if failed:
        out += [f"{failed} of the {n} points have a run that failed (counted as failing).", ""]
    out += ["| claim | holds at | fails at |", "|---|---|---|"]
    for name, text, _ in (*CLAIMS, ("all", "all three claims", None)):
        h = res.holds[name]
        out.append(f"| {text} | {sum(h)} of {n} points | {n - sum(h)} of {n} points |")
    out.append("")
    for name, text, _ in (*CLAIMS, ("all", "all three claims", None)):
        h = res.holds[name]
        if 0 < sum(h) < n and spec.keys:
            out.append(f"Where **{text}** holds, by swept value (holds / points):")
            out.append("")
            out += [f"- {line}" for line in _levels(spec, res, name)]
            out.append("")
        elif sum(h) == 0 and n:
            out += [f"**{text}** fails at every point.", ""]
        elif n:
            out += [f"**{text}** holds at every point.", ""]
    good = [p for p, h in zip(res.points, res.holds["all"], strict=True) if h]
    if good and spec.keys:
        out += ["Points where all three hold:", ""]
        out += [f"- `{p.point_id}`: " + ", ".join(
            f"{k} = {c}" for k, c in zip(p.values, p.cells(), strict=True)) for p in good]
        out.append("")
    return out


def _table(spec: SweepSpec, results: Sequence[ClaimResult]) -> list[str]:
    head = ["point", *spec.keys]
    for r in results:
        w = f"{r.window_s:g}s"
        head += [f"W_p/W_o {w}", f"F_o/F_p {w}", f"T_p/T_o {w}"]
    out = ["## Every point", "", "| " + " | ".join(head) + " |",
           "|" + "---|" * len(head)]
    base = results[0]
    for j, p in enumerate(base.points):
        cells = [f"`{p.point_id}`", *p.cells()]
        for r in results:
            ratio = r.ratios[j]
            cells += ["failed"] * 3 if ratio is None else [_fmt(x) for x in ratio]
        out.append("| " + " | ".join(cells) + " |")
    out.append("")
    return out


def _figure(results: Sequence[ClaimResult], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results), figsize=(5.2 * len(results), 4.4), squeeze=False)
    for ax, res in zip(axes[0], results, strict=True):
        ok = [(r, t) for r, t in zip(res.ratios, res.holds["torque"], strict=True)
              if r is not None and all(math.isfinite(x) and x > 0 for x in r[:2])]
        for tau_ok, marker, label in ((True, "o", "|tau| within 2x"),
                                      (False, "x", "|tau| not within 2x")):
            xs = [r[0] for r, t in ok if t == tau_ok]
            ys = [r[1] for r, t in ok if t == tau_ok]
            if xs:
                ax.scatter(xs, ys, marker=marker, label=label, alpha=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.axvline(5.0, color="k", lw=0.8, ls="--")
        ax.axhline(2.0, color="k", lw=0.8, ls="--")
        xl, yl = ax.get_xlim(), ax.get_ylim()
        ax.fill_between([5.0, max(xl[1], 6.0)], 2.0, max(yl[1], 2.5), color="g", alpha=0.1,
                        label="winding and |f| claims")
        ax.set_xlim(min(xl[0], 0.5), max(xl[1], 6.0))
        ax.set_ylim(min(yl[0], 0.5), max(yl[1], 2.5))
        ax.set_xlabel("winding ratio W_p / W_o")
        ax.set_ylabel("side-force ratio F_o / F_p")
        n, k = len(res.points), sum(res.holds["all"])
        ax.set_title(f"{WINDOW_TEXT.get(res.window_s, f'{res.window_s:g} s run')}\n"
                     f"all three claims at {k} of {n} points", fontsize=9)
        ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_claims(spec: SweepSpec, out: Path, *, figure: bool = True) -> Path:
    """Write ``out/claims.md`` (and ``out/claims.png`` with ``figure``) from
    ``out/results.csv``; returns the path of claims.md."""
    _, rows = read_results(out / RESULTS_FILE)
    ids = {p.point_id for p in spec.points}
    rows = [r for r in rows if r.get("point") in ids]
    md = out / "claims.md"
    lines = ["# The paper's claims over the sweep", "",
             f"SPEC {spec.source}: {len(spec.points)} points x controllers "
             f"{list(spec.controllers)}, runs of {spec.duration_s:g} s; "
             f"{len(rows)} of {spec.n_runs} runs in results.csv."]
    if spec.description:
        lines += ["", spec.description.strip()]
    lines.append("")
    if not {"proposed", "ordinary"} <= set(spec.controllers):
        lines += ["The claims compare the proposed with the ordinary measure at the same point; "
                  "this sweep does not run both.", ""]
        md.write_text("\n".join(lines))
        return md
    results = []
    for w in (30.0, 60.0):
        if w > spec.duration_s * (1.0 + 1e-12):
            lines += [f"## Window: {WINDOW_TEXT[w]}", "",
                      f"Not available: the runs last {spec.duration_s:g} s.", ""]
            continue
        res = evaluate_claims(spec, rows, w)
        results.append(res)
        lines += _window_section(spec, res)
    if results and results[0].points:
        if figure:
            _figure(results, out / "claims.png")
            lines += ["![claims](claims.png)", "",
                      "*Each marker is one point: the winding ratio against the side-force "
                      "ratio (log scales); the shaded corner is where both hold, a circle "
                      "where the torque claim holds too.*", ""]
        lines += _table(spec, results)
    md.write_text("\n".join(lines))
    return md
