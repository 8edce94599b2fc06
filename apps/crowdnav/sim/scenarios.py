"""The scenario catalogue: the doorway corridor (the paper's test set, `crowdnav.sim.doorway`),
its head-on variant, circle crossing, the two qualitative scenarios of the paper's Figs. 5 and
6, and user-registered sets.

Seeds of the fixed splits. The ``doorway`` family uses the paper's seeds (the same for every
N): test i -> ``1000 + i``, validation i -> ``i``, training i -> ``2000 + i``, drawn with
``numpy.random.default_rng(seed)``. The other families use::

    seed = SPLIT_SEED_BASE[split] + SEEDS_PER_HUMAN_COUNT * n_humans + index

so test (500 per N), validation (100 per N) and training (generated on demand, any index below
SEEDS_PER_HUMAN_COUNT) never share a seed. Generators draw only through ``rng.random()``
scaled by hand, whose output is fixed by the PCG64 and SeedSequence specifications, so a seed
gives the same scenario on every machine and numpy version. `scenario_digests.json` pins the
SHA-256 of every fixed split so that a changed generator is noticed.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import lru_cache
from importlib import resources

import numpy as np

from crowdnav.crowd_rules import DOOR_WAYPOINT_RADIUS
from crowdnav.robot import DEFAULT_RADIUS as ROBOT_RADIUS
from crowdnav.sim.doorway import (
    DOOR_Y,
    DOORWAY_BOUNDS,
    DOORWAY_ROBOT_GOAL,
    DOORWAY_ROBOT_START,
    HUMAN_RADIUS,
    ROBOT_START_HEADING,
    doorway_walls,
    generate_doorway,
    near_any,
)
from crowdnav.sim.errors import ConfigError, ScenarioError
from crowdnav.sim.scenario import Scenario, ScenarioSet
from crowdnav.sim.validation import require_choice, require_nonnegative, require_positive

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
HUMAN_SPEED = (0.5, 1.5)
"""Preferred speed ~ U(0.5, 1.5) m/s."""
MAX_SAMPLING_ATTEMPTS = 10_000

# --- Circle crossing (CrowdNav's standard benchmark) -----------------------------------------
CIRCLE_RADIUS = 4.0
CIRCLE_HUMANS = 5
CIRCLE_NOISE = 1.0
"""Start positions get uniform noise in [-0.5, 0.5] * CIRCLE_NOISE per axis (CrowdNav)."""
CIRCLE_DISCOMFORT = 0.2
"""A start is rejected closer than r_i + r_j + CIRCLE_DISCOMFORT to any start or goal."""
CIRCLE_HUMAN_SPEED = 1.0
CIRCLE_BOUNDS_HALF_WIDTH = 6.0

# --- Qualitative scenarios (paper Figs. 5 and 6; coordinates chosen by us) -----------------
OPEN_FLOOR_HALF_WIDTH = 5.0
STANDING_HUMAN_SPEED = 1.0
"""Preferred speed of a standing human (used only to walk back to its spot if pushed away)."""
BLOCKED_GOAL_WALKER_SPEED = 0.8
DOORWAY_BLOCKED_WALKER_SPEED = 1.0

# --- Splits -----------------------------------------------------------------------------------
SPLITS = ("test", "val", "train")
SPLIT_SIZES = {"test": 500, "val": 100}
SPLIT_SEED_BASE = {"test": 10_000_000, "val": 20_000_000, "train": 30_000_000}
SEEDS_PER_HUMAN_COUNT = 100_000
FAMILIES = ("doorway", "doorway-headon", "circle_crossing")
PAPER_SEED_OFFSET = {"test": 1000, "val": 0, "train": 2000}
"""The doorway family's seeds: ``PAPER_SEED_OFFSET[split] + index`` (the paper's 500 test
scenes are seeds 1000-1499)."""
PAPER_TRAIN_SIZE = 1_000_000
"""Training indices of the doorway family stay below this (any such index is a new seed)."""
DIGEST_FILE = "scenario_digests.json"


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    """U(lo, hi) from rng.random() (stable across numpy versions)."""
    lo, hi = bounds
    return lo + (hi - lo) * float(rng.random())


def _rng(seed: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(seed))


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
    rng = _rng(seed)
    r = params.human_radius
    starts: list[tuple[float, float]] = []
    goals: list[tuple[float, float]] = []
    speeds: list[float] = []
    min_human = 2.0 * r + params.human_clearance
    min_robot = r + params.robot_clearance
    for i in range(n_humans):
        sign = 1.0 if float(rng.random()) < params.p_towards_robot else -1.0
        for _ in range(MAX_SAMPLING_ATTEMPTS):
            start = (_uniform(rng, HUMAN_X), sign * _uniform(rng, HUMAN_START_Y))
            if not (near_any(start, starts, min_human)
                    or near_any(start, [DOORWAY_ROBOT_START], min_robot)):
                break
        else:
            raise ScenarioError(f"seed {seed}: no valid start for human {i}; too crowded")
        for _ in range(MAX_SAMPLING_ATTEMPTS):
            goal = (_uniform(rng, HUMAN_X), sign * _uniform(rng, HUMAN_GOAL_Y))
            if not params.separate_goals or not near_any(goal, goals, min_human):
                break
        else:
            raise ScenarioError(f"seed {seed}: no valid goal for human {i}; too crowded")
        starts.append(start)
        goals.append(goal)
        speeds.append(_uniform(rng, HUMAN_SPEED))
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


def generate_circle_crossing(seed: int, n_humans: int = CIRCLE_HUMANS) -> Scenario:
    """CrowdNav-style circle crossing: humans start on a 4 m circle (with noise) and cross to
    the antipode of their start; robot from (0, -4) to (0, 4). Open floor, no walls."""
    if n_humans < 0:
        raise ConfigError(f"n_humans must be >= 0, got {n_humans!r}")
    rng = _rng(seed)
    r = HUMAN_RADIUS
    robot_start = (0.0, -CIRCLE_RADIUS)
    robot_goal = (0.0, CIRCLE_RADIUS)
    taken: list[tuple[tuple[float, float], float]] = [(robot_start, ROBOT_RADIUS)]
    taken.append((robot_goal, ROBOT_RADIUS))
    starts: list[tuple[float, float]] = []
    for i in range(n_humans):
        for _ in range(MAX_SAMPLING_ATTEMPTS):
            angle = 2.0 * math.pi * float(rng.random())
            nx = (float(rng.random()) - 0.5) * CIRCLE_NOISE
            ny = (float(rng.random()) - 0.5) * CIRCLE_NOISE
            start = (CIRCLE_RADIUS * math.cos(angle) + nx, CIRCLE_RADIUS * math.sin(angle) + ny)
            goal = (-start[0], -start[1])
            if all(
                math.hypot(p[0] - q[0], p[1] - q[1]) >= r + ro + CIRCLE_DISCOMFORT
                for q, ro in taken
                for p in (start, goal)
            ):
                break
        else:
            raise ScenarioError(f"seed {seed}: no valid start for human {i}; too crowded")
        starts.append(start)
        taken.append((start, r))
        taken.append((goal, r))
    starts_arr = np.array(starts).reshape(-1, 2)
    h = CIRCLE_BOUNDS_HALF_WIDTH
    return Scenario(
        name=f"circle_crossing-n{n_humans}-seed{seed}",
        robot_start=robot_start,
        robot_heading=ROBOT_START_HEADING,
        robot_goal=robot_goal,
        human_starts=starts_arr,
        human_goals=-starts_arr,
        human_speeds=np.full(n_humans, CIRCLE_HUMAN_SPEED),
        human_radii=np.full(n_humans, r),
        human_waypoints=tuple(np.zeros((0, 2)) for _ in range(n_humans)),
        obstacles=np.zeros((0, 2, 2)),
        obstacle_kinds=(),
        bounds=(-h, h, -h, h),
        seed=seed,
        meta={"family": "circle_crossing"},
    )


def blocked_goal() -> Scenario:
    """Fig. 5: two humans stand near the robot's goal, a third crosses in front of it."""
    h = OPEN_FLOOR_HALF_WIDTH
    standing = np.array([[0.0, 1.3], [0.55, 1.7]])
    return Scenario(
        name="blocked-goal",
        robot_start=(0.0, -2.0),
        robot_heading=ROBOT_START_HEADING,
        robot_goal=(0.0, 1.5),
        human_starts=np.vstack([standing, [[-2.5, 1.0]]]),
        human_goals=np.vstack([standing, [[2.5, 1.0]]]),
        human_speeds=[STANDING_HUMAN_SPEED, STANDING_HUMAN_SPEED, BLOCKED_GOAL_WALKER_SPEED],
        human_radii=np.full(3, HUMAN_RADIUS),
        human_waypoints=tuple(np.zeros((0, 2)) for _ in range(3)),
        obstacles=np.zeros((0, 2, 2)),
        obstacle_kinds=(),
        bounds=(-h, h, -h, h),
        meta={"family": "qualitative"},
    )


