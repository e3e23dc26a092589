"""The Gymnasium environments: Gymnasium's own checker, determinism, a random policy, the vector
form against single copies, and errors."""

import os
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import quadcpg  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402


def test_check_env_passes():
    with warnings.catch_warnings():
        # Velocities and joint angles have no bounds: Gymnasium warns about infinite limits.
        warnings.simplefilter("ignore", UserWarning)
        check_env(quadcpg.CpgEnv(gait="trot", duration=2), skip_render_check=True)
        check_env(gym.make("quadcpg/Cpg-v0", gait="walk", duration=2).unwrapped, skip_render_check=True)


def episode(seed, steps=100, action_seed=0, **kw):
    env = quadcpg.CpgEnv(gait="trot", duration=5, **kw)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    out, rewards = [obs], []
    for _ in range(steps):
        obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 8))
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


def test_the_same_seed_gives_the_same_trajectory():
    a, ra = episode(3)
    b, rb = episode(3)
    assert np.array_equal(a, b) and np.array_equal(ra, rb)
    c, _ = episode(4)
    assert not np.array_equal(a, c)


def test_a_random_policy_for_1000_steps():
    env = quadcpg.CpgEnv(gait="walk", duration=8)
    env.action_space.seed(0)
    obs, _ = env.reset(seed=0)
    episodes, falls = 1, 0
    for _ in range(1000):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        assert obs.dtype == np.float32 and obs.shape == (quadcpg.env.OBS_DIM,)
        assert np.all(np.isfinite(obs)) and np.isfinite(r)
        assert env.observation_space.contains(obs)
        assert r <= 1.0
        for key in ["t", "forward_speed_mps", "power_w", "cost_of_transport", "fell"]:
            assert key in info
        if term or trunc:
            falls += int(term)
            episodes += 1
            obs, _ = env.reset()
    # 1000 steps of 20 ms are 20 s: at least two 8 s episodes ended.
    assert episodes >= 3


def test_the_zero_action_keeps_the_designed_gait():
    # The designed trot (zero action) goes at its preset's speed; the speed over the last 2 s
    # agrees with the plain run's mean over its analysis window within 5 %.
    env = quadcpg.CpgEnv(gait="trot", duration=8)
    env.reset(seed=1)
    speeds = []
    for _ in range(env.max_steps):
        _, _, term, trunc, info = env.step(np.zeros(8))
        assert not term
        speeds.append(info["forward_speed_mps"])
    v = float(np.mean(speeds[-100:]))
    s = quadcpg.run(gait="trot", duration=8)
    assert abs(v - s["mean_forward_speed_mps"]) < 0.05 * s["mean_forward_speed_mps"], (v, s["mean_forward_speed_mps"])


def test_the_vector_env_is_single_envs_side_by_side():
    n = 3
    venv = quadcpg.CpgVecEnv(n, gait="trot", duration=0.4)
    singles = [quadcpg.CpgEnv(gait="trot", duration=0.4) for _ in range(n)]
    obs, _ = venv.reset(seed=10)
    assert obs.shape == (n, quadcpg.env.OBS_DIM) and venv.observation_space.contains(obs)
    for i, e in enumerate(singles):
        o, _ = e.reset(seed=10 + i)
        assert np.array_equal(obs[i], o)
    rng = np.random.default_rng(1)
    done = [False] * n
    autoresets = 0
    for _ in range(45):
        acts = rng.uniform(-1, 1, (n, 8))
        obs, rew, term, trunc, infos = venv.step(acts)
        assert rew.shape == (n,) and term.dtype == bool and "forward_speed_mps" in infos
        for i, e in enumerate(singles):
            if done[i]:
                o, r = e.reset()[0], 0.0
                done[i] = False
                autoresets += 1
            else:
                o, r, t1, t2, info = e.step(acts[i])
                assert (t1, t2) == (term[i], trunc[i])
                # The vector's infos carry every key of the single env's, copy by copy.
                for k, v in info.items():
                    assert infos["_" + k][i] and infos[k][i] == v, (k, infos[k][i], v)
                done[i] = t1 or t2
            assert np.array_equal(obs[i], o) and rew[i] == r
    assert autoresets >= n


