"""Write the Foxglove layouts of the suite, in both formats, from one description.

    python scripts/gen_foxglove_layout.py            # (re)write both files
    python scripts/gen_foxglove_layout.py --check    # exit 1 if a file differs

* ``docs/foxglove/snake.json``: the current Foxglove app's format (``version``, ``content``,
  ``userScripts``; built with foxglove-sdk's ``foxglove.layouts``);
* ``docs/foxglove/snake-studio1.json``: the format of Foxglove Studio 1.x and Lichtblick
  (``configById``, a mosaic ``layout``, ``userNodes``). Studio 1.x imports the newer format as
  an empty layout, so both are shipped.

Both hold the panels of :data:`PANELS` (import one: Layouts > Import from file):

* a 3D panel on the bridge's ``/scene`` and the nodes' ``/markers`` (what a bag has), fixed
  frame ``odom``; the camera follows the frame ``head`` (``/tf``: the bridge live, the bag's
  own ``/tf`` from a file), position only, so the view does not spin with the head. Switch the
  display frame to ``odom`` in the panel's settings to watch from the world;
* plots of sigma2 (``/manipulability``, and both measures from ``/manipulability_detail``),
  |f| and |tau| (two user scripts compute the norms of ``/side_forces`` and of the applied
  torques in ``/joint_states``), the joint angles phi_j (``/joint_states.position[j]``, one
  series per joint: a path both formats understand) and the head trace y over x.

User scripts import their types as ``from "./types"`` (Studio 1.x does not compile an import
path ending in ``.ts``). Topic names are those of a suite in the root namespace; the layouts
read bags (snake-record) and the live bridge (snake-foxglove) alike. test/test_foxglove.py
checks that the shipped files equal what this writes.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import foxglove.layouts as fl

__all__ = ["LAYOUT_PATH", "STUDIO1_LAYOUT_PATH", "PANELS", "layout", "layout_json",
           "studio1_layout", "studio1_layout_json", "main"]

ROOT = Path(__file__).resolve().parents[1]
LAYOUT_PATH = ROOT / "docs" / "foxglove" / "snake.json"
STUDIO1_LAYOUT_PATH = ROOT / "docs" / "foxglove" / "snake-studio1.json"

#: Joints of the default robot (n_links - 1 = 9): one plot series each.
N_JOINTS = 9
#: The frame the 3D camera follows, and the fixed frame (snake_msgs_py.conventions).
FOLLOW_FRAME = "head"
FIXED_FRAME = "odom"


def _script(doc: str, topic: str, field_expr: str, out: str, value: str, unit: str) -> str:
    return f'''// {doc}
import {{ Input }} from "./types";

export const inputs = ["{topic}"];
export const output = "/snake_script/{out}";

export default function script(event: Input<"{topic}">): {{ {value}: number }} {{
  const v = Array.from(event.message.{field_expr} as ArrayLike<number>);
  return {{ {value}: Math.sqrt(v.reduce((s, x) => s + x * x, 0)) }};  // [{unit}]
}}
'''


#: User scripts: id -> (name, source).
SCRIPTS = {
    "f_norm": ("|f| of side_forces", _script(
        "|f| of /side_forces (std_msgs/Float64MultiArray, one entry per wheel) [N]",
        "/side_forces", "data", "f_norm", "f_norm_N", "N")),
    "tau_norm": ("|tau| of joint_states", _script(
        "|tau| of the applied torques (/joint_states effort) [N m]",
        "/joint_states", "effort", "tau_norm", "tau_norm_Nm", "N m")),
}


@dataclass(frozen=True)
class Plot:
    """A plot panel: series (path, label), a y label, optionally a custom x path."""

    id: str
    title: str
    series: tuple[tuple[str, str], ...]
    y_label: str
    x_path: str | None = None
    x_label: str | None = None


@dataclass(frozen=True)
class Scene:
    """The 3D panel: topics drawn, the followed and the fixed frame, the camera."""

    id: str
    title: str
    topics: tuple[str, ...] = ("/scene", "/markers")
    follow: str = FOLLOW_FRAME
    fixed: str = FIXED_FRAME
    camera: dict = field(default_factory=lambda: {
        "distance": 14.0, "perspective": True, "phi": 35.0, "thetaOffset": 0.0, "fovy": 45.0,
        "near": 0.5, "far": 5000.0, "target": [0.0, 0.0, 0.0],
        "targetOffset": [0.0, 0.0, 0.0], "targetOrientation": [0.0, 0.0, 0.0, 1.0]})


SCENE = Scene("3D!snake", "snake (camera follows head)")
TRACE = Plot("Plot!head_trace", "head trace y over x [m]",
             (("/head_pose.pose.position.y", "head y [m]"),), "y [m]",
             x_path="/head_pose.pose.position.x", x_label="x [m]")
SIGMA2 = Plot("Plot!sigma2", "sigma2 [m/s^2]", (
    ("/manipulability.data", "sigma2 (node's measure)"),
    ("/manipulability_detail.data[1]", "sigma2 proposed"),
    ("/manipulability_detail.data[3]", "sigma2 ordinary"),
), "sigma2 [m/s^2]")
NORMS = Plot("Plot!norms", "|f| [N], |tau| [N m]", (
    ("/snake_script/f_norm.f_norm_N", "|f| [N]"),
    ("/snake_script/tau_norm.tau_norm_Nm", "|tau| [N m]"),
), "|f| [N], |tau| [N m]")
JOINTS = Plot("Plot!joints", "joint angles phi [rad]", tuple(
    (f"/joint_states.position[{j}]", f"phi_{j + 1}") for j in range(N_JOINTS)), "phi [rad]")

#: Every panel; the arrangement: a row of [scene over trace] (60 %) and [sigma2, norms,
#: joints] (40 %).
PANELS = (SCENE, TRACE, SIGMA2, NORMS, JOINTS)
LEFT, RIGHT = (SCENE, TRACE), (SIGMA2, NORMS, JOINTS)
#: Shares of the two columns (3 : 2, so the left one has 60 %).
PROPORTIONS = (3, 2)


# ------------------------------------------------------------------ the current app's format


def _new_panel(p):
    if isinstance(p, Scene):
        c = p.camera
        return fl.ThreeDeePanel(title=p.title, config=fl.ThreeDeeConfig(
            follow_tf=p.follow, follow_mode="follow-position", fixed_frame=p.fixed,
            camera_state=fl.ThreeDeeCameraState(
                distance=c["distance"], perspective=c["perspective"], phi=c["phi"],
                theta_offset=c["thetaOffset"], fovy=c["fovy"], near=c["near"], far=c["far"],
                target=tuple(c["target"]), target_offset=tuple(c["targetOffset"]),
                target_orientation=tuple(c["targetOrientation"])),
            topics={"/scene": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                    "/markers": fl.BaseRendererRosMarkerTopicSettings(visible=True)}))
    extra = {}
    if p.x_path is not None:
        extra = dict(x_axis_val="custom", x_axis_label=p.x_label,
                     x_axis_path=fl.PlotXAxisPath(value=p.x_path, enabled=True))
    series = [fl.PlotSeries(value=v, label=label, timestamp_method="receiveTime")
              for v, label in p.series]
    return fl.PlotPanel(title=p.title, config=fl.PlotConfig(
        paths=series, y_axis_label=p.y_label, show_legend=True, **extra))


def layout() -> fl.Layout:
    """The layout in the current Foxglove app's format."""

    def column(panels) -> fl.SplitContainer:
        return fl.SplitContainer(direction="column",
                                 items=[fl.SplitItem(content=_new_panel(p)) for p in panels])

    return fl.Layout(
        content=fl.SplitContainer(direction="row", items=[
            fl.SplitItem(proportion=PROPORTIONS[0], content=column(LEFT)),
            fl.SplitItem(proportion=PROPORTIONS[1], content=column(RIGHT)),
        ]),
        user_scripts={sid: fl.UserScript(name=name, source_code=src)
                      for sid, (name, src) in SCRIPTS.items()},
    )


