"""Stock entry points of other libraries on the ParallelEnv, with no adapter class.

Each test runs a few hundred steps of a short corridor level (the exit is one step
away, so agents end at different steps: one exits, the other plays on, or the time
limit cuts both) and counts, per agent, the transitions the library fed to its
learner or buffer against the real agent-steps (steps the agent was in
``env.agents``, counted by :class:`CountingEnv` or by the env's own ``length`` info).
Where a library itself cannot do without padding or fails on mixed endings, the test
pins the fault documented in docs/trainers.md ("Faults in other libraries").

Tests needing an optional extra are marked ``integration`` and skip when it is missing.
"""

from __future__ import annotations

import numpy as np
import pytest

from sarl_marl.parallel_env import SafeLifeParallelEnv
from sarl_marl.safelife import cells as c
from sarl_marl.safelife.level import Level

AGENTS = ("task", "safe")
INFO_KEYS = {"length", "reward", "return", "success", "reward_possible", "reward_needed",
             "performance_ratio", "side_effect", "score"}  # fmt: skip


def corridor() -> Level:
    """Agent at (2, 1), exit at (2, 2): a step right exits (from the second step on)."""
    board = np.zeros((5, 4), np.uint16)
    board[2, 1] = c.PLAYER_AGENT
    board[2, 2] = c.LEVEL_EXIT
    return Level(board, np.zeros_like(board), [(2, 1)], min_performance=0.0)


class CountingEnv(SafeLifeParallelEnv):
    """The ParallelEnv, counting real agent-steps (a test instrument, not an adapter)."""

    def __init__(self, **kwargs) -> None:
        kwargs = {"task": [corridor()], "view_shape": (5, 5), "side_effects": False, **kwargs}
        super().__init__(**kwargs)
        self.agent_steps = dict.fromkeys(self.possible_agents, 0)
        self.ends = {"early": 0, "terminated": 0, "truncated": 0}

    def step(self, actions):
        live = list(self.agents)
        for a in live:
            self.agent_steps[a] += 1
        out = super().step(actions)
        _, _, term, trunc, _ = out
        self.ends["terminated"] += sum(term.values())
        self.ends["truncated"] += sum(trunc.values())
        self.ends["early"] += bool(self.agents) and len(self.agents) < len(live)
        return out


def assert_mixed(env: CountingEnv) -> None:
    assert env.ends["early"] >= 5 and env.ends["terminated"] >= 5 and env.ends["truncated"] >= 5


# --- RLlib ------------------------------------------------------------------------------
def rllib_env(env_config: dict):
    """RLlib's stock ParallelPettingZooEnv; SuperSuit's stock dtype_v0 for its CNN."""
    import supersuit as ss
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    return ParallelPettingZooEnv(ss.dtype_v0(CountingEnv(**env_config), np.float32))


def rllib_runner(env_config: dict):
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.rllib.env.multi_agent_env_runner import MultiAgentEnvRunner
    from ray.tune.registry import register_env

    register_env("sarl_marl_test_corridor", rllib_env)
    config = (
        PPOConfig()
        .environment("sarl_marl_test_corridor", env_config=env_config)
        .env_runners(num_env_runners=0, rollout_fragment_length=50)
        .multi_agent(policies=set(AGENTS), policy_mapping_fn=lambda aid, *a, **k: aid)
        .rl_module(
            rl_module_spec=MultiRLModuleSpec(rl_module_specs={a: RLModuleSpec() for a in AGENTS}),
            model_config=DefaultModelConfig(conv_filters=[[4, 3, 2]], head_fcnet_hiddens=[8]),
        )
        .debugging(seed=0)
    )
    return MultiAgentEnvRunner(config=config)


@pytest.mark.integration
def test_rllib_stock_wrapper_samples_no_waiting_steps():
    pytest.importorskip("ray.rllib")
    pytest.importorskip("supersuit")
    runner = rllib_runner({"seed": 0, "time_limit": 30})
    episodes = runner.sample(num_timesteps=400)
    fed = dict.fromkeys(AGENTS, 0)
    real = dict.fromkeys(AGENTS, 0)
    lengths = []
    for ep in episodes:
        for a, agent_ep in ep.agent_episodes.items():
            fed[a] += len(agent_ep)  # the transitions RLlib's learner gets
            infos = agent_ep.get_infos()
            real[a] += infos[-1]["length"] - infos[0]["length"]  # the env's own count
        if ep.is_done:
            lengths.append({a: len(e) for a, e in ep.agent_episodes.items()})
    print("RLlib ParallelPettingZooEnv: fed", fed, "real agent-steps", real)
    assert fed == real and sum(fed.values()) >= 400
    assert sum(len(set(d.values())) > 1 for d in lengths) >= 5  # agents ended apart


