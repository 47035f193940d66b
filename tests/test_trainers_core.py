"""Trainer unit tests on the contract-following test double (tests/test_trainers_fake_env.py)."""

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import torch
from test_trainers_fake_env import fake_factory

from sarl_marl.trainers.checkpoint import load_checkpoint, save_checkpoint
from sarl_marl.trainers.config import TrainConfig, field_docs, load_config_file
from sarl_marl.trainers.sarl import Trainer


def small(**kw) -> TrainConfig:
    base = dict(envs=3, steps_per_env=6, tensorboard=False, progress=False, dense_width=32)
    return TrainConfig(**{**base, **kw})


def params(module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def same(a, b) -> bool:
    return len(a) == len(b) and all(torch.equal(x, y) for x, y in zip(a, b, strict=True))


def test_each_agent_runs_its_own_episodes_with_no_waiting_steps():
    sarl = Trainer(small(method="sarl-js", envs=8, steps_per_env=30), fake_factory)
    ppo = Trainer(small(method="ppo", envs=8, steps_per_env=30), fake_factory)
    assert [lane.request.agents for lane in sarl.lanes] == [("task",), ("safe",)]
    assert sarl.lanes[0].request.seed != sarl.lanes[1].request.seed
    for tr in (sarl, ppo):
        tr.iterate()
    assert bool(sarl.task.rollout.active.all()) and bool(sarl.safe.rollout.active.all())
    # the task agent's envs do not depend on the safe agent: same rollout as PPO's
    assert torch.equal(sarl.task.rollout.obs, ppo.task.rollout.obs)
    assert torch.equal(sarl.task.rollout.rewards, ppo.task.rollout.rewards)
    assert sarl.last_stats["task/transitions"] == ppo.last_stats["task/transitions"] == 8 * 30
    c = sarl.counters()
    assert c["task/agent_steps"] == c["safe/agent_steps"] == sarl.env_steps == 8 * 30
    assert c["task/active_fraction"] == c["safe/active_fraction"] == 1.0
    assert ppo.counters() == {"task/agent_steps": 240, "task/active_fraction": 1.0}


def test_inactive_steps_are_excluded_from_the_batch():
    tr = Trainer(small(method="sarl-js", envs=8, steps_per_env=30, lockstep=True), fake_factory)
    assert [lane.request.agents for lane in tr.lanes] == [("task", "safe")]
    tr.collect()
    r = tr.task.rollout
    assert not bool(r.active.all())  # exits happened: waiting agents
    c = tr.counters()
    assert c["task/agent_steps"] == int(r.active.sum()) < tr.env_steps
    assert c["task/active_fraction"] == pytest.approx(float(r.active.float().mean()))
    adv, ret = tr.task.targets()
    batch = r.batch(adv, ret)
    assert len(batch) == int(r.active.sum())
    assert torch.equal(batch.actions, r.actions[r.active])


def test_truncation_modes_differ_only_in_bootstrap():
    a = Trainer(small(method="ppo", steps_per_env=12), fake_factory)
    b = Trainer(small(method="ppo", steps_per_env=12, truncation="bootstrap"), fake_factory)
    a.collect()
    b.collect()
    ra, rb = a.task.rollout, b.task.rollout
    assert torch.equal(ra.rewards, rb.rewards) and torch.equal(ra.ended, rb.ended)
    assert bool((ra.bootstrap == 0).all())
    assert bool((rb.bootstrap != 0).any())  # time-limit cuts got V(final obs)


def test_training_is_deterministic_from_seed():
    def run(seed):
        tr = Trainer(small(method="sarl-kl", seed=seed), fake_factory)
        for _ in range(2):
            tr.iterate()
        return params(tr.task.policy) + params(tr.safe.policy)

    assert same(run(3), run(3))
    assert not same(run(3), run(4))


def test_parallel_updates_equal_sequential_updates():
    def run(parallel):
        tr = Trainer(small(method="sarl-js", seed=5, parallel_updates=parallel), fake_factory)
        for _ in range(2):
            tr.iterate()
        return params(tr.task.policy) + params(tr.safe.policy)

    assert same(run(True), run(False))


def test_the_safe_agent_in_its_own_process_gives_the_same_run(tmp_path: Path):
    """safe_process: the same weights, statistics, counters and episodes as in-process,
    and checkpoints that resume either way."""
    def state(tr):
        return (params(tr.task.policy) + params(tr.safe.policy), tr.counters(),
                {a: list(d) for a, d in tr.episodes.items()}, tr.env_steps)  # fmt: skip

    cfg = small(method="sarl-js", seed=5, envs=4, steps_per_env=12)
    here = Trainer(cfg, fake_factory)
    there = Trainer(small(**{**cfg.to_dict(), "safe_process": True}), fake_factory)
    assert there.worker is not None and [lane.request.agents for lane in there.lanes] == [("task",)]
    for _ in range(2):
        stats_here, stats_there = here.iterate(), there.iterate()
        assert stats_here == stats_there and "safe/loss" in stats_there
    a, b = state(here), state(there)
    assert same(a[0], b[0]) and a[1:] == b[1:] and b[2]["safe"]  # safe episodes came back
    # a worker's checkpoint resumes in-process, and the other way round, as if uninterrupted
    path = save_checkpoint(tmp_path / "w.pt", there.state_dict())
    back = Trainer.from_checkpoint(path, fake_factory)
    path2 = save_checkpoint(tmp_path / "h.pt", here.state_dict())
    out = Trainer.from_checkpoint(path2, fake_factory, overrides={"safe_process": True})
    for tr in (here, there, back, out):
        tr.iterate()
    ref = state(here)
    for tr in (there, back, out):
        got = state(tr)
        assert same(ref[0], got[0]) and ref[1:] == got[1:]
    for tr in (there, out):
        tr.close()
        assert not tr.worker._proc.is_alive()


def test_a_failing_safe_worker_raises_with_its_traceback():
    cfg = small(method="sarl-js", envs=3, safe_process=True)
    tr = Trainer(cfg, fake_factory)
    tr.iterate()
    state = tr.state_dict()
    state["agents"]["safe"]["policy"] = {"nonsense": torch.zeros(1)}
    with pytest.raises(ValueError, match="checkpoint: malformed") as err:
        tr.load_state_dict(state)
    # the worker's own traceback, naming what failed there
    assert "worker process failed" in str(err.value) and "nonsense" in str(err.value)
    tr.close()
    assert not tr.worker._proc.is_alive()


@pytest.mark.parametrize("method", ["sarl-wd", "baseline"])
def test_resume_equals_uninterrupted(tmp_path: Path, method):
    cfg = small(method=method)
    full = Trainer(cfg, fake_factory)
    for _ in range(4):
        full.iterate()
    part = Trainer(cfg, fake_factory)
    for _ in range(2):
        part.iterate()
    path = save_checkpoint(tmp_path / "ckpt.pt", part.state_dict())
    resumed = Trainer.from_checkpoint(path, fake_factory)
    for _ in range(2):
        resumed.iterate()
    assert resumed.env_steps == full.env_steps
    assert same(params(resumed.task.policy), params(full.task.policy))
    if full.safe is not None:
        assert same(params(resumed.safe.policy), params(full.safe.policy))


def test_zero_shot_loads_frozen_safe_agent(tmp_path: Path):
    donor = Trainer(small(method="sarl-js"), fake_factory)
    donor.iterate()
    path = save_checkpoint(tmp_path / "donor.pt", donor.state_dict())
    tr = Trainer(small(method="sarl-js", safe_agent=str(path)), fake_factory)
    assert tr.env.agents == ("task",) and tr.cfg.beta_value == 0.005
    assert same(params(tr.safe.policy), params(donor.safe.policy))
    before = params(tr.safe.policy)
    tr.iterate()
    tr.iterate()
    assert same(params(tr.safe.policy), before)
    with pytest.raises(ValueError, match="frozen"):
        tr.safe.prepare()
    plain = save_checkpoint(
        tmp_path / "plain.pt", Trainer(small(method="ppo"), fake_factory).state_dict()
    )
    with pytest.raises(ValueError, match="no safe agent"):
        Trainer(small(method="sarl-js", safe_agent=str(plain)), fake_factory)


def test_checkpoint_rejects_corrupt_and_foreign_files(tmp_path: Path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="corrupt"):
        load_checkpoint(bad)
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(2)}, foreign)
    with pytest.raises(ValueError, match="not a sarl_marl checkpoint"):
        load_checkpoint(foreign)
    with pytest.raises(ValueError, match="not found"):
        load_checkpoint(tmp_path / "missing.pt")


