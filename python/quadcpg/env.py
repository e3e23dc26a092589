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
the target speed (1). ``observation_space`` bounds what the physics bounds: gravity's direction,
the cos and sin in [-1, 1], contacts in [0, 1], amplitude ratios >= 0, the target speed v within +-|v|,
and each limited joint's angle within its range widened by 0.2 rad (MuJoCo's limits are soft: a
joint pushed into its limit passes it a little). Velocities, joint rates, unlimited joints'
angles and the amplitude ratios' tops are unbounded (inf): nothing physical bounds them; scale
them by hand or with a running normalisation (e.g. Gymnasium's ``NormalizeObservation``).
Actions outside [-1, 1] are clipped to it; NaN or infinite actions raise ValueError.

``render_mode`` (None)
    ``"rgb_array"``: ``render()`` returns the robot as an (H, W, 3) uint8 image (``render_width``
    × ``render_height``, 640 × 480 by default), drawn by MuJoCo's offscreen renderer (the
    ``mujoco`` bindings, which the package depends on) on the same model and state, the camera
    following the base; headless through EGL (``MUJOCO_GL=egl`` is set when no display is
    present and ``MUJOCO_GL`` is unset; ``osmesa`` works too). ``"human"``: MuJoCo's passive
    viewer window, updated every step (needs a display). ``metadata["render_fps"]`` is
    1 / ``control_dt``, so Gymnasium's ``RecordVideo`` plays the episode in real time.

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



def _obs_space(core) -> spaces.Box:
    # The extension's bounds: finite where the physics bounds an entry (gravity's direction,
    # limited joints' angles, contacts, cos and sin, the commanded speed), infinite where nothing
    # does (velocities, rates, the amplitude ratios' tops); see the module's documentation.
    lo, hi = core.observation_bounds()
    return spaces.Box(np.array(lo, np.float32), np.array(hi, np.float32), dtype=np.float32)


_ACT_SPACE = spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)


RENDER_MODES = ["human", "rgb_array"]


def _mujoco():
    """The ``mujoco`` bindings, with a headless OpenGL backend chosen when there is no display.
    MuJoCo picks its backend when it is first imported, from ``MUJOCO_GL``."""
    import os
    import sys

    if "mujoco" not in sys.modules and not os.environ.get("MUJOCO_GL") and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"
    import mujoco

    return mujoco


class _View:
    """MuJoCo's renderer on a copy of an environment's model, posed from its ``qpos``."""

    def __init__(self, core, mode: str, width: int, height: int):
        import os
        import weakref

        mujoco = _mujoco()
        self.mujoco, self.mode = mujoco, mode
        self.model = mujoco.MjModel.from_binary_path("quadcpg.mjb", {"quadcpg.mjb": bytes(core.model_mjb())})
        self.data = mujoco.MjData(self.model)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self.camera.trackbodyid = int(core.base_body)
        self.camera.azimuth, self.camera.elevation = 135.0, -20.0
        self.camera.distance = 0.0  # set from the base's height at the first frame
        self.renderer = self.viewer = None
        self._placed = False
        backend = os.environ.get("MUJOCO_GL", "(unset: GLFW, which needs a display)")
        try:
            if mode == "rgb_array":
                g = self.model.vis.global_
                g.offwidth, g.offheight = max(g.offwidth, width), max(g.offheight, height)
                self.renderer = mujoco.Renderer(self.model, height, width)
            else:
                import mujoco.viewer

                self.viewer = mujoco.viewer.launch_passive(self.model, self.data, show_left_ui=False, show_right_ui=False)
                with self.viewer.lock():
                    # The window follows the base as the offscreen frames do (the user may turn it).
                    self.viewer.cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
                    self.viewer.cam.trackbodyid = self.camera.trackbodyid
                    self.viewer.cam.azimuth, self.viewer.cam.elevation = self.camera.azimuth, self.camera.elevation
        except Exception as e:  # noqa: BLE001 - every backend failure says the same thing
            what = "a display for render_mode='human'" if mode == "human" else f"an OpenGL backend (MUJOCO_GL={backend})"
            raise RuntimeError(
                f"render: could not create {what}: {type(e).__name__}: {e}. Headless rendering needs Mesa's EGL "
                "(Debian: libegl1 libegl-mesa0 libgl1-mesa-dri) with MUJOCO_GL=egl, or OSMesa (libosmesa6) with "
                "MUJOCO_GL=osmesa, set before mujoco is first imported"
            ) from e
        # Close before the interpreter tears the GL modules down (else EGL complains at exit).
        self._finalizer = weakref.finalize(self, _View._close, self.renderer, self.viewer)

    @staticmethod
    def _close(renderer, viewer):
        if renderer is not None:
            renderer.close()
        if viewer is not None:
            viewer.close()
            # close() only asks the viewer's thread to stop; wait until it has destroyed its
            # window (its simulate object is then gone), or an exit right after would tear GLFW
            # down under a frame being swapped (GLXBadDrawable, a segfault).
            import time

            deadline = time.monotonic() + 5.0
            while viewer._sim() is not None and time.monotonic() < deadline:
                time.sleep(0.01)

    def close(self):
        self._finalizer()

    def _pose(self, qpos):
        if qpos is not None:
            self.data.qpos[:] = qpos
        self.mujoco.mj_forward(self.model, self.data)
        if self.camera.distance == 0.0:
            self.camera.distance = max(1.0, 4.0 * float(self.data.xpos[self.camera.trackbodyid][2]))

    def draw(self, qpos):
        mujoco = self.mujoco
        if self.viewer is not None:
            if self.viewer.is_running():
                # The viewer's thread reads the same data: pose it under the viewer's lock.
                with self.viewer.lock():
                    self._pose(qpos)
                    if not self._placed:  # once: after that the distance is the user's
                        self.viewer.cam.distance, self._placed = self.camera.distance, True
                self.viewer.sync()
            return None
        self._pose(qpos)
        self.renderer.update_scene(self.data, camera=self.camera)
        return self.renderer.render()


