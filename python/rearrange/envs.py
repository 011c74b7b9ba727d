"""``rearrange/Push-v0``: the Gymnasium environment and its parallel vector environment.

Everything is computed by the Rust crate (``rearrange._rearrange``); this module only turns
Gymnasium's calls into the crate's and checks their arguments.
"""

from __future__ import annotations

import json
import operator
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _rearrange

OBS_SIDE = _rearrange.OBS_SIDE

#: The five pushes (paper Fig. 2, our 0-based numbering): angle k*45 degrees from +X.
ACTION_NAMES = ("right", "forward_right", "forward", "forward_left", "left")

#: Values of ``info["outcome"]`` once an episode has ended (``None`` before).
OUTCOMES = ("success", "collision", "tool_out_of_bounds", "object_out_of_bounds", "timeout")

CAMERAS = ("oblique", "top_down")
OPTION_KEYS = ("scene", "distribution", "obstacles", "test_index")
# The scene generators a stream may draw from (`rearrange scene --distribution`).
DISTRIBUTIONS = ("train", "test", "near")

_SEED_LIMIT = 2**64


def _observation_space() -> spaces.Box:
    return spaces.Box(0, 255, (OBS_SIDE, OBS_SIDE, 3), np.uint8)


def _check_config(camera, episode_limit, friction, distribution, obstacles):
    if camera not in CAMERAS:
        raise ValueError(f"camera={camera!r}: expected one of {CAMERAS}")
    if isinstance(episode_limit, bool) or not isinstance(episode_limit, (int, np.integer)):
        raise ValueError(f"episode_limit={episode_limit!r}: expected a positive int")
    if not 1 <= episode_limit <= 2**32 - 1:
        raise ValueError(f"episode_limit={episode_limit}: must be at least 1")
    if friction is not None:
        friction = float(friction)
    if distribution not in DISTRIBUTIONS:
        raise ValueError(f"distribution={distribution!r}: expected 'train', 'test' or 'near'")
    if isinstance(obstacles, bool) or not isinstance(obstacles, (int, np.integer)) or obstacles < 0:
        raise ValueError(f"obstacles={obstacles!r}: expected an int in 0..=4")
    return int(episode_limit), friction, int(obstacles)


def _check_seed(seed, what="seed") -> int | None:
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < _SEED_LIMIT:
        raise ValueError(f"{what}={seed!r}: expected None or an int in 0..2**64")
    return int(seed)


