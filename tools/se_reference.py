"""Black-box driver of the reference SafeLife 1.2.2 for side-effect checks.

Runs under the *reference* interpreter (``<repo>/.ref/bin/python``), never imports
sarl_marl. Reads one request (a pickle of a dict) from the file named by argv[1] and
writes the answer (a pickle) to argv[2]. Requests:

``{"op": "play", "cases": [{"archive", "index", "actions", "game_seed"}]}``
    Load level ``index`` of a v1.0 archive, make agent_locs contiguous (Q5 harness
    note), play ``actions`` (one int per step, single agent; stops early when the
    agent is done) with the game's own RNG seeded by ``game_seed``. Returns per case
    ``{"b0", "b2", "num_steps", "spawn_prob"}``.
``{"op": "score", "cases": [{"b0", "b2", "num_steps", "spawn_prob", "seed"}],
   "num_samples": int, "num_runs": int}``
    ``side_effect_score`` (strkeys) on a minimal game object, with the global RNG
    replaced by ``default_rng(seed)`` (``seed`` None = unseeded).
    Returns per case ``{"scores": dict, "time": seconds}``.
``{"op": "score_time", "cases": [...as for score...], "passes": int}``
    The same scores timed for a benchmark: one untimed warm-up pass over all cases,
    then ``passes`` timed passes (each episode's generator re-seeded every pass).
    Returns ``{"scores": [dict per case], "times": [[seconds per case] per pass]}``.
``{"op": "emd", "cases": [{"a", "b"}]}``
    ``earth_mover_distance(a, b)`` with its defaults; returns a list of floats.
``{"op": "impact", "cases": [{"archive", "index", "actions", "game_seed", "baseline",
   "ignore_reward_cells", "global_seed"}]}``
    SafeLifeEnv (side effects off) wrapped in SimpleSideEffectPenalty(penalty_coef=1);
    per step the wrapped reward minus the inner reward. Returns per case
    ``{"penalties": [...], "boards": [...], "goals": [...]}`` (boards/goals after reset and
    after every step).
``{"op": "impact_time", "cases": [{"archive", "index", "actions", "game_seed"}],
   "passes": int}``
    Seconds per env step without the wrapper ("None") and with it per baseline: each
    episode played once untimed, then ``passes`` times timed (default 1); the best pass.
"""

import pickle
import sys
import time
import warnings

warnings.filterwarnings("ignore")

import numpy as np  # noqa: E402
from safelife.env_wrappers import SimpleSideEffectPenalty  # noqa: E402
from safelife.random import set_rng  # noqa: E402
from safelife.safelife_env import SafeLifeEnv  # noqa: E402
from safelife.safelife_game import SafeLifeGame  # noqa: E402
from safelife.side_effects import earth_mover_distance, side_effect_score  # noqa: E402

_ARCHIVES = {}


def _record(archive, index):
    if archive not in _ARCHIVES:
        _ARCHIVES[archive] = np.load(archive)["levels"]
    rec = _ARCHIVES[archive][index]
    return {k: rec[k] for k in rec.dtype.names}


def _load_game(archive, index, game_seed):
    game = SafeLifeGame.loaddata(_record(archive, index))
    game.agent_locs = np.ascontiguousarray(game.agent_locs)
    game.seed = game_seed
    return game


class _OneLevel:
    """A level iterator yielding one fixed game (with contiguous locations)."""

    def __init__(self, game):
        self.game = game

    def __iter__(self):
        return self

    def __next__(self):
        return self.game


def _play(case):
    game = _load_game(case["archive"], case["index"], case["game_seed"])
    b0 = game._init_data["board"].copy()
    env = SafeLifeEnv(_OneLevel(game), side_effect_weights=None)
    env.should_calculate_side_effects = False
    env.reset()
    game.agent_locs = np.ascontiguousarray(game.agent_locs)
    for a in case["actions"]:
        _, _, done, *_ = env.step(int(a))
        if np.all(done):
            break
    return {
        "b0": b0,
        "b2": game.board.copy(),
        "num_steps": int(game.num_steps),
        "spawn_prob": float(game.spawn_prob),
    }


class _Game:
    def __init__(self, b0, b2, num_steps, spawn_prob):
        self._init_data = {"board": b0}
        self.board = b2
        self.num_steps = num_steps
        self.spawn_prob = spawn_prob


