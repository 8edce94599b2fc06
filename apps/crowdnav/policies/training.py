"""Training SARL and RGL (`crowdnav train --policy sarl|rgl`): imitation learning from ORCA
demonstrations, then SB3 DQN with the original's value update (`value_rl.ValueDQN`).

As the original SICNav code (``RL_nav``, its configs):

1. Imitation learning: `TrainConfig.il_episodes` episodes of the ORCA robot (the humans' ORCA
   parameters; safety space `TrainConfig.il_safety_space`, 0 m: the original's config says
   0.15 m, but its code applies it only when the robot is invisible to the humans, and its
   robot is visible; with 0.15 m on every radius our ORCA robot fails 7 of 10 doorway training
   scenes, with 0 none of 10); the states of the successful ones, each with its discounted
   return (gamma_bar per step) as the value target, fit V by MSE (SGD with momentum 0.9,
   lr 0.01, batch 100, `il_epochs` epochs).
2. DQN (SB3): the Q-values are the one-step lookahead of `crowdnav.policies.lookahead`,
   V is trained on the TD error V(s) vs r + gamma_bar V_target(s'); lr 5e-4, buffer 10,000,
   batch 32, a gradient step every 4 steps, epsilon 0.05 throughout (exploration fraction 0),
   Huber loss, gradient norm 10; SB3's random-action warm-up and the target-network period are
   `learning_starts` and `target_update` (the original: 50,000 and 10,000 of 200,000 steps).
   Rewards: `crowdnav.policies.lookahead.RewardWeights`.

Training scenario families (`TRAIN_FAMILIES`): "doorway" (the doorway family's train split:
the paper's test layout and rule with held-out seeds) and "original" (the original code's
training layout: the same doorway with R = 1.0, human radius 0.35, preferred speed 1.5). Both
with the 90 s time limit and the humans of `TrainConfig.sim` (ORCA by default, as the paper).
One model per number of humans.

A run writes to its output folder: ``checkpoint.zip`` and ``replay_buffer.pkl`` (SB3; a run
with the same folder resumes from them), ``il.pt`` (the imitation-learning network; kept, so a
resumed run skips that stage), ``model.pt`` (the value network, `value_rl.save_network`),
``episodes.csv`` (every training episode), ``checkpoints/model_{step}.pt`` (the value network at
each validation point), ``last.pt`` (the network after the last step) and ``train.json``
(command, seed, timesteps, times, the validation curve, the final validation).

``model.pt`` is the validation-selected network: of the checkpoints (the imitation-learning
network included) the one with the most successes on the first `eval_episodes` validation
scenes, then the fewest episodes with a collision, then the latest (a long DQN run can
collapse: one of ours learnt to wait at the start for good); with `eval_episodes` 0 it is the
last network.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from crowdnav.orca.params import ORCAParams
from crowdnav.sim import CrowdNavEnv
from crowdnav.sim.errors import ConfigError
from crowdnav.sim.humans import HUMAN_MODELS
from crowdnav.sim.observation import Observation
from crowdnav.sim.scenarios.doorway import generate_doorway
from crowdnav.sim.validation import require_choice

from .lookahead import (
    N_ACTIONS,
    LookaheadModel,
    flat_observation,
    flat_size,
    human_states,
    robot_state,
    step_reward,
)
from .orca_robot import ORCARobotPolicy
from .value_rl import (
    GAMMA,
    LookaheadDQNPolicy,
    LookaheadQ,
    ValueDQN,
    ValueRLPolicy,
    current_value,
    load_network,
    make_network,
    save_network,
    step_gamma,
)

logger = logging.getLogger(__name__)

TRAIN_FAMILIES = ("doorway", "original")
ORIGINAL_LAYOUT = {"circle_radius": 1.0, "human_radius": 0.35, "human_speed": 1.5}
"""The original code's RL training scenes (its env.config: circle_radius 1, radius 0.35,
v_pref 1.5)."""
ORIGINAL_SEED_BASE = 40_000_000
"""Seed of training scene i of the "original" family: base + 1,000,000 N + i."""
ORIGINAL_TRAIN_SIZE = 1_000_000
VAL_SPLIT = "val"


@dataclass(frozen=True)
class TrainConfig:
    """A training run; the defaults are the original's except `timesteps` (200,000 there) and
    the two step counts scaled with it (see the module docstring)."""

    policy: str = "sarl"
    humans: int = 3
    family: str = "doorway"
    sim: str = "orca"
    seed: int = 0
    timesteps: int = 200_000
    il_episodes: int = 300
    il_epochs: int = 100
    il_lr: float = 0.01
    il_batch: int = 100
    il_safety_space: float = 0.0
    lr: float = 5e-4
    buffer_size: int = 10_000
    batch_size: int = 32
    train_freq: int = 4
    epsilon: float = 0.05
    learning_starts: int | None = None
    """None: a quarter of `timesteps` (the original: 50,000 of 200,000)."""
    target_update: int | None = None
    """None: a twentieth of `timesteps` (the original: 10,000 of 200,000)."""
    checkpoint_every: int = 10_000
    eval_episodes: int = 20
    """Validation episodes at each checkpoint (the curve); the final evaluation has
    `final_eval_episodes`."""
    final_eval_episodes: int = 100

    def __post_init__(self) -> None:
        require_choice("policy", self.policy, ("sarl", "rgl"))
        require_choice("family", self.family, TRAIN_FAMILIES)
        require_choice("sim", self.sim, HUMAN_MODELS)
        for name in ("humans", "seed", "il_episodes", "il_epochs", "eval_episodes",
                     "final_eval_episodes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ConfigError(f"{name} must be a non-negative integer, got {value!r}")
        for name in ("timesteps", "il_batch", "buffer_size", "batch_size", "train_freq",
                     "checkpoint_every"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
                raise ConfigError(f"{name} must be a positive integer, got {value!r}")
        if not (isinstance(self.il_safety_space, int | float) and self.il_safety_space >= 0):
            raise ConfigError(f"il_safety_space must be >= 0, got {self.il_safety_space!r}")
        for name in ("il_lr", "lr"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigError(f"{name} must be a positive number, got {value!r}")
        if not 0.0 <= self.epsilon <= 1.0:
            raise ConfigError(f"epsilon must be in [0, 1], got {self.epsilon!r}")

    @property
    def warmup(self) -> int:
        return self.timesteps // 4 if self.learning_starts is None else self.learning_starts

    @property
    def target_period(self) -> int:
        return max(1, self.timesteps // 20) if self.target_update is None else self.target_update


# --- scenario families -----------------------------------------------------------------------
class _GeneratedEnv(CrowdNavEnv):
    """A `CrowdNavEnv` over scenes made on demand by `generator(index)` (the "original" family,
    which the simulator's catalogue does not hold)."""

    def __init__(self, generator: Callable[[int], Any], size: int, humans: int,
                 family: str, sim: str = "orca") -> None:
        self._generator, self._size = generator, size
        super().__init__("doorway", humans=humans, split="train", human_model=sim)
        self.family = family

    @property
    def n_scenarios(self) -> int:
        return self._size

    def _scenario(self, index: int):
        if not 0 <= index < self._size:
            raise ConfigError(f"scenario must be in [0, {self._size}), got {index!r}")
        return self._generator(index)


def original_scene(n_humans: int, index: int):
    """Training scene `index` of the original code's layout (`ORIGINAL_LAYOUT`)."""
    seed = ORIGINAL_SEED_BASE + 1_000_000 * n_humans + index
    return generate_doorway(seed, n_humans, family="original", **ORIGINAL_LAYOUT)


def training_env(family: str, humans: int, sim: str = "orca") -> CrowdNavEnv:
    """The training env of a family (humans moved by `sim`; scenes drawn from the env's seeded
    generator at each reset)."""
    require_choice("family", family, TRAIN_FAMILIES)
    if family == "doorway":
        return CrowdNavEnv("doorway", humans=humans, split="train", human_model=sim)
    return _GeneratedEnv(lambda i: original_scene(humans, i), ORIGINAL_TRAIN_SIZE, humans,
                         "original", sim)


def validation_env(humans: int, sim: str = "orca") -> CrowdNavEnv:
    """The doorway validation split (100 scenes), where every model is measured."""
    return CrowdNavEnv("doorway", humans=humans, split=VAL_SPLIT, human_model=sim)


# --- the training env ------------------------------------------------------------------------
class LookaheadEnv(gym.Env):
    """The SB3 view of a `CrowdNavEnv`: Discrete(31) actions, the flat lookahead observation
    (`crowdnav.policies.lookahead.flat_observation`), the RL rewards (`step_reward`).
    ``info["success"]``/``["collision_steps"]`` summarise finished episodes."""

    metadata = {"render_modes": []}

    def __init__(self, base: CrowdNavEnv, model: LookaheadModel | None = None) -> None:
        super().__init__()
        self.base = base
        self.model = model or LookaheadModel(base.config.unicycle, base.config.orca,
                                             base.config.dt)
        n = base.n_humans
        self.n_humans = max(n, 1)  # one dummy human when there are none
        size = flat_size(self.n_humans)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (size,), np.float32)
        self.action_space = gym.spaces.Discrete(N_ACTIONS)
        self._obs: Observation | None = None
        self._look = None
        self._collisions = 0

    def _observe(self, obs: dict) -> np.ndarray:
        self._obs = Observation.from_dict(obs)
        self._look = self.model(self._obs)
        return flat_observation(self._look)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, info = self.base.reset(seed=seed, options=options)
        self._collisions = 0
        return self._observe(obs), info

    def step(self, action):
        k = int(action)
        speed, rotation = self.model.actions[k]
        before = self._obs
        obs, _, terminated, truncated, info = self.base.step((speed, rotation / self.model.dt))
        after = Observation.from_dict(obs)
        info = dict(info, dt=self.model.dt)
        reward = step_reward(before, after, terminated, truncated, info)
        self._collisions += int(info["collision"])
        if terminated or truncated:
            info["collision_steps"] = self._collisions
        return self._observe(obs), reward, terminated, truncated, info


