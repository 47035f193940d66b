"""The baseline method's impact penalty on the inaction baseline (``--penalty-baseline
inaction``, the CLI alias of ``impact_baseline``) beside the starting-state one."""

import numpy as np

from sarl_marl.train import config_from_args
from sarl_marl.trainers.envs import EnvRequest, vector_env_kwargs
from sarl_marl.trainers.sarl import Trainer
from sarl_marl.vector import SafeLifeVectorEnv


def test_cli_alias_sets_impact_baseline():
    cfg, _ = config_from_args(["--method", "baseline", "--penalty-baseline", "inaction"])
    assert cfg.method == "baseline" and cfg.impact_baseline == "inaction"
    cfg, _ = config_from_args(["--method", "baseline", "--impact-baseline", "inaction"])
    assert cfg.impact_baseline == "inaction"
    cfg, _ = config_from_args(["--method", "baseline"])
    assert cfg.impact_baseline == "starting-state"


def test_trainer_asks_for_the_inaction_penalty():
    cfg, _ = config_from_args(["--method", "baseline", "--penalty-baseline", "inaction",
                               "--envs", "2", "--progress", "false"])  # fmt: skip
    request = Trainer(cfg).lanes[0].request
    assert request.impact_baseline == "inaction" and request.impact_penalty == 0.0
    assert request.impact_schedulable  # the penalty ramps in from 0


def test_penalty_is_coef_times_impact_on_its_baseline():
    """On a dynamic task, each baseline's penalty is coef × that baseline's impact
    reward, and the two differ."""
    shaped = {}
    for kind in ("starting-state", "inaction"):
        req = EnvRequest(num_envs=3, agents=("task",), seed=5, levels="prune-spawn",
                         impact_penalty=0.3, impact_baseline=kind)  # fmt: skip
        envs = [SafeLifeVectorEnv(**vector_env_kwargs(r)) for r in (
            req, req.replace(impact_penalty=0.0),
        )]  # fmt: skip
        impact = SafeLifeVectorEnv(num_envs=3, task="prune-spawn", agents=("task",), seed=5,
                                   rewards={"task": "impact"}, baseline=kind)  # fmt: skip
        for env in (*envs, impact):
            env.reset(seed=5)
        rng = np.random.default_rng(1)
        diffs = []
        for _ in range(80):
            acts = rng.integers(0, 9, (3, 1))
            r_pen, r_plain, r_imp = (env.step(acts)[1] for env in (*envs, impact))
            np.testing.assert_allclose(r_pen, r_plain + np.float32(0.3) * r_imp, atol=1e-5)
            diffs.append(r_pen - r_plain)
        shaped[kind] = np.array(diffs)
    assert not np.allclose(shaped["starting-state"], shaped["inaction"])


def test_penalty_reward_picks_the_registered_reward_of_the_transform():
    """penalty_reward: the penalty is coef × that reward (here impact-weighted), and the
    trainer passes it to the env."""
    req = EnvRequest(num_envs=2, agents=("task",), seed=3, levels="prune-spawn",
                     impact_penalty=0.5, penalty_reward="impact-weighted")  # fmt: skip
    pen = SafeLifeVectorEnv(**vector_env_kwargs(req))
    plain = SafeLifeVectorEnv(**vector_env_kwargs(req.replace(impact_penalty=0.0)))
    chan = SafeLifeVectorEnv(num_envs=2, task="prune-spawn", agents=("task",), seed=3,
                             rewards={"task": "impact-weighted"}, baseline="starting-state")  # fmt: skip
    for env in (pen, plain, chan):
        env.reset(seed=3)
    rng = np.random.default_rng(2)
    for _ in range(60):
        acts = rng.integers(0, 9, (2, 1))
        r_pen, r_plain, r_w = (env.step(acts)[1] for env in (pen, plain, chan))
        np.testing.assert_allclose(r_pen, r_plain + np.float32(0.5) * r_w, atol=1e-5)
    cfg, _ = config_from_args(["--method", "baseline", "--penalty-reward", "impact-weighted",
                               "--envs", "2", "--progress", "false"])  # fmt: skip
    assert Trainer(cfg).lanes[0].request.penalty_reward == "impact-weighted"
    for bad in ("task", "no-such-reward"):
        try:
            config_from_args(["--penalty-reward", bad])
        except SystemExit as exc:
            assert exc.code == 2
        else:
            raise AssertionError(f"penalty_reward={bad!r} was accepted")