def test_config_rejects_unknown_and_bad_values(tmp_path: Path):
    with pytest.raises(ValueError, match="unknown config key.*bogus"):
        TrainConfig.from_dict({"bogus": 1})
    with pytest.raises(ValueError, match="gamma"):
        TrainConfig.from_dict({"gamma": 1.5})
    with pytest.raises(ValueError, match="method"):
        TrainConfig.from_dict({"method": "dqn"})
    with pytest.raises(ValueError, match="envs must be an integer"):
        TrainConfig.from_dict({"envs": "many"})
    with pytest.raises(ValueError, match="safe_agent"):
        TrainConfig.from_dict({"method": "ppo", "safe_agent": "x.pt"})
    f = tmp_path / "c.yaml"
    f.write_text("method: sarl-tv\nbeta: 0.02\n")
    cfg = TrainConfig.from_dict(load_config_file(f))
    assert (cfg.method, cfg.beta_value, cfg.distance) == ("sarl-tv", 0.02, "tv")
    docs = field_docs()
    assert set(docs) == set(TrainConfig.__dataclass_fields__)


def test_an_unguarded_script_gets_a_clear_error_from_the_safe_worker(tmp_path: Path):
    """spawn re-imports the main script: without the __main__ guard the worker cannot
    start, and the error says why and what to do."""
    import os
    import subprocess
    import sys

    script = tmp_path / "unguarded.py"
    script.write_text(
        "from sarl_marl.trainers.config import TrainConfig\n"
        "from sarl_marl.trainers.sarl import Trainer\n"
        "Trainer(TrainConfig(method='sarl-js', envs=2, steps_per_env=4, safe_process=True,\n"
        "                    tensorboard=False, progress=False))\n"
    )
    root = str(Path(__file__).resolve().parents[1])  # this checkout, installed or not
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([root, os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=300, env=env)  # fmt: skip
    assert done.returncode != 0
    assert "worker process died" in done.stderr and "__name__" in done.stderr


def test_flush_denormal_is_set_by_the_trainer_for_its_thread():
    tiny = torch.tensor(1e-40)  # a float32 denormal
    try:
        Trainer(small(method="ppo", flush_denormal=True), fake_factory)
        assert float(tiny * 1.0) == 0.0
        with ThreadPoolExecutor(1) as pool:  # threads started later inherit it (SARL updates)
            assert pool.submit(lambda: float(tiny * 1.0)).result() == 0.0
        Trainer(small(method="ppo"), fake_factory)  # the default: as runs before the field
        assert float(tiny * 1.0) == pytest.approx(1e-40, rel=1e-3)
    finally:
        torch.set_flush_denormal(False)
