"""Training runs that lose nothing: kill and resume, Ctrl-C, the CLI's error lines (issue 17).

The faults are real (SIGKILL, SIGINT) and hit a child process running the CLI on the
fake env (``tests/train_child.py``); the resumed and the uninterrupted runs are then
compared file by file, byte for byte.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from test_trainers_fake_env import fake_factory

from sarl_marl import train
from sarl_marl.trainers.checkpoint import load_checkpoint, save_checkpoint
from sarl_marl.trainers.config import TrainConfig
from sarl_marl.trainers.runner import Run

LEVELS = [0, 1, 2]
CHILD = Path(__file__).resolve().parent / "train_child.py"
#: 8 iterations of 5 env steps; logs every 5, evaluations and checkpoints every 10
ARGS = dict(method="sarl-js", envs=1, steps_per_env=5, steps=40, eval_every=10,
            checkpoint_every=10, log_every=5, keep_checkpoints=10, epochs=1, tensorboard=False,
            progress=False, dense_width=16, eval_random=True)  # fmt: skip
#: the files a resumed run must write exactly as an uninterrupted one
SAME = ("train.csv", "evaluations.csv", "evaluations.json", "config.json", "test_levels.json",
        "checkpoint-40.pt", "champion-length.pt", "champion-performance_ratio.pt",
        "champion-side_effect.pt")  # fmt: skip


#: name -> (kill, sigint) of the faulted runs (see train_child.py)
SCENARIOS = {
    "kill-mid-logs": ("iterate:6", ""),  # logs flushed at 25, newest checkpoint 20
    "kill-after-checkpoint": ("iterate:5", ""),  # right after checkpoint-20 and its evaluation
    "kill-in-save": ("replace:checkpoint-30.pt", ""),  # inside the save of checkpoint-30
    "ctrl-c": ("", "3"),  # stops after iteration 3 with a checkpoint at 15
    "ctrl-c-twice": ("", "3,3"),  # stops at once
}


def argv(out: Path) -> list[str]:
    flags = []
    for key, value in ARGS.items():
        flags += [f"--{key.replace('_', '-')}", str(value).lower()]
    return flags + ["--out", str(out)]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> tuple[Path, Path, dict[str, int]]:
    """``(out, reference, exit codes)``: the faulted runs, made by one child process at
    ``out`` (each then moved to ``out-<name>``), and the uninterrupted run (made in this
    process at ``out`` too, then moved to ``reference``: runs are the same across
    processes, and equal paths make equal files)."""
    base = tmp_path_factory.mktemp("faults")
    out, ref = base / "run", base / "reference"
    Run.create(TrainConfig(**ARGS, out=str(out)), fake_factory, LEVELS).train()
    out.rename(ref)
    todo = json.dumps([[name, *fault] for name, fault in SCENARIOS.items()])
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    proc = subprocess.run([sys.executable, str(CHILD), todo, *argv(out)], env=env,
                          capture_output=True, text=True, timeout=600, check=False)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return out, ref, json.loads(proc.stdout)


def faulted(runs, name: str) -> tuple[Path, str]:
    """Scenario ``name``'s folder moved back to ``out`` (its stderr too)."""
    out = runs[0]
    shutil.rmtree(out, ignore_errors=True)
    src = out.with_name(f"{out.name}-{name}")
    if src.exists():
        shutil.copytree(src, out)
    return out, out.with_name(f"{out.name}-{name}.err").read_text()


def resume_and_compare(out: Path, reference: Path) -> None:
    Run.resume(str(out), {}, fake_factory, LEVELS).train()
    for name in SAME:
        assert (out / name).read_bytes() == (reference / name).read_bytes(), name


@pytest.mark.parametrize("name", ["kill-mid-logs", "kill-after-checkpoint", "kill-in-save"])
def test_kill_and_resume_writes_the_same_logs_and_checkpoint_byte_for_byte(runs, name):
    out, err = faulted(runs, name)
    assert runs[2][name] == -9, err
    if name == "kill-in-save":
        assert not (out / "checkpoint-30.pt").exists()  # the old state is whole
    resume_and_compare(out, runs[1])
    steps = sorted(int(p.stem.split("-")[1]) for p in out.glob("checkpoint-*.pt"))
    assert steps == [10, 20, 30, 40]  # on schedule only: no off-schedule checkpoint


def test_ctrl_c_saves_at_the_iteration_boundary_and_resumes_exactly(runs):
    out, err = faulted(runs, "ctrl-c")
    assert runs[2]["ctrl-c"] == 130 and "Traceback" not in err, err
    assert err.strip().splitlines()[-1] == (
        f"interrupted at step 15: checkpoint saved to {out / 'checkpoint-15.pt'}; "
        f"continue with --resume {out}"
    )
    assert load_checkpoint(out / "checkpoint-15.pt")["env_steps"] == 15
    resume_and_compare(out, runs[1])


