"""A ``rearrange`` checkpoint's greedy policy, run by the crate's own network engine."""

from __future__ import annotations

import os

import numpy as np

from . import _rearrange


class Policy:
    """The greedy policy argmax_a Q(x, a) of a checkpoint written by ``rearrange train``,
    ``imitate`` or ``average`` (e.g. the shipped ``fixtures/model/policy.safetensors``).

    The network sees the observation exactly as in Rust (each byte v as v / 255, channels
    first), so acting on an env's observations reproduces ``rearrange eval``.
    """

    def __init__(self, core: _rearrange.Policy, path: str):
        self._core = core
        self.path = path

    @classmethod
    def load(cls, path: str | os.PathLike, env=None) -> "Policy":
        """Loads a checkpoint; with ``env``, refuses it unless it observes through the camera
        the checkpoint records (``ValueError``)."""
        path = os.fspath(path)
        policy = cls(_rearrange.Policy(path), path)
        if env is not None:
            policy.check_env(env)
        return policy

    @property
    def camera(self) -> str:
        """The camera the checkpoint was trained through: ``"oblique"`` or ``"top_down"``."""
        return self._core.camera

    @property
    def tags(self) -> dict:
        """The checkpoint's tags."""
        return self._core.tags

    def check_env(self, env) -> None:
        """Raises ``ValueError`` if ``env`` (a ``PushEnv``/``PushVectorEnv``, possibly wrapped)
        does not observe through this checkpoint's camera."""
        base = getattr(env, "unwrapped", env)
        camera = getattr(base, "camera", None)
        if camera is None:
            raise ValueError(f"{env!r} is not a rearrange environment (it has no camera)")
        if camera != self.camera:
            raise ValueError(
                f"{self.path} was trained through the {self.camera} camera; this environment "
                f"observes through the {camera} camera (make it with camera={self.camera!r})"
            )

    def q_values(self, obs) -> np.ndarray:
        """Q-values (logits for imitation models): ``(128, 128, 3)`` uint8 gives ``(5,)``,
        ``(B, 128, 128, 3)`` gives ``(B, 5)``."""
        obs = _as_frames(obs)
        q = self._core.q_values(obs[None] if obs.ndim == 3 else obs)
        return q[0] if obs.ndim == 3 else q

    def act(self, obs):
        """The greedy action (ties to the lowest index): an ``int`` for one observation, an
        ``int64`` array for a batch."""
        obs = _as_frames(obs)
        q = self._core.q_values(obs[None] if obs.ndim == 3 else obs)
        a = _rearrange.greedy(q)
        return int(a[0]) if obs.ndim == 3 else a


def _as_frames(obs) -> np.ndarray:
    arr = np.asarray(obs)
    if arr.dtype != np.uint8:
        raise ValueError(f"observations must be uint8 camera images, got dtype {arr.dtype}")
    if arr.ndim not in (3, 4):
        raise ValueError(
            f"observations of shape {arr.shape}: expected (128, 128, 3) or (B, 128, 128, 3)"
        )
    return np.ascontiguousarray(arr)
