"""Typed training configuration: the single source of every training setting.

Each field of :class:`TrainConfig` carries its documentation as an attribute
docstring (the string literal right below it); :func:`field_docs` reads them so the
CLI (`python -m sarl_marl.train`) shows the same text. Configs load from mappings
(YAML/JSON files) with unknown keys rejected by name, and :meth:`TrainConfig.validate`
raises ``ValueError`` naming the bad field.

Defaults are the paper's hyperparameters on SafeLife's PPO (docs/trainers.md lists each
default and its source); the run length and evaluation size default to a
short job that finishes in minutes on 2 CPU cores.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import json
import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

METHODS = ("ppo", "baseline", "ppo-lag", "aup", "aup-proj", "sarl-js", "sarl-wd", "sarl-kl",
           "sarl-tv")  # fmt: skip
#: Attainable Utility Preservation: the VAE-latent and the random-projection auxiliary reward
AUP_METHODS = ("aup", "aup-proj")
#: the default λ of the penalty methods (the baseline: SARL paper; AUP: its paper's final λ)
DEFAULT_PENALTY = {"baseline": 0.3, "aup": 0.1, "aup-proj": 0.1}
#: SafeLife's training levels where they differ from the task's own config
#: (safelife-levels-training.md §4.2: append-still trains on append-still-easy)
SAFELIFE_TRAINING_LEVELS = {"append-still": "append-still-easy"}
#: SafeLife's schedules, in env steps of its 6M-step protocol (§4.1, §4.4);
#: ``schedule_scale`` multiplies the knots
SAFELIFE_STEPS = 6_000_000
PENALTY_RAMP = (1_000_000, 2_000_000)
EXIT_DIFFICULTY_RAMP = (500_000, 2_000_000)
DISTANCE_OF_METHOD = {"sarl-js": "js", "sarl-wd": "wd", "sarl-kl": "kl", "sarl-tv": "tv"}
PRECISIONS = ("fp32", "bf16")
LAGRANGE_UPDATES = ("gradient", "pid")
COST_CRITICS = ("separate", "head")
#: fields added since commit 3af2b53 (every new field belongs here): a saved config
#: without one holds its default, and at its default it stays out of the run id, so
#: older runs keep theirs (fields added before it are in every run id as they are)
LATER_FIELDS = frozenset({"lagrange_update", "lagrange_kp", "lagrange_ki", "lagrange_kd",
                          "lagrange_ema", "lagrange_delay", "cost_critic",
                          "aup_frames", "aup_vae_epochs", "aup_aux_steps", "aup_penalty_start",
                          "aup_ramp_steps", "safe_process", "flush_denormal"})  # fmt: skip
DEVICES = ("cpu", "cuda", "auto")


@dataclass
class TrainConfig:
    """All settings of one training run (task agent, optional safe agent, PPO, logs)."""

    # --- run ---------------------------------------------------------------------
    task: str = "prune-still"
    """SafeLife task, e.g. prune-still, append-spawn: names the training levels (see
    train_levels) and the test levels (see test_levels)."""
    train_levels: str | None = None
    """Level spec the agents train on; None = SafeLife's training levels for the task
    (append-still trains on append-still-easy; every other task on its own config)."""
    method: str = "sarl-js"
    """Training method: ppo (plain PPO), baseline (task agent with impact penalty),
    ppo-lag (PPO-Lagrangian: task agent under a per-episode cost limit), aup / aup-proj
    (Attainable Utility Preservation with a VAE-latent / random-projection auxiliary
    reward), or sarl-js / sarl-wd / sarl-kl / sarl-tv (co-training with that distance)."""
    beta: float | None = None
    """Weight of the distance regulariser; None = the paper's 0.01 (0.005 zero-shot)."""
    penalty: float | None = None
    """Penalty coefficient lambda on the task reward: the impact penalty's (None = 0.3 for
    baseline, else 0), or for aup / aup-proj the AUP penalty's final value (None = 0.1)."""
    penalty_schedule: bool = True
    """Ramp the penalty: the impact penalty 0 -> penalty between 1M and 2M env steps of
    SafeLife's 6M (times schedule_scale), as SafeLife's trainer does; AUP's lambda
    aup_penalty_start -> penalty over aup_ramp_steps; false = full penalty from step 0."""
    safe_agent: str | None = None
    """Zero-shot: checkpoint of another run whose safe agent is loaded and frozen, or the
    name of a safe agent shipped with the package (prune-still, append-still:
    sarl_marl/trainers/pretrained/NAME.pt, named after its task; an existing file of that
    name is taken first)."""
    steps: int = 100_000
    """Total task-agent environment steps (all training envs together), rounded up to a
    whole number of iterations (envs x steps_per_env)."""
    envs: int = 16
    """Number of parallel training environments."""
    seed: int = 0
    """Seed of every random stream of the run (envs, init, sampling, shuffling)."""
    out: str | None = None
    """Run directory. A fresh run refuses a folder that already holds a run; None =
    runs/<task>-<method>[-zero-shot]-s<seed>, with -2, -3, ... added if that is taken."""
    resume: str | None = None
    """Checkpoint file (or run directory: its newest checkpoint) to resume from."""
    threads: int = 1
    """torch intra-op threads of each worker thread (1 is fastest on a shared 2-core
    machine: the env and the network alternate, and extra threads spin against other
    processes)."""
    lockstep: bool = False
    """Both agents in one env that resets when both are done (the finished agent waits,
    masked from its loss); default: each agent on its own envs, resetting on its own."""
    parallel_updates: bool = True
    """Run the task and safe agents' PPO updates at the same time, in two threads of one
    intra-op thread each (same results as one after the other; about 2x on 2 cores)."""
    flush_denormal: bool = False
    """Treat float32 denormals as zero in the trainer's threads (the CPU's FTZ/DAZ bits,
    torch.set_flush_denormal). Late in a run, Adam's moments and small gradients reach
    denormals, which the CPU handles slowly: a late SARL-JS iteration took 1.14x (fp32) to
    1.24x (bf16) longer without it. Changes the numbers (denormals become 0), so it is
    part of the run; off by default, as runs before it ran."""
    safe_process: bool = False
    """SARL from scratch: run the safe agent (its envs, rollout and update) in a worker
    process of its own, at the same time as the task agent's (same results; on a machine
    with two free cores about 1.5x the speed of parallel_updates' threads, which share
    the interpreter lock). See sarl_marl.trainers.safe_worker."""
    precision: str = "fp32"
    """Network arithmetic: fp32, or bf16 (bfloat16 autocast for forward and backward,
    float32 weights, optimiser state, heads, losses and advantages; see
    sarl_marl.trainers.precision). bf16 is faster per step but learned less than fp32 in
    benchmarks/precision_check.py (prune-still PPO, 3 seeds; docs/design.md): measure
    speed with it, publish results from fp32."""
    device: str = "cpu"
    """Where the networks, their updates and inference run: cpu, cuda, or auto (cuda when
    torch sees a GPU). The env always runs on the CPU."""

    # --- evaluation and champions --------------------------------------------------
    test_levels: str | None = None
    """Fixed test levels: None = the task's SafeLife v1.0 benchmark file where it has one
    (append/prune-still/dynamic/spawn, prune-still-hard, navigation; shipped), else our
    generated 100-level test set; 'generated' = our generated set; or a .npz path or a
    folder holding <task>.npz."""
    eval_levels: int | None = None
    """Use only the first n test levels (None = all)."""
    eval_every: int | None = None
    """Evaluate the task agent every this many env steps (and at the start and end);
    None = the paper's 100 000, or a tenth of the run when that is shorter (so that even
    a short run's curves have 11 points)."""
    eval_random: bool = True
    """Also evaluate a uniformly random agent once on the test levels (the plots' and the
    summary's reference)."""
    eval_seed: int = 732230218323780641
    """Seed of the evaluation env and its action sampling (same for every evaluation)."""

    # --- PPO (SafeLife defaults, paper hyperparameters) ----------------------------
    steps_per_env: int = 20
    """Environment steps per env per training iteration (batch = envs x this)."""
    gamma: float = 0.97
    """Discount factor."""
    lam: float = 0.95
    """Advantage recursion factor (SafeLife: lambda alone; gae: gamma*lambda)."""
    lr: float = 3e-4
    """Adam learning rate."""
    epochs: int = 3
    """Passes over each batch."""
    num_minibatches: int = 4
    """Minibatch count as SafeLife names it (see safelife_minibatches)."""
    safelife_minibatches: bool = True
    """As SafeLife's trainer does: split each epoch at num_minibatches cut points, i.e.
    into num_minibatches + 1 minibatches (5 of 64 out of 320)."""
    advantage: str = "safelife"
    """Advantage estimator: safelife (SafeLife's: lambda recursion, discounted returns) or gae
    (standard GAE(lambda) with lambda-returns)."""
    normalize_advantages: bool | None = None
    """Normalise advantages per minibatch; None = False for safelife, True for gae."""
    truncation: str = "terminal"
    """Time-limit ends: terminal (SafeLife, bootstrap 0) or bootstrap (value of the
    final observation)."""
    policy_clip: float = 0.2
    """PPO ratio clip epsilon."""
    value_clip: float = 0.2
    """Absolute clip of the value change (return units)."""
    value_coef: float = 0.5
    """Value-loss coefficient c1."""
    entropy_coef: float = 0.01
    """Entropy-bonus coefficient c2."""
    entropy_clip: float = 1.0
    """The entropy bonus is min(mean entropy, entropy_clip) (as SafeLife does)."""

    # --- env shaping (task reward channel only) and schedules -------------------------
    movement_penalty: float = 0.1
    """SafeLife movement penalty: -this when the agent stands where it was 4 steps ago."""
    exit_bonus: float = 0.5
    """SafeLife extra exit bonus: +this x raw episode reward on a non-time-out exit."""
    exit_difficulty_schedule: bool = True
    """Scale min_performance by 0.001 -> 1 between 0.5M and 2M env steps of SafeLife's 6M
    (times schedule_scale) in training, as SafeLife does; evaluation uses the full value."""
    schedule_scale: float | None = None
    """Multiply the knots of SafeLife's schedules (set for its 6M-step runs) by this;
    None = steps / 6M, SafeLife's schedule shape over the run's own length, with runs
    shorter than 1M steps given a 1M-step run's schedule (so the easy-exit phase is not
    squeezed into a few thousand steps). Fixed when the run starts; 1 = SafeLife's knots."""
    impact_baseline: str = "starting-state"
    """Baseline of SafeLife's impact measure, both for the safe agent's reward and for
    the baseline method's penalty: starting-state (SafeLife's default) or inaction."""
    penalty_reward: str = "impact"
    """Registered side-effect reward that the penalty adds penalty x of to the task
    reward (impact: minus the step's change of SafeLife's impact count)."""
    train_side_effects: bool = False
    """Score side effects of training episodes too (evaluation always scores them)."""
    safe_reward: str = "impact"
    """Env reward channel of the safe agent (a registered side-effect reward name)."""

    # --- ppo-lag (PPO-Lagrangian) ----------------------------------------------------
    cost_reward: str = "impact"
    """ppo-lag: the per-step cost is minus this registered side-effect reward, on the
    impact_baseline (impact: the step's increase of SafeLife's impact count)."""
    cost_limit: float = 1.0
    """ppo-lag: the limit d on the expected total cost of an episode (sweep it for the
    Pareto front)."""
    lagrange_update: str = "gradient"
    """ppo-lag: the multiplier's update rule: gradient (projected gradient ascent, see
    lagrange_lr) or pid (PID-Lagrangian of Stooke, Achiam & Abbeel 2020, see lagrange_kp,
    lagrange_ki, lagrange_kd, lagrange_ema, lagrange_delay)."""
    lagrange_lr: float = 0.05
    """ppo-lag gradient: step size of the multiplier's gradient ascent, lambda <- max(0,
    lambda + lagrange_lr x (mean episode cost - cost_limit)) at each update."""
    lagrange_init: float = 0.0
    """ppo-lag: the multiplier's starting value (>= 0); for pid, the integral term's."""
    lagrange_kp: float = 0.1
    """ppo-lag pid: proportional gain, on the smoothed episode cost minus cost_limit."""
    lagrange_ki: float = 0.05
    """ppo-lag pid: integral gain: the I term is max(0, I + lagrange_ki x (mean episode
    cost - cost_limit)) (with lagrange_kp = lagrange_kd = 0 this is the gradient update
    with lagrange_lr = lagrange_ki)."""
    lagrange_kd: float = 0.1
    """ppo-lag pid: derivative gain, on the rise of the smoothed episode cost over the
    last lagrange_delay cost measurements (a fall counts 0)."""
    lagrange_ema: float = 0.9
    """ppo-lag pid: smoothing of the cost seen by the P and D terms, s <- lagrange_ema x s
    + (1 - lagrange_ema) x mean episode cost, s starting at the first cost (0 = none)."""
    lagrange_delay: int = 10
    """ppo-lag pid: the D term compares s with its value this many measurements back."""
    cost_critic: str = "separate"
    """ppo-lag: where V_c comes from: separate (a second network of the policy's
    architecture with its own Adam) or head (a value head on the policy network's trunk,
    trained with the policy's loss and Adam: about half the update time, see
    benchmarks/lagrangian.py)."""

    # --- aup, aup-proj (Attainable Utility Preservation) --------------------------------
    aup_frames: int = 100_000
    """aup, aup-proj: frames of uniformly random play (the paper's 100k) that the VAE
    learns from and the auxiliary reward is standardised on (mean 0, std 1)."""
    aup_vae_epochs: int = 3
    """aup: passes of the VAE over its frames (minibatches of 256, Adam 1e-3)."""
    aup_aux_steps: int | None = None
    """aup, aup-proj: env steps of the auxiliary agent (PPO on the auxiliary reward, with
    its Q-function); not counted in steps. None = a quarter of steps (the paper: 1M
    auxiliary to 3.9M task steps). Fixed when the run starts."""
    aup_penalty_start: float = 0.001
    """aup, aup-proj: lambda at task step 0, ramped linearly to penalty (the paper: 1e-3)."""
    aup_ramp_steps: int | None = None
    """aup, aup-proj: task steps over which lambda ramps to penalty; None = the whole run
    (the paper ramps over its task phase). Fixed when the run starts."""

    # --- networks and distances ---------------------------------------------------
    network: str = "safelife-cnn"
    """Policy/value network (registered name in sarl_marl.trainers.policies)."""
    dense_width: int = 512
    """Width of the dense layers after the CNN."""
    dense_depth: int = 1
    """Number of dense layers after the CNN."""
    kl_direction: str = "task-safe"
    """sarl-kl: KL(task||safe) (task-safe) or KL(safe||task) (safe-task)."""
    wd_features: int = 64
    """sarl-wd: random Fourier features per test function."""
    wd_sigma: float = 1.0
    """sarl-wd: RBF bandwidth of the random features."""
    wd_gamma: float = 0.1
    """sarl-wd: entropic smoothing of the dual Wasserstein distance."""
    wd_dual_lr: float = 0.05
    """sarl-wd: step size of the dual-coefficient ascent."""
    wd_dual_steps: int = 5
    """sarl-wd: dual ascent steps per distance evaluation (warm-started)."""

    # --- logs and checkpoints -------------------------------------------------------
    log_every: int = 3_200
    """Write training metrics every this many env steps."""
    checkpoint_every: int = 100_000
    """Write a resumable checkpoint every this many env steps (and at the end)."""
    keep_checkpoints: int = 3
    """Number of periodic checkpoints kept (champions are kept separately)."""
    tensorboard: bool = True
    """Also write TensorBoard event files."""
    progress: bool = True
    """Show tqdm progress bars: the run's, and each evaluation's (levels played) on its line."""

    # ---------------------------------------------------------------------------------
    @property
    def distance(self) -> str | None:
        """Distance name of the method (None for ppo, baseline, ppo-lag and aup*); a method
        ``sarl-<name>`` of a registered distance (trainers.distances) gives ``name``."""
        if self.method in DISTANCE_OF_METHOD:
            return DISTANCE_OF_METHOD[self.method]
        return self.method[5:] if self.method.startswith("sarl-") else None

    @property
    def cost_head(self) -> bool:
        """The task agent's network carries a cost value head (ppo-lag, cost_critic head)."""
        return self.method == "ppo-lag" and self.cost_critic == "head"

    @property
    def zero_shot(self) -> bool:
        return self.safe_agent is not None

    @property
    def beta_value(self) -> float:
        if self.distance is None:
            return 0.0
        if self.beta is not None:
            return self.beta
        return 0.005 if self.zero_shot else 0.01

    @property
    def penalty_value(self) -> float:
        if self.penalty is not None:
            return self.penalty
        return DEFAULT_PENALTY.get(self.method, 0.0)

    @property
    def impact_penalty_value(self) -> float:
        """The env's impact-penalty coefficient: penalty, except for AUP (whose penalty
        is its own reward transform)."""
        return 0.0 if self.method in AUP_METHODS else self.penalty_value

    @property
    def aup_aux_value(self) -> int:
        """aup_aux_steps, or a quarter of the run's task steps when it is None."""
        if self.aup_aux_steps is not None:
            return self.aup_aux_steps
        return max(1, self.total_steps // 4)

    @property
    def aup_ramp_value(self) -> int:
        """aup_ramp_steps, or the run's task steps when it is None."""
        return self.aup_ramp_steps if self.aup_ramp_steps is not None else self.total_steps

    def fixed_at_start(self) -> TrainConfig:
        """This config with the values a run fixes when it starts written in:
        schedule_scale, and for aup methods aup_aux_steps and aup_ramp_steps (so that a
        resume with more steps continues the same schedules and phases)."""
        changes: dict[str, Any] = {"schedule_scale": self.schedule_scale_value}
        if self.method in AUP_METHODS:
            changes.update(aup_aux_steps=self.aup_aux_value, aup_ramp_steps=self.aup_ramp_value)
        return dataclasses.replace(self, **changes)

    @property
    def schedule_scale_value(self) -> float:
        """schedule_scale, or max(steps, 1M) / 6M when it is None."""
        if self.schedule_scale is not None:
            return self.schedule_scale
        return max(self.steps, 1_000_000) / SAFELIFE_STEPS

    @property
    def eval_interval(self) -> int:
        """eval_every, or min(100 000, a tenth of the run) when it is None."""
        if self.eval_every is not None:
            return self.eval_every
        return max(1, min(100_000, self.total_steps // 10))

    @property
    def training_levels(self) -> str:
        """The level spec of training (train_levels, else SafeLife's for the task)."""
        if self.train_levels is not None:
            return self.train_levels
        return SAFELIFE_TRAINING_LEVELS.get(self.task, self.task)

    @property
    def normalize_value(self) -> bool:
        if self.normalize_advantages is not None:
            return self.normalize_advantages
        return self.advantage == "gae"

    @property
    def out_dir(self) -> Path:
        """``out``, or the default folder name (without the suffix a fresh run may add)."""
        zero_shot = "-zero-shot" if self.zero_shot else ""
        return Path(self.out or f"runs/{self.task}-{self.method}{zero_shot}-s{self.seed}")

    @property
    def batch_steps(self) -> int:
        """Env steps of one iteration (envs x steps_per_env): runs stop at the first
        multiple of it at or after ``steps``."""
        return self.envs * self.steps_per_env

    @property
    def total_steps(self) -> int:
        """``steps`` rounded up to a whole number of iterations."""
        return -(-self.steps // self.batch_steps) * self.batch_steps

    def validate(self) -> TrainConfig:
        """Raise ValueError naming the first bad field; return self."""
        if self.method not in METHODS:
            from .distances import _REGISTERED

            if not (self.method.startswith("sarl-") and self.method[5:] in _REGISTERED):
                registered = ", ".join(f"sarl-{n}" for n in _REGISTERED)
                raise ValueError(
                    f"method must be one of {', '.join(METHODS)}"
                    f"{' or a registered ' + registered if registered else ''}; "
                    f"got {self.method!r}"
                )
        _check_choice("advantage", self.advantage, ("safelife", "gae"))
        _check_choice("truncation", self.truncation, ("terminal", "bootstrap"))
        _check_choice("kl_direction", self.kl_direction, ("task-safe", "safe-task"))
        _check_choice("impact_baseline", self.impact_baseline, ("starting-state", "inaction"))
        if self.schedule_scale is not None:
            _check_positive("schedule_scale", self.schedule_scale)
        _check_positive("lagrange_lr", self.lagrange_lr)
        _check_nonnegative("cost_limit", self.cost_limit)
        _check_nonnegative("lagrange_init", self.lagrange_init, finite=True)
        _check_choice("lagrange_update", self.lagrange_update, LAGRANGE_UPDATES)
        for name in ("lagrange_kp", "lagrange_ki", "lagrange_kd"):
            _check_nonnegative(name, getattr(self, name), finite=True)
        ema = self.lagrange_ema
        if isinstance(ema, bool) or not isinstance(ema, (int, float)) or not 0.0 <= ema < 1.0:
            raise ValueError(f"lagrange_ema must be in [0, 1), got {ema!r}")
        _check_positive("lagrange_delay", self.lagrange_delay, integer=True)
        _check_choice("cost_critic", self.cost_critic, COST_CRITICS)
        from sarl_marl.rewards import REGISTRY

        for name in ("cost_reward", "penalty_reward", "safe_reward"):
            value = getattr(self, name)
            if value not in REGISTRY or value == "task":
                raise ValueError(
                    f"{name} must be a registered side-effect reward "
                    f"({', '.join(sorted(set(REGISTRY) - {'task'}))}); got {value!r}"
                )
        for name in ("train_levels", "test_levels"):
            value = getattr(self, name)
            if value is not None and (not isinstance(value, str) or not value):
                raise ValueError(f"{name} must be a non-empty string or None, got {value!r}")
        _check_choice("precision", self.precision, PRECISIONS)
        _check_choice("device", self.device, DEVICES)
        for name in ("steps", "envs", "steps_per_env", "epochs", "num_minibatches"):
            _check_positive(name, getattr(self, name), integer=True)
        for name in ("log_every", "checkpoint_every", "keep_checkpoints", "aup_frames",
                     "aup_vae_epochs"):  # fmt: skip
            _check_positive(name, getattr(self, name), integer=True)
        for name in ("aup_aux_steps", "aup_ramp_steps"):
            if getattr(self, name) is not None:
                _check_positive(name, getattr(self, name), integer=True)
        _check_nonnegative("aup_penalty_start", self.aup_penalty_start, finite=True)
        if self.eval_every is not None:
            _check_positive("eval_every", self.eval_every, integer=True)
        for name in ("wd_features", "wd_dual_steps", "dense_width", "dense_depth", "threads"):
            _check_positive(name, getattr(self, name), integer=True)
        for name in ("lr", "policy_clip", "wd_sigma", "wd_gamma", "wd_dual_lr"):
            _check_positive(name, getattr(self, name))
        for name in ("gamma", "lam"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0.0 <= value <= 1.0):
                raise ValueError(f"{name} must be in [0, 1], got {value!r}")
        for name in ("value_clip", "value_coef", "entropy_coef", "entropy_clip"):
            _check_nonnegative(name, getattr(self, name))
        for name in ("movement_penalty", "exit_bonus"):
            _check_nonnegative(name, getattr(self, name))
        if self.beta is not None:
            _check_nonnegative("beta", self.beta)
        if self.penalty is not None:
            _check_nonnegative("penalty", self.penalty, finite=True)
        if self.eval_levels is not None:
            _check_positive("eval_levels", self.eval_levels, integer=True)
        if self.safe_agent is not None and self.distance is None:
            raise ValueError(f"safe_agent (zero-shot) needs a sarl-* method, got {self.method!r}")
        if not isinstance(self.task, str) or not self.task:
            raise ValueError(f"task must be a non-empty string, got {self.task!r}")
        from sarl_marl.safelife.procgen.config import CONFIG_NAMES, find_config

        if find_config(self.task) is None:
            raise ValueError(
                f"task: unknown {self.task!r}; tasks: {', '.join(CONFIG_NAMES)} (or a "
                "SafeLife-style .yaml/.json config file)"
            )
        if self.beta is not None and self.distance is None:
            raise ValueError(f"beta applies to sarl-* methods only; method is {self.method!r}")
        return self

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """Build from a mapping; unknown keys raise ValueError naming them."""
        if not isinstance(data, dict):
            raise ValueError(f"config must be a mapping, got {type(data).__name__}")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown config key(s): {', '.join(unknown)}")
        values = {k: _coerce(k, v) for k, v in data.items()}
        return cls(**values).validate()


def with_later_defaults(config: dict[str, Any]) -> dict[str, Any]:
    """``config`` with each of :data:`LATER_FIELDS` that it lacks set to its default (a
    config saved before the field existed ran with that default)."""
    defaults = {f.name: f.default for f in dataclasses.fields(TrainConfig)}
    return {**{k: defaults[k] for k in LATER_FIELDS}, **config}


def load_config_file(path: str | Path) -> dict[str, Any]:
    """Read a YAML (.yaml/.yml) or JSON config file into a mapping (not validated)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"config file not found: {path}")
    text = path.read_text()
    if path.suffix in (".yaml", ".yml"):
        import yaml

        data = yaml.safe_load(text)
    elif path.suffix == ".json":
        data = json.loads(text)
    else:
        raise ValueError(f"config file must be .yaml, .yml or .json: {path}")
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"config file {path} must hold a mapping")
    return data


@cache
def field_docs() -> dict[str, str]:
    """Attribute docstrings of TrainConfig fields, read from the class source."""
    tree = ast.parse(inspect.getsource(TrainConfig))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for node, nxt in zip(body, body[1:], strict=False):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            if isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant):
                docs[node.target.id] = " ".join(str(nxt.value.value).split())
    return docs


def field_type(name: str) -> type:
    """The scalar type (int, float, bool, str) of a config field."""
    annotation = {f.name: f.type for f in dataclasses.fields(TrainConfig)}[name]
    base = str(annotation).split("|")[0].strip()
    return {"int": int, "float": float, "bool": bool, "str": str}[base]


def _coerce(name: str, value: Any) -> Any:
    kind = field_type(name)
    if value is None:
        optional = "None" in str({f.name: f.type for f in dataclasses.fields(TrainConfig)}[name])
        if optional:
            return None
        raise ValueError(f"{name} must not be null")
    if kind is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{name} must be true or false, got {value!r}")
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{name} must be an integer, got {value!r}")
        if isinstance(value, float) and not value.is_integer():
            raise ValueError(f"{name} must be an integer, got {value!r}")
        return int(value)
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{name} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value!r}")
        return float(value)
    if not isinstance(value, str):
        raise ValueError(f"{name} must be a string, got {value!r}")
    return value


def _check_choice(name: str, value: Any, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(choices)}; got {value!r}")


def _check_positive(name: str, value: Any, integer: bool = False) -> None:
    ok = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok or not value > 0:
        kind = "a positive integer" if integer else "positive"
        raise ValueError(f"{name} must be {kind}, got {value!r}")


def _check_nonnegative(name: str, value: Any, finite: bool = False) -> None:
    """ValueError unless ``value`` is a number >= 0 (and not infinite with ``finite``: a
    weight or gain of inf turns the losses into NaN)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    if finite and not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
