"""The fixed splits: every family's seeds, `generate`, `scenario_set`, and the digests that pin
the test and validation splits.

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
from collections.abc import Callable
from dataclasses import replace
from functools import lru_cache
from importlib import resources

import numpy as np

from crowdnav.sim.errors import ConfigError
from crowdnav.sim.scenarios.base import Scenario, ScenarioSet
from crowdnav.sim.scenarios.circle_crossing import generate_circle_crossing
from crowdnav.sim.scenarios.doorway import generate_doorway, generate_doorway_headon
from crowdnav.sim.validation import require_choice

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

GENERATORS: dict[str, Callable[[int, int], Scenario]] = {
    "doorway": generate_doorway,
    "doorway-headon": lambda seed, n: generate_doorway_headon(seed, n),
    "circle_crossing": generate_circle_crossing,
}
"""Family -> generator(seed, n_humans)."""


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
    scenario = GENERATORS[family](scenario_seed(family, split, n_humans, index), n_humans)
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
    text = resources.files("crowdnav.sim.scenarios").joinpath(DIGEST_FILE).read_text()
    return dict(json.loads(text))


def pinned_set_names() -> list[str]:
    """Names of the fixed splits whose digests are shipped."""
    return sorted(pinned_digests())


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
