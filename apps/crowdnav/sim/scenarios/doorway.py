"""The doorway family: the paper's doorway test scenes, drawn by its simulator's rule.

The rule is the one of the SICNav simulator's ``hallway_bottleneck`` layout (CrowdNav+
``generate_hallway_human``), re-implemented here. Per human, with an effective height h that
starts at the corridor height H = 4 and grows by 10 % at every rejection, repeat:

1. preferred speed ``rng.uniform(0.5, 1.5)``;
2. direction d = +1 (walking -y, towards the robot) if ``rng.random() < 0.15``, else -1
   (walking +y, the robot's way);
3. p_right = 0.8 if d > 0 else 0.2; side s = -1 if ``rng.random() < p_right`` else +1;
4. p_cross = 0.7 if ``rng.random() < p_right`` else 0.3; goal side c = -s if
   ``rng.random() < p_cross`` else s;
5. start x = ``rng.random() * 0.5 * s * (W - 2 r)``, y = ``rng.random() * 0.25 * d * R * (h - 2 r)``
   (W = 2, R = 1.5, r = 0.3); rejected closer than r + r_robot + 0.2 to the robot, closer than
   the sum of radii to the robot or an earlier human, or closer than r + 0.01 to a segment;
6. goal x = ``rng.random() * 0.5 * c * (W - 2 r)``, y = ``rng.random() * 0.5 * -d * R * (h - 2 r)``;
   rejected closer than the sum of radii to the robot's goal or to an earlier human's current
   target (the door centre while it must still cross the door band and is more than 0.5 m
   from the door centre, else its goal: ``get_g_xy`` at its start), or closer than r to a
   segment.

A rejection multiplies h by 1.1 and restarts at 1, so crowded scenes spread out along the
corridor (starts and goals can lie beyond its open ends; the map bounds widen to hold them).
Humans get a head start of 10 steps (2.5 s) before the robot's clock starts, a door band of
|y| <= 0.2 and their models' own preferred-velocity rules (``preferred_velocity_rule="native"``:
ORCA humans relax onto their targets, Social-Force humans walk at full speed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from crowdnav.crowd_rules import DOOR_WAYPOINT_RADIUS
from crowdnav.crowd_rules import door_target as crowd_door_target
from crowdnav.robot import DEFAULT_RADIUS as ROBOT_RADIUS
from crowdnav.sim.errors import ConfigError, ScenarioError
from crowdnav.sim.geometry import point_segment_distance
from crowdnav.sim.scenarios.base import Scenario, scenario_rng, uniform_draw
from crowdnav.sim.validation import require_nonnegative, require_positive

# --- Geometry (shared by every doorway family) ------------------------------------------------
CORRIDOR_HALF_WIDTH = 1.0
"""Walls at x = +-1: a 2 m wide corridor."""
CORRIDOR_Y_MIN = -4.0
CORRIDOR_Y_MAX = 4.0
"""The corridor walls run from y = -4 to y = 4; its ends are open."""
DOOR_Y = 0.0
DOOR_HALF_WIDTH = 0.5
"""The bottleneck at y = 0 leaves a 1 m doorway between x = -0.5 and x = 0.5."""
DOORWAY_ROBOT_START = (0.0, -1.5)
DOORWAY_ROBOT_GOAL = (0.0, 1.5)
ROBOT_START_HEADING = math.pi / 2.0
"""The robot starts facing +y, at rest."""
HUMAN_RADIUS = 0.3
DOOR_CENTRE = (0.0, DOOR_Y)
DOOR_NORMAL = (0.0, 1.0)
DOORWAY_BOUNDS = (-CORRIDOR_HALF_WIDTH, CORRIDOR_HALF_WIDTH, CORRIDOR_Y_MIN, CORRIDOR_Y_MAX)

# --- The paper's draw ---------------------------------------------------------------------------
CORRIDOR_WIDTH = 2.0 * CORRIDOR_HALF_WIDTH
CORRIDOR_HEIGHT = 4.0
"""H: the starting effective height of the draw."""
ROBOT_CIRCLE_RADIUS = 1.5
"""R: the robot starts at (0, -R) and its goal is (0, R)."""
P_AGAINST_ROBOT = 0.15
"""Probability that a human walks towards the robot (-y); the others walk the robot's way."""
P_RIGHT = 0.8
P_CROSS = 0.7
DISCOMFORT_DISTANCE = 0.2
"""Starts are rejected closer than r + r_robot + this to the robot."""
SEGMENT_CLEARANCE = 0.01
"""Starts are rejected closer than r + this to a segment (goals closer than r)."""
HEIGHT_GROWTH = 1.1
HUMAN_SPEED = (0.5, 1.5)
HEAD_START_STEPS = 10
"""The humans walk 10 steps (2.5 s) before the robot's clock starts."""
DOOR_BAND = 0.2
"""A human crosses the door when its position and goal lie on opposite sides of |y| <= 0.2."""
MAX_REJECTIONS = 200
"""h grows 1.1^200 ~ 2e8 times: a draw that still fails is a bug, not bad luck."""
BOUNDS_MARGIN = HUMAN_RADIUS
"""The map bounds hold every start and goal with this margin."""


