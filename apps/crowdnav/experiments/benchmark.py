"""The benchmark runner: every (policy, simulator, N, scenario) episode of a `BenchmarkSpec`,
run by a pool of workers and written to a `ResultStore` as each finishes (``crowdnav
benchmark``).

Resumable: episodes already in the store (finished or failed) are skipped, so the same command
after a kill ends with the same rows as an uninterrupted run. An episode whose policy raises
is stored with its traceback and the run goes on.
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
import traceback
from collections.abc import Callable, Generator, Iterable, Mapping
from dataclasses import asdict, dataclass, field
from importlib.metadata import PackageNotFoundError, version
from typing import Any

import numpy as np

from crowdnav.sim.errors import ConfigError
from crowdnav.sim.validation import require_int

from .store import ResultStore, episode_id, pack_record

log = logging.getLogger(__name__)

EXECUTORS = ("process", "dask", "serial")
"""``process``: a local process pool (default); ``dask``: a Dask distributed cluster
(``--scheduler ADDRESS``, or a local cluster); ``serial``: this process (debugging)."""


def package_version() -> str:
    try:
        return version("sicnav-bilevel")
    except PackageNotFoundError:  # running from a source tree without installation
        return "unknown"


def config_hash(config: Mapping[str, Any]) -> str:
    """The configuration's hash (16 hex digits of SHA-256 of its canonical JSON)."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class EpisodeJob:
    """One episode to run: its identity and everything a worker needs to run it."""

    policy: str
    sim: str
    humans: int
    family: str
    split: str
    scenario: int
    seed: int
    policy_options: tuple[tuple[str, Any], ...] = ()
    sim_config: tuple[tuple[str, Any], ...] = ()

    @property
    def id(self) -> str:
        return episode_id(self.policy, self.sim, self.humans, self.family, self.split,
                          self.scenario)


@dataclass(frozen=True)
class BenchmarkSpec:
    """A benchmark: the grid of episodes and the configuration every episode shares.

    Args:
        policies: registry names (`crowdnav.policies.POLICY_NAMES`).
        sims: human models ("orca", "sfm").
        humans: numbers of humans N.
        family: scenario family (`crowdnav.sim.scenarios.FAMILIES`).
        split: "test" (500 scenarios), "val" (100) or "train".
        episodes: scenarios per (policy, sim, N): indices first_scenario, ...
        first_scenario: index of the first scenario.
        seed: base seed; an episode's reset seed is drawn from (seed, scenario), the same for
            every policy (common random numbers), and only drives observation noise.
        policy_options: policy name -> options for its factory (e.g. a planner's config).
        sim_config: `SimConfig` field changes (a dict as `SimConfig.from_dict` reads).
    """

    policies: tuple[str, ...]
    sims: tuple[str, ...] = ("orca",)
    humans: tuple[int, ...] = (3,)
    family: str = "doorway"
    split: str = "test"
    episodes: int = 500
    first_scenario: int = 0
    seed: int = 0
    policy_options: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    sim_config: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        from crowdnav.policies import POLICY_NAMES
        from crowdnav.sim.config import SimConfig
        from crowdnav.sim.humans import HUMAN_MODELS
        from crowdnav.sim.scenarios import FAMILIES, SPLIT_SIZES, SPLITS
        from crowdnav.sim.validation import require_choice

        set_ = lambda k, v: object.__setattr__(self, k, v)
        for name in ("policies", "sims", "humans"):
            value = getattr(self, name)
            if isinstance(value, str | int) or not value:
                raise ConfigError(f"{name} must be a non-empty list, got {value!r}")
            set_(name, tuple(value))
        for p in self.policies:
            require_choice("policy", p, POLICY_NAMES)
        for s in self.sims:
            require_choice("sim", s, HUMAN_MODELS)
        for n in self.humans:
            require_int("humans", n, 0, ConfigError)
        for name, items in (("policies", self.policies), ("sims", self.sims),
                            ("humans", self.humans)):
            if len(set(items)) != len(items):
                raise ConfigError(f"{name} has duplicates: {list(items)!r}")
        require_choice("family", self.family, FAMILIES)
        require_choice("split", self.split, SPLITS)
        require_int("episodes", self.episodes, 1, ConfigError)
        require_int("first_scenario", self.first_scenario, 0, ConfigError)
        require_int("seed", self.seed, 0, ConfigError)
        size = SPLIT_SIZES.get(self.split)
        if size is not None and self.first_scenario + self.episodes > size:
            raise ConfigError(
                f"the {self.split} split has {size} scenarios; first_scenario "
                f"{self.first_scenario} + episodes {self.episodes} exceeds it")
        unknown = set(self.policy_options) - set(self.policies)
        if unknown:
            raise ConfigError(f"policy_options for policies not in the run: {sorted(unknown)}")
        SimConfig.from_dict(dict(self.sim_config))  # validates, naming the field

    def configuration(self) -> dict[str, Any]:
        """What every episode of the run shares and a store must agree on: the simulator
        configuration (resolved, all fields), the policies' options, the seed and the package
        version. The grid (policies, N, scenarios) is not part of it: a store grows by runs
        of the same configuration."""
        from crowdnav.sim.config import SimConfig

        sim = asdict(SimConfig.from_dict(dict(self.sim_config)))
        sim.pop("human_model")  # a grid axis
        options = {p: dict(o) for p, o in sorted(self.policy_options.items()) if o}
        return {"sim_config": sim, "policy_options": options, "seed": self.seed,
                "version": package_version()}

    def jobs(self) -> list[EpisodeJob]:
        """Every episode, in a fixed order (N, simulator, policy, scenario)."""
        sim_config = tuple(sorted(self.sim_config.items()))
        out = []
        for n in self.humans:
            for sim in self.sims:
                for policy in self.policies:
                    opts = tuple(sorted(dict(self.policy_options.get(policy, {})).items()))
                    for s in range(self.first_scenario, self.first_scenario + self.episodes):
                        out.append(EpisodeJob(policy, sim, n, self.family, self.split, s,
                                              episode_seed(self.seed, s), opts, sim_config))
        return out