def doorway_blocked() -> Scenario:
    """Fig. 6: one human stands in the doorway, two walk through it towards the robot."""
    segments, kinds = doorway_walls()
    door = np.array([[0.0, DOOR_Y]])
    return Scenario(
        name="doorway-blocked",
        robot_start=DOORWAY_ROBOT_START,
        robot_heading=ROBOT_START_HEADING,
        robot_goal=DOORWAY_ROBOT_GOAL,
        human_starts=[[0.0, 0.1], [0.3, 3.0], [-0.3, 3.5]],
        human_goals=[[0.0, 0.1], [0.2, -3.5], [-0.2, -3.5]],
        human_speeds=[STANDING_HUMAN_SPEED, DOORWAY_BLOCKED_WALKER_SPEED,
                      DOORWAY_BLOCKED_WALKER_SPEED],  # fmt: skip
        human_radii=np.full(3, HUMAN_RADIUS),
        human_waypoints=(door, door, door),
        obstacles=segments,
        obstacle_kinds=kinds,
        bounds=DOORWAY_BOUNDS,
        waypoint_radius=DOOR_WAYPOINT_RADIUS,
        meta={"family": "qualitative"},
    )


NAMED_SCENARIOS: dict[str, Callable[[], Scenario]] = {
    "blocked-goal": blocked_goal,
    "doorway-blocked": doorway_blocked,
}
_GENERATORS: dict[str, Callable[[int, int], Scenario]] = {
    "doorway": lambda seed, n: generate_doorway(seed, n),
    "doorway-headon": lambda seed, n: generate_doorway_headon(seed, n),
    "circle_crossing": lambda seed, n: generate_circle_crossing(seed, n),
}
_USER_SETS: dict[str, ScenarioSet] = {}