def doorway_walls() -> tuple[np.ndarray, tuple[str, ...]]:
    """Corridor walls and door segments (4, 2, 2) with their kinds."""
    w, d = CORRIDOR_HALF_WIDTH, DOOR_HALF_WIDTH
    segments = np.array(
        [
            [[-w, CORRIDOR_Y_MIN], [-w, CORRIDOR_Y_MAX]],
            [[w, CORRIDOR_Y_MIN], [w, CORRIDOR_Y_MAX]],
            [[-w, DOOR_Y], [-d, DOOR_Y]],
            [[d, DOOR_Y], [w, DOOR_Y]],
        ],
        dtype=np.float64,
    )
    return segments, ("wall", "wall", "door", "door")


def near_any(point: tuple[float, float], others: list[tuple[float, float]], d: float) -> bool:
    """`point` is closer than d to one of `others`."""
    return any(math.hypot(point[0] - o[0], point[1] - o[1]) < d for o in others)


def _near_segment(point: tuple[float, float], segments: np.ndarray, d: float) -> bool:
    return bool(np.min(point_segment_distance(np.array(point), segments)) < d)


def door_target(position: tuple[float, float], goal: tuple[float, float]) -> np.ndarray:
    """A human's current target (`crowdnav.crowd_rules.door_target`) in the doorway corridor,
    whose door line is y = DOOR_Y with the band DOOR_BAND."""
    return crowd_door_target(position, goal, DOOR_CENTRE, DOOR_NORMAL, band=DOOR_BAND)


def _bounds(points: np.ndarray) -> tuple[float, float, float, float]:
    lo = np.minimum(points.min(axis=0) - BOUNDS_MARGIN, [DOORWAY_BOUNDS[0], DOORWAY_BOUNDS[2]])
    hi = np.maximum(points.max(axis=0) + BOUNDS_MARGIN, [DOORWAY_BOUNDS[1], DOORWAY_BOUNDS[3]])
    return (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))


