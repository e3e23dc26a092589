"""stable-baselines3's ``VecEnv`` interface over quadcpg's vector environment.

    from quadcpg.sb3 import Sb3VecEnv
    from stable_baselines3 import PPO
    env = Sb3VecEnv(8, gait="trot", target_speed=0.8)        # CpgVecEnv's keywords
    PPO("MlpPolicy", env).learn(200_000)

stable-baselines3 steps its vector environments in its own convention, which differs from
Gymnasium's: ``reset()`` returns the observations alone; ``step_async`` then ``step_wait``
returns (obs, rewards, dones, infos) with ``infos`` a list of dicts, one per copy; a copy whose
episode ended is reset **in the same step** (its row of ``obs`` is the new episode's first
observation, the last one is in ``infos[i]["terminal_observation"]``, and
``infos[i]["TimeLimit.truncated"]`` says whether the episode was cut at ``duration`` rather than
ended by a fall). This class gives that on top of ``CpgVecEnv``'s Rust copies (stepped in
parallel, the GIL released): the ended copies are reset right after the step, each from its own
seed sequence as the next step would have done. Every info of ``CpgEnv`` (``t``,
``forward_speed_mps``, ``power_w``, ``cost_of_transport``, ``fell``, ``physics_error`` when
set) is in each copy's dict.

When stable-baselines3 is installed the class derives from its ``VecEnv`` (so ``VecNormalize``,
``VecMonitor``, ``VecVideoRecorder`` and the algorithms accept it); without it the class has the
same methods, for tools that only duck-type the interface.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .env import ACTION_DIM, CpgVecEnv

try:  # pragma: no cover - depends on what is installed
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv as _Base
except Exception:  # noqa: BLE001 - any failure to import it means "not available"
    _Base = object


class Sb3VecEnv(_Base):
    """``num_envs`` quadruped copies in stable-baselines3's ``VecEnv`` convention."""

    def __init__(self, num_envs: int, **kwargs: Any):
        self.venv = CpgVecEnv(num_envs, **kwargs)
        self._core = self.venv._env
        self.num_envs = self.venv.num_envs
        self.observation_space = self.venv.single_observation_space
        self.action_space = self.venv.single_action_space
        self.render_mode = self.venv.render_mode
        self.metadata = self.venv.metadata
        self._seed: int | None = None
        self._actions: np.ndarray | None = None
        self.reset_infos = [{} for _ in range(self.num_envs)]

    # -- the stepping protocol -------------------------------------------------------------
    def seed(self, seed: int | None = None) -> list[int | None]:
        """The seed of the next ``reset()``: copy i gets ``seed + i``."""
        self._seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def reset(self) -> np.ndarray:
        obs, _ = self.venv.reset(seed=self._seed)
        self._seed = None
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        a = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, ACTION_DIM)
        self._actions = a

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        obs, rew, term, trunc, infos = self.venv.step(self._actions)
        self._actions = None
        dones = term | trunc
        out = []
        for i in range(self.num_envs):
            info = {k: infos[k][i] for k in ("t", "forward_speed_mps", "power_w", "cost_of_transport", "fell")}
            info = {k: (v.item() if hasattr(v, "item") else v) for k, v in info.items()}
            if "physics_error" in infos and infos["_physics_error"][i]:
                info["physics_error"] = infos["physics_error"][i]
            if dones[i]:
                info["terminal_observation"] = obs[i].copy()
                info["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
            out.append(info)
        if dones.any():
            idx, first = self._core.reset_done()
            obs = obs.copy()
            for j, i in enumerate(idx):
                obs[i] = first.reshape(len(idx), -1)[j]
        return obs, rew.astype(np.float32), dones, out

    def step(self, actions: np.ndarray):
        self.step_async(actions)
        return self.step_wait()

    def close(self) -> None:
        self.venv.close()

    # -- the attribute protocol (every copy shares one configuration) ----------------------
    def _indices(self, indices: None | int | Sequence[int]) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.venv, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError(f"set_attr({attr_name!r}): the copies share one configuration; make a new Sb3VecEnv instead")

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        if method_name == "render":
            frames = self.venv.render()
            return [frames[i] for i in self._indices(indices)] if frames is not None else [None] * len(self._indices(indices))
        raise AttributeError(f"env_method({method_name!r}): not available on the Rust copies")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.venv.render()
        return list(frames) if frames is not None else [None] * self.num_envs

    def render(self, mode: str | None = None):
        """The copies' images tiled in a grid (stable-baselines3's ``VecEnv.render``)."""
        images = [im for im in self.get_images() if im is not None]
        if not images:
            return None
        cols = int(np.ceil(np.sqrt(len(images))))
        rows = int(np.ceil(len(images) / cols))
        h, w, c = images[0].shape
        grid = np.zeros((rows * h, cols * w, c), np.uint8)
        for k, im in enumerate(images):
            r, q = divmod(k, cols)
            grid[r * h : (r + 1) * h, q * w : (q + 1) * w] = im
        return grid

    @property
    def unwrapped(self):
        return self
