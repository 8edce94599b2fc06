"""`crowdnav train`: a tiny run end to end, its determinism, resuming, the training scenes.

Skipped without the [rl] extra (torch, stable-baselines3)."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from crowdnav.cli import main  # noqa: E402
from crowdnav.policies import make_policy  # noqa: E402
from crowdnav.policies.training import (  # noqa: E402
    ORIGINAL_LAYOUT,
    TrainConfig,
    original_scene,
    train,
    training_env,
)
from crowdnav.sim.errors import ConfigError  # noqa: E402

TINY = dict(timesteps=120, il_episodes=2, il_epochs=2, checkpoint_every=60, eval_episodes=1,
            final_eval_episodes=1, learning_starts=40, target_update=20, batch_size=8)


def _weights(path):
    return torch.load(path, weights_only=True)["state_dict"]


def test_tiny_run_end_to_end_is_fast_and_writes_everything(tmp_path):
    t0 = time.perf_counter()
    record = train(TrainConfig(policy="sarl", humans=3, seed=3, **TINY), tmp_path, "cmd")
    assert time.perf_counter() - t0 < 30.0
    for name in ("model.pt", "il.pt", "checkpoint.zip", "replay_buffer.pkl", "train.json"):
        assert (tmp_path / name).is_file(), name
    saved = json.loads((tmp_path / "train.json").read_text())
    assert saved == json.loads(json.dumps(record))
    assert saved["command"] == "cmd" and saved["timesteps_done"] == 120
    assert saved["imitation"]["successful"] >= 1
    assert [p["timesteps"] for p in saved["curve"]] == [0, 60, 120]
    assert saved["validation"]["episodes"] == 1
    # model.pt is the validation-selected checkpoint, last.pt the network after the last step
    step = saved["selected_timesteps"]
    assert step == saved["best"]["timesteps"] and step in (0, 60, 120)
    best = _weights(tmp_path / "checkpoints" / f"model_{step}.pt")
    shipped = _weights(tmp_path / "model.pt")
    assert all(torch.equal(best[k], shipped[k]) for k in best)
    assert (tmp_path / "last.pt").is_file()
    # the result is a working policy
    policy = make_policy("sarl", weights=tmp_path / "model.pt")
    env = training_env("doorway", 3)
    obs, info = env.reset(seed=0)
    v, w = policy.act(obs, info)
    assert np.isfinite(v) and np.isfinite(w)


def test_same_seed_same_weights_other_seed_other_weights(tmp_path):
    cfg = dict(TINY, eval_episodes=0, final_eval_episodes=0)
    for name, seed in (("a", 5), ("b", 5), ("c", 6)):
        train(TrainConfig(policy="rgl", humans=2, seed=seed, **cfg), tmp_path / name)
    a, b, c = (_weights(tmp_path / n / "model.pt") for n in "abc")
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not all(torch.equal(a[k], c[k]) for k in a)


def test_rerun_resumes_and_another_configuration_is_refused(tmp_path):
    cfg = TrainConfig(policy="rgl", humans=1, seed=0, **dict(TINY, eval_episodes=0,
                                                             final_eval_episodes=0))
    train(cfg, tmp_path)
    before = _weights(tmp_path / "model.pt")
    lines = []
    record = train(cfg, tmp_path, echo=lines.append)  # nothing left to do: same weights
    assert any("resuming" in line and "step 120" in line for line in lines)
    assert not any("imitation" in line for line in lines)  # il.pt is reused
    after = _weights(tmp_path / "model.pt")
    assert all(torch.equal(before[k], after[k]) for k in before)
    assert record["timesteps_done"] == 120
    with pytest.raises(ConfigError, match="another configuration"):
        train(TrainConfig(policy="rgl", humans=1, seed=1, **TINY), tmp_path)


def test_an_interrupted_run_resumes_from_its_last_checkpoint(tmp_path):
    cfg = TrainConfig(policy="sarl", humans=1, seed=0, **dict(
        TINY, checkpoint_every=30, eval_episodes=0, final_eval_episodes=0))

    class Interrupt(Exception):
        pass

    def stop_at_90(line):
        if "step 90/" in line:  # printed before the checkpoint of step 90 is written
            raise Interrupt

    with pytest.raises(Interrupt):
        train(cfg, tmp_path, echo=stop_at_90)
    assert json.loads((tmp_path / "train.json").read_text())["timesteps_done"] == 60
    lines = []
    record = train(cfg, tmp_path, echo=lines.append)
    assert any("resuming" in line and "step 60" in line for line in lines)
    assert record["timesteps_done"] == 120
    episodes = (tmp_path / "episodes.csv").read_text().splitlines()
    assert episodes[0].startswith("timesteps,")


def test_original_training_layout():
    s = original_scene(3, 0)
    assert tuple(s.robot_start) == (0.0, -1.0) and tuple(s.robot_goal) == (0.0, 1.0)
    assert np.all(s.human_radii == ORIGINAL_LAYOUT["human_radius"])
    assert np.all(s.human_speeds == 1.5)
    env = training_env("original", 3)
    _, info = env.reset(seed=1)
    assert info["scenario_name"].startswith("original-n3")


def test_cli_train_and_its_mistakes(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--policy", "rgl", "--humans", "1", "--sim", "orca", "--timesteps",
                 "30", "--il-episodes", "1", "--il-epochs", "1", "--checkpoint-every", "30",
                 "--eval-episodes", "0", "--final-eval-episodes", "0", "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["model"] == f"{out}/model.pt"
    record = json.loads((out / "train.json").read_text())
    assert record["command"].startswith("crowdnav train --policy rgl --humans 1 --sim orca")
    with pytest.raises(SystemExit) as exc:
        main(["train", "--policy", "ppo", "--humans", "3"])
    assert exc.value.code == 2
    assert "--policy" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["train", "--policy", "sarl", "--humans", "-1"])
    assert "--humans" in capsys.readouterr().err


@pytest.mark.parametrize("field, value", [("policy", "ppo"), ("family", "hall"),
                                          ("timesteps", 0), ("humans", -1), ("lr", -1.0),
                                          ("epsilon", 2.0), ("sim", "cv")])
def test_bad_configuration_names_the_field(field, value):
    with pytest.raises(ConfigError, match=field):
        TrainConfig(**{field: value})