def draw_doorway_humans(rng: np.random.Generator, n_humans: int, *,
                        circle_radius: float = ROBOT_CIRCLE_RADIUS,
                        human_radius: float = HUMAN_RADIUS,
                        human_speed: float | None = None) -> dict:
    """The paper's draw (see the module docstring) of `n_humans` humans from `rng`.

    `circle_radius` (R: the robot starts at (0, -R), its goal is (0, R)), `human_radius` and a
    fixed `human_speed` (None: drawn from HUMAN_SPEED; drawn and replaced when given, so the
    random stream is the same) give the original SICNav code's RL training layout (R = 1.0,
    radius 0.35, speed 1.5; `crowdnav.policies.training`); the defaults are the paper's test
    scenes.

    Returns starts (n, 2), goals (n, 2), speeds (n,), and the draw statistics
    ``directions_drawn`` (every direction drawn, rejected attempts included) and
    ``rejections`` (per human).
    """
    r = human_radius
    segments, _ = doorway_walls()
    robot, robot_goal = (0.0, -circle_radius), (0.0, circle_radius)
    starts: list[tuple[float, float]] = []
    goals: list[tuple[float, float]] = []
    targets: list[tuple[float, float]] = []
    speeds: list[float] = []
    directions: list[int] = []
    rejections: list[int] = []
    for i in range(n_humans):
        height = CORRIDOR_HEIGHT
        for attempt in range(MAX_REJECTIONS):  # noqa: B007 (counted in `rejections`)
            speed = HUMAN_SPEED[0] + (HUMAN_SPEED[1] - HUMAN_SPEED[0]) * float(rng.random())
            speed = speed if human_speed is None else float(human_speed)
            d = 1 if float(rng.random()) < P_AGAINST_ROBOT else -1
            directions.append(d)
            p_right = P_RIGHT if d > 0 else 1.0 - P_RIGHT
            side = -1 if float(rng.random()) < p_right else 1
            p_cross = P_CROSS if float(rng.random()) < p_right else 1.0 - P_CROSS
            cross = -side if float(rng.random()) < p_cross else side
            # products in the original's order, so the scenes agree to the last bit
            start = (
                float(rng.random()) * 0.5 * side * (CORRIDOR_WIDTH - r * 2),
                float(rng.random()) * 0.25 * d * circle_radius * (height - r * 2),
            )
            if (
                near_any(start, [robot], r + ROBOT_RADIUS + DISCOMFORT_DISTANCE)
                or near_any(start, starts, 2.0 * r)
                or _near_segment(start, segments, r + SEGMENT_CLEARANCE)
            ):
                height *= HEIGHT_GROWTH
                continue
            goal = (
                float(rng.random()) * 0.5 * cross * (CORRIDOR_WIDTH - r * 2),
                float(rng.random()) * 0.5 * -d * circle_radius * (height - r * 2),
            )
            if (
                near_any(goal, [robot_goal], r + ROBOT_RADIUS)
                or near_any(goal, targets, 2.0 * r)
                or _near_segment(goal, segments, r)
            ):
                height *= HEIGHT_GROWTH
                continue
            break
        else:
            raise ScenarioError(f"no valid start and goal for human {i} after {attempt + 1} draws")
        starts.append(start)
        goals.append(goal)
        speeds.append(speed)
        targets.append(door_target(start, goal))
        rejections.append(attempt)
    return {
        "starts": np.array(starts, dtype=np.float64).reshape(-1, 2),
        "goals": np.array(goals, dtype=np.float64).reshape(-1, 2),
        "speeds": np.array(speeds, dtype=np.float64),
        "directions_drawn": directions,
        "rejections": rejections,
    }


def generate_doorway(seed: int, n_humans: int, *, circle_radius: float = ROBOT_CIRCLE_RADIUS,
                     human_radius: float = HUMAN_RADIUS, human_speed: float | None = None,
                     family: str = "doorway") -> Scenario:
    """Doorway scenario from `seed` (``numpy.random.default_rng(seed)``) by the paper's rule;
    the keywords as in `draw_doorway_humans` (defaults: the paper's test scenes), `family`
    names the scenario and goes to its meta."""
    if isinstance(n_humans, bool) or not isinstance(n_humans, int | np.integer) or n_humans < 0:
        raise ConfigError(f"n_humans must be a non-negative integer, got {n_humans!r}")
    n_humans = int(n_humans)
    draw = draw_doorway_humans(np.random.default_rng(seed), n_humans, circle_radius=circle_radius,
                               human_radius=human_radius, human_speed=human_speed)
    segments, kinds = doorway_walls()
    door = np.array([[0.0, DOOR_Y]])
    points = np.vstack([draw["starts"], draw["goals"]])
    return Scenario(
        name=f"{family}-n{n_humans}-seed{seed}",
        robot_start=(0.0, -circle_radius),
        robot_heading=ROBOT_START_HEADING,
        robot_goal=(0.0, circle_radius),
        human_starts=draw["starts"],
        human_goals=draw["goals"],
        human_speeds=draw["speeds"],
        human_radii=np.full(n_humans, human_radius),
        human_waypoints=tuple(door for _ in range(n_humans)),
        obstacles=segments,
        obstacle_kinds=kinds,
        bounds=_bounds(points) if n_humans else DOORWAY_BOUNDS,
        waypoint_radius=DOOR_WAYPOINT_RADIUS,
        door_band=DOOR_BAND,
        preferred_velocity_rule="native",
        human_head_start_steps=HEAD_START_STEPS,
        seed=seed,
        meta={"family": family},
    )