def _check_render_mode(mode):
    if mode is not None and mode not in RENDER_MODES:
        raise ValueError(f"render_mode: expected one of {RENDER_MODES} or None, got {mode!r}")
    return mode


def _seed_of(seed: int | None) -> int | None:
    if seed is None:
        return None
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    return int(seed)


class CpgEnv(gym.Env):
    """One quadruped whose CPG an agent modulates; see the module's documentation."""

    metadata = {"render_modes": RENDER_MODES, "render_fps": 50}

    def __init__(self, render_mode: str | None = None, render_width: int = 640, render_height: int = 480, **kwargs: Any):
        self._kwargs = dict(kwargs, render_mode=render_mode, render_width=render_width, render_height=render_height)
        self.render_mode = _check_render_mode(render_mode)
        self._render_size = (int(render_width), int(render_height))
        self._view: _View | None = None
        self._env = _core.Env(**kwargs)
        # What makes this env's state, for pickling and deep copies: the resets since the last
        # one with an explicit seed (each later seed comes from that one) and the current
        # episode's actions. A copy is rebuilt from the configuration and replays them: the
        # simulation is deterministic, so its next steps equal the original's bit for bit.
        self._resets: list[int | None] = []
        self._actions: list[np.ndarray] = []
        self.observation_space = _obs_space(self._env)
        self.action_space = _ACT_SPACE
        self.control_dt: float = self._env.control_dt
        self.max_steps: int = self._env.max_steps
        self.mass_kg: float = self._env.mass_kg
        self.metadata = {**type(self).metadata, "render_fps": round(1.0 / self.control_dt)}

    def render(self):
        """The robot now: an (H, W, 3) uint8 array (``render_mode="rgb_array"``), or the viewer
        window updated (``"human"``); None without a render mode, as Gymnasium's envs do."""
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: make the env with render_mode='rgb_array' or 'human'")
            return None
        if self._view is None:
            self._view = _View(self._env, self.render_mode, *self._render_size)
        return self._view.draw(self._env.qpos)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs = self._env.reset(_seed_of(seed))
        if seed is not None:
            self._resets = []
        self._resets.append(seed)
        self._actions = []
        if self.render_mode == "human":
            self.render()
        return obs, {}

    def __getstate__(self):
        return {"kwargs": self._kwargs, "resets": list(self._resets), "actions": [a.copy() for a in self._actions]}

    def __setstate__(self, state):
        # A copy records nothing: two environments writing one `record_dir` would clash.
        # The replay draws nothing; the copy renders as the original from then on.
        kwargs = {k: v for k, v in state["kwargs"].items() if k != "record_dir"}
        mode = kwargs.pop("render_mode", None)
        self.__init__(**kwargs)
        for s in state["resets"]:
            self.reset(seed=s)
        for a in state["actions"]:
            self.step(a)
        self.render_mode = mode
        self._kwargs["render_mode"] = mode

    @property
    def recordings(self) -> list[str]:
        """The MCAP files of the episodes finished so far (with ``record_dir``)."""
        return self._env.recordings

    def close(self):
        self._env.close()
        if self._view is not None:
            self._view.close()
            self._view = None

    def step(self, action):
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (ACTION_DIM,):
            raise ValueError(f"action: expected {ACTION_DIM} numbers, got shape {np.shape(action)}")
        obs, reward, terminated, truncated, info = self._env.step(a)
        self._actions.append(a.copy())
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), bool(terminated), bool(truncated), info