def layout_json() -> str:
    """The text of docs/foxglove/snake.json (indented JSON, ends with a newline)."""
    return json.dumps(json.loads(layout().to_json()), indent=2) + "\n"


# ------------------------------------------------------------------ Studio 1.x / Lichtblick


def _studio1_config(p) -> dict:
    if isinstance(p, Scene):
        return {
            "cameraState": dict(p.camera),
            "followMode": "follow-position",
            "followTf": p.follow,
            "scene": {},
            "transforms": {},
            "topics": {t: {"visible": True} for t in p.topics},
            "layers": {"grid": {"visible": True, "layerId": "foxglove.Grid",
                                "frameId": p.fixed, "size": 20, "divisions": 20,
                                "lineWidth": 1, "color": "#a0a0a080", "position": [0, 0, 0],
                                "rotation": [0, 0, 0], "order": 1}},
            "publish": {"type": "point", "poseTopic": "/move_base_simple/goal",
                        "pointTopic": "/clicked_point", "poseEstimateTopic": "/initialpose",
                        "poseEstimateXDeviation": 0.5, "poseEstimateYDeviation": 0.5,
                        "poseEstimateThetaDeviation": 0.26179939},
            "imageMode": {},
            "foxglovePanelTitle": p.title,
        }
    config = {
        "paths": [{"value": v, "enabled": True, "timestampMethod": "receiveTime",
                   "label": label} for v, label in p.series],
        "showXAxisLabels": True, "showYAxisLabels": True, "showLegend": True,
        "legendDisplay": "floating", "showPlotValuesInLegend": False, "isSynced": True,
        "xAxisVal": "timestamp", "sidebarDimension": 240, "foxglovePanelTitle": p.title,
    }
    if p.x_path is not None:
        config["xAxisVal"] = "custom"
        config["xAxisPath"] = {"value": p.x_path, "enabled": True}
    return config