def test_a_second_ctrl_c_stops_at_once(runs):
    out, err = faulted(runs, "ctrl-c-twice")
    assert runs[2]["ctrl-c-twice"] == 130 and "Traceback" not in err, err
    assert err.strip().splitlines()[-1].startswith("interrupted at once")
    assert not (out / "checkpoint-15.pt").exists()


# --- the CLI: one error line and exit code 2 -----------------------------------------------


def cli_error(args: list[str], capsys) -> str:
    with pytest.raises(SystemExit) as exc:
        code = train.main(args)
        raise SystemExit(code)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    return err


@pytest.fixture
def finished_run(tmp_path) -> Path:
    out = tmp_path / "done"
    Run.create(TrainConfig(**{**ARGS, "steps": 20}, out=str(out)), fake_factory, LEVELS).train()
    return out


def test_cli_error_lines(tmp_path, capsys, finished_run, monkeypatch):
    bad_yaml = tmp_path / "bad.yaml"
    bad_yaml.write_text("method: [unclosed\n")
    assert "--config" in cli_error(["--config", str(bad_yaml)], capsys)
    tag = tmp_path / "tag.yaml"
    tag.write_text("method: !!python/object/apply:os.system ['echo hi']\n")
    assert "cannot read it" in cli_error(["--config", str(tag)], capsys)
    a_file = tmp_path / "file"
    a_file.write_text("")
    assert "is a file" in cli_error(["--out", str(a_file), "--steps", "10"], capsys)
    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
    else:  # root writes anywhere but in sysfs
        ro = Path("/sys/sarl-marl-test")
    assert "cannot write there" in cli_error(["--out", str(ro / "x"), "--steps", "10"], capsys)
    champion = finished_run / "champion-length.pt"
    assert "not a training checkpoint" in cli_error(["--resume", str(champion)], capsys)
    err = cli_error(["--resume", str(finished_run), "--dense-width", "32"], capsys)
    assert "dense_width: 16 vs 32" in err


def test_disk_full_is_an_error_line(tmp_path, capsys, monkeypatch):
    import sarl_marl.trainers.runner as runner_mod

    create = Run.create.__func__
    monkeypatch.setattr(Run, "create", classmethod(
        lambda cls, cfg, *a, **k: create(cls, cfg, fake_factory, LEVELS)))  # fmt: skip

    def full(path, payload):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(runner_mod, "save_checkpoint", full)
    err = cli_error(argv(tmp_path / "run"), capsys)
    assert err.startswith("error: cannot write the run: No space left on device")


def test_checkpoints_of_another_network_or_damaged_contents_are_value_errors(finished_run):
    ckpt = load_checkpoint(finished_run / "checkpoint-20.pt")
    policy = ckpt["agents"]["task"]["policy"]
    key = next(k for k, v in policy.items() if v.ndim == 2)
    policy[key] = torch.zeros(3, 3)  # weights of another width
    save_checkpoint(finished_run / "checkpoint-40.pt", ckpt)
    with pytest.raises(ValueError, match="another network"):
        Run.resume(str(finished_run / "checkpoint-40.pt"), {"steps": 40}, fake_factory, LEVELS)
    ckpt = load_checkpoint(finished_run / "checkpoint-20.pt")
    ckpt["env_steps"] = "20"
    save_checkpoint(finished_run / "checkpoint-40.pt", ckpt)
    with pytest.raises(ValueError, match="env_steps must be an integer"):
        Run.resume(str(finished_run / "checkpoint-40.pt"), {"steps": 40}, fake_factory, LEVELS)
    ckpt = load_checkpoint(finished_run / "checkpoint-20.pt")
    ckpt["run_id"] = "0" * 16
    save_checkpoint(finished_run / "checkpoint-40.pt", ckpt)
    with pytest.raises(ValueError, match="run id does not match"):
        Run.resume(str(finished_run / "checkpoint-40.pt"), {"steps": 40}, fake_factory, LEVELS)


def test_resume_keeps_log_text_as_written(runs):
    """Resume rewrites train.csv from its text (0 stays 0, empty cells stay empty), so a
    run resumed from a finished 20-step run equals a run of 40 steps."""
    out = runs[0]
    shutil.rmtree(out, ignore_errors=True)
    Run.create(TrainConfig(**{**ARGS, "steps": 20}, out=str(out)), fake_factory, LEVELS).train()
    text = (out / "train.csv").read_text()
    assert "\n0," in text and ",," in text
    Run.resume(str(out), {"steps": 40}, fake_factory, LEVELS).train()
    for name in ("train.csv", "evaluations.csv", "evaluations.json"):
        assert (out / name).read_bytes() == (runs[1] / name).read_bytes(), name
