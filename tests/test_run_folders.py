"""Run folders never mix: fresh runs, resumes, checkpoint names (on the fake env)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from test_trainers_fake_env import fake_factory

from sarl_marl.trainers.config import TrainConfig
from sarl_marl.trainers.runner import Run

LEVELS = [0, 1, 2]


def cfg(**kw) -> TrainConfig:
    base = dict(envs=2, steps_per_env=5, steps=30, eval_every=20, checkpoint_every=20,
                tensorboard=False, progress=False, dense_width=16, method="ppo")  # fmt: skip
    return TrainConfig(**{**base, **kw})


def run(c: TrainConfig) -> Run:
    r = Run.create(c, fake_factory, LEVELS)
    r.train()
    return r


def test_default_folders_get_a_suffix_and_explicit_ones_are_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    first, second = run(cfg()), run(cfg())
    assert first.out == Path("runs/prune-still-ppo-s0")
    assert second.out == Path("runs/prune-still-ppo-s0-2")
    zs_name = TrainConfig(method="sarl-js", safe_agent="x.pt").out_dir.name
    assert zs_name == "prune-still-sarl-js-zero-shot-s0"
    with pytest.raises(ValueError, match="already holds a run: continue it with --resume"):
        Run.create(cfg(out=str(first.out)), fake_factory, LEVELS)
    info = json.loads((first.out / "run.json").read_text())
    assert info["sarl_marl"] and "started" in info and info["torch"]
    import torch

    from sarl_marl.trainers.runner import cpu_model

    # exact reproduction holds on the same kind of CPU: the run says which it had
    assert info["cpu"] == cpu_model() != "" and info["cpu"] != "unknown"
    assert info["cpu_capability"] == torch.backends.cpu.get_cpu_capability()


def test_checkpoints_follow_the_steps_and_none_after_the_first_iteration(tmp_path):
    r = run(cfg(out=str(tmp_path / "r"), steps=28))  # 28 is not a multiple of 10
    assert r.cfg.total_steps == 30 and r.trainer.env_steps == 30
    names = sorted(p.name for p in (tmp_path / "r").glob("checkpoint-*.pt"))
    assert names == ["checkpoint-20.pt", "checkpoint-30.pt"]  # not checkpoint-10.pt


def test_resume_refuses_options_that_change_the_run(tmp_path):
    from sarl_marl.trainers.runner import check_resume

    r = run(cfg(out=str(tmp_path / "r")))
    ckpt = tmp_path / "r" / "checkpoint-30.pt"
    check_resume(ckpt, {"steps": 60, "progress": False})  # longer: fine
    with pytest.raises(ValueError, match="would change it: method: 'ppo' vs 'sarl-js'"):
        check_resume(ckpt, {"method": "sarl-js"})
    with pytest.raises(ValueError, match="seed: 0 vs 3"):
        Run.resume(str(tmp_path / "r"), {"seed": 3}, fake_factory, LEVELS)
    assert r.out == tmp_path / "r"


def test_tensorboard_holds_the_runs_hyperparameters(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    r = Run.create(cfg(out=str(tmp_path / "r"), tensorboard=True), fake_factory, LEVELS)
    r.train()
    ea = EventAccumulator(str(tmp_path / "r" / "tensorboard"))
    ea.Reload()
    assert "_hparams_/experiment" in ea.PluginTagToContent("hparams")
    assert "hparam/champion_performance_ratio" in ea.Tags()["scalars"]


def test_pruning_and_resume_touch_only_the_runs_own_checkpoints(tmp_path):
    """A checkpoint of another run in the folder (newer steps) is neither resumed nor
    pruned; named explicitly it is refused. Each checkpoint carries its run id."""
    from sarl_marl.trainers.checkpoint import checkpoint_run_id, latest_checkpoint
    from sarl_marl.trainers.runner import folder_run_id

    r = run(cfg(out=str(tmp_path / "r"), keep_checkpoints=1))
    other = run(cfg(out=str(tmp_path / "o"), seed=5))
    foreign = tmp_path / "r" / "checkpoint-45.pt"  # newer, and not a step this run saves
    foreign.write_bytes((other.out / "checkpoint-30.pt").read_bytes())
    own = folder_run_id(r.out)
    assert checkpoint_run_id(r.out / "checkpoint-30.pt") == own == r.run_id
    assert checkpoint_run_id(foreign) == other.run_id != own
    assert latest_checkpoint(r.out, own).name == "checkpoint-30.pt"
    with pytest.raises(ValueError, match="is not the checkpoint of the run in"):
        Run.resume(str(foreign), {}, fake_factory, LEVELS)
    resumed = Run.resume(str(r.out), {"steps": 50}, fake_factory, LEVELS)
    assert resumed.trainer.env_steps == 30  # its own newest, not the other run's 45
    resumed.train()
    names = sorted(p.name for p in r.out.glob("checkpoint-*.pt"))
    assert names == ["checkpoint-45.pt", "checkpoint-50.pt"]  # 1 of its own kept; 45 untouched
    assert checkpoint_run_id(r.out / "checkpoint-50.pt") == own
    assert checkpoint_run_id(foreign) == other.run_id  # untouched


def test_fields_added_later_keep_the_run_ids_and_configs_of_older_runs():
    from sarl_marl.trainers.config import LATER_FIELDS
    from sarl_marl.trainers.runner import config_diff, run_id

    # a ppo-lag run's config.json as written before LATER_FIELDS existed (commit 3af2b53)
    saved = json.loads((Path(__file__).parent / "golden" / "ppo-lag-config-3af2b53.json")
                       .read_text())  # fmt: skip
    assert run_id(saved) == "bb1a84a356127d69"  # its id then
    assert not LATER_FIELDS & set(saved)
    reloaded = TrainConfig.from_dict(saved).to_dict()  # what a resume runs with now
    assert run_id(reloaded) == run_id(saved) and config_diff(saved, reloaded, set()) == ""
    pid = {**reloaded, "lagrange_update": "pid"}
    assert run_id(pid) != run_id(saved)
    assert config_diff(saved, pid, set()) == "lagrange_update: 'gradient' vs 'pid'"
    # every field added since is one of LATER_FIELDS (the PID, cost-head and AUP fields)
    added = set(reloaded) - set(saved)
    assert added == LATER_FIELDS and {"aup_frames", "aup_aux_steps", "aup_ramp_steps"} <= added
    # a pre-AUP method's start fixes schedule_scale alone, as Run.create did at 3af2b53
    cfg = TrainConfig.from_dict(saved)
    then = {**saved, "schedule_scale": cfg.schedule_scale_value}
    now = cfg.fixed_at_start().to_dict()
    assert run_id(now) == run_id(then) and config_diff(then, now, set()) == ""
    # a set AUP field is another run
    frames = {**reloaded, "aup_frames": 5000}
    assert run_id(frames) != run_id(saved)
    assert config_diff(saved, frames, set()) == "aup_frames: 100000 vs 5000"


def test_a_copied_run_folder_resumes_where_it_lies(tmp_path):
    import shutil

    first = run(cfg(out=str(tmp_path / "a"), steps=20))
    shutil.copytree(first.out, tmp_path / "b")
    before = {p.name: p.read_bytes() for p in (tmp_path / "a").iterdir() if p.is_file()}
    resumed = Run.resume(str(tmp_path / "b"), {"steps": 30}, fake_factory, LEVELS)
    resumed.train()
    assert resumed.out == tmp_path / "b" and (tmp_path / "b" / "checkpoint-30.pt").is_file()
    after = {p.name: p.read_bytes() for p in (tmp_path / "a").iterdir() if p.is_file()}
    assert after == before  # the original run folder is untouched


def test_resume_on_another_kind_of_cpu_warns(tmp_path):
    import warnings

    r = run(cfg(out=str(tmp_path / "r")))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the CPU it started on: no warning
        Run.resume(str(r.out), {"steps": 40}, fake_factory, LEVELS)
    info_path = r.out / "run.json"
    info = json.loads(info_path.read_text())
    info_path.write_text(json.dumps({**info, "cpu": "Other CPU", "cpu_capability": "AVX512"}))
    with pytest.warns(UserWarning, match=r"started on Other CPU \(AVX512\) and resumes on "):
        Run.resume(str(r.out), {"steps": 50}, fake_factory, LEVELS)