def _mosaic(ids: list[str], direction: str):
    """A mosaic tree splitting ``ids`` evenly along ``direction``."""
    if len(ids) == 1:
        return ids[0]
    return {"direction": direction, "first": ids[0], "second": _mosaic(ids[1:], direction),
            "splitPercentage": round(100.0 / len(ids), 1)}


def studio1_layout() -> dict:
    """The layout in Foxglove Studio 1.x's (and Lichtblick's) format."""
    return {
        "configById": {p.id: _studio1_config(p) for p in PANELS},
        "globalVariables": {},
        "userNodes": {sid: {"name": name, "sourceCode": src}
                      for sid, (name, src) in SCRIPTS.items()},
        "playbackConfig": {"speed": 1},
        "layout": {"direction": "row",
                   "first": _mosaic([p.id for p in LEFT], "column"),
                   "second": _mosaic([p.id for p in RIGHT], "column"),
                   "splitPercentage": round(100.0 * PROPORTIONS[0] / sum(PROPORTIONS), 1)},
    }


def studio1_layout_json() -> str:
    """The text of docs/foxglove/snake-studio1.json (indented JSON, ends with a newline)."""
    return json.dumps(studio1_layout(), indent=2) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check`` compare) both layout files; the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 if a shipped file differs")
    args = parser.parse_args(argv)
    stale = 0
    for path, text in ((LAYOUT_PATH, layout_json()), (STUDIO1_LAYOUT_PATH,
                                                      studio1_layout_json())):
        current = path.read_text() if path.is_file() else None
        if current == text:
            continue
        if args.check:
            print(f"gen_foxglove_layout: {path.relative_to(ROOT)} is out of date "
                  "(run scripts/gen_foxglove_layout.py)", file=sys.stderr)
            stale += 1
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        print(f"gen_foxglove_layout: wrote {path.relative_to(ROOT)}")
    return 1 if stale else 0


if __name__ == "__main__":
    raise SystemExit(main())
