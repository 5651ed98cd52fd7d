"""Hard to break, from the command line: bad and extreme input gets a named error, never
a panic, abort, hang or traceback; Ctrl-C stops long commands promptly and keeps what was
finished; training and study configs are refused before any folder (the library's
faces from Python: tests/test_python_errors.py)."""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import xsycon_env as xs

CLI = [sys.executable, "-m", "xsycon_env.cli"]
SWEEP = str(Path(__file__).resolve().parents[1] / "configs" / "paper_sweep.toml")
TRAIN = str(xs.config_path("train/ppo_baseline.toml"))


def cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize(
    "args, words",
    [
        (["run", "--set", "service_radius=3e9"], ["service_radius", "diagonal"]),
        (["run", "--set", "separation_radius=1e300"], ["separation_radius", "1e300"]),
        (["run", "--set", "initial_des=4294967295", "--set", "max_active_des=4294967295"], ["max_active_des"]),
        (["run", "--set", "reward.work=1e39"], ["reward.work", "float32"]),
        (["run", "--set", "observation.field_noise=1e300"], ["observation.field_noise"]),
        (["run", "--set", "hz_source=1e300"], ["hz_source"]),
        (
            [
                "run",
                "--set",
                "observation.scale=normalized",
                "--set",
                "s0=0",
                "--set",
                "alpha=0",
                "--set",
                "beacon_bonus=0",
            ],
            ["observation.scale"],
        ),
        (["run", "--seed", "-1"], ["--seed"]),
        (["run", "--set", "kappa"], ["--set", "key=value"]),
        (["run", "--set", "kappa=1", "--set", "kappa.x=2"], ["kappa"]),
        (["run", "--set", "kapa=1"], ["did you mean `kappa`?"]),
        (["run", "--set", "diffusion=4"], ["diffusion", "integer `4`", "`moore8` or `vonneumann4`"]),
        (["run", "--set", "sensing.noise=1e200"], ["sensing.noise", "float32"]),
        (["run", "--set", "num_carriers=-3"], ["num_carriers", "whole number"]),
        (["run", "missing.toml"], ["missing.toml"]),
        (["sweep", SWEEP, "--out", "x.csv", "--jobs", "-1"], ["--jobs"]),
        (["sweep", SWEEP, "--out", "x.csv", "--seeds", "0"], ["--seeds"]),
        (["sweep", SWEEP, "--out", "x.csv", "--seeds", "1000000000000"], ["more than one sweep may have"]),
        (["snapshot", "--tick", "-1", "--out", "a.png"], ["--tick"]),
        # It used to draw the run's last tick, 5000, and say nothing.
        (["snapshot", "--tick", str(10**20), "--out", "a.png"], [f"tick {10**20}", "max_ticks = 5000"]),
        # Both used to be found by matplotlib after the run.
        (["snapshot", "--tick", "3", "--out", "s.txt"], ["s.txt: expected a .png file name"]),
        (["snapshot", "--tick", "3", "--out", "."], [".: a folder; expected the figure's file name"]),
        (["eval", "--episodes", "0", "--policy", "greedy"], ["--episodes"]),
        (["eval", "--seed", "-1", "--policy", "greedy"], ["--seed"]),
        (["eval", "--grid", "nosuch.toml", "--policy", "random"], ["nosuch.toml"]),
        (["eval", "--grid", str(xs.config_path("baseline.toml")), "--policy", "random"], ["[sweep.grid]"]),
        (["eval", str(xs.config_path("baseline.toml")), "--policy", "nosuch.json"], ["nosuch.json", "no such file"]),
        (["distill", "nosuch.zip", "--out", "r.json", "--ticks", "1"], ["nosuch.zip"]),
        (["render", "--policy", "oracle", "--out", "o.gif", "--frames", "2"], ["--policy oracle", "xsycon eval"]),
        (["distill", "x.zip", "--out", "r.json", "--leaves", "1"], ["--leaves"]),
        (["eval", "--seed", str(2**64 - 1), "--episodes", "2", "--policy", "greedy"], ["seeds beyond"]),
        (["validate", "--reference", "r.csv", "--seeds", "1"], ["--seeds", "variance"]),
        (["validate", "--reference", "missing.csv"], ["missing.csv"]),
        (["render", "--every", "0", "--out", "a.gif"], ["--every"]),
        (["render", "--fps", "0", "--out", "a.gif"], ["--fps"]),
        (["render", "--frames", "0", "--out", "a.gif"], ["--frames"]),
        (["render", "--out", "x.avi"], [".gif or .mp4"]),
        (["figures", SWEEP, "--out", "figs"], ["not a sweep CSV"]),
        (["sweep", SWEEP, "--out", "."], ["is a folder, not a file"]),
        # A FIFO stands in for /dev/null, which a finished sweep's rename would replace.
        (["sweep", SWEEP, "--out", "pipe.csv"], ["pipe.csv", "special file, not a file"]),
        (["report", "header_only.csv"], ["no runs"]),
        (["sweep", "value_and_keys.toml", "--out", "x.csv"], ["`reward` is given both a value and keys of its own"]),
        (
            ["sweep", "nobase_sweep.toml", "--out", "x.csv"],
            ['nobase_sweep.toml: `sweep.base` = "gone.toml": no such file'],
        ),
        (["train", "nobase_train.toml"], ["nobase_train.toml: [env] base = 'gone.toml': no such file"]),
        (["report", "short_row.csv"], ["short_row.csv, line 2: 2 fields, the header has"]),
        (["report", "word.csv"], ["word.csv, line 3: num_carriers = 'ten'; expected a number"]),
        # It printed the mean of the column, inf, as a finding.
        (["report", "inf.csv"], ["inf.csv, line 3: miss_rate = 'inf'; expected a finite number"]),
        (["figures", "nan.csv", "--out", "figs"], ["nan.csv, line 2: miss_rate = 'nan'; expected a finite number"]),
        (["report", "no_metric.csv"], ["no columns service_throughput"]),
        (["figures", "binary.csv", "--out", "figs"], ["binary.csv: not UTF-8 text"]),
        (["figures", "header_only.csv", "--out", "figs"], ["no runs"]),
        (["bench", "nope"], ["unknown benchmark"]),
        (["view", "--no-browser", "--models", "nosuch"], ["--models nosuch", "no such folder"]),
        (["view", "--no-browser", "--host", "256.1.1.1"], ["--host 256.1.1.1", "not an address of this machine"]),
        # A model config given where a training or study config belongs.
        (["train", str(xs.config_path("paper.toml"))], ["keys outside a table", "alpha", "under [env]"]),
        (["study", str(xs.config_path("paper.toml"))], ["keys outside a table", "[arm], [study]"]),
        (["train", "bad.toml"], ["bad.toml: not valid TOML"]),
        (["train", TRAIN, "--set", "env.max_ticks=-1"], ["ppo_baseline.toml: [env] key `max_ticks`"]),
        (["train", TRAIN, "--set", "kappa=1.6"], ["`kappa` is not a table of it", "env.kappa"]),
        (["train", TRAIN, "--set", "env=3"], ["`env` is a table; set one of its keys, as env.KEY=VALUE"]),
        (["train", TRAIN, "--set", "ppo.gamma=1.5"], ["[ppo] gamma: expected a number from 0 to 1, got 1.5"]),
        (
            ["sweep", SWEEP, "--out", "x.csv", "--set", "kapa=3"],
            ["override: unknown key `kapa`; did you mean `kappa`?"],
        ),
        (["sweep", SWEEP, "--out", "x.csv", "--set", "kappa=1"], ["override `kappa`", "swept by this sweep's grid"]),
        (["sweep", SWEEP, "--out", "x.csv", "--bogus", "1"], ["unrecognized arguments: --bogus 1", "sweep --help"]),
        (["train", "deep.toml"], ["deep.toml: not valid TOML", "nested too deeply"]),
        (["run", "deep.toml"], ["deep.toml: TOML parse error"]),
        # An endless device where a file belongs is refused, not read forever (the
        # timeout fails the test); zero.zip and zero.json are links to /dev/zero.
        (["run", "/dev/zero"], ["/dev/zero: longer than 64 MiB; expected a TOML file"]),
        (["sweep", "/dev/urandom", "--out", "x.csv"], ["/dev/urandom: longer than 64 MiB"]),
        (["train", "/dev/zero"], ["/dev/zero: longer than 64 MiB"]),
        (["study", "/dev/zero"], ["/dev/zero: longer than 64 MiB"]),
        (["eval", "--grid", "/dev/zero", "--policy", "random"], ["/dev/zero: longer than 64 MiB"]),
        (["validate", "--reference", "/dev/zero"], ["/dev/zero", "special file, not a file", "BehaviorSpace"]),
        (["report", "/dev/zero"], ["/dev/zero", "special file, not a file", "sweep CSV"]),
        (["figures", "runs.csv", "--out", "figs"], ["runs.csv", "special file, not a file"]),
        (["eval", "--policy", "zero.zip"], ["policy zero.zip", "special file, not a file", "model.zip"]),
        (["eval", "--policy", "zero.json"], ["policy zero.json", "special file, not a file", "distilled rule"]),
        (["distill", "zero.zip", "--out", "r.json"], ["policy zero.zip", "special file, not a file"]),
        # A file where an output folder belongs: mkdir said only "File exists" (theory's
        # after its runs).
        (["theory", "--out", "afile"], ["afile: not a folder; expected a folder for the figure"]),
        (["train", TRAIN, "--out", "afile"], ["afile: not a folder; expected a folder for the training run"]),
        # A render's frames stay in memory until the end: 128 GB here (more than a test
        # machine has) are refused at the first frame instead of being killed later.
        (
            ["render", "--set", "world_width=2049", "--set", "world_height=2049"]
            + ["--frames", "5000", "--every", "1", "--out", "a.gif"],
            ["5000 frames of 2049 x 2079 pixels needs about 127.8 GB of memory"],
        ),
        # distill keeps every carrier-tick it watches: 1.6 TB of them are refused up front.
        (
            ["distill", str(Path(__file__).resolve().parents[1] / "results/ppo_baseline_40M/model.zip")]
            + ["--out", "r.json", "--ticks", "1000000"],
            ["5,920,000,000 carrier-ticks (1000000 ticks of 2 worlds in 64 settings) needs about", "of memory"],
        ),
        # An output naming an input: the input was overwritten.
        (["run", "bad.toml", "--events", "bad.toml"], ["--events bad.toml is the file given as config"]),
        (["sweep", "nobase_sweep.toml", "--out", "nobase_sweep.toml", "--force"], ["--out nobase_sweep.toml is the"]),
        (["distill", "afile", "--out", "afile"], ["--out afile is the file given as model"]),
    ],
)
def test_bad_cli_input_is_one_clean_line_and_exit_2(args, words, tmp_path):
    columns = xs.sweep_columns(SWEEP)
    (tmp_path / "header_only.csv").write_text(",".join(columns) + "\n")
    (tmp_path / "short_row.csv").write_text(",".join(columns) + "\n1,2\n")
    row = ["1"] * len(columns)
    (tmp_path / "word.csv").write_text(
        "\n".join([",".join(columns), ",".join(row), ",".join(row).replace("1", "ten", 1)])
    )
    miss = columns.index("miss_rate")
    for name, line, value in (("inf.csv", 2, "inf"), ("nan.csv", 1, "nan")):
        rows = [list(row), list(row)]
        rows[line - 1][miss] = value
        (tmp_path / name).write_text("\n".join(",".join(r) for r in [columns, *rows]) + "\n")
    kept = [c for c in columns if c != "service_throughput"]
    (tmp_path / "no_metric.csv").write_text(",".join(kept) + "\n" + ",".join(["1"] * len(kept)) + "\n")
    (tmp_path / "binary.csv").write_bytes(b"\xff\xfe\x00\x01")
    (tmp_path / "value_and_keys.toml").write_text(
        '[sweep]\nseeds = 1\n[sweep.grid]\nreward = [1]\n"reward.team" = [true]\n'
    )
    (tmp_path / "nobase_sweep.toml").write_text('[sweep]\nbase = "gone.toml"\nseeds = 1\n')
    (tmp_path / "nobase_train.toml").write_text('[env]\nbase = "gone.toml"\n[train]\ntotal_timesteps = 100\n')
    (tmp_path / "bad.toml").write_text("[env\n")
    (tmp_path / "deep.toml").write_text("kappa = " + "[" * 100_000 + "]" * 100_000 + "\n")
    for name in ("zero.zip", "zero.json", "runs.csv"):
        (tmp_path / name).symlink_to("/dev/zero")
    os.mkfifo(tmp_path / "pipe.csv")
    (tmp_path / "afile").write_text("not a folder")
    r = subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert len(lines) == 1 and lines[0].startswith(f"xsycon {args[0]}"), r.stderr
    assert "Traceback" not in r.stderr and "panicked" not in r.stderr
    for w in words:
        assert w in lines[0], lines[0]


