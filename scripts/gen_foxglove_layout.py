"""Write the Foxglove layout docs/foxglove/snake.json with foxglove.layouts.

    python scripts/gen_foxglove_layout.py            # (re)write docs/foxglove/snake.json
    python scripts/gen_foxglove_layout.py --check    # exit 1 if the file differs

The layout (import it in Foxglove: Layouts > Import from file) holds

* a 3D panel on the bridge's ``/scene`` (frame ``odom``, camera from above);
* plots of sigma2 (``/manipulability``, and both measures from ``/manipulability_detail``),
  |f| and |tau| (two layout scripts compute the norms of ``/side_forces`` and of the
  applied torques in ``/joint_states``), the joint angles phi_j (``/joint_states.position``,
  one series per joint) and the head trace y over x (``/head_pose``).

Topic names are those of a suite in the root namespace. It reads bags (snake-record) and the
live bridge (snake-foxglove) alike. test/test_foxglove.py checks that the shipped file equals
what this writes.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import foxglove.layouts as fl

__all__ = ["LAYOUT_PATH", "layout", "layout_json", "main"]

ROOT = Path(__file__).resolve().parents[1]
LAYOUT_PATH = ROOT / "docs" / "foxglove" / "snake.json"


_F_NORM = '''// |f| of /side_forces (std_msgs/Float64MultiArray, one entry per wheel) [N]
import { Input } from "./types.ts";

export const inputs = ["/side_forces"];
export const output = "/snake_script/f_norm";

export default function script(event: Input<"/side_forces">): { f_norm_N: number } {
  const f = Array.from(event.message.data as ArrayLike<number>);
  return { f_norm_N: Math.sqrt(f.reduce((s, v) => s + v * v, 0)) };
}
'''

_TAU_NORM = '''// |tau| of the applied torques (/joint_states effort) [N m]
import { Input } from "./types.ts";

export const inputs = ["/joint_states"];
export const output = "/snake_script/tau_norm";

export default function script(event: Input<"/joint_states">): { tau_norm_Nm: number } {
  const tau = Array.from(event.message.effort as ArrayLike<number>);
  return { tau_norm_Nm: Math.sqrt(tau.reduce((s, v) => s + v * v, 0)) };
}
'''


def _plot(title: str, series: list[fl.PlotSeries], y_label: str, **config) -> fl.PlotPanel:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(paths=series, y_axis_label=y_label,
                                                          show_legend=True, **config))


def layout() -> fl.Layout:
    """The layout of the module docstring."""
    scene = fl.ThreeDeePanel(
        title="snake (odom)",
        config=fl.ThreeDeeConfig(
            follow_tf="odom",
            topics={"/scene": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                    "/markers": fl.BaseRendererRosMarkerTopicSettings(visible=False)},
        ),
    )
    sigma2 = _plot("sigma2 [m/s^2]", [
        fl.PlotSeries(value="/manipulability.data", label="sigma2 (node's measure)"),
        fl.PlotSeries(value="/manipulability_detail.data[1]", label="sigma2 proposed"),
        fl.PlotSeries(value="/manipulability_detail.data[3]", label="sigma2 ordinary"),
    ], "sigma2 [m/s^2]")
    norms = _plot("|f| [N], |tau| [N m]", [
        fl.PlotSeries(value="/snake_script/f_norm.f_norm_N", label="|f| [N]"),
        fl.PlotSeries(value="/snake_script/tau_norm.tau_norm_Nm", label="|tau| [N m]"),
    ], "|f| [N], |tau| [N m]")
    joints = _plot("joint angles phi [rad]", [
        fl.PlotSeries(value="/joint_states.position", label="phi", array_expansion="byIndex"),
    ], "phi [rad]")
    trace = _plot("head trace y over x [m]", [
        fl.PlotSeries(value="/head_pose.pose.position.y", label="head y [m]"),
    ], "y [m]", x_axis_val="custom",
        x_axis_path=fl.PlotXAxisPath(value="/head_pose.pose.position.x", enabled=True),
        x_axis_label="x [m]")

    def column(*panels) -> fl.SplitContainer:
        return fl.SplitContainer(direction="column",
                                 items=[fl.SplitItem(content=p) for p in panels])

    return fl.Layout(
        content=fl.SplitContainer(direction="row", items=[
            fl.SplitItem(proportion=3, content=column(scene, trace)),
            fl.SplitItem(proportion=2, content=column(sigma2, norms, joints)),
        ]),
        user_scripts={
            "f_norm": fl.UserScript(name="|f| of side_forces", source_code=_F_NORM),
            "tau_norm": fl.UserScript(name="|tau| of joint_states", source_code=_TAU_NORM),
        },
    )


def layout_json() -> str:
    """The text of docs/foxglove/snake.json: the layout's JSON, indented (ends with a newline)."""
    return json.dumps(json.loads(layout().to_json()), indent=2) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check`` compare) the layout file; the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 if the shipped file differs")
    args = parser.parse_args(argv)
    text = layout_json()
    current = LAYOUT_PATH.read_text() if LAYOUT_PATH.is_file() else None
    if args.check:
        if current != text:
            print(f"gen_foxglove_layout: {LAYOUT_PATH.relative_to(ROOT)} is out of date "
                  "(run scripts/gen_foxglove_layout.py)", file=sys.stderr)
            return 1
        return 0
    if current != text:
        LAYOUT_PATH.parent.mkdir(parents=True, exist_ok=True)
        LAYOUT_PATH.write_text(text)
        print(f"gen_foxglove_layout: wrote {LAYOUT_PATH.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