def episode_seed(seed: int, scenario: int) -> int:
    """The reset seed of scenario `scenario` under base seed `seed` (independent streams)."""
    return int(np.random.SeedSequence([seed, scenario]).generate_state(1)[0])


# --- the worker side ---------------------------------------------------------------------------
_ENVS: dict[tuple, Any] = {}
_POLICIES: dict[tuple, Any] = {}


def _env(job: EpisodeJob):
    key = (job.family, job.sim, job.humans, job.split, job.sim_config)
    if key not in _ENVS:
        from crowdnav.sim import CrowdNavEnv

        _ENVS[key] = CrowdNavEnv(job.family, humans=job.humans, human_model=job.sim,
                                 split=job.split, config=dict(job.sim_config) or None)
    return _ENVS[key]


def _policy(job: EpisodeJob):
    key = (job.policy, job.policy_options)
    if key not in _POLICIES:
        from crowdnav.policies import make_policy

        _POLICIES[key] = make_policy(job.policy, **dict(job.policy_options))
    return _POLICIES[key]


def run_job(job: EpisodeJob) -> dict[str, Any]:
    """Run one episode and return its store row (never raises for a policy's failure: the
    row then has status "error" and the traceback)."""
    from crowdnav.sim.metrics import episode_metrics

    from .episode import rollout

    row: dict[str, Any] = {
        "episode_id": job.id, "policy": job.policy, "sim": job.sim, "humans": job.humans,
        "family": job.family, "split": job.split, "scenario": job.scenario, "seed": job.seed,
        "version": package_version(),
    }  # fmt: skip
    t0 = time.perf_counter()
    try:
        record = rollout(_env(job), _policy(job), job.scenario, seed=job.seed,
                         episode_id=job.id)
        metrics = episode_metrics(record, time_limit=float(record.meta["time_limit"]))
    except Exception:  # the policy's (or the simulator's) failure is a result, not a crash
        _POLICIES.pop((job.policy, job.policy_options), None)  # may be left half-updated
        row.update(status="error", error=traceback.format_exc(limit=20),
                   wall_s=time.perf_counter() - t0, finished_at=_now())
        return row
    times = [t for t in record.decision_times or () if t is not None]
    ms = np.array(times) * 1e3 if times else np.array([np.nan])
    row.update(metrics.as_dict())
    row.update(
        status="ok", error=None, record=pack_record(record),
        decision_ms_p50=_finite(np.percentile(ms, 50)),
        decision_ms_p95=_finite(np.percentile(ms, 95)),
        decision_ms_max=_finite(np.max(ms)),
        wall_s=time.perf_counter() - t0, finished_at=_now(),
    )  # fmt: skip
    return row


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime())