def test_bad_input_raises():
    with pytest.raises(ValueError, match="control_dt"):
        quadcpg.CpgEnv(control_dt=-1)
    with pytest.raises(TypeError, match="no_such"):
        quadcpg.CpgEnv(no_such=1)
    with pytest.raises(ValueError, match="gait"):
        quadcpg.CpgEnv(gait="gallopp")
    env = quadcpg.CpgEnv(gait="trot", duration=1)
    with pytest.raises(ValueError, match="reset"):
        env.step(np.zeros(8))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.zeros(5))
    with pytest.raises(ValueError, match="num_envs"):
        quadcpg.CpgVecEnv(0)


def test_episodes_are_recorded(tmp_path):
    env = quadcpg.CpgEnv(gait="trot", duration=0.5, record_dir=str(tmp_path / "eps"))
    for seed in (0, 1):
        env.reset(seed=seed)
        while True:
            _, _, term, trunc, _ = env.step(np.zeros(8))
            if term or trunc:
                break
    files = env.recordings
    assert len(files) == 2 and all(f.endswith(".mcap") for f in files)
    for f in files:
        data = open(f, "rb").read()
        # A finished MCAP file starts and ends with the magic.
        assert data[:8] == b"\x89MCAP0\r\n" and data[-8:] == b"\x89MCAP0\r\n", f


def test_import_quadcpg_registers_the_env_in_a_fresh_interpreter():
    # `import quadcpg` alone (not quadcpg.env) makes "quadcpg/Cpg-v0" known to gymnasium.
    import subprocess
    import sys

    code = "import gymnasium as gym, quadcpg; e = gym.make('quadcpg/Cpg-v0', duration=1); print(type(e.unwrapped).__name__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "CpgEnv"


def test_nan_or_infinite_actions_are_refused():
    env = quadcpg.CpgEnv(gait="trot", duration=1)
    env.reset(seed=0)
    for bad in (np.nan, np.inf):
        a = np.zeros(8)
        a[3] = bad
        with pytest.raises(ValueError, match="element 3"):
            env.step(a)
    env.step(np.full(8, 5.0))  # finite but out of range: clipped, as documented
    env.close()


def test_a_pickled_or_copied_env_steps_as_the_original():
    import copy
    import pickle

    env = quadcpg.CpgEnv(gait="trot", duration=2)
    env.reset(seed=3)
    env.reset()  # a second episode, its seed drawn from the first's
    rng = np.random.default_rng(7)
    for _ in range(15):
        env.step(rng.uniform(-1, 1, 8))
    copies = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]
    for _ in range(10):
        a = rng.uniform(-1, 1, 8)
        o, r, t1, t2, _ = env.step(a)
        for c in copies:
            oc, rc, c1, c2, _ = c.step(a)
            assert np.array_equal(o, oc) and r == rc and (t1, t2) == (c1, c2)


def _renderable(env):
    """The env's first frame, or a skip naming what is missing where no GL backend exists."""
    try:
        return env.render()
    except RuntimeError as e:
        if "could not create" in str(e):
            pytest.skip(f"no OpenGL backend on this machine: {e}")
        raise


def test_render_rgb_array_shows_the_robot_moving():
    env = quadcpg.CpgEnv(gait="trot", duration=2, render_mode="rgb_array", render_width=160, render_height=120)
    assert "rgb_array" in env.metadata["render_modes"] and env.metadata["render_fps"] == 50
    env.reset(seed=0)
    first = _renderable(env)
    assert first.shape == (120, 160, 3) and first.dtype == np.uint8
    # Not a blank image: the scene has more than one colour.
    assert first.reshape(-1, 3).std(axis=0).max() > 5
    for _ in range(10):
        env.step(np.zeros(8))
    later = env.render()
    # The legs moved (the camera follows the base, so the background barely changes): the
    # frames differ in a good number of pixels.
    changed = np.any(first != later, axis=2).mean()
    assert changed > 0.005, changed
    env.close()


