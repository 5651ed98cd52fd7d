"""More than one algorithm: the centralised critic (MAPPO), the critic's pooled view of
the world, the study runner (arms x seeds at one budget, resumable) and its checks."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from test_grid import cli  # the same `xsycon ...` subprocess helper as the grid tests

import xsycon_env as xs
from xsycon_env import _core
from xsycon_env.central_state import CentralStateVecEnv, pool_state
from xsycon_env.vector import VecEnv

pytest.importorskip("stable_baselines3")


def test_vecenv_state_is_the_worlds_own_state():
    env = VecEnv(xs.load_config(num_carriers=6, max_ticks=50), num_worlds=3, seed=4)
    env.reset()
    for _ in range(5):
        env.step(np.random.default_rng(0).integers(0, 5, env.num_agents))
    for w in range(3):
        snap = env.world(w)
        ref = np.zeros((len(_core.STATE_CHANNELS), 33, 33), np.float32)
        snap.state(ref)
        np.testing.assert_array_equal(env.state(w), ref)
    with pytest.raises(ValueError, match="world 3 out of range"):
        env.state(3)


def test_pool_state_is_log1p_of_block_means():
    rng = np.random.default_rng(1)
    s = rng.uniform(0, 5, (6, 33, 33)).astype(np.float32)
    p = pool_state(s, cells=11).reshape(6, 11, 11)
    np.testing.assert_allclose(p[2, 4, 7], np.log1p(s[2, 12:15, 21:24].mean()), rtol=1e-6)
    # A side that is not a multiple of the block: the edge block is padded with zeros.
    q = pool_state(s[:, :32, :32], cells=11).reshape(6, 11, 11)
    np.testing.assert_allclose(q[0, 10, 10], np.log1p(s[0, 30:32, 30:32].sum() / 9), rtol=1e-6)


def test_central_state_env_appends_the_pooled_state_of_each_agents_world():
    from xsycon_env.sb3 import XSyconVecEnv

    inner = XSyconVecEnv(xs.load_config(num_carriers=4, max_ticks=6), num_worlds=2, seed=2)
    env = CentralStateVecEnv(inner)
    obs = env.reset()
    d = env.local_size
    assert obs.shape == (8, d + 6 * 121) and env.observation_space.contains(obs[0])
    for _ in range(6):
        env.step_async(np.zeros(8, np.int64))
        obs, _, dones, infos = env.step_wait()
    for w in range(2):
        rows = inner.env.agents_of(w)
        pooled = pool_state(inner.env.state(w))
        np.testing.assert_array_equal(obs[rows, d:], np.broadcast_to(pooled, (4, len(pooled))))
    # The episode ended at tick 6: the terminal observation is extended too.
    assert dones.all() and all(i["terminal_observation"].shape == (d + 726,) for i in infos)


TINY = (
    '[env]\nbase = "{paper}"\nmax_ticks = 40\nnum_carriers = 5\n[vec]\nnum_worlds = 2\n'
    "[ppo]\n{ppo}n_steps = 20\nbatch_size = 100\nn_epochs = 1\nnet_arch = [16]\n[train]\ntotal_timesteps = 400\n"
)


def train_tiny(tmp_path, ppo: str):
    """A 400-step training run of the given [ppo] lines; (its config, its model)."""
    t = tmp_path / "train.toml"
    t.write_text(TINY.format(paper=xs.config_path("paper.toml"), ppo=ppo))
    cli("train", str(t), "--out", str(tmp_path / "run"))
    return t, tmp_path / "run" / "model.zip"


def eval_tiny(tmp_path, model) -> None:
    """``xsycon eval`` of ``model`` on 2 short episodes (it must run end to end)."""
    env = tmp_path / "env.toml"
    env.write_text("max_ticks = 60\nnum_carriers = 5\n")
    cli("eval", str(env), "--policy", str(model), "--episodes", "2", "--out", str(tmp_path / "e"))


def test_recurrent_ppo_trains_and_keeps_its_memory_in_evaluation(tmp_path):
    pytest.importorskip("sb3_contrib")
    t, model = train_tiny(tmp_path, 'algorithm = "RecurrentPPO"\n')
    from baselines.learned import LearnedPolicy

    pol = LearnedPolicy(model)
    assert type(pol.model).__name__ == "RecurrentPPO" and pol.recurrent
    obs = np.zeros((6, 21), np.float32)
    pol(obs)
    h = pol._state[0].copy()
    assert h.shape[1] == 6 and np.abs(h).sum() > 0  # memory of the first step, per agent
    pol(obs)
    assert not np.array_equal(pol._state[0], h)  # carried on, not restarted
    pol(np.zeros((3, 21), np.float32))
    assert pol._state[0].shape[1] == 3  # a batch of another size starts afresh
    eval_tiny(tmp_path, model)
    bad = tmp_path / "bad.toml"
    bad.write_text(t.read_text().replace('"RecurrentPPO"', '"SAC"'))
    r = cli("train", str(bad), "--out", str(tmp_path / "b"), check=False)
    assert r.returncode == 2 and "algorithm = 'SAC': expected one of PPO, RecurrentPPO, MAPPO" in r.stderr


def test_mappo_actor_reads_only_the_local_observation_and_evaluates_on_the_env(tmp_path):
    import torch

    t, model = train_tiny(tmp_path, 'algorithm = "MAPPO"\n')
    from baselines.learned import LearnedPolicy

    pol = LearnedPolicy(model)
    policy = pol.model.policy
    assert type(policy).__name__ == "CentralCriticPolicy" and pol.padding == 726
    x = torch.rand(7, 21 + 726)
    y = x.clone()
    y[:, 21:] = torch.rand(7, 726) * 5  # another world state, the same local observations
    with torch.no_grad():
        np.testing.assert_array_equal(
            policy.get_distribution(x).distribution.logits, policy.get_distribution(y).distribution.logits
        )
        assert not torch.equal(policy.predict_values(x), policy.predict_values(y))  # the critic sees it
    eval_tiny(tmp_path, model)
    bad = tmp_path / "bad.toml"
    bad.write_text(t.read_text().replace("net_arch = [16]", "net_arch = [16]\nlstm_hidden_size = 8"))
    r = cli("train", str(bad), "--out", str(tmp_path / "b"), check=False)
    assert r.returncode == 2 and "lstm_hidden_size: only for algorithm = 'RecurrentPPO'" in r.stderr


def test_shipped_study_files_are_valid():
    from baselines.study import arm_overrides, load_study
    from baselines.train import env_config, load_training_config

    files = sorted(xs.config_path("paper.toml").parent.glob("study/*.toml"))
    assert files
    for f in files:
        study = load_study(f)
        for arm in study["arms"]:
            # Every arm's tables make a valid training config and env config.
            cfg = load_training_config(arm["config"], arm_overrides(study, arm))
            assert env_config(cfg).observation_size == 21


def _study(tmp_path, arms: str) -> str:
    paper = xs.config_path("paper.toml")
    base = tmp_path / "base.toml"
    base.write_text(
        f'[env]\nbase = "{paper}"\nmax_ticks = 40\nnum_carriers = 5\n[vec]\nnum_worlds = 2\n'
        '[ppo]\npolicy = "MlpPolicy"\nn_steps = 20\nbatch_size = 100\nn_epochs = 1\nnet_arch = [16]\n'
    )
    study = tmp_path / "study.toml"
    study.write_text(
        f'[study]\nbudget = 400\nseeds = [0, 1]\neval_every = 200\neval_episodes = 2\nout_dir = "{tmp_path / "out"}"\n'
        + arms
    )
    return str(study)


ARMS = (
    '[[arm]]\nname = "PPO"\nconfig = "base.toml"\n'
    '[[arm]]\nname = "PPO team"\nconfig = "base.toml"\nenv = { reward = { team = true } }\n'
    '[[arm]]\nname = "MAPPO"\nconfig = "base.toml"\nppo = { algorithm = "MAPPO" }\n'
)


def test_study_trains_every_arm_and_seed_once_and_resumes(tmp_path):
    study = _study(tmp_path, ARMS)
    r = cli("study", study)
    out = tmp_path / "out"
    assert "| MAPPO |" in r.stdout and "| oracle (reference) |" in r.stdout
    with open(out / "curves.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    # 3 arms x 2 seeds x (checkpoint at 200, end at 400: the 400 checkpoint is the end).
    assert sorted({(r["arm"], r["seed"]) for r in rows}) == sorted(
        (a, s) for a in ("PPO", "PPO team", "MAPPO") for s in ("0", "1")
    )
    assert sorted({int(r["agent_steps"]) for r in rows}) == [200, 400] and len(rows) == 12
    # The arms' tables reached their runs: the team reward in the env, MAPPO's policy.
    team = xs.Config.from_toml((out / "ppo_team" / "seed1" / "env.toml").read_text())
    assert (
        team.reward["team"] and not xs.Config.from_toml((out / "ppo" / "seed1" / "env.toml").read_text()).reward["team"]
    )
    assert "MAPPO" in (out / "mappo" / "seed0" / "overrides.json").read_text()
    # Seeds differ, runs of one seed are reproducible: seed 0 and 1 gave different models.
    a, b = (out / "ppo" / f"seed{s}" / "model.zip" for s in (0, 1))
    assert a.read_bytes() != b.read_bytes()
    assert (out / "learning_curves.png").stat().st_size > 10_000
    # Again: nothing is retrained or re-evaluated, the table is rewritten.
    stamp = a.stat().st_mtime_ns
    cli("study", study)
    assert a.stat().st_mtime_ns == stamp
    with open(out / "curves.csv", newline="") as f:
        assert len(list(csv.DictReader(f))) == 12
    # A run removed is trained again, alone.
    import shutil

    shutil.rmtree(out / "mappo" / "seed1")
    r = cli("study", study)
    assert "run 6/6: MAPPO, seed 1" in r.stdout and "run 1/6" not in r.stdout
    with open(out / "curves.csv", newline="") as f:
        assert len(list(csv.DictReader(f))) == 12  # its points replaced, not added to
    # A changed study is not mixed with the runs of the old one.
    study_file = tmp_path / "study.toml"
    study_file.write_text(study_file.read_text().replace("budget = 400", "budget = 800"))
    r = cli("study", study, check=False)
    assert r.returncode == 2 and "made by another version of arm 'PPO'" in r.stderr, r.stderr


def test_a_finished_run_is_kept_and_a_folder_has_one_writer_at_a_time(tmp_path):
    from filelock import FileLock

    from baselines.rllib_train import train_rllib
    from baselines.study import run_study
    from baselines.train import train

    study = _study(tmp_path, '[[arm]]\nname = "PPO"\nconfig = "base.toml"\n')
    base, run = tmp_path / "base.toml", tmp_path / "run"
    train(base, out_dir=run, total_timesteps=200, progress=False)
    model = (run / "model.zip").read_bytes()
    assert not (run / "run.lock").exists(), "a run that ended leaves no lock file"
    r = cli("train", str(base), "--out", str(run), "--timesteps", "200", check=False)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert f"{run}: holds a finished training run (model.zip); pass --force" in r.stderr
    assert (run / "model.zip").read_bytes() == model, "the finished run's model is untouched"
    # A run writing into the folder holds its lock: another is refused, even with --force,
    # before it writes anything; so is a second study on a study's folder.
    with FileLock(str(run / "run.lock")):
        stamp = (run / "env.toml").stat().st_mtime_ns
        with pytest.raises(ValueError, match="another training run is writing into it now"):
            train(base, out_dir=run, total_timesteps=200, progress=False, force=True)
        assert (run / "env.toml").stat().st_mtime_ns == stamp
    (tmp_path / "out").mkdir()
    with FileLock(str(tmp_path / "out" / "study.lock")):
        with pytest.raises(ValueError, match=r"another study is writing into it now \(study.lock is locked\)"):
            run_study(study, progress=False)
    assert not (tmp_path / "out" / "ppo").exists()
    # RLlib's finished run is its checkpoint folder: refused before Ray is started.
    rllib_cfg = tmp_path / "rllib.toml"
    rllib_cfg.write_text(f'[env]\nbase = "{xs.config_path("paper.toml")}"\n[rllib]\n')
    (tmp_path / "rl" / "checkpoint").mkdir(parents=True)
    with pytest.raises(ValueError, match=r"holds a finished training run \(checkpoint\)"):
        train_rllib(rllib_cfg, out_dir=tmp_path / "rl")
    # --force trains over the finished run (the same seed: the same model, written again),
    # its outputs removed first: one run's curves, not two; other files stay.
    stamp = (run / "model.zip").stat().st_mtime_ns
    (run / "notes.txt").write_text("mine")
    assert len(list(run.glob("events.out.tfevents.*"))) == 1
    train(base, out_dir=run, total_timesteps=200, progress=False, force=True)
    assert (run / "model.zip").stat().st_mtime_ns != stamp
    assert len(list(run.glob("events.out.tfevents.*"))) == 1 and (run / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize(
    "arms, message",
    [
        ("", "expected at least one [[arm]] table"),
        ('[[arm]]\nname = "A"\nconfig = "nope.toml"\n', "config 'nope.toml': no such file"),
        ('[[arm]]\nname = "A"\nconfig = "base.toml"\n[[arm]]\nname = "A"\nconfig = "base.toml"\n', "used twice"),
        ('[[arm]]\nname = "A"\nconfig = "base.toml"\nppo = { algorithm = "SAC" }\n', "algorithm = 'SAC'"),
        ('[[arm]]\nname = "A"\nconfig = "base.toml"\nlearning = 1\n', "unknown keys ['learning']"),
        # Checked as the study is read, before any arm trains.
        (
            '[[arm]]\nname = "A"\nconfig = "base.toml"\n'
            '[[arm]]\nname = "B"\nconfig = "base.toml"\nppo = { gamma = 2 }\n',
            "[[arm]] 'B': ",  # then the training file's path and "[ppo] gamma: expected ..."
        ),
    ],
)
def test_bad_study_files_are_named(tmp_path, arms, message):
    r = cli("study", _study(tmp_path, arms), check=False)
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr
    assert not list(tmp_path.glob("**/model.zip")), "nothing trained"


def test_ctrl_c_stops_a_study_and_keeps_the_model_so_far(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    study = _study(tmp_path, '[[arm]]\nname = "PPO"\nconfig = "base.toml"\n')
    study_file = tmp_path / "study.toml"
    study_file.write_text(study_file.read_text().replace("budget = 400", "budget = 100_000_000"))
    p = subprocess.Popen(
        [sys.executable, "-m", "xsycon_env.cli", "study", study],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # Ctrl-C once run 1 (100M agent-steps: hours) is training: its first checkpoint is
    # saved (every 200 agent-steps here), then a second more of rollouts and saves.
    checkpoints = tmp_path / "out" / "ppo" / "seed0" / "checkpoints"
    deadline = time.monotonic() + 120
    while not any(checkpoints.glob("*_steps.zip")) and time.monotonic() < deadline and p.poll() is None:
        time.sleep(0.2)
    time.sleep(1.0)
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    # Tolerance: a rollout of 40 agent-steps and saving the model take well under a second;
    # 20 s allows for a loaded machine.
    assert p.returncode == 130 and time.monotonic() - t0 < 20, err
    last = err.strip().splitlines()[-1]
    assert "interrupted" in last and "the finished runs are kept" in last and "model_interrupted.zip" in last, last
    assert (tmp_path / "out" / "ppo" / "seed0" / "model_interrupted.zip").exists()
    assert not (tmp_path / "out" / "ppo" / "seed0" / "model.zip").exists()  # so a rerun trains it again
    # Checkpoints are saved every 200 agent-steps here, dozens a second: the Ctrl-C may land in
    # one. Each file left is whole (torch's zip, every member's CRC checked) and none partial.
    import zipfile

    saved = list(checkpoints.iterdir())
    assert saved and all(p.name.endswith("_steps.zip") for p in saved), saved
    for p in saved:
        with zipfile.ZipFile(p) as z:
            assert z.testzip() is None, p


@pytest.mark.parametrize(
    "ppo, train, message",
    [
        ("", "torch_threads = 0\n", "[train] torch_threads: expected a whole number >= 1, got 0"),
        (
            'algorithm = "RecurrentPPO"\nlstm_hidden_size = -3\n',
            "",
            "[ppo] lstm_hidden_size: expected a whole number >= 1",
        ),
    ],
)
def test_bad_threads_and_lstm_sizes_are_named(tmp_path, ppo, train, message):
    t = tmp_path / "t.toml"
    t.write_text(TINY.format(paper=xs.config_path("paper.toml"), ppo=ppo) + train)
    r = cli("train", str(t), "--out", str(tmp_path / "run"), check=False)
    assert r.returncode == 2 and message in r.stderr, r.stderr


def test_ctrl_c_while_evaluating_keeps_the_points_so_far(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    study = _study(tmp_path, '[[arm]]\nname = "PPO"\nconfig = "base.toml"\n')
    f = tmp_path / "study.toml"
    f.write_text(
        f.read_text().replace("eval_every = 200", "eval_every = 40").replace("eval_episodes = 2", "eval_episodes = 50")
    )
    base = tmp_path / "base.toml"
    base.write_text(base.read_text().replace("max_ticks = 40", "max_ticks = 2000"))  # evaluation takes a while
    p = subprocess.Popen(
        [sys.executable, "-m", "xsycon_env.cli", "study", study],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    curves = tmp_path / "out" / "curves.csv"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and not (curves.exists() and curves.read_text().count("\n") >= 2):
        time.sleep(0.5)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    last = err.strip().splitlines()[-1]
    assert p.returncode == 130 and "checkpoints evaluated this time are kept in" in last, err
    kept = curves.read_text().count("\n") - 1
    assert 1 <= kept < 20 and f"{kept} of 20 checkpoints" in last, last  # 2 seeds x 10 points


def _small_model():
    from stable_baselines3 import PPO

    from xsycon_env.sb3 import XSyconVecEnv

    venv = XSyconVecEnv(xs.load_config(num_carriers=4, max_ticks=20), num_worlds=1, seed=0)
    return PPO("MlpPolicy", venv, n_steps=8, batch_size=8, seed=0, policy_kwargs={"net_arch": [8]})


def test_ctrl_c_during_a_save_finishes_the_file_then_stops(tmp_path, monkeypatch):
    import os
    import signal

    import torch
    from stable_baselines3 import PPO

    from baselines.saving import save_model

    model = _small_model()
    real = torch.save

    def save_hit_by_ctrl_c(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C arrives while the zip is being written
        real(*args, **kwargs)

    monkeypatch.setattr(torch, "save", save_hit_by_ctrl_c)
    path = tmp_path / "model.zip"
    with pytest.raises(KeyboardInterrupt):
        save_model(model, path)
    loaded = PPO.load(path, device="cpu")  # whole: torch's zip reader accepts it
    for name, value in model.policy.state_dict().items():
        np.testing.assert_array_equal(loaded.policy.state_dict()[name].numpy(), value.numpy())
    assert [p.name for p in tmp_path.iterdir()] == ["model.zip"]  # no partial file left
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # Ctrl-C is Ctrl-C again


def test_a_failed_save_keeps_the_file_it_would_have_replaced(tmp_path, monkeypatch):
    import torch

    from baselines.saving import save_model

    model = _small_model()
    path = save_model(model, tmp_path / "model.zip")
    before = path.read_bytes()

    def save_that_breaks(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(torch, "save", save_that_breaks)
    with pytest.raises(OSError, match="disk full"):
        save_model(model, path)
    assert path.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["model.zip"]
