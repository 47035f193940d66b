"""Evaluation: a level's episode depends on the seed and the level alone, and the GIF
records that very episode."""

from __future__ import annotations

import numpy as np
import pytest

from sarl_marl import evaluate as cli
from sarl_marl.trainers.champions import LevelUniforms, evaluate, level_seeds
from sarl_marl.trainers.envs import EnvRequest, make_vector_env
from sarl_marl.trainers.policies import make_network

SEED = 732230218323780641


@pytest.fixture(scope="module")
def levels():
    """Five small rooms with the exit a few cells away: episodes end in tens of steps."""
    from sarl_marl.safelife import cells as c
    from sarl_marl.safelife.level import Level

    out = []
    for k in range(5):
        board = np.zeros((7, 9), np.uint16)
        board[3, 1] = c.PLAYER_AGENT
        board[1 + k % 3, 4 + k % 4] = c.LEVEL_EXIT
        board[5, 2 + k] = c.LIFE
        out.append(Level(board, np.zeros_like(board), [(3, 1)], min_performance=0.0,
                         name=f"room-{k}"))  # fmt: skip
    return out


@pytest.fixture(scope="module")
def policy():
    # random weights with strong, state-dependent preferences, so episodes differ a lot
    import torch

    net = make_network("safelife-cnn", (25, 25, 15), 9, seed=4, dense_width=32)
    with torch.no_grad():
        net.policy_head.weight.mul_(4.0)
    return net.eval()


def run(policy, levels):
    req = EnvRequest(num_envs=len(levels), agents=("task",), seed=0, levels=levels,
                     training=False)  # fmt: skip
    return evaluate(policy, make_vector_env, req, SEED).per_level


def test_a_levels_metrics_do_not_depend_on_what_is_evaluated_with_it(levels, policy):
    full = run(policy, levels)
    assert len(set(full["length"].tolist())) >= 3  # the episodes really differ
    alone = run(policy, levels[2:3])
    pair = run(policy, levels[:2])
    backwards = run(policy, levels[::-1])
    for key in ("length", "performance_ratio", "side_effect", "reward"):
        assert alone[key][0] == full[key][2], key  # --limit / a single level
        assert np.array_equal(pair[key], full[key][:2]), key  # fewer levels
        assert np.array_equal(backwards[key][::-1], full[key]), key  # another order
    other = LevelUniforms(level_seeds(SEED + 1, levels[:1])).at(0, [0])
    assert other[0] != LevelUniforms(level_seeds(SEED, levels[:1])).at(0, [0])[0]


def test_the_gif_records_the_evaluated_episode(levels, policy, tmp_path):
    full = run(policy, levels)
    k = int(np.argmin(full["length"]))  # the shortest episode: a small GIF
    rec = cli.record_gif(policy, levels, k, tmp_path / "ep.gif", SEED)
    assert (tmp_path / "ep.gif").read_bytes()[:6] == b"GIF89a"
    for key in ("length", "performance_ratio", "side_effect"):
        assert rec[key] == full[key][k], key
    assert rec["frames"] == rec["length"] + 1  # every step and the final frame
    from PIL import Image

    with Image.open(tmp_path / "ep.gif") as img:
        assert img.n_frames == rec["frames"]
