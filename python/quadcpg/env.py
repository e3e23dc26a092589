"""Gymnasium environments: a learning agent modulates quadcpg's designed CPG, leg by leg.

``CpgEnv`` is one simulated quadruped; ``CpgVecEnv(n)`` steps ``n`` copies in parallel in Rust
(the GIL released). Both take the keyword arguments of ``quadcpg.run`` (``gait``, ``duration``
= the episode length, ``terrain``, ``model``, ``config={...}``, ...) and these of their own:

``control_dt`` (0.02 s)
    how long an action holds (rounded to whole control ticks of the run, 2 ms by default).
``target_speed`` (0.5 m/s), ``speed_tolerance`` (0.25 m/s), ``energy_weight`` (0.1)
    the reward, per step: ``exp(-((v - target_speed) / speed_tolerance)**2)
    - energy_weight * P / (m g max(target_speed, 0.1))``, with v the step's mean forward speed
    and P its mean mechanical power sum|tau * qdot|: speed tracking minus the step's cost of
    transport.
``amplitude_range`` (0.5), ``frequency_range`` (0.3)
    the action's reach (below).
``record_dir`` (None)
    record every episode as an MCAP file there (``episode-NNNNN-seed-S.mcap``, 50 Hz: the robot,
    joints, contacts, CPG; open it in Foxglove, or ``quadcpg replay FILE --rrd out.rrd`` for
    Rerun); ``CpgVecEnv`` gives copy i the folder ``copy-II``. A file is finished when its episode
    ends, at the next reset, or at ``close()``; ``env.recordings`` lists them.

The action is 8 numbers in [-1, 1] (CPG-RL's action space, Bellegarda & Ijspeert, RA-L 2022):
four amplitudes ``a`` then four frequencies ``f`` for the legs LF, RF, LH, RH. Oscillator i's
amplitude is driven to ``1 + amplitude_range * a[i]`` times its designed value (and its leg's
stroke with it), its natural frequency moved by ``frequency_range * f[i]`` times the gait's
locked rhythm. The coupling stays the designed one, so the gait's phase locking acts all along;
the zero action is the designed gait (a plain ``quadcpg.run``, bit for bit).

The observation (``OBS_NAMES``, 50 float32): gravity in the base frame (3), base velocity in
its heading frame (3), base angular velocity (3), joint angles and rates (24), foot contacts
(4), oscillator amplitudes over their designed values (4), oscillator phases as cos, sin (8),
the target speed (1).

An episode terminates on a fall (the run's fall rule) or diverged physics (``info["physics_error"]``)
and is truncated at ``duration``. ``info`` has ``t``, ``forward_speed_mps``, ``power_w``,
``cost_of_transport`` and ``fell``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _core

OBS_DIM: int = _core.OBS_DIM
ACTION_DIM: int = _core.ACTION_DIM
OBS_NAMES: list[str] = list(_core.OBS_NAMES)



def _obs_space() -> spaces.Box:
    # Bounded entries get their bounds (gravity's direction, contacts, cos and sin); the rest
    # (velocities, angles, amplitudes) are unbounded.
    lo = np.full(OBS_DIM, -np.inf, np.float32)
    hi = np.full(OBS_DIM, np.inf, np.float32)
    for i, name in enumerate(OBS_NAMES):
        if name.startswith(("gravity_", "cos_phase_", "sin_phase_")):
            lo[i], hi[i] = -1.0, 1.0
        elif name.startswith("contact_"):
            lo[i], hi[i] = 0.0, 1.0
        elif name.startswith("amp_"):
            lo[i] = 0.0
    return spaces.Box(lo, hi, dtype=np.float32)


_OBS_SPACE = _obs_space()
_ACT_SPACE = spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)


def _seed_of(seed: int | None) -> int | None:
    if seed is None:
        return None
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    return int(seed)


class CpgEnv(gym.Env):
    """One quadruped whose CPG an agent modulates; see the module's documentation."""

    metadata = {"render_modes": []}

    def __init__(self, **kwargs: Any):
        self._kwargs = dict(kwargs)
        self._env = _core.Env(**kwargs)
        # What makes this env's state, for pickling and deep copies: the resets since the last
        # one with an explicit seed (each later seed comes from that one) and the current
        # episode's actions. A copy is rebuilt from the configuration and replays them: the
        # simulation is deterministic, so its next steps equal the original's bit for bit.
        self._resets: list[int | None] = []
        self._actions: list[np.ndarray] = []
        self.observation_space = _OBS_SPACE
        self.action_space = _ACT_SPACE
        self.control_dt: float = self._env.control_dt
        self.max_steps: int = self._env.max_steps
        self.mass_kg: float = self._env.mass_kg

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs = self._env.reset(_seed_of(seed))
        if seed is not None:
            self._resets = []
        self._resets.append(seed)
        self._actions = []
        return obs, {}

    def __getstate__(self):
        return {"kwargs": self._kwargs, "resets": list(self._resets), "actions": [a.copy() for a in self._actions]}

    def __setstate__(self, state):
        # A copy records nothing: two environments writing one `record_dir` would clash.
        kwargs = {k: v for k, v in state["kwargs"].items() if k != "record_dir"}
        self.__init__(**kwargs)
        for s in state["resets"]:
            self.reset(seed=s)
        for a in state["actions"]:
            self.step(a)

    @property
    def recordings(self) -> list[str]:
        """The MCAP files of the episodes finished so far (with ``record_dir``)."""
        return self._env.recordings

    def close(self):
        self._env.close()

    def step(self, action):
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (ACTION_DIM,):
            raise ValueError(f"action: expected {ACTION_DIM} numbers, got shape {np.shape(action)}")
        obs, reward, terminated, truncated, info = self._env.step(a)
        self._actions.append(a.copy())
        return obs, float(reward), bool(terminated), bool(truncated), info