def test_record_video_writes_a_file(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = gym.make("quadcpg/Cpg-v0", gait="trot", duration=0.5, render_mode="rgb_array", render_width=160, render_height=120)
    env = RecordVideo(env, str(tmp_path), episode_trigger=lambda i: True, disable_logger=True)
    env.reset(seed=0)
    _renderable(env.unwrapped)
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(np.zeros(8))
        done = term or trunc
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000, videos


def test_the_vector_env_renders_records_and_pickles(tmp_path):
    import pickle

    venv = quadcpg.CpgVecEnv(2, gait="trot", duration=0.3, render_mode="rgb_array", render_width=80, render_height=60, record_dir=str(tmp_path))
    venv.reset(seed=5)
    frames = _renderable(venv)
    assert len(frames) == 2 and all(f.shape == (60, 80, 3) for f in frames)
    rng = np.random.default_rng(2)
    for _ in range(20):
        venv.step(rng.uniform(-1, 1, (2, 8)))
    # 0.3 s episodes of 15 steps: each copy finished one by now.
    rec = venv.recordings
    assert len(rec) == 2 and all(len(r) >= 1 and r[0].endswith(".mcap") for r in rec), rec
    # A pickled vector is recreated from its configuration at its last seeded reset: its next
    # steps equal a fresh vector's reset with that seed.
    copy = pickle.loads(pickle.dumps(venv))
    fresh = quadcpg.CpgVecEnv(2, gait="trot", duration=0.3)
    fresh.reset(seed=5)
    for _ in range(10):
        a = rng.uniform(-1, 1, (2, 8))
        o, r, t1, t2, _ = fresh.step(a)
        oc, rc, c1, c2, _ = copy.step(a)
        assert np.array_equal(o, oc) and np.array_equal(r, rc) and np.array_equal(t1, c1) and np.array_equal(t2, c2)
    for e in (venv, copy, fresh):
        e.close()


def test_observation_bounds_hold_under_random_actions():
    # The bounds are finite where the physics bounds an entry; random actions at full reach,
    # through whole episodes with falls, never leave them.
    env = quadcpg.CpgEnv(gait="walk", duration=4, amplitude_range=0.9, frequency_range=0.5)
    lo, hi = env.observation_space.low, env.observation_space.high
    names = quadcpg.env.OBS_NAMES
    finite = {n for n, a, b in zip(names, lo, hi) if np.isfinite(a) and np.isfinite(b)}
    assert {"gravity_z", "q_LF_knee", "contact_RH", "cos_phase_LH", "cmd_forward_speed"} <= finite
    assert "vel_forward" not in finite and "qd_LF_hip" not in finite
    env.action_space.seed(1)
    env.reset(seed=1)
    for _ in range(600):
        obs, _, term, trunc, _ = env.step(env.action_space.sample())
        bad = [n for n, x, a, b in zip(names, obs, lo, hi) if not a <= x <= b]
        assert not bad, (bad, obs)
        if term or trunc:
            env.reset()


def test_render_without_a_mode_and_a_bad_mode():
    with pytest.raises(ValueError, match="render_mode"):
        quadcpg.CpgEnv(render_mode="video")
    env = quadcpg.CpgEnv(duration=1)
    env.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert env.render() is None


def test_the_sb3_adapter_resets_in_the_same_step():
    # stable-baselines3's convention over the Rust copies: a copy that ended returns the new
    # episode's first observation in the same step, the last one in terminal_observation; the
    # trajectory otherwise equals CpgVecEnv's (which resets on the next step).
    from quadcpg.sb3 import Sb3VecEnv

    n = 2
    sb = Sb3VecEnv(n, gait="trot", duration=0.2)
    ref = quadcpg.CpgVecEnv(n, gait="trot", duration=0.2)
    sb.seed(4)
    obs = sb.reset()
    obs_ref, _ = ref.reset(seed=4)
    assert np.array_equal(obs, obs_ref) and obs.shape == (n, quadcpg.env.OBS_DIM)
    rng = np.random.default_rng(3)
    ends = 0
    for _ in range(25):
        a = rng.uniform(-1, 1, (n, 8))
        obs, rew, dones, infos = sb.step(a)
        o_ref, r_ref, t_ref, tr_ref, _ = ref.step(a)
        assert len(infos) == n and all("forward_speed_mps" in i and "fell" in i for i in infos)
        assert np.array_equal(dones, t_ref | tr_ref)
        if dones.any():
            ends += 1
            # The reference resets on its next step: give it any action, compare first rows.
            o_next, r0, *_ = ref.step(np.zeros((n, 8)))
            for i in np.flatnonzero(dones):
                assert np.array_equal(infos[i]["terminal_observation"], o_ref[i])
                assert infos[i]["TimeLimit.truncated"] == bool(tr_ref[i] and not t_ref[i])
                assert np.array_equal(obs[i], o_next[i])
            # Copies that did not end stepped once more in the reference: re-sync both.
            sb.seed(100 + ends)
            obs = sb.reset()
            ref.reset(seed=100 + ends)
        else:
            assert np.array_equal(obs, o_ref)
    assert ends >= 2
    for name in ("step_async", "step_wait", "get_attr", "set_attr", "env_method", "env_is_wrapped", "seed", "close"):
        assert callable(getattr(sb, name))
    sb.close()
    ref.close()


_HUMAN_CHILD = r"""
import os, sys, time
import numpy as np
import gymnasium as gym
import quadcpg
from PIL import ImageGrab

env = gym.make("quadcpg/Cpg-v0", gait="trot", duration=5, render_mode="human")
env.reset(seed=0)
frames = []
for k in range(40):
    env.step(np.zeros(8))
    env.render()
    if k in (4, 39):
        time.sleep(0.5)  # the viewer's own thread draws what sync() handed it
        frames.append(np.asarray(ImageGrab.grab(xdisplay=os.environ["DISPLAY"]).convert("RGB")))
assert env.unwrapped._view.viewer.is_running()
env.close()
np.savez(sys.argv[1], first=frames[0], later=frames[1])
"""


def test_render_human_opens_a_window_that_follows_the_robot(tmp_path):
    """render_mode="human" on a display: MuJoCo's viewer window shows the robot and its picture
    changes as the robot moves. The test starts its own X server (Xvfb, Mesa's GL)."""
    import shutil
    import subprocess
    import sys

    pytest.importorskip("PIL.ImageGrab")
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("no X server to open a window on: install Debian's xvfb to test render_mode='human'")
    r, w = os.pipe()
    server = subprocess.Popen([xvfb, "-displayfd", str(w), "-screen", "0", "800x600x24", "-nolisten", "tcp"], pass_fds=(w,), stderr=subprocess.DEVNULL)
    os.close(w)
    try:
        with os.fdopen(r) as f:
            display = ":" + f.readline().strip()
        env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
        env["DISPLAY"] = display
        out = tmp_path / "frames.npz"
        child = subprocess.run([sys.executable, "-c", _HUMAN_CHILD, str(out)], env=env, capture_output=True, text=True, timeout=120)
        assert child.returncode == 0, child.stderr[-2000:]
        frames = np.load(out)
        first, later = frames["first"], frames["later"]
        assert first.shape == (600, 800, 3)
        # A window with a scene in it (the root window alone is black), and the scene moved.
        lit = first.max(axis=2) > 0
        assert lit.mean() > 0.2, lit.mean()
        assert first[lit].std(axis=0).max() > 5
        changed = np.any(first != later, axis=2).mean()
        assert changed > 0.005, changed
    finally:
        server.terminate()
        server.wait(timeout=10)