# --- Doorway head-on (our stress test: most humans walk against the robot) -------------------
P_TOWARDS_ROBOT = 0.85
"""Probability that a human walks towards the robot (from +y to -y)."""
HUMAN_START_Y = (0.8, 3.5)
HUMAN_GOAL_Y = (-3.5, -0.8)
"""Start/goal y ranges of a human walking towards the robot (mirrored for the others)."""
HUMAN_X = (-0.65, 0.65)
HUMAN_CLEARANCE = 0.1
"""Starts are rejected closer than 2 r + HUMAN_CLEARANCE to another human's start."""
ROBOT_CLEARANCE = 0.5
"""Starts are rejected closer than r + ROBOT_CLEARANCE to the robot's start."""
MAX_SAMPLING_ATTEMPTS = 10_000


@dataclass(frozen=True)
class DoorwayParams:
    """Parameters of the head-on doorway generator (`generate_doorway_headon`)."""

    human_radius: float = HUMAN_RADIUS
    p_towards_robot: float = P_TOWARDS_ROBOT
    human_clearance: float = HUMAN_CLEARANCE
    robot_clearance: float = ROBOT_CLEARANCE
    robot_radius: float = ROBOT_RADIUS
    separate_goals: bool = True
    """Also keep goals 2 r + clearance apart, so that every human can reach its goal."""

    def __post_init__(self) -> None:
        require_positive("human_radius", self.human_radius)
        require_nonnegative("human_clearance", self.human_clearance)
        require_nonnegative("robot_clearance", self.robot_clearance)
        require_positive("robot_radius", self.robot_radius)
        p = require_nonnegative("p_towards_robot", self.p_towards_robot)
        if p > 1.0:
            raise ConfigError(f"p_towards_robot must be in [0, 1], got {self.p_towards_robot!r}")


def generate_doorway_headon(
    seed: int, n_humans: int, params: DoorwayParams | None = None
) -> Scenario:
    """Head-on doorway scenario from `seed`: every human crosses the door, 85 % of them against
    the robot, no head start. Per human, in order: direction (rng.random() < p_towards_robot),
    then start (x, y) redrawn until clear of earlier starts and the robot, then goal (x, y)
    (redrawn until clear of earlier goals if `separate_goals`), then speed."""
    params = params or DoorwayParams()
    if n_humans < 0:
        raise ConfigError(f"n_humans must be >= 0, got {n_humans!r}")
    rng = scenario_rng(seed)
    r = params.human_radius
    starts: list[tuple[float, float]] = []
    goals: list[tuple[float, float]] = []
    speeds: list[float] = []
    min_human = 2.0 * r + params.human_clearance
    min_robot = r + params.robot_clearance
    for i in range(n_humans):
        sign = 1.0 if float(rng.random()) < params.p_towards_robot else -1.0
        for _ in range(MAX_SAMPLING_ATTEMPTS):
            start = (uniform_draw(rng, HUMAN_X), sign * uniform_draw(rng, HUMAN_START_Y))
            if not (near_any(start, starts, min_human)
                    or near_any(start, [DOORWAY_ROBOT_START], min_robot)):
                break
        else:
            raise ScenarioError(f"seed {seed}: no valid start for human {i}; too crowded")
        for _ in range(MAX_SAMPLING_ATTEMPTS):
            goal = (uniform_draw(rng, HUMAN_X), sign * uniform_draw(rng, HUMAN_GOAL_Y))
            if not params.separate_goals or not near_any(goal, goals, min_human):
                break
        else:
            raise ScenarioError(f"seed {seed}: no valid goal for human {i}; too crowded")
        starts.append(start)
        goals.append(goal)
        speeds.append(uniform_draw(rng, HUMAN_SPEED))
    segments, kinds = doorway_walls()
    door = np.array([[0.0, DOOR_Y]])
    return Scenario(
        name=f"doorway-headon-n{n_humans}-seed{seed}",
        robot_start=DOORWAY_ROBOT_START,
        robot_heading=ROBOT_START_HEADING,
        robot_goal=DOORWAY_ROBOT_GOAL,
        human_starts=np.array(starts).reshape(-1, 2),
        human_goals=np.array(goals).reshape(-1, 2),
        human_speeds=np.array(speeds),
        human_radii=np.full(n_humans, r),
        human_waypoints=tuple(door for _ in range(n_humans)),
        obstacles=segments,
        obstacle_kinds=kinds,
        bounds=DOORWAY_BOUNDS,
        waypoint_radius=DOOR_WAYPOINT_RADIUS,
        seed=seed,
        meta={"family": "doorway-headon"},
    )