class CpgVecEnv(VectorEnv):
    """``num_envs`` copies of ``CpgEnv`` stepped in parallel in Rust (one model, prepared once).

    Episodes that end are reset on the next step (Gymnasium's next-step autoreset): that step
    returns the new episode's first observation with reward 0. ``reset(seed=s)`` gives copy i
    the seed ``s + i``. ``infos`` has ``CpgEnv``'s info keys, each an array over the copies with
    its ``_key`` mask. ``render()`` (``render_mode="rgb_array"``) returns one image per copy;
    ``recordings`` lists each copy's MCAP files (with ``record_dir``). Pickling recreates the
    vector from its configuration and its last ``reset(seed=...)``: the copy starts where the
    original's episodes started, not where they are now (replaying every step since would grow
    without bound under autoreset; subprocess vector envs pickle an env factory, not a running
    vector). ``CpgEnv`` pickles its exact state.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, render_mode: str | None = None, render_width: int = 640, render_height: int = 480, **kwargs: Any):
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be at least 1, got {num_envs}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: a vector env renders 'rgb_array' (one image per copy) or None, got {render_mode!r}")
        self._kwargs = dict(kwargs, render_mode=render_mode, render_width=render_width, render_height=render_height)
        self.render_mode = render_mode
        self._render_size = (int(render_width), int(render_height))
        self._view: _View | None = None
        self._last_seed: int | None = None
        self._env = _core.VecEnv(int(num_envs), **kwargs)
        self.num_envs = int(num_envs)
        self.single_observation_space = _obs_space(self._env)
        self.single_action_space = _ACT_SPACE
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(_ACT_SPACE, self.num_envs)
        self.control_dt: float = self._env.control_dt
        self.max_steps: int = self._env.max_steps
        self.metadata = {**type(self).metadata, "render_fps": round(1.0 / self.control_dt)}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._np_random, self._np_random_seed = gym.utils.seeding.np_random(seed)
            self._last_seed = seed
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

    def render(self):
        """One (H, W, 3) uint8 image per copy (``render_mode="rgb_array"``), else None."""
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: make the env with render_mode='rgb_array'")
            return None
        if self._view is None:
            self._view = _View(self._env, self.render_mode, *self._render_size)
        return tuple(self._view.draw(self._env.qpos(i)) for i in range(self.num_envs))

    @property
    def recordings(self) -> list[list[str]]:
        """Each copy's MCAP files of the episodes finished so far (with ``record_dir``)."""
        return self._env.recordings

    def close_extras(self, **kwargs):
        self._env.close()
        if self._view is not None:
            self._view.close()
            self._view = None

    def __getstate__(self):
        return {"num_envs": self.num_envs, "kwargs": self._kwargs, "seed": self._last_seed}

    def __setstate__(self, state):
        kwargs = {k: v for k, v in state["kwargs"].items() if k != "record_dir"}
        self.__init__(state["num_envs"], **kwargs)
        if state["seed"] is not None:
            self.reset(seed=state["seed"])


# `gymnasium.make("quadcpg/Cpg-v0", gait="walk", ...)`.
if "quadcpg/Cpg-v0" not in gym.registry:
    gym.register(id="quadcpg/Cpg-v0", entry_point="quadcpg.env:CpgEnv")


def _env_signatures():
    # `inspect.signature(CpgEnv)` and `help(CpgEnv)` list every keyword, from the extension's
    # table (the run's keywords document themselves with the CLI's help texts).
    import inspect

    from . import _signature

    sig, params = _signature("CpgEnv")
    kw = inspect.Parameter.KEYWORD_ONLY
    render = [
        inspect.Parameter("render_mode", kw, default=None, annotation="str | None"),
        inspect.Parameter("render_width", kw, default=640, annotation="int"),
        inspect.Parameter("render_height", kw, default=480, annotation="int"),
    ]
    params += (
        "\nrender_mode : str | None = None\n    'rgb_array' (render() returns an image) or 'human' (a viewer window; CpgEnv only)."
        "\nrender_width : int = 640\n    The image's width, pixels.\nrender_height : int = 480\n    The image's height, pixels."
    )
    this = inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD)
    n = inspect.Parameter("num_envs", inspect.Parameter.POSITIONAL_OR_KEYWORD, annotation="int")
    CpgEnv.__init__.__signature__ = sig.replace(parameters=[this, *render, *sig.parameters.values()])
    CpgVecEnv.__init__.__signature__ = sig.replace(parameters=[this, n, *render, *sig.parameters.values()])
    for cls in (CpgEnv, CpgVecEnv):
        cls.__doc__ = (cls.__doc__ or "") + "\n\nParameters\n----------\n" + params + "\n"


_env_signatures()