def _worker_init() -> None:
    import os

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    logging.getLogger("crowdnav").setLevel(logging.ERROR)  # per-episode warnings: in the rows


# --- the driver side ---------------------------------------------------------------------------
@dataclass
class RunSummary:
    """What one `run_benchmark` call did."""

    total: int
    skipped: int
    ran: int
    errors: int
    wall_s: float
    config_hash: str
    interrupted: bool = False

    def as_dict(self) -> dict:
        return asdict(self)


def run_benchmark(spec: BenchmarkSpec, store: str | ResultStore, *, workers: int = 2,
                  executor: str = "process", scheduler: str | None = None,
                  append: bool = False,
                  progress: Callable[[int, int, int], None] | None = None) -> RunSummary:
    """Run the episodes of `spec` not yet in `store` and write each row as it finishes.

    Args:
        spec: the grid and configuration.
        store: a store path (created if absent) or an open `ResultStore` bound to
            ``spec.configuration()``.
        workers: parallel episodes (process pool size; ignored by "serial").
        executor: one of `EXECUTORS`.
        scheduler: a Dask scheduler address (executor "dask"; None: a local cluster).
        append: allow a store holding another configuration's rows.
        progress: called as ``progress(done, total, errors)`` after each episode.
    """
    from crowdnav.sim.validation import require_choice

    require_choice("executor", executor, EXECUTORS)
    require_int("workers", workers, 1, ConfigError)
    if scheduler is not None and executor != "dask":
        raise ConfigError(f"scheduler {scheduler!r} needs executor 'dask', got {executor!r}")
    own = not isinstance(store, ResultStore)
    db = ResultStore(store, spec.configuration(), append=append) if own else store
    t0 = time.perf_counter()
    try:
        jobs = spec.jobs()
        done = db.done_ids()
        todo = [j for j in jobs if j.id not in done]
        summary = RunSummary(len(jobs), len(jobs) - len(todo), 0, 0, 0.0, db.config_hash or "")
        if progress:
            progress(summary.skipped, summary.total, 0)
        rows = _execute(todo, executor, workers, scheduler)
        try:
            for row in rows:
                db.write(row)
                summary.ran += 1
                summary.errors += row["status"] == "error"
                if progress:
                    progress(summary.skipped + summary.ran, summary.total, summary.errors)
        except KeyboardInterrupt:
            summary.interrupted = True
        finally:
            rows.close()  # stops the workers at once when interrupted
        summary.wall_s = time.perf_counter() - t0
        return summary
    finally:
        if own:
            db.close()


def _execute(jobs: list[EpisodeJob], executor: str, workers: int,
             scheduler: str | None) -> Generator[dict, None, None]:
    """Rows of `jobs` in the order they finish."""
    if not jobs:
        return
    if executor == "serial":
        for job in jobs:
            yield run_job(job)
    elif executor == "process":
        yield from _process_pool(jobs, workers)
    else:
        yield from _dask(jobs, scheduler, workers)


def _process_pool(jobs: list[EpisodeJob], workers: int) -> Iterable[dict]:
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    # spawn: workers start clean (no inherited solver state or threads), as on a cluster
    pool = ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"),
                               initializer=_worker_init)
    pending = iter(jobs)
    running: set = set()
    try:
        # keep a short queue per worker: a kill loses few episodes, memory stays flat
        for job in pending:
            running.add(pool.submit(run_job, job))
            if len(running) >= 2 * workers:
                break
        while running:
            finished, running = wait(running, return_when=FIRST_COMPLETED)
            for fut in finished:
                yield fut.result()
                nxt = next(pending, None)
                if nxt is not None:
                    running.add(pool.submit(run_job, nxt))
    except BaseException:  # interrupted: drop the queued episodes, do not wait for them
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _dask(jobs: list[EpisodeJob], scheduler: str | None, workers: int) -> Iterable[dict]:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ConfigError("executor 'dask' needs dask[distributed]: pip install "
                          "-e '.[dask]'") from None
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        client.run(_worker_init)
        futures = [client.submit(run_job, job, pure=False) for job in jobs]
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