# --- imitation learning ----------------------------------------------------------------------
def demonstrations(env: CrowdNavEnv, episodes: int, seed: int, gamma_bar: float,
                   safety_space: float = 0.0):
    """States and value targets of the ORCA robot's successful episodes (every ORCA radius
    padded by `safety_space` more).

    Returns (robots (S, 9), humans (S, N, 5), values (S,), successes among `episodes`)."""
    demo = ORCARobotPolicy(
        params=replace(ORCAParams(), radius_padding=ORCAParams().radius_padding + safety_space),
        limits=env.config.unicycle, dt=env.config.dt,
    )  # fmt: skip
    robots, humans, values, successes = [], [], [], 0
    obs, info = env.reset(seed=seed)
    for _ in range(episodes):
        demo.reset()
        states, rewards = [], []
        done = terminated = False
        while not done:
            o = Observation.from_dict(obs)
            states.append((robot_state(o), human_states(o)))
            obs, _, terminated, truncated, info = env.step(demo.act(obs, info))
            info = dict(info, dt=env.config.dt)
            rewards.append(step_reward(o, Observation.from_dict(obs), terminated, truncated, info))
            done = terminated or truncated
        if terminated:  # the original learns from the successful demonstrations only
            successes += 1
            ret = 0.0
            returns = []
            for r in reversed(rewards):
                ret = r + gamma_bar * ret
                returns.append(ret)
            for (rs, hs), v in zip(states, reversed(returns), strict=True):
                robots.append(rs)
                humans.append(hs)
                values.append(v)
        obs, info = env.reset()
    if not values:
        raise ConfigError(f"none of the {episodes} ORCA demonstrations succeeded; "
                          "imitation learning has no data")
    return (np.array(robots, np.float32), np.array(humans, np.float32),
            np.array(values, np.float32), successes)