def _parse_options(options) -> dict[str, Any]:
    """The crate's reset arguments from Gymnasium's ``options``; unknown keys are refused."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValueError(f"options must be a dict, got {type(options).__name__}")
    unknown = sorted(set(options) - set(OPTION_KEYS))
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}: expected some of {list(OPTION_KEYS)}")
    out: dict[str, Any] = {}
    if options.get("scene") is not None:
        scene = options["scene"]
        if isinstance(scene, dict):
            try:
                out["scene_json"] = json.dumps(scene)
            except (TypeError, ValueError) as e:
                raise ValueError(f'options["scene"] is not JSON-serialisable: {e}') from None
        elif isinstance(scene, str):
            out["scene_json"] = scene
        else:
            raise ValueError(
                f'options["scene"] must be a dict in the scene-file format, got {type(scene).__name__}'
            )
    if options.get("distribution") is not None:
        d = options["distribution"]
        if d not in DISTRIBUTIONS:
            raise ValueError(f'options["distribution"]={d!r}: expected "train", "test" or "near"')
        out["distribution"] = d
    for key in ("obstacles", "test_index"):
        v = options.get(key)
        if v is not None:
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise ValueError(f"options[{key!r}]={v!r}: expected a non-negative int")
            out[key] = int(v)
    if "scene_json" in out and len(out) > 1:
        raise ValueError('options["scene"] gives the whole scene: it takes no other option')
    if "test_index" in out and "distribution" in out and out["distribution"] != "test":
        raise ValueError('options["test_index"] picks a test-set scene: distribution must be "test"')
    return out


def _action(action) -> int:
    if isinstance(action, (bool, np.bool_)):
        raise ValueError(f"action {action!r}: expected an int in 0..=4")
    try:
        a = operator.index(np.asarray(action).item() if isinstance(action, np.ndarray) else action)
    except TypeError:
        raise ValueError(f"action {action!r}: expected an int in 0..=4") from None
    if not 0 <= a <= 4:
        raise ValueError(f"action {a} is not one of the 5 push directions 0..=4")
    return a


def _ended(outcome):
    """``(terminated, truncated)`` of an outcome name."""
    if outcome is None:
        return False, False
    return outcome != "timeout", outcome == "timeout"


class PushEnv(gym.Env):
    """Push the blue cube to the green target among red obstacles, seeing a 128x128 RGB image.

    * observation: ``Box(0, 255, (128, 128, 3), uint8)``, the agent's camera image (HWC);
    * action: ``Discrete(5)``: push 1 cm at ``k * 45`` degrees from +X (0 right, 2 forward,
      4 left; see ``ACTION_NAMES``);
    * reward: the paper's ``0.1 r_tool + 0.2 r_target + r_term``, as in Rust, including the
      timeout's ``-1`` at the episode limit;
    * ``terminated`` on success, collision, or the tool or object leaving the table;
      ``truncated`` at the episode limit (``info["outcome"] == "timeout"``).

    ``reset(seed=S)`` starts the training scene of ``rearrange scene --seed S``; each later
    reset without a seed starts the next scene of the stream ``S`` seeds (episode k's scene
    seed is that of episode k of ``rearrange train --method dqn --seed S``). ``options``:
    ``scene`` (a dict in the scene-file format), ``distribution`` (``"train"``/``"test"``, or
    ``"near"``: ours, the target 3-12 cm from the object with a free straight path, as
    ``scenes.near_share`` mixes into RL training), ``obstacles`` (0..=4), ``test_index``
    (scene i of ``rearrange eval``'s test set, with ``obstacles`` obstacles), for that reset
    only.

    Keyword arguments (``gym.make`` passes them): ``camera`` (``"oblique"``, the paper's, or
    ``"top_down"``, the shipped model's), ``episode_limit`` (150), ``friction`` (the table
    friction of every generated scene; default 0.5), ``distribution`` and ``obstacles`` (the
    stream's defaults), ``render_mode="rgb_array"`` with ``render_size`` (512): the picture of
    ``rearrange render --size 512``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        render_mode: str | None = None,
        camera: str = "oblique",
        episode_limit: int = 150,
        friction: float | None = None,
        distribution: str = "train",
        obstacles: int = 2,
        render_size: int = 512,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode={render_mode!r}: expected None or 'rgb_array'")
        episode_limit, friction, obstacles = _check_config(
            camera, episode_limit, friction, distribution, obstacles
        )
        self._core = _rearrange.Env(camera, episode_limit, friction, distribution, obstacles)
        self.render_mode = render_mode
        self.render_size = int(render_size)
        if not 16 <= self.render_size <= 2048:
            raise ValueError(f"render_size={render_size}: must lie in 16..=2048")
        self.observation_space = _observation_space()
        self.action_space = spaces.Discrete(5)
        self._stream_started = False
        self._done = True

    @property
    def camera(self) -> str:
        """The observation camera: ``"oblique"`` or ``"top_down"``."""
        return self._core.camera

    @property
    def episode_limit(self) -> int:
        return self._core.episode_limit

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        seed = _check_seed(seed)
        kwargs = _parse_options(options)
        super().reset(seed=seed)
        if seed is None and not self._stream_started:
            # Never seeded: the stream's seed comes from Gymnasium's (entropy-seeded) generator.
            seed = int(self.np_random.integers(0, 2**63))
        obs = self._core.reset(seed, **kwargs)
        self._stream_started = True
        self._done = False
        return obs, self._core.info()

    def step(self, action):
        a = _action(action)
        if self._done:
            raise gym.error.ResetNeeded("call reset() before step() (the episode has ended or not started)")
        obs, reward, outcome = self._core.step(a)
        terminated, truncated = _ended(outcome)
        self._done = terminated or truncated
        return obs, float(reward), terminated, truncated, self._core.info()

    def render(self):
        if self.render_mode == "rgb_array":
            return self._core.render(self.render_size)
        return None

    def scene(self) -> dict:
        """The current situation in the scene-file format (``options={"scene": ...}`` starts
        from it, with the cubes at rest)."""
        return json.loads(self._core.scene_json())

    def state(self) -> dict:
        """The simulator state (cm, radians), as JSON data."""
        return json.loads(self._core.state_json())


class PushVectorEnv(VectorEnv):
    """``num_envs`` copies of ``PushEnv`` stepped in parallel inside Rust (rayon), with
    Gymnasium's next-step autoreset: a copy whose episode ended at one step starts the next
    scene of its stream at the following step, ignoring that step's action, with reward 0.

    ``reset(seed=S)`` seeds copy i with ``S + i`` (a list gives each copy its own), as
    Gymnasium's own vector envs do; the same seeds give the same batches on any
    ``num_threads`` (default: all cores). Other keyword arguments are ``PushEnv``'s.
    ``infos`` hold per-copy arrays with ``_key`` masks (Gymnasium's vector format).
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        render_mode: str | None = None,
        camera: str = "oblique",
        episode_limit: int = 150,
        friction: float | None = None,
        distribution: str = "train",
        obstacles: int = 2,
        num_threads: int | None = None,
    ):
        if render_mode is not None:
            raise ValueError("the vector environment does not render; make single envs for rgb_array")
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r}: expected a positive int")
        if num_threads is None:
            num_threads = 0
        elif isinstance(num_threads, bool) or not isinstance(num_threads, (int, np.integer)) or num_threads < 1:
            raise ValueError(f"num_threads={num_threads!r}: expected None or a positive int")
        episode_limit, friction, obstacles = _check_config(
            camera, episode_limit, friction, distribution, obstacles
        )
        self._core = _rearrange.VecEnv(
            int(num_envs), camera, episode_limit, friction, distribution, obstacles, int(num_threads)
        )
        self.num_envs = int(num_envs)
        self.render_mode = None
        self.single_observation_space = _observation_space()
        self.single_action_space = spaces.Discrete(5)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._stream_started = False
        self._started = False

    @property
    def camera(self) -> str:
        return self._core.camera

    @property
    def num_threads(self) -> int:
        return self._core.num_threads

    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        n = self.num_envs
        if isinstance(seed, (list, tuple)):
            if len(seed) != n:
                raise ValueError(f"{len(seed)} seeds for {n} environments")
            seeds = [_check_seed(s, f"seed[{i}]") for i, s in enumerate(seed)]
            super().reset(seed=next((s for s in seeds if s is not None), None))
        else:
            s = _check_seed(seed)
            super().reset(seed=s)
            if s is None and not self._stream_started:
                s = int(self.np_random.integers(0, 2**63))
            seeds = [None if s is None else (s + i) % _SEED_LIMIT for i in range(n)]
        if not self._stream_started and any(s is None for s in seeds):
            base = int(self.np_random.integers(0, 2**63))
            seeds = [base + i if s is None else s for i, s in enumerate(seeds)]
        obs = self._core.reset(seeds, **_parse_options(options))
        self._stream_started = True
        self._started = True
        return obs, self._infos(None)

    def step(self, actions):
        if not self._started:
            raise gym.error.ResetNeeded("call reset() before step()")
        acts = np.asarray(actions)
        if acts.shape != (self.num_envs,):
            raise ValueError(
                f"actions of shape {acts.shape}: expected ({self.num_envs},), one per environment"
            )
        if acts.dtype == np.bool_ or not np.issubdtype(acts.dtype, np.integer):
            raise ValueError(f"actions of dtype {acts.dtype}: expected integers in 0..=4")
        obs, rewards, outcomes, _resets = self._core.step(np.ascontiguousarray(acts, dtype=np.int64))
        terminations = np.array([_ended(o)[0] for o in outcomes], dtype=np.bool_)
        truncations = np.array([_ended(o)[1] for o in outcomes], dtype=np.bool_)
        return obs, rewards.astype(np.float64), terminations, truncations, self._infos(outcomes)

    def _infos(self, outcomes) -> dict:
        per_env = self._core.infos()
        n = self.num_envs
        if outcomes is None:
            outcomes = [None] * n
        infos: dict[str, Any] = {}
        infos["outcome"] = np.array(outcomes, dtype=object)
        infos["is_success"] = np.array([o == "success" for o in outcomes], dtype=np.bool_)
        infos["steps"] = np.array([d["steps"] for d in per_env], dtype=np.int64)
        infos["scene_seed"] = np.array([d["scene_seed"] for d in per_env], dtype=object)
        for key in ("tool", "object", "target"):
            infos[key] = np.stack([d[key] for d in per_env])
        obstacles = [d["obstacles"] for d in per_env]
        if len({o.shape for o in obstacles}) == 1:
            infos["obstacles"] = np.stack(obstacles)
        else:
            arr = np.empty(n, dtype=object)
            arr[:] = obstacles
            infos["obstacles"] = arr
        mask = np.ones(n, dtype=np.bool_)
        for key in list(infos):
            infos["_" + key] = mask.copy()
        return infos

    def scene(self, i: int) -> dict:
        """Copy i's current situation in the scene-file format."""
        return json.loads(self._core.scene_json(int(i)))

    def close_extras(self, **kwargs):
        pass