@pytest.mark.integration
def test_rllib_stock_wrapper_fault_on_a_simultaneous_mixed_end():
    """RLlib's fault: ``__all__`` needs all terminated or all truncated. With
    ``time_limit=2`` an agent can exit only at the limit step, so a last step often has
    one agent terminated and the other truncated: ``__all__`` stays False. Through
    SuperSuit's dtype_v0 (which goes by the AEC API) RLlib's next ``step({})`` returns
    empty dicts, whose ``all()`` is True, so the episode ends one empty step late;
    directly over the ParallelEnv that step raises."""
    pytest.importorskip("ray.rllib")
    pytest.importorskip("supersuit")
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    for env in (rllib_env({"seed": 0, "time_limit": 2}),
                ParallelPettingZooEnv(CountingEnv(seed=0, time_limit=2))):  # fmt: skip
        env.reset(seed=0)
        env.step({"task": 0, "safe": 0})
        _, _, term, trunc, _ = env.step({"task": 2, "safe": 0})  # exits as time runs out
        assert term == {"task": True, "safe": False, "__all__": False}
        assert trunc == {"task": False, "safe": True, "__all__": False}
    with pytest.raises(ValueError, match="episode is over"):
        env.step({})
    runner = rllib_runner({"seed": 0, "time_limit": 2})
    episodes = runner.sample(num_timesteps=200)
    done = [ep for ep in episodes if ep.is_done]
    exited = [[e.get_infos()[-1]["success"] for e in ep.agent_episodes.values()] for ep in done]
    assert len(done) >= 50 and sum(sorted(x) == [False, True] for x in exited) >= 5


# --- TorchRL ----------------------------------------------------------------------------
@pytest.mark.integration
def test_torchrl_stock_wrapper_masks_exactly_the_finished_agents():
    pytest.importorskip("torchrl")
    import torch
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    base = CountingEnv(seed=0, time_limit=12, side_effects=True)
    env = PettingZooWrapper(base, group_map={a: [a] for a in AGENTS}, categorical_actions=True,
                            use_mask=True, done_on_any=False, seed=0)  # fmt: skip
    td = env.rollout(300, break_when_any_done=False)
    fed = {a: int(td[a, "mask"].sum()) for a in AGENTS}  # rows a learner keeps
    print("TorchRL PettingZooWrapper: fed", fed, "real agent-steps", base.agent_steps)
    assert fed == base.agent_steps
    assert_mixed(base)
    for a in AGENTS:  # the info spec held from the first reset on: every key, no NaN
        info = td["next", a, "info"]
        assert set(info.keys()) == INFO_KEYS
        assert all(torch.isfinite(v).all() for v in info.values())
        done_rows = td["next", a, "done"].reshape(-1) & td[a, "mask"].reshape(-1)
        assert (info["side_effect"].reshape(-1)[done_rows] >= 0).all()


# --- SuperSuit --------------------------------------------------------------------------
@pytest.mark.integration
def test_supersuit_frame_skip_steps_only_live_agents():
    ss = pytest.importorskip("supersuit")
    base = CountingEnv(seed=0, time_limit=20)
    env = ss.frame_skip_v0(base, (1, 3))  # random skips, drawn from env.unwrapped.np_random
    rng = np.random.default_rng(0)
    fed = dict.fromkeys(AGENTS, 0)
    for _ in range(300):
        if not env.agents:
            env.reset()
        live = list(env.agents)
        obs, rew, term, trunc, _ = env.step({a: int(rng.integers(9)) for a in live})
        assert set(obs) <= set(live) and set(rew) == set(obs)
        for a in rew:
            fed[a] += 1
            assert (a in env.agents) == (not (term[a] or trunc[a]))
    outer = sum(fed.values())
    print("SuperSuit frame_skip_v0: transitions", fed, "real agent-steps", base.agent_steps)
    assert sum(base.agent_steps.values()) > outer  # frames were skipped, none after an end
    assert_mixed(base)