def train_split_size(family: str) -> int:
    """How many training indices a family has (the train split is generated on demand)."""
    return PAPER_TRAIN_SIZE if family == "doorway" else SEEDS_PER_HUMAN_COUNT


def scenario_seed(family: str, split: str, n_humans: int, index: int) -> int:
    """The documented seed of scenario `index` of `family`'s `split` for `n_humans` humans."""
    require_choice("split", split, SPLITS)
    require_choice("family", family, FAMILIES)
    limit = SPLIT_SIZES.get(split, train_split_size(family))
    if isinstance(index, bool) or not isinstance(index, int | np.integer) or not 0 <= index < limit:
        raise ConfigError(f"index must be in [0, {limit}) for split {split!r}, got {index!r}")
    if not 0 <= n_humans < SPLIT_SEED_BASE["test"] // SEEDS_PER_HUMAN_COUNT:
        raise ConfigError(f"n_humans out of range, got {n_humans!r}")
    if family == "doorway":
        return PAPER_SEED_OFFSET[split] + int(index)
    return SPLIT_SEED_BASE[split] + SEEDS_PER_HUMAN_COUNT * n_humans + int(index)


def generate(family: str, n_humans: int, split: str, index: int) -> Scenario:
    """Scenario `index` of a family's split (train indices are unbounded up to
    `train_split_size`)."""
    require_choice("family", family, FAMILIES)
    scenario = _GENERATORS[family](scenario_seed(family, split, n_humans, index), n_humans)
    return replace(scenario, meta=dict(scenario.meta, split=split, index=index))


