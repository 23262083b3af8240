"""The Foxglove layout of cns: the 3D robot, the depth image, plots of the CPG's r, φ and m_p, the service logs.

``python -m services.viz.layout [ROBOT] > docs/foxglove_layout.json`` writes the committed file (a test keeps it
current); in Foxglove: Layouts, Import from file. Built with foxglove-sdk's ``foxglove.layouts``.
"""

from __future__ import annotations

import json
import sys

import foxglove.layouts as fl

from schemas.topics import DEFAULT_ROBOT, key, load_topics
from services.constants import LEG_NAMES, N_LEGS
from services.cpg.morphology import MORPH_NAMES
from services.viz.view import DEPTH, LOG, SCENE, viz_key

_CPG_STATE_FIELDS = {  # field of cns.v1.CpgState -> plot title (services/cpg: eq. (1)-(5))
    "r": "r — oscillator amplitude, eq. (1)",
    "phase": "φ — leg phase [rad], eq. (3)",
    "morphology": "m_p — pose shape (lateral path)",
}


_LABELS = {"morphology": (len(MORPH_NAMES), MORPH_NAMES)}  # the rest: one series per leg


def _series(topic: str, field: str, n: int, labels: tuple[str, ...]) -> list[fl.PlotSeries]:
    # a topic name without a leading "/" is quoted in Foxglove's message paths
    return [fl.PlotSeries(value=f'"{topic}".{field}[{i}]', label=labels[i]) for i in range(n)]


def layout(robot: str = DEFAULT_ROBOT) -> fl.Layout:
    prefix = load_topics().prefix
    cpg_state = key("cpg_state", robot)
    three_d = fl.ThreeDeePanel(
        title="hexapod",
        config=fl.ThreeDeeConfig(
            follow_tf="torso",
            topics={
                viz_key(prefix, robot, SCENE): fl.BaseRendererSceneUpdateTopicSettings(visible=True),
            },
        ),
    )
    depth = fl.ImagePanel(
        title="depth camera",
        config=fl.ImageConfig(
            image_mode=fl.ImageModeConfig(image_topic=viz_key(prefix, robot, DEPTH), color_map="turbo")
        ),
    )
    plots = [
        fl.PlotPanel(
            title=title,
            config=fl.PlotConfig(
                paths=_series(cpg_state, field, *_LABELS.get(field, (N_LEGS, LEG_NAMES))),
                show_legend=True,
                time_range="latest",
            ),
        )
        for field, title in _CPG_STATE_FIELDS.items()
    ]
    logs = fl.LogPanel(title="service logs", config=fl.LogConfig(topic_to_render=viz_key(prefix, robot, LOG)))
    left = fl.SplitContainer(
        direction="column",
        items=[fl.SplitItem(proportion=3, content=three_d), fl.SplitItem(proportion=1, content=logs)],
    )
    right = fl.SplitContainer(
        direction="column",
        items=[fl.SplitItem(content=depth), *(fl.SplitItem(content=p) for p in plots)],
    )
    return fl.Layout(
        content=fl.SplitContainer(
            direction="row", items=[fl.SplitItem(proportion=3, content=left), fl.SplitItem(proportion=2, content=right)]
        )
    )


def layout_json(robot: str = DEFAULT_ROBOT) -> str:
    """The layout as the committed, readable JSON file."""
    return json.dumps(json.loads(layout(robot).to_json()), indent=2) + "\n"


if __name__ == "__main__":
    sys.stdout.write(layout_json(*sys.argv[1:2]))