class CpgVecEnv(VectorEnv):
    """``num_envs`` copies of ``CpgEnv`` stepped in parallel in Rust (one model, prepared once).

    Episodes that end are reset on the next step (Gymnasium's next-step autoreset): that step
    returns the new episode's first observation with reward 0. ``reset(seed=s)`` gives copy i
    the seed ``s + i``. ``infos`` has ``forward_speed_mps`` per copy.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, **kwargs: Any):
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be at least 1, got {num_envs}")
        self._env = _core.VecEnv(int(num_envs), **kwargs)
        self.num_envs = int(num_envs)
        self.single_observation_space = _OBS_SPACE
        self.single_action_space = _ACT_SPACE
        self.observation_space = batch_space(_OBS_SPACE, self.num_envs)
        self.action_space = batch_space(_ACT_SPACE, self.num_envs)
        self.control_dt: float = self._env.control_dt
        self.max_steps: int = self._env.max_steps

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._np_random, self._np_random_seed = gym.utils.seeding.np_random(seed)
        return self._env.reset(_seed_of(seed)), {}

    def step(self, actions):
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, ACTION_DIM):
            raise ValueError(f"actions: expected shape ({self.num_envs}, {ACTION_DIM}), got {a.shape}")
        obs, rew, term, trunc, raw = self._env.step(a)
        # Gymnasium's vector convention: each key an array over the copies, with its "_key" mask
        # of the copies that have it (physics_error only where a copy's physics diverged).
        infos = {}
        every = np.ones(self.num_envs, dtype=bool)
        for k in ("t", "forward_speed_mps", "power_w", "cost_of_transport", "fell"):
            infos[k] = raw[k]
            infos["_" + k] = every
        errors = raw["physics_error"]
        if any(e is not None for e in errors):
            infos["physics_error"] = np.array(errors, dtype=object)
            infos["_physics_error"] = np.array([e is not None for e in errors])
        return obs, rew, term, trunc, infos


# `gymnasium.make("quadcpg/Cpg-v0", gait="walk", ...)`.
if "quadcpg/Cpg-v0" not in gym.registry:
    gym.register(id="quadcpg/Cpg-v0", entry_point="quadcpg.env:CpgEnv")