def scenario_set(family: str, n_humans: int, split: str, count: int | None = None) -> ScenarioSet:
    """A family's split as a set: test/val have fixed sizes; train needs `count`."""
    require_choice("split", split, SPLITS)
    if count is None:
        if split == "train":
            raise ConfigError("count must be given for the train split (it is unbounded)")
        count = SPLIT_SIZES[split]
    return ScenarioSet(
        f"{family}-n{n_humans}-{split}",
        tuple(generate(family, n_humans, split, i) for i in range(count)),
    )


def set_digest(scenarios: ScenarioSet) -> str:
    """SHA-256 of the canonical JSON of a set (what `scenario_digests.json` pins)."""
    text = json.dumps(scenarios.to_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


@lru_cache(maxsize=1)
def pinned_digests() -> dict[str, str]:
    """The shipped digests of the fixed splits, keyed by set name."""
    text = resources.files("crowdnav.sim").joinpath(DIGEST_FILE).read_text()
    return dict(json.loads(text))


def pinned_set_names() -> list[str]:
    """Names of the fixed splits whose digests are shipped."""
    return sorted(pinned_digests())


def register_scenario_set(scenarios: ScenarioSet, *, overwrite: bool = False) -> None:
    """Make a user's set available by name (to `get_scenario_set` and the env)."""
    if scenarios.name in _USER_SETS and not overwrite:
        raise ConfigError(f"scenario set {scenarios.name!r} is already registered")
    _USER_SETS[scenarios.name] = scenarios


def get_scenario_set(name: str) -> ScenarioSet:
    """A registered user set, a named qualitative scenario, or `<family>-n<N>-<split>`."""
    if name in _USER_SETS:
        return _USER_SETS[name]
    if name in NAMED_SCENARIOS:
        return ScenarioSet(name, (NAMED_SCENARIOS[name](),))
    parts = name.rsplit("-", 2)
    if len(parts) == 3 and parts[0] in FAMILIES and parts[1].startswith("n"):
        try:
            n = int(parts[1][1:])
        except ValueError:
            n = -1
        if n >= 0 and parts[2] in SPLIT_SIZES:
            return scenario_set(parts[0], n, parts[2])
    raise ConfigError(f"unknown scenario set {name!r}; known: {list_scenario_sets()}")


def list_scenario_sets() -> list[str]:
    """Names accepted by `get_scenario_set` (fixed splits, named scenarios, user sets)."""
    return sorted(set(pinned_digests()) | set(NAMED_SCENARIOS) | set(_USER_SETS))


PINNED_SETS = (
    ("doorway", 3), ("doorway", 5), ("doorway-headon", 3), ("doorway-headon", 5),
    ("circle_crossing", 5),
)  # fmt: skip
"""(family, N) pairs whose test and validation splits are pinned by digest."""


def compute_digests() -> dict[str, str]:
    """Digests of every pinned split, freshly generated (compare with `pinned_digests`)."""
    out = {}
    for family, n in PINNED_SETS:
        for split in SPLIT_SIZES:
            s = scenario_set(family, n, split)
            out[s.name] = set_digest(s)
    return out