def imitation_learning(net, robots, humans, values, cfg: TrainConfig) -> list[float]:
    """Fit V to the demonstrations' returns (MSE, SGD with momentum); the epoch losses."""
    gen = torch.Generator().manual_seed(cfg.seed)
    opt = torch.optim.SGD(net.parameters(), lr=cfg.il_lr, momentum=0.9)
    r, h, v = (torch.from_numpy(a) for a in (robots, humans, values[:, None]))
    losses = []
    net.train()
    for _ in range(cfg.il_epochs):
        order = torch.randperm(len(v), generator=gen)
        total, batches = 0.0, 0
        for i in range(0, len(v), cfg.il_batch):
            idx = order[i:i + cfg.il_batch]
            loss = torch.nn.functional.mse_loss(net.value(r[idx], h[idx]), v[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total, batches = total + loss.item(), batches + 1
        losses.append(total / batches)
    return losses


# --- evaluation ------------------------------------------------------------------------------
def evaluate(policy: ValueRLPolicy, humans: int, scenarios: range | list[int],
             sim: str = "orca") -> list[dict]:
    """Run `policy` on doorway validation scenes; per scene: success, collision (any step),
    collision steps, navigation time (s, None without success), steps."""
    env = validation_env(humans, sim)
    out = []
    for i in scenarios:
        policy.reset()
        obs, info = env.reset(options={"scenario": int(i)})
        collisions, steps, done, terminated = 0, 0, False, False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
            collisions += int(info["collision"])
            steps += 1
            done = terminated or truncated
        out.append({"scenario": int(i), "success": bool(terminated),
                    "collision": collisions > 0, "collision_steps": collisions,
                    "time": round(steps * env.config.dt, 6) if terminated else None,
                    "steps": steps})
    return out


def summary(outcomes: list[dict]) -> dict:
    """Success rate, collision rate (episodes with a collision), mean time over successes."""
    n = len(outcomes)
    times = [o["time"] for o in outcomes if o["success"]]
    return {"episodes": n,
            "success_rate": sum(o["success"] for o in outcomes) / n if n else None,
            "collision_rate": sum(o["collision"] for o in outcomes) / n if n else None,
            "mean_time": float(np.mean(times)) if times else None}


class _NetPolicy(ValueRLPolicy):
    """A `ValueRLPolicy` around a network in memory (evaluation during training)."""

    def __init__(self, net, kind: str) -> None:
        self.kind = kind
        super().__init__()
        self._net = net

    def _net_for(self, n_humans: int):
        return self._net


# --- the run ---------------------------------------------------------------------------------
class _Progress(BaseCallback):
    """Episode log, a progress line, checkpoints (with validation) every `every` steps."""

    def __init__(self, run: Trainer, every: int) -> None:
        super().__init__()
        self.run, self.every = run, every
        self.report_every = max(1, min(every, 2000))

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
            if done and "episode" in info:
                self.run.log_episode(self.num_timesteps, info)
        if self.num_timesteps % self.report_every == 0:
            self.run.progress_line(self.num_timesteps)
        # the last checkpoint comes after learn(), past SB3's last gradient step
        if self.num_timesteps % self.every == 0 and self.num_timesteps < self.run.cfg.timesteps:
            self.run.checkpoint(self.model)
        return True


class Trainer:
    """One training run into `out` (see the module docstring); `run()` returns `train.json`'s
    content. `echo` receives the progress lines."""

    def __init__(self, cfg: TrainConfig, out: str | Path, command: str = "",
                 echo: Callable[[str], None] | None = None) -> None:
        self.cfg, self.out, self.command = cfg, Path(out), command
        self.echo = echo or (lambda line: logger.info("%s", line))
        self.out.mkdir(parents=True, exist_ok=True)
        self.gamma_bar = step_gamma(GAMMA)
        self.t0 = time.perf_counter()
        self.recent: list[dict] = []
        self.record = self._load_record()

    def _load_record(self) -> dict:
        path = self.out / "train.json"
        record = json.loads(path.read_text()) if path.is_file() else {}
        if record and record.get("config") != asdict(self.cfg):
            raise ConfigError(f"output folder {str(self.out)!r} holds a run with another "
                              f"configuration; use a new --out or the same options")
        record.setdefault("config", asdict(self.cfg))
        record.setdefault("training_seconds", {"imitation": 0.0, "dqn": 0.0})
        return record

    def _save_record(self) -> None:
        (self.out / "train.json").write_text(json.dumps(self.record, indent=2) + "\n")

    # stage 1
    def imitation(self):
        cfg = self.cfg
        path = self.out / "il.pt"
        torch.manual_seed(cfg.seed)
        net = make_network(cfg.policy)
        if path.is_file():
            net.load_state_dict(torch.load(path, weights_only=True)["state_dict"])
            return net
        t0 = time.perf_counter()
        robots, humans, values, ok = demonstrations(
            training_env(cfg.family, cfg.humans, cfg.sim), cfg.il_episodes, cfg.seed,
            self.gamma_bar, cfg.il_safety_space)
        self.echo(f"imitation: {ok}/{cfg.il_episodes} ORCA demonstrations succeeded, "
                  f"{len(values)} states")
        losses = imitation_learning(net, robots, humans, values, cfg)
        self.record["training_seconds"]["imitation"] = time.perf_counter() - t0
        self.record["imitation"] = {"demonstrations": cfg.il_episodes, "successful": ok,
                                    "states": int(len(values)),
                                    "final_loss": losses[-1] if losses else None}
        save_network(net, path)
        if cfg.eval_episodes:
            val = summary(evaluate(_NetPolicy(net.eval(), cfg.policy), cfg.humans,
                                   range(cfg.eval_episodes), cfg.sim))
            self.record.pop("curve", None)
            self._candidate(net, 0, val)
            self.echo(f"imitation: validation success {val['success_rate']:.2f} "
                      f"on {cfg.eval_episodes} scenes")
        self._save_record()
        return net

    # stage 2
    def make_env(self):
        return LookaheadEnv(training_env(self.cfg.family, self.cfg.humans, self.cfg.sim))

    def dqn(self, il_net):
        from stable_baselines3.common.monitor import Monitor

        cfg = self.cfg
        env = Monitor(self.make_env())
        ckpt = self.out / "checkpoint.zip"
        if ckpt.is_file():
            model = ValueDQN.load(ckpt, env=env, device="cpu")
            model.load_replay_buffer(self.out / "replay_buffer.pkl")
            self.echo(f"resuming from {ckpt} at step {model.num_timesteps}")
        else:
            model = ValueDQN(
                LookaheadDQNPolicy, env, learning_rate=cfg.lr, buffer_size=cfg.buffer_size,
                learning_starts=cfg.warmup, batch_size=cfg.batch_size, gamma=self.gamma_bar,
                train_freq=cfg.train_freq, gradient_steps=1,
                target_update_interval=cfg.target_period, exploration_fraction=0.0,
                exploration_initial_eps=cfg.epsilon, exploration_final_eps=cfg.epsilon,
                max_grad_norm=10.0, seed=cfg.seed, device="cpu",
                policy_kwargs={
                    "features_extractor_class": LookaheadQ, "net_arch": [],
                    "features_extractor_kwargs": {"kind": cfg.policy,
                                                  "n_humans": max(cfg.humans, 1),
                                                  "gamma_bar": self.gamma_bar},
                },
            )  # fmt: skip
            for q in (model.q_net, model.q_net_target):
                q.features_extractor.net.load_state_dict(il_net.state_dict())
        remaining = cfg.timesteps - model.num_timesteps
        t0 = time.perf_counter()
        self._dqn_before = self.record["training_seconds"]["dqn"]
        self._dqn_t0 = t0
        if remaining > 0:
            model.learn(remaining, callback=_Progress(self, cfg.checkpoint_every),
                        reset_num_timesteps=False)
            self.checkpoint(model)
        self.record["training_seconds"]["dqn"] = self._dqn_before + time.perf_counter() - t0
        return model

    def log_episode(self, step: int, info: dict) -> None:
        row = {"timesteps": step, "return": float(info["episode"]["r"]),
               "length": int(info["episode"]["l"]), "success": bool(info.get("success")),
               "collision_steps": int(info.get("collision_steps", 0))}
        self.recent = (self.recent + [row])[-50:]
        path = self.out / "episodes.csv"
        new = not path.is_file()
        with path.open("a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(row))
            if new:
                w.writeheader()
            w.writerow(row)

    def progress_line(self, step: int) -> None:
        n = len(self.recent)
        ok = sum(r["success"] for r in self.recent) / n if n else float("nan")
        ret = float(np.mean([r["return"] for r in self.recent])) if n else float("nan")
        elapsed = time.perf_counter() - self.t0
        self.echo(f"{self.cfg.policy} N={self.cfg.humans}: step {step}/{self.cfg.timesteps} "
                  f"({100 * step / self.cfg.timesteps:.0f}%), last {n} episodes: success "
                  f"{ok:.2f}, return {ret:.2f}; {elapsed:.0f} s")

    def checkpoint(self, model) -> None:
        """Save SB3's state (resumable), the value network and a validation point."""
        model.save(self.out / "checkpoint.zip")
        model.save_replay_buffer(self.out / "replay_buffer.pkl")
        net = model.q_net.features_extractor.net
        save_network(net, self.out / "model.pt")
        self.record["training_seconds"]["dqn"] = (self._dqn_before + time.perf_counter()
                                                  - self._dqn_t0)
        self.record["timesteps_done"] = int(model.num_timesteps)
        if self.cfg.eval_episodes:
            net.eval()
            val = summary(evaluate(_NetPolicy(net, self.cfg.policy), self.cfg.humans,
                                   range(self.cfg.eval_episodes), self.cfg.sim))
            net.train()
            self._candidate(net, int(model.num_timesteps), val)
            self.echo(f"checkpoint at step {model.num_timesteps}: validation success "
                      f"{val['success_rate']:.2f} on {self.cfg.eval_episodes} scenes")
        self._save_record()

    def _candidate(self, net, step: int, val: dict) -> None:
        """A validation point of the curve; its network is kept as ``checkpoints/model_{step}.pt``
        and becomes the run's ``best`` if it ranks higher: more successes, then fewer episodes
        with a collision, then the later step."""
        self.record.setdefault("curve", []).append({"timesteps": step, **val})
        (self.out / "checkpoints").mkdir(exist_ok=True)
        save_network(net, self.out / "checkpoints" / f"model_{step}.pt")
        rank = lambda p: (p["success_rate"], -p["collision_rate"], p["timesteps"])
        best = self.record.get("best")
        if best is None or rank({"timesteps": step, **val}) >= rank(best):
            self.record["best"] = {"timesteps": step, **val}

    def run(self) -> dict:
        torch.set_num_threads(1)  # small networks: threads cost more than they give
        self.record["command"] = self.command
        il_net = self.imitation()
        model = self.dqn(il_net)
        net = model.q_net.features_extractor.net.eval()
        save_network(net, self.out / "last.pt")
        best = self.record.get("best")
        if best is not None:  # the validation-selected checkpoint (see `_candidate`)
            net = load_network(self.out / "checkpoints" / f"model_{best['timesteps']}.pt")
            self.echo(f"selected the checkpoint of step {best['timesteps']} (validation "
                      f"success {best['success_rate']:.2f} on {self.cfg.eval_episodes} scenes)")
        self.record["selected_timesteps"] = (best or {}).get("timesteps", int(model.num_timesteps))
        meta = {"policy": self.cfg.policy, "humans": self.cfg.humans, "seed": self.cfg.seed,
                "timesteps": self.cfg.timesteps, "family": self.cfg.family,
                "command": self.command, "selected_timesteps": self.record["selected_timesteps"]}
        save_network(net, self.out / "model.pt", meta)
        if self.cfg.final_eval_episodes:
            t0 = time.perf_counter()
            outcomes = evaluate(_NetPolicy(net, self.cfg.policy), self.cfg.humans,
                                range(self.cfg.final_eval_episodes), self.cfg.sim)
            self.record["validation"] = {"split": f"doorway-n{self.cfg.humans}-val",
                                         "sim": self.cfg.sim,
                                         **summary(outcomes),
                                         "seconds": time.perf_counter() - t0}
            self.echo(f"validation success {self.record['validation']['success_rate']:.2f} "
                      f"on {len(outcomes)} doorway val scenes")
        self.record["timesteps_done"] = int(model.num_timesteps)
        self._save_record()
        return self.record


def train(cfg: TrainConfig, out: str | Path, command: str = "",
          echo: Callable[[str], None] | None = None) -> dict:
    """Run (or resume) a training run into `out`; returns the run record (`train.json`)."""
    return Trainer(cfg, out, command, echo).run()


def value_of(net, flat: np.ndarray, n_humans: int) -> np.ndarray:
    """V(s) of flat observations (B, L) (a convenience for tests and notebooks)."""
    with torch.no_grad():
        return current_value(net, torch.from_numpy(np.asarray(flat, np.float32)),
                             n_humans).numpy()
