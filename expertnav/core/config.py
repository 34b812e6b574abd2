"""Typed configuration: dataclasses loaded from YAML with errors that name the file and the key.

Every section is a dataclass with a docstring per field (CleanRL style). ``load_config(path)``
returns a :class:`Config`; unknown keys and wrong types are refused, never ignored.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from pathlib import Path
from typing import Any, Optional, Union

import yaml


class ConfigError(ValueError):
    """A configuration file or mapping that does not match the schema."""


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp))


def _coerce(value: Any, tp: Any, where: str) -> Any:
    """Check ``value`` against the annotation ``tp`` and return it converted (int -> float ok)."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors, fitting = [], []
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(value, a, where)
            except ConfigError as e:
                errors.append(str(e))
                if isinstance(value, dict) == _takes_mapping(a):
                    fitting.append(str(e))
        # the error of the alternative the value was meant for: a mapping's is the dataclass's
        # (its bad key named), anything else's the scalar's
        raise ConfigError((fitting or errors or [f"{where}: unexpected value {value!r}"])[0])
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a mapping, got {type(value).__name__}")
        return from_dict(tp, value, where)
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list, got {value!r}")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise ConfigError(f"{where}: expected {len(args)} items, got {len(value)}")
            return tuple(_coerce(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
        inner = args[0] if args else Any
        out = [_coerce(v, inner, f"{where}[{i}]") for i, v in enumerate(value)]
        return tuple(out) if origin is tuple else out
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a mapping, got {value!r}")
        kt, vt = args if args else (Any, Any)
        return {_coerce(k, kt, where): _coerce(v, vt, f"{where}.{k}") for k, v in value.items()}
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, float) and value.is_integer():
            return int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    if isinstance(tp, type) and not isinstance(value, tp):
        raise ConfigError(f"{where}: expected {_type_name(tp)}, got {value!r}")
    return value


def _takes_mapping(tp: Any) -> bool:
    """Whether the annotation ``tp`` is read from a mapping (a dataclass or a dict)."""
    return dataclasses.is_dataclass(tp) or typing.get_origin(tp) is dict


def _at(where: str, text: str) -> str:
    """``text`` located at ``where``: 'config.train: ...', or 'FILE: ...' at a file's top level."""
    return f"{where} {text}" if where.endswith(":") else f"{where}: {text}"


def _key(where: str, name: str) -> str:
    """The path of key ``name`` inside ``where``: 'config.train.steps', or 'FILE: train'."""
    return f"{where} {name}" if where.endswith(":") else f"{where}.{name}"


def from_dict(cls: type, data: dict, where: str = "config") -> Any:
    """Build dataclass ``cls`` from ``data``; refuse unknown keys; fill missing keys by default.

    ``where`` names ``data`` in error messages: a key path ('config', 'config.env.sim') or, ending
    in ':', a file's top level ('runs/a.yaml:' gives 'runs/a.yaml: train.steps: ...')."""
    if not isinstance(data, dict):
        raise ConfigError(_at(where, f"expected a mapping, got {type(data).__name__}"))
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(_at(where, f"unknown key(s) {unknown}; expected some of {sorted(names)}"))
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name in data:
            kwargs[f.name] = _coerce(data[f.name], hints[f.name], _key(where, f.name))
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(_at(where, f"missing required key '{f.name}'"))
    obj = cls(**kwargs)
    check = getattr(obj, "validate", None)
    if check is not None:
        try:
            check()
        except ValueError as e:
            raise ConfigError(_at(where, str(e))) from None
    return obj


def to_dict(obj: Any) -> Any:
    """Dataclass -> plain dict (tuples as lists) suitable for YAML/JSON."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj


def read_yaml(path: str | Path) -> dict:
    path = Path(path)
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML: {e}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level")
    return data


def deep_update(base: dict, override: dict) -> dict:
    """Return ``base`` updated recursively with ``override`` (neither is modified)."""
    out = dict(base)
    for k, v in override.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_update(out[k], v)
        else:
            out[k] = v
    return out


def _require(ok: bool, name: str, rule: str, value: Any) -> None:
    """The error of a ``validate`` method: field ``name`` breaks ``rule`` unless ``ok``. Write
    ``ok`` as the rule itself (``x > 0``, not ``not x <= 0``), so that NaN breaks it too."""
    if not ok:
        raise ValueError(f"{name} must be {rule}, got {value!r}")


# ---------------------------------------------------------------------------------------------
# The sections. Each field's docstring is the string literal right below it.


@dataclasses.dataclass
class SimConfig:
    """The batched simulator (docs/paper.md, "Robot, time and actions" and "State")."""

    lidar_noise: float = 0.01
    """Std of the Gaussian range noise, m."""
    lidar_mode: str = "2d"
    """'2d': one horizontal plane at ``mount_height``; '3d': 16-channel VLP-16-like (eq 19)."""
    mount_height: float = 0.3
    """Lidar height above the floor, m. In 2-D mode obstacles lower than this are not seen."""
    max_steps: int = 500
    """Truncation length of an episode, steps."""
    backend: str = "numba"
    """Ray-casting kernel: 'numba' (compiled, culls by angle) or 'numpy' (reference)."""

    def validate(self) -> None:
        if self.lidar_mode not in ("2d", "3d"):
            raise ValueError(f"lidar_mode must be '2d' or '3d', got {self.lidar_mode!r}")
        if self.backend not in ("numba", "numpy"):
            raise ValueError(f"backend must be 'numba' or 'numpy', got {self.backend!r}")
        _require(0 <= self.lidar_noise < math.inf, "lidar_noise", "finite and >= 0", self.lidar_noise)
        _require(0 < self.mount_height < math.inf, "mount_height", "finite and > 0", self.mount_height)
        _require(self.max_steps >= 1, "max_steps", ">= 1", self.max_steps)


@dataclasses.dataclass
class EnvConfig:
    """The training environment."""

    world: str = "training_arena"
    """World name (a YAML file under expertnav/core/worlds/), a path to a world file or map_server
    map, or 'generated' (a new generated floor at every env reset). With ``worlds``, the world of
    the trainer's periodic evaluation (its fixed pairs), which must be one of them."""
    num_envs: int = 4
    """Environments stepped together in one batch."""
    worlds: Optional[dict[str, int]] = None
    """A mix of worlds: world -> how many of the ``num_envs`` envs step there, e.g.
    ``{training_arena: 8, generated: 8}`` (envs 0-7 in the arena, 8-15 on a new generated floor per
    reset; expertnav.core.env.mixed). The counts sum to ``num_envs``; None: every env in ``world``."""
    goal_distance: Optional[tuple[float, float]] = None
    """Start-goal distance range, m; None takes the world's own spawn.goal_distance."""
    sim: SimConfig = dataclasses.field(default_factory=SimConfig)
    """Simulator settings."""

    def validate(self) -> None:
        _require(self.num_envs >= 1, "num_envs", ">= 1", self.num_envs)
        if self.worlds is not None:
            if not self.worlds:
                raise ValueError("worlds must name at least one world with its env count, or be left out")
            for name, n in self.worlds.items():
                _require(n >= 1, f"worlds.{name}", "an env count >= 1", n)
            total = sum(self.worlds.values())
            if total != self.num_envs:
                raise ValueError(f"worlds: the env counts {dict(self.worlds)} sum to {total}, not num_envs "
                                 f"{self.num_envs}")
            if self.world not in self.worlds:
                raise ValueError(f"world {self.world!r} (the world of the periodic evaluation) must be one of "
                                 f"worlds {list(self.worlds)}")
        if self.goal_distance is not None:
            lo, hi = self.goal_distance
            _require(0 <= lo <= hi < math.inf and hi > 0, "goal_distance",
                     "[min, max] with 0 <= min <= max, max > 0 (m)", list(self.goal_distance))


@dataclasses.dataclass
@dataclasses.dataclass
class MLPNetworkConfig:
    """Actor and critic MLPs in place of the networks of Tables 1-2 (``agent.network: {type: mlp,
    hidden: [256, 256], layer_norm: true}``; expertnav.core.agents.mlp). The actor maps the
    observation to the action through ``hidden`` and ends in tanh; the critic maps
    concat(observation, action) to Q. Both scale their inputs as the paper networks do when
    ``agent.scale_inputs``. Trained by the plain autograd TD3 / DDPG (expertnav.core.agents.autograd)."""

    type: str = "mlp"
    """The network kind: 'mlp'."""
    hidden: tuple[int, ...] = (256, 256)
    """Widths of the hidden layers, input side first; the same for the actor and the critic."""
    layer_norm: bool = False
    """LayerNorm after each hidden linear layer, before its ReLU."""

    def validate(self) -> None:
        if self.type != "mlp":
            raise ValueError(f"type must be 'mlp', got {self.type!r}")
        _require(len(self.hidden) >= 1 and all(h >= 1 for h in self.hidden), "hidden",
                 "a non-empty list of widths >= 1", list(self.hidden))


@dataclasses.dataclass
class AgentConfig:
    """TD3 / DDPG hyper-parameters (section 4; docs/paper.md, "Replay buffers and training")."""

    algo: str = "td3"
    """'td3' or 'ddpg'."""
    actor_lr: float = 1e-3
    """Adam learning rate of the actor."""
    critic_lr: float = 1e-3
    """Adam learning rate of the critic(s)."""
    discount: float = 0.99
    """gamma."""
    tau: float = 0.005
    """Soft target update rate."""
    policy_noise: float = 0.2
    """Target policy smoothing noise std (actor space). TD3 only."""
    noise_clip: float = 0.5
    """Target policy smoothing noise clip (actor space). TD3 only."""
    policy_delay: int = 2
    """Actor and target updates every this many critic updates. TD3 only (DDPG: 1)."""
    scale_inputs: bool = True
    """Scale observations inside the network (lidar / 10, delta / 10, theta / pi)."""
    device: str = "cpu"
    """'cpu' or 'cuda' (or 'cuda:N', GPU number N)."""
    parallel_threads: int = 2
    """CPU threads (at most this many, at most the cores there are) for the parts of an update
    whose result does not depend on the thread count: the Adam steps and the soft target update
    (elementwise), the critics' batched products over two or more members (each member's product
    stays on one thread) and, from 2, the actor's two big layers as products over two blocks of
    output features (expertnav.core.agents.threads). The rest runs on ``train.threads``. 1 turns it
    off; the results are the same bit for bit either way (tests check it). Paper networks only: the
    plain agent of other networks runs on ``train.threads``."""
    network: Union[str, MLPNetworkConfig] = "paper"
    """The actor and critic networks: 'paper' (Tables 1-2, trained by the closed-form agent of
    expertnav.core.agents.td3) or a mapping such as ``{type: mlp, hidden: [256, 256], layer_norm:
    true}`` (:class:`MLPNetworkConfig`, trained by the plain autograd agent of
    expertnav.core.agents.autograd). A stored config without this key is 'paper'."""
    bc_alpha: Optional[float] = None
    """Not in the paper: a behaviour-cloning term on the batch's expert (E) rows in the actor's
    loss, TD3+BC's (Fujimoto & Gu 2021, eq 3): ``-lambda mean_B Q_1(s, A(s)) + mean_E |A(s) -
    a|^2`` with ``lambda = bc_alpha / mean_B |Q_1(s, A(s))|`` (their alpha 2.5; 0 clones alone).
    None: off, the deterministic policy gradient alone. Trained by the plain autograd agent
    (expertnav.core.agents.autograd), also with the paper's networks."""
    bc_q_filter: bool = False
    """With ``bc_alpha``: clone an expert row only where ``Q_1(s, a_expert) > Q_1(s, A(s))``
    (DDPGfD's Q-filter, Nair et al. 2018)."""
    target_networks: bool = True
    """False (not in the paper; CrossQ-like, Bhatt et al. 2024): no target networks, the TD target
    uses the online actor and critics, and there is no soft update. Trained by the plain autograd agent."""

    def autograd_only(self) -> list[str]:
        """The keys set here that the closed-form agent of the paper's networks does not implement
        (with them, the paper's networks get the plain autograd agent)."""
        return [k for k, on in (("bc_alpha", self.bc_alpha is not None),
                                ("target_networks", not self.target_networks)) if on]

    def validate(self) -> None:
        if self.bc_alpha is not None:
            _require(0 <= self.bc_alpha < math.inf, "bc_alpha", "finite and >= 0 (or null: off)", self.bc_alpha)
        if self.parallel_threads < 1:
            raise ValueError(f"parallel_threads must be >= 1, got {self.parallel_threads}")
        if self.algo not in ("td3", "ddpg"):
            raise ValueError(f"algo must be 'td3' or 'ddpg', got {self.algo!r}")
        for name in ("actor_lr", "critic_lr"):
            lr = getattr(self, name)
            _require(0 < lr < math.inf, name, "finite and > 0", lr)
        _require(0 < self.discount <= 1, "discount", "in (0, 1]", self.discount)
        _require(0 < self.tau <= 1, "tau", "in (0, 1]", self.tau)
        for name in ("policy_noise", "noise_clip"):
            x = getattr(self, name)
            _require(0 <= x < math.inf, name, "finite and >= 0", x)
        _require(self.policy_delay >= 1, "policy_delay", ">= 1", self.policy_delay)
        _require(re.fullmatch(r"cpu|cuda(:\d+)?", self.device) is not None, "device",
                 "'cpu', 'cuda' or 'cuda:N'", self.device)
        if isinstance(self.network, str) and self.network != "paper":
            raise ValueError(f"network must be 'paper' or a mapping such as {{type: mlp, hidden: [256, 256]}}, "
                             f"got {self.network!r}")


@dataclasses.dataclass
class ReplayConfig:
    """The experience buffer H (section 4.2) and the TD target horizon."""

    capacity: int = 1_000_000
    """N_H, transitions kept in H (FIFO)."""
    h_batch: int = 40
    """Samples drawn from H per update."""
    n_step: int = 1
    """TD target horizon n (expertnav.core.nstep): 1 is the paper's one-step target y = r + gamma Q';
    n > 1 sums n discounted rewards and bootstraps with gamma^n."""

    def validate(self) -> None:
        if self.n_step < 1:
            raise ValueError(f"n_step must be >= 1, got {self.n_step}")
        _require(self.capacity >= 1, "capacity", ">= 1", self.capacity)
        _require(self.h_batch >= 0, "h_batch", ">= 0", self.h_batch)
        if self.h_batch < 1 and self.extra_batch() < 1:
            raise ValueError("h_batch + e_batch must be >= 1 (the batch of an update), got 0")
        if self.capacity < self.h_batch:  # training updates once H holds h_batch transitions
            raise ValueError(f"capacity must be >= h_batch, got capacity {self.capacity} < h_batch "
                             f"{self.h_batch}: H could never fill a batch, so training would make no update")

    def extra_batch(self) -> int:
        """Samples per update from a method's extra batch source (none in the core)."""
        return 0


@dataclasses.dataclass
class TrainConfig:
    """The training loop (section 5)."""

    steps: int = 200_000
    """Total environment steps (summed over the batch of environments; rounded up to a whole step of
    the batch: 3000 with 16 envs trains 3008)."""
    seed: int = 0
    """Seed of networks, exploration and environments."""
    warmup_steps: int = 2_000
    """Environment steps before learning starts, acted by ``warmup_policy``."""
    warmup_policy: str = "random"
    """Actions during warm-up: 'random' (uniform in [-1, 1]^2) or 'go_to_goal' (the hand-written
    controller of expertnav.core.controllers plus the exploration noise)."""
    expl_noise_start: float = 0.5
    """Gaussian exploration std at the start (actor space)."""
    expl_noise_end: float = 0.1
    """Exploration std after ``expl_noise_decay_steps``."""
    expl_noise_decay_steps: int = 100_000
    """Environment steps over which the exploration std decays linearly."""
    updates_per_step: float = 1.0
    """Gradient updates per environment step (update-to-data ratio)."""
    log_every: int = 1_000
    """Environment steps between metrics.jsonl records."""
    checkpoint_every: int = 20_000
    """Environment steps between checkpoints (0: only the one at the end of the run)."""
    curriculum_steps: int = 0
    """Environment steps over which the goal-distance range widens from ``curriculum_start`` to
    the env's range (the author's code widens the goal range as training goes); 0: off."""
    curriculum_start: tuple[float, float] = (1.0, 2.5)
    """Start-goal distance range at the beginning of the curriculum, m."""
    eval_every: int = 0
    """Environment steps between evaluations on fixed pairs during training (0: only the final one)."""
    eval_episodes: int = 100
    """Start/goal pairs of each evaluation (the run always ends with one)."""
    eval_seed: int = 12345
    """Seed of the evaluation pairs (fixed across methods and training seeds)."""
    select_best: bool = True
    """At every evaluation also run ``eval_episodes`` validation pairs (seed ``val_seed``, not
    the evaluation pairs) and make the actor with the best validation success the run's policy
    (checkpoints/latest.pt at the end; the last actor is kept as checkpoints/last.pt)."""
    val_seed: int = 777000
    """Seed of the validation pairs used by ``select_best``."""
    threads: int = 1
    """torch.set_num_threads for the learner. Values above 1 change the results' bits (MKL splits the
    products differently); ``agent.parallel_threads`` is the bit-neutral way to use a second core."""

    def validate(self) -> None:
        if self.warmup_policy not in ("random", "go_to_goal"):
            raise ValueError(f"warmup_policy must be 'random' or 'go_to_goal', got {self.warmup_policy!r}")
        _require(self.steps >= 1, "steps", ">= 1", self.steps)
        _require(0 <= self.updates_per_step < math.inf, "updates_per_step", "finite and >= 0",
                 self.updates_per_step)
        _require(self.log_every >= 1, "log_every", ">= 1", self.log_every)
        for name in ("seed", "eval_seed", "val_seed"):  # numpy and gymnasium refuse negative seeds
            _require(getattr(self, name) >= 0, name, ">= 0", getattr(self, name))
        for name in ("warmup_steps", "expl_noise_decay_steps", "curriculum_steps"):
            _require(getattr(self, name) >= 0, name, ">= 0", getattr(self, name))
        for name in ("expl_noise_start", "expl_noise_end"):
            x = getattr(self, name)
            _require(0 <= x < math.inf, name, "finite and >= 0 (a std)", x)
        _require(self.checkpoint_every >= 0, "checkpoint_every", ">= 0 (0: only at the end)", self.checkpoint_every)
        _require(self.eval_every >= 0, "eval_every", ">= 0 (0: none during training)", self.eval_every)
        _require(self.eval_episodes >= 1, "eval_episodes", ">= 1", self.eval_episodes)
        _require(self.threads >= 1, "threads", ">= 1", self.threads)
        lo, hi = self.curriculum_start
        if not 0 <= lo <= hi:
            raise ValueError("curriculum_start must be [min, max] with 0 <= min <= max, "
                             f"got {list(self.curriculum_start)}")


@dataclasses.dataclass
class Config:
    """A core run (a reward plugged in by code, no extra batch source). The paper's method adds its
    reward and expert-buffer sections in :class:`expertnav.method.config.Config`."""

    env: EnvConfig = dataclasses.field(default_factory=EnvConfig)
    agent: AgentConfig = dataclasses.field(default_factory=AgentConfig)
    buffer: ReplayConfig = dataclasses.field(default_factory=ReplayConfig)
    train: TrainConfig = dataclasses.field(default_factory=TrainConfig)


def read_config_yaml(path: str | Path, _seen: tuple = ()) -> dict:
    """A config file's mapping with its ``base:`` (a file relative to it) merged underneath."""
    path = Path(path)
    if path.resolve() in _seen:
        raise ConfigError(f"{path}: 'base' includes itself")
    data = read_yaml(path)
    base = data.pop("base", None)
    if base is None:
        return data
    if not isinstance(base, str):
        raise ConfigError(f"{path}: base: expected a file name, got {base!r}")
    return deep_update(read_config_yaml(path.parent / base, _seen + (path.resolve(),)), data)


def load_config(path: str | Path | None = None, overrides: dict | None = None, cls: type = Config) -> Any:
    """Load a ``cls`` config (a dataclass of sections, :class:`Config` by default) from YAML
    (missing keys take defaults; ``base: FILE`` is merged underneath); errors name the file."""
    data = read_config_yaml(path) if path is not None else {}
    if overrides:
        data = deep_update(data, overrides)
    return from_dict(cls, data, where=f"{path}:" if path is not None else "config")