def test_every_option_has_help_and_there_is_a_version():
    r = cli("--version")
    assert r.returncode == 0 and r.stdout.startswith("xsycon ") and xs.__version__ in r.stdout
    from xsycon_env.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name, sp in sub.choices.items():
        for action in sp._actions:
            if action.dest != "help":
                assert action.help, f"xsycon {name} {action.option_strings or action.dest}: no help text"


def test_broken_pipe_is_quiet():
    p = subprocess.run(
        f"{sys.executable} -m xsycon_env.cli run --set max_ticks=200 | head -1",
        shell=True,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert "Traceback" not in p.stderr and "BrokenPipe" not in p.stderr, p.stderr
    assert len(p.stdout.splitlines()) == 1


def _interrupt(args: list[str], after: float, cwd: Path) -> tuple[subprocess.CompletedProcess, float]:
    p = subprocess.Popen([*CLI, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=cwd)
    time.sleep(after)
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=30)
    return subprocess.CompletedProcess(args, p.returncode, out, err), time.monotonic() - t0


def test_ctrl_c_stops_a_long_run_promptly(tmp_path):
    # Four billion ticks without a quota: hours of work, stopped within seconds.
    args = ["run", "--set", "de_quota=0", "--set", "max_ticks=4000000000", "--events", "ev.csv"]
    r, waited = _interrupt(args, 2.0, tmp_path)
    assert r.returncode == 130, r.stderr
    assert not (tmp_path / "ev.csv").exists(), "no empty per-demand log is left"
    # Tolerance: the binding checks for Ctrl-C every ~50 ms; 5 s allows for a loaded machine.
    assert waited < 5.0, waited
    lines = r.stderr.strip().splitlines()
    assert lines[-1] == "xsycon run: interrupted" and "Traceback" not in r.stderr, r.stderr
    # A run that takes more than a second shows its progress (ticks) until the Ctrl-C.
    assert "run:" in r.stderr and "tick/s" in r.stderr, r.stderr


def test_ctrl_c_keeps_sweep_rows_and_says_how_to_resume(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text("max_ticks = 30000\nde_quota = 0\n[sweep]\nseeds = 50\n[sweep.grid]\nkappa = [0.5, 1.6]\n")
    out = tmp_path / "runs.csv"
    sweep = ["sweep", str(spec), "--out", str(out), "--jobs", "2", "--set", "reward.team=true"]
    r, waited = _interrupt(sweep, 3.0, tmp_path)
    assert r.returncode == 130 and waited < 5.0, (r.stderr, waited)
    last = r.stderr.strip().splitlines()[-1]
    assert "interrupted" in last and "--resume" in last, last
    kept = len(out.read_text().splitlines()) - 1
    assert f"{kept} of 100 runs" in last, last
    # The command the line gives, as given (with the sweep's --set), finishes the file.
    command = shlex.split(last.split("to finish: ", 1)[1])
    assert command[0] == "xsycon" and "--set" in command, command
    r = cli(*command[1:], timeout=300)
    assert r.returncode == 0 and f"{kept} kept from before" in r.stdout, r.stdout + r.stderr
    assert len(out.read_text().splitlines()) == 101


def test_training_without_tensorboard_says_which_extra_to_install(monkeypatch, tmp_path):
    from baselines.train import train

    monkeypatch.setitem(sys.modules, "tensorboard", None)  # import tensorboard fails
    with pytest.raises(ImportError, match=r"pip install 'xsycon\[rl\]' \(tensorboard is missing\)"):
        train(xs.config_path("train/ppo_baseline.toml"), out_dir=tmp_path / "run", total_timesteps=64)
    assert not (tmp_path / "run").exists()  # refused before anything was written


def test_a_training_config_with_a_bad_env_leaves_no_folder(tmp_path):
    cfg = tmp_path / "t.toml"
    cfg.write_text('[env]\nbase = "nothere.toml"\n[train]\nout_dir = "' + str(tmp_path / "run") + '"\n')
    r = cli("train", str(cfg))
    assert r.returncode == 2 and "nothere.toml" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert not (tmp_path / "run").exists(), "refused before the output folder was made"


@pytest.mark.parametrize(
    "table, key, value, words",
    [
        ("ppo", "learning_rate", "-1", "a number > 0, got -1"),  # torch: "Invalid learning rate"
        ("ppo", "n_steps", "0", "a whole number >= 1, got 0"),  # SB3: an AssertionError
        ("ppo", "gamma", "1.5", "a number from 0 to 1, got 1.5"),  # SB3 trained with it
        ("ppo", "ent_coef", '"x"', "a number >= 0, got 'x'"),  # torch: "only integer tensors..."
        ("ppo", "net_arch", "[0]", "a list of layer widths, whole numbers >= 1, got [0]"),  # trained
        ("train", "total_timesteps", "0", "a whole number >= 1, got 0"),  # saved an untrained model
        ("train", "checkpoint_every", "-5", "a whole number >= 0, got -5"),
        ("vec", "num_worlds", "0", "a whole number from 1 to 4294967295, got 0"),  # left a folder
    ],
)
def test_a_bad_training_number_is_named_before_any_folder(table, key, value, words, tmp_path):
    from baselines.train import train

    text = xs.config_path("train/ppo_baseline.toml").read_text()
    base = str(xs.config_path("paper.toml"))
    text = text.replace('base = "../paper.toml"', f"base = {base!r}")
    text = re.sub(rf"(?m)^{key} = .*$", f"{key} = {value}", text)
    assert f"{key} = {value}" in text
    (tmp_path / "t.toml").write_text(text)
    with pytest.raises(ValueError) as e:
        train(tmp_path / "t.toml", out_dir=tmp_path / "run", total_timesteps=64)  # if not refused: brief
    assert str(e.value) == f"{tmp_path / 't.toml'}: [{table}] {key}: expected {words}"
    assert not (tmp_path / "run").exists()


def test_a_study_arm_too_large_for_memory_is_refused_before_the_first_run(tmp_path):
    """Checked with the study's other rules, not when that arm's turn comes (an hour in)."""
    from baselines.study import run_study

    train = xs.config_path("train/ppo_baseline.toml")
    (tmp_path / "s.toml").write_text(
        f"[study]\nbudget = 1000\nseeds = [0]\neval_every = 1000\neval_episodes = 1\neval_seed = 1\n"
        f'out_dir = "{tmp_path / "out"}"\n'
        f'[[arm]]\nname = "small"\nconfig = "{train}"\n'
        f'[[arm]]\nname = "huge"\nconfig = "{train}"\nppo = {{ net_arch = [100000000] }}\n'
    )
    with pytest.raises(MemoryError, match=r"s.toml: \[\[arm\]\] 'huge': .*net_arch = \[100000000\]"):
        run_study(tmp_path / "s.toml", progress=False)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("trainer, table", [("ppo_baseline.toml", "ppo"), ("rllib_ppo.toml", "rllib")])
def test_networks_too_large_for_memory_are_refused_before_any_folder(trainer, table, tmp_path):
    """`net_arch = [100000000]` was killed by the kernel (24 GB resident, no message) and
    took the machine's memory with it; SB3's and RLlib's configs alike."""
    from baselines.train import train

    if table == "rllib":
        pytest.importorskip("ray.rllib")
        from baselines.rllib_train import train_rllib as train
    out = tmp_path / "run"
    with pytest.raises(MemoryError) as e:
        train(xs.config_path(f"train/{trainer}"), out_dir=out, overrides={table: {"net_arch": [100_000_000]}})
    message = str(e.value)
    assert f"[{table}] training: net_arch = [100000000] (5.2e+09 weights)" in message, message
    assert "GB available" in message, message
    assert not out.exists()
    if table == "ppo":  # and a rollout buffer too long (numpy's 30 TiB, or the kernel's kill)
        with pytest.raises(MemoryError, match=r"rollouts of 400000000000 agent-steps \(n_steps x agents\)"):
            train(xs.config_path(f"train/{trainer}"), out_dir=out, overrides={"ppo": {"n_steps": 10**9}})
        assert not out.exists()
    # What the configs ship passes the same check (64 x 64: some 12 kB of weights).
    from baselines.train import check_policy_memory

    check_policy_memory("[ppo]", [64, 64], 21, 7, 6400)


@pytest.mark.parametrize(
    "key, value, words",
    [
        ("gamma", "2", "a number from 0 to 1, got 2"),
        ("num_env_runners", "-1", "a whole number from 0 to 4096, got -1"),
        ("net_arch", "[64, 0]", "a list of layer widths, whole numbers >= 1, got [64, 0]"),
        ("total_timesteps", "0", "a whole number >= 1, got 0"),
    ],
)
def test_a_bad_rllib_number_is_named(key, value, words, tmp_path):
    from baselines.rllib_train import load_rllib_config

    text = re.sub(rf"(?m)^{key} = .*$", f"{key} = {value}", xs.config_path("train/rllib_ppo.toml").read_text())
    assert f"{key} = {value}" in text
    (tmp_path / "r.toml").write_text(text)
    table = "train" if key == "total_timesteps" else "rllib"
    with pytest.raises(ValueError, match=re.escape(f"[{table}] {key}: expected {words}")):
        load_rllib_config(tmp_path / "r.toml")


def test_a_training_seed_beyond_32_bits_is_named():
    r = cli("train", str(xs.config_path("train/ppo_baseline.toml")), "--seed", str(2**32), "--timesteps", "64")
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.strip().endswith(f"seed: expected a whole number from 0 to 4294967295, got {2**32}"), r.stderr


def test_plain_install_finds_shipped_configs():
    assert xs.config_path("baseline.toml").is_file()
    assert xs.find_config("configs/ablations/beacon_off.toml").is_file()
    with pytest.raises(FileNotFoundError, match="nope.toml"):
        xs.config_path("nope.toml")
    assert os.path.samefile(xs.config_path("paper.toml").parent, Path(xs.__file__).parent / "configs")


def test_a_shipped_config_named_from_elsewhere_in_python_points_at_config_path(tmp_path, monkeypatch):
    """The command line finds `configs/NAME` among the shipped configs from any folder;
    Python said only "No such file or directory (os error 2)"."""
    monkeypatch.chdir(tmp_path)
    for make in (xs.load_config, xs.parallel_env, xs.VecEnv):
        with pytest.raises(FileNotFoundError, match=r"xs\.config_path\('scenarios/wind\.toml'\)"):
            make("configs/scenarios/wind.toml")
    with pytest.raises(OSError, match="configs/nothing.toml"):  # not shipped: the core's own error
        xs.load_config("configs/nothing.toml")
    (tmp_path / "configs").mkdir()
    (tmp_path / "configs" / "paper.toml").write_text("kappa = 0.7\n")
    assert xs.load_config("configs/paper.toml").kappa == 0.7  # a file of that name here is the one read


def test_a_toml_text_given_as_a_path_is_one_line_that_says_so():
    """A config's text where its path belongs (an easy slip in a script) is named by its
    start and length, from Python and from the CLI, not echoed over 80 lines."""
    text = xs.config_path("paper.toml").read_text()
    for call in (lambda: xs.load_config(text), lambda: xs.find_config(text)):
        with pytest.raises(OSError) as e:
            call()
        assert "expected the path of a file" in str(e.value) and "\n" not in str(e.value)
    r = cli("run", text)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.count("\n") == 1 and "expected the path of a file" in r.stderr, r.stderr


def test_a_bad_policy_is_named_before_any_episode_runs(tmp_path):
    """With greedy first and a missing model second, the error comes at once, not after
    greedy's episodes (over a grid that would be minutes of work thrown away)."""
    for args in (
        ["eval", "--grid", str(xs.config_path("paper_sweep.toml"))],
        ["eval", str(xs.config_path("baseline.toml")), "--episodes", "50"],
    ):
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "xsycon_env.cli",
                *args,
                "--policy",
                "greedy",
                "--policy",
                "nosuch.zip",
                "--out",
                str(tmp_path / "e"),
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert r.returncode == 2 and "nosuch.zip" in r.stderr and "Traceback" not in r.stderr
        assert "tick" not in r.stderr, "greedy's episodes ran (a progress bar) before the bad policy was named"
        assert not (tmp_path / "e.csv").exists()


def test_ctrl_c_stops_a_grid_evaluation_and_keeps_finished_policies(tmp_path):
    spec = tmp_path / "g.toml"
    spec.write_text("max_ticks = 100000\nde_quota = 0\n[sweep]\n[sweep.grid]\nnum_carriers = [10, 25]\n")
    r, waited = _interrupt(["eval", "--grid", str(spec), "--policy", "random", "--out", "ev"], 3.0, tmp_path)
    assert r.returncode == 130, r.stderr
    # Tolerance: a tick of this small grid takes well under a millisecond; 5 s allows for load.
    assert waited < 5.0, waited
    last = r.stderr.strip().splitlines()[-1]
    assert last.endswith("xsycon eval: interrupted; greedy was not finished; ev.csv is unchanged"), r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "ev.csv").exists()


@pytest.mark.parametrize(
    "module, argv, extra",
    [
        ("sklearn", ["distill", "results/ppo_baseline_40M/model.zip", "--out", "{tmp}/d.json"], "rl"),
        ("stable_baselines3", ["eval", "--policy", "results/ppo_baseline_40M/model.zip", "--episodes", "1"], "rl"),
        ("filelock", ["study", "configs/study/algorithms.toml"], "rl"),
    ],
)
def test_a_command_whose_extra_is_missing_names_the_extra(tmp_path, monkeypatch, capsys, module, argv, extra):
    from xsycon_env.cli import main

    class NotInstalled:
        """The import system's own error for a package that is not there."""

        def find_spec(self, fullname, path, target=None):
            if fullname == module or fullname.startswith(module + "."):
                raise ModuleNotFoundError(f"No module named {fullname!r}", name=fullname)
            return None

    monkeypatch.chdir(Path(xs.__file__).parent.parent)
    for name in [m for m in sys.modules if m == module or m.startswith(module + ".")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setattr(sys, "meta_path", [NotInstalled(), *sys.meta_path])
    assert main([a.replace("{tmp}", str(tmp_path)) for a in argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"xsycon {argv[0]}: this needs {module}, from the {extra!r} extra: pip install 'xsycon[{extra}]'"]
