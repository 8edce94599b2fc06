"""Colours, sizes and user-facing names: the one place the pictures' look is decided.

The colours follow the paper's Figs. 5 and 6: robot yellow, humans grey, goal a green star,
the MPC plan blue, the predicted human trajectories green.
"""

from __future__ import annotations

from collections.abc import Mapping

ROBOT = "#f5c400"
ROBOT_EDGE = "#7a6000"
ROBOT_TRAIL = "#d9a400"
HUMAN = "#9e9e9e"
HUMAN_EDGE = "#424242"
HUMAN_TRAIL = "#9e9e9e"
HUMAN_ID = "black"
GOAL = "#2e9e3e"
PLAN = "#1f5fd1"
PREDICTION = "#27a844"
WALL = "black"
COLLISION = "#d62728"
HEAD_START = "#6a1b9a"
"""Text colour of the humans' head start (before the robot's clock starts)."""

WALL_WIDTH = 3.0
PLAN_WIDTH = 2.0
PREDICTION_WIDTH = 1.6
TRAIL_WIDTH = 1.4
GOAL_SIZE = 18
ID_FONT_SIZE = 11
TITLE_FONT_SIZE = 12
CAPTION_FONT_SIZE = 10
LEGEND_FONT_SIZE = 9

VIEW_CONTEXT = 1.0
"""Metres of the scene shown around the robot's path and goal, widened for the humans who come
near it (walls and humans further away are cut off, so that where the robot acts fills the
picture)."""
VIEW_PAD = 0.3
"""Metres of margin around the shown scene."""

POLICY_TITLES: Mapping[str, str] = {
    "sicnav-p": "SICNav-p (ours: ORCA predictions, planned jointly)",
    "sicnav-np": "SICNav-np (ours: no privileged human goals)",
    "mpc-cvmm": "MPC-CVMM (constant-velocity predictions)",
    "orca": "ORCA robot (holonomic)",
    "dwa": "DWA",
}
"""Registry name -> what a figure title calls the policy."""

SCENARIO_TITLES: Mapping[str, str] = {
    "doorway-blocked": "a human stands in the doorway (the paper's Fig. 6)",
    "blocked-goal": "humans stand at the robot's goal (the paper's Fig. 5)",
}
"""Named scenario -> what a figure title calls it."""

FAMILY_TITLES: Mapping[str, str] = {
    "doorway": "doorway",
    "doorway-headon": "doorway, head-on",
    "circle_crossing": "circle crossing",
}


def human_label(index: int) -> str:
    """The id a human is shown with (1-based, as in the paper: "human 1")."""
    return str(index + 1)


def policy_title(meta: Mapping) -> str:
    """The policy in the user's words, from a record's meta (its registry name otherwise)."""
    name = meta.get("policy")
    if not name:
        return "unknown policy"
    return POLICY_TITLES.get(str(name), str(name))


def scenario_title(meta: Mapping, n_humans: int) -> str:
    """The scenario in the user's words, from a record's meta: a named scene's description, or
    "doorway, test scene 0, 3 humans" for a generated one."""
    name = str(meta.get("scenario", "scenario"))
    if name in SCENARIO_TITLES:
        return SCENARIO_TITLES[name]
    family = meta.get("family")
    if family in FAMILY_TITLES and meta.get("split") not in (None, "custom"):
        index = meta.get("scenario_index", "?")
        return (f"{FAMILY_TITLES[family]}, {meta['split']} scene {index}, "
                f"{n_humans} human{'s' if n_humans != 1 else ''}")
    return name


def run_title(meta: Mapping, n_humans: int) -> str:
    """One line: policy and scenario in the user's words."""
    return f"{policy_title(meta)}: {scenario_title(meta, n_humans)}"
