"""Env state as plain data: resume equals an uninterrupted run; shaping schedules; dealing."""

import numpy as np
import pytest

from sarl_marl.parallel_env import parallel_env
from sarl_marl.trainers.checkpoint import load_checkpoint, save_checkpoint
from sarl_marl.vector import SafeLifeVectorEnv


def _run(env, rng, steps):
    out = []
    for _ in range(steps):
        obs, rew, term, trunc, info = env.step(rng.integers(0, 9, (env.num_envs, env.num_agents)))
        out.append((obs, rew, term, trunc, info["active"]))
    return out


@pytest.mark.parametrize("task", ["prune-still", "v1.0"])
def test_state_dict_round_trip_through_a_checkpoint_resumes_exactly(task, tmp_path, levels_dir):
    spec = str(levels_dir / "prune-spawn.npz") if task == "v1.0" else task
    kw = dict(task=spec, seed=3, impact_penalty=0.1, time_limit=25, side_effects=True)
    a = SafeLifeVectorEnv(3, **kw)
    rng = np.random.default_rng(0)
    _run(a, rng, 40)  # past a reset of every env
    save_checkpoint(tmp_path / "env.pt", {"env": a.state_dict()})
    b = SafeLifeVectorEnv(3, **kw)
    b.load_state_dict(load_checkpoint(tmp_path / "env.pt")["env"])
    rng_b = np.random.default_rng(1)
    rng_a = np.random.default_rng(1)
    for x, y in zip(_run(a, rng_a, 60), _run(b, rng_b, 60), strict=True):
        for u, v in zip(x, y, strict=True):
            assert np.array_equal(u, v)


def test_load_state_dict_rejects_other_envs_and_garbage():
    a = SafeLifeVectorEnv(2, seed=0, side_effects=False)
    b = SafeLifeVectorEnv(3, seed=0, side_effects=False)
    with pytest.raises(ValueError, match="env state"):
        b.load_state_dict(a.state_dict())
    with pytest.raises(ValueError, match="env state"):
        a.load_state_dict({"game": {}})


def test_set_shaping_schedules_the_impact_coefficient():
    kw = dict(task="prune-still", seed=1, side_effects=False, rewards={"safe": "impact"})
    off = SafeLifeVectorEnv(2, **kw)
    with pytest.raises(ValueError, match="impact_penalty"):
        off.set_shaping(impact_penalty=0.3)
    with pytest.raises(ValueError, match="unknown shaping"):
        off.set_shaping(impact_coef=0.3)
    ramp = SafeLifeVectorEnv(2, impact_penalty=0.0, impact_schedulable=True, **kw)
    ramp.set_shaping(impact_penalty=0.5)  # SafeLife's 0 -> penalty schedule
    assert ramp._core.shaping.impact_penalty == 0.5
    on = SafeLifeVectorEnv(2, impact_penalty=1.0, **kw)
    same = SafeLifeVectorEnv(2, impact_penalty=1.0, **kw)
    raw = SafeLifeVectorEnv(2, impact_penalty=1.0, **kw)
    on.set_shaping(impact_penalty=2.0)
    raw.set_shaping(impact_penalty=0.0)
    rng = np.random.default_rng(2)
    penalised = 0
    for _ in range(60):
        act = rng.integers(0, 9, (2, 2))
        _, r_on, *_ = on.step(act)
        _, r_same, *_ = same.step(act)
        _, r_raw, *_ = raw.step(act)
        # the task agent's penalty doubles: on = raw - 2 (raw - same); safe is untouched
        np.testing.assert_allclose(
            r_on[:, 0], r_raw[:, 0] - 2 * (r_raw[:, 0] - r_same[:, 0]), atol=1e-5
        )
        assert np.array_equal(r_on[:, 1], r_same[:, 1])
        penalised += int((r_raw[:, 0] != r_same[:, 0]).sum())
    assert penalised > 0


def test_fixed_levels_are_dealt_across_envs(levels_dir):
    from sarl_marl.safelife.level import load_levels

    levels = load_levels(levels_dir / "append-still.npz")[:6]
    env = SafeLifeVectorEnv(3, task=levels, seed=0, side_effects=False)
    names = [env.game_state.levels[n * 2].name for n in range(3)]
    assert names == [levels[n].name for n in range(3)]
    single = parallel_env(task=levels, seed=0, side_effects=False)
    single.reset(seed=0)
    assert single.game_state.levels[0].name == levels[0].name