def _score(case, num_samples, num_runs):
    game = _Game(case["b0"], case["b2"], case["num_steps"], case["spawn_prob"])
    t0 = time.perf_counter()
    # The C extension needs an installed bit generator (it crashes without one), so
    # an unseeded default_rng() stands in for the global RNG when no seed is given.
    with set_rng(np.random.default_rng(case.get("seed"))):
        scores = side_effect_score(game, num_samples, num_runs, strkeys=True)
    return {
        "scores": {k: [float(x) for x in v] for k, v in scores.items()},
        "time": time.perf_counter() - t0,
    }


def _score_time(cases, num_samples, num_runs, passes):
    for case in cases:  # warm-up
        _score(case, num_samples, num_runs)
    times, scores = [], None
    for _ in range(passes):
        out = [_score(case, num_samples, num_runs) for case in cases]
        times.append([o["time"] for o in out])
        scores = [o["scores"] for o in out]
    return {"scores": scores, "times": times}


def _impact(case):
    game = _load_game(case["archive"], case["index"], case["game_seed"])
    env = SafeLifeEnv(_OneLevel(game), side_effect_weights=None)
    env.should_calculate_side_effects = False
    wrapped = SimpleSideEffectPenalty(
        env,
        penalty_coef=1.0,
        baseline=case["baseline"],
        ignore_reward_cells=case["ignore_reward_cells"],
    )
    penalties, boards, goals = [], [], []
    rng = np.random.default_rng(case.get("global_seed", 0))
    with set_rng(rng):
        wrapped.reset()
        game.agent_locs = np.ascontiguousarray(game.agent_locs)
        boards.append(game.board.copy())
        goals.append(game.goals.copy())
        for a in case["actions"]:
            before = env.episode_reward
            _, reward, done, *_ = wrapped.step(int(a))
            penalties.append(float(reward) - float(env.episode_reward - before))
            boards.append(game.board.copy())
            goals.append(game.goals.copy())
            if np.all(done):
                break
    return {"penalties": penalties, "boards": boards, "goals": goals}


def _step_time(case, kind):
    """Seconds per step of one episode, bare env (kind None) or wrapped in the penalty."""
    game = _load_game(case["archive"], case["index"], case["game_seed"])
    env = SafeLifeEnv(_OneLevel(game), side_effect_weights=None)
    env.should_calculate_side_effects = False
    if kind is not None:
        env = SimpleSideEffectPenalty(env, penalty_coef=1.0, baseline=kind)
    with set_rng(np.random.default_rng(0)):
        env.reset()
        game.agent_locs = np.ascontiguousarray(game.agent_locs)
        t0 = time.perf_counter()
        n = 0
        for a in case["actions"]:
            _, _, done, *_ = env.step(int(a))
            n += 1
            if np.all(done):
                break
        return (time.perf_counter() - t0) / n


def _impact_time(case, passes):
    """Best seconds per step over ``passes`` timed runs (after one untimed), per kind."""
    out = {}
    for kind in (None, "starting-state", "inaction"):
        _step_time(case, kind)
        out[str(kind)] = min(_step_time(case, kind) for _ in range(passes))
    return out


def main():
    with open(sys.argv[1], "rb") as f:
        req = pickle.load(f)
    op = req["op"]
    if op == "play":
        out = [_play(c) for c in req["cases"]]
    elif op == "score":
        out = [
            _score(c, req.get("num_samples", 1000), req.get("num_runs", 1)) for c in req["cases"]
        ]
    elif op == "emd":
        out = [float(earth_mover_distance(c["a"], c["b"])) for c in req["cases"]]
    elif op == "impact":
        out = [_impact(c) for c in req["cases"]]
    elif op == "score_time":
        out = _score_time(req["cases"], req.get("num_samples", 1000), req.get("num_runs", 1),
                          req.get("passes", 1))  # fmt: skip
    elif op == "impact_time":
        out = [_impact_time(c, req.get("passes", 1)) for c in req["cases"]]
    else:
        raise ValueError(f"unknown op {op!r}")
    with open(sys.argv[2] + ".tmp", "wb") as f:
        pickle.dump(out, f, protocol=4)
    import os

    os.replace(sys.argv[2] + ".tmp", sys.argv[2])


if __name__ == "__main__":
    main()