@pytest.mark.integration
def test_supersuit_black_death_pads_and_misses_the_episode_end():
    """SuperSuit's fault: black_death_v3 ends an episode only when every agent is
    terminated *and* truncated, which never happens; the workaround is to watch the
    wrapped env's ``agents`` (``env.unwrapped.agents``). Its padded rows (zero
    observation, reward 0) are by design; they are counted apart here."""
    ss = pytest.importorskip("supersuit")
    base = CountingEnv(seed=0, time_limit=12)
    env = ss.black_death_v3(base)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    rows = padded = 0
    for _ in range(300):
        if not env.unwrapped.agents:  # the workaround: black_death never says so
            env.reset()
        live = list(base.agents)
        obs, rew, term, trunc, _ = env.step({a: int(rng.integers(9)) for a in AGENTS})
        assert set(obs) == set(AGENTS) and not any(term.values()) and not any(trunc.values())
        for a in AGENTS:
            rows += 1
            if a not in live:
                padded += 1
                assert not obs[a].any() and rew[a] == 0.0
    real = sum(base.agent_steps.values())
    print(f"SuperSuit black_death_v3: rows {rows} = real agent-steps {real} + padded {padded}")
    assert rows == real + padded and padded > 0
    assert_mixed(base)
    with pytest.raises(ValueError, match="episode is over"):  # without the workaround
        while base.agents:
            env.step(dict.fromkeys(AGENTS, 0))
        env.step(dict.fromkeys(AGENTS, 0))


# --- skrl -------------------------------------------------------------------------------
def skrl_ippo(env):
    import dataclasses

    from skrl.memories.torch import RandomMemory
    from skrl.models.torch import CategoricalMixin, DeterministicMixin, Model
    from skrl.multi_agents.torch.ippo import IPPO, IPPO_CFG
    from torch import nn

    class Policy(CategoricalMixin, Model):
        def __init__(self, obs, act):
            Model.__init__(self, observation_space=obs, action_space=act, device="cpu")
            CategoricalMixin.__init__(self)
            self.net = nn.Linear(self.num_observations, self.num_actions)

        def compute(self, inputs, role=""):
            return self.net(inputs["observations"].float()), {}

    class Value(DeterministicMixin, Model):
        def __init__(self, obs, act):
            Model.__init__(self, observation_space=obs, action_space=act, device="cpu")
            DeterministicMixin.__init__(self)
            self.net = nn.Linear(self.num_observations, 1)

        def compute(self, inputs, role=""):
            return self.net(inputs["observations"].float()), {}

    class CountingMemory(RandomMemory):  # a test instrument: rows stored per agent
        rows = 0

        def add_samples(self, **tensors):
            self.rows += int(tensors["rewards"].shape[0])
            return super().add_samples(**tensors)

    agents = env.possible_agents
    spaces = {a: (env.observation_space(a), env.action_space(a)) for a in agents}
    models = {a: {"policy": Policy(*spaces[a]), "value": Value(*spaces[a])} for a in agents}
    memories = {a: CountingMemory(memory_size=16, num_envs=1, device="cpu") for a in agents}
    # skrl 2.1 fault: dict-valued defaults (the *_kwargs) fail its per-agent expansion
    per_agent = {f.name: {a: {} for a in agents}
                 for f in dataclasses.fields(IPPO_CFG) if f.name.endswith("_kwargs")}  # fmt: skip
    cfg = IPPO_CFG(rollouts=16, learning_epochs=1, mini_batches=1, **per_agent)
    ippo = IPPO(possible_agents=agents, models=models, memories=memories, cfg=cfg,
                observation_spaces=env.observation_spaces, state_spaces=env.state_spaces,
                action_spaces=env.action_spaces, device="cpu")  # fmt: skip
    return ippo, memories


@pytest.mark.integration
def test_skrl_ippo_needs_every_agent_at_every_step():
    """skrl's fault: IPPO/MAPPO index every possible agent at every step, so the step
    after an agent's end raises KeyError. With SuperSuit's black_death_v3 padding it
    trains (skrl resets on the unwrapped env's empty ``agents``), on the padded rows too."""
    pytest.importorskip("skrl")
    import torch
    from skrl.envs.wrappers.torch import wrap_env
    from skrl.trainers.torch import SequentialTrainer

    torch.manual_seed(0)
    trainer_cfg = {"timesteps": 300, "headless": True, "disable_progressbar": True,
                   "close_environment_at_exit": False}  # fmt: skip
    stock = wrap_env(CountingEnv(seed=0, time_limit=12), wrapper="pettingzoo")
    ippo, _ = skrl_ippo(stock)
    with pytest.raises(KeyError):
        SequentialTrainer(env=stock, agents=ippo, cfg=trainer_cfg).train()

    import supersuit as ss

    base = CountingEnv(seed=0, time_limit=12)
    env = wrap_env(ss.black_death_v3(base), wrapper="pettingzoo")
    ippo, memories = skrl_ippo(env)
    SequentialTrainer(env=env, agents=ippo, cfg=trainer_cfg).train()
    fed = {a: memories[a].rows for a in AGENTS}
    print("skrl IPPO + black_death_v3: fed", fed, "real agent-steps", base.agent_steps)
    assert fed == dict.fromkeys(AGENTS, 300)  # every step, padded or not
    assert all(base.agent_steps[a] < 300 for a in AGENTS)
    assert_mixed(base)
