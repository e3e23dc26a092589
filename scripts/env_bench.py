#!/usr/bin/env python3
"""Environment steps per second: quadcpg.CpgEnv and CpgVecEnv against the same control loop
written in Python over the official `mujoco` bindings (BENCHMARKS.md, the Python environment).

    python3 scripts/env_bench.py [--steps 3000] [--repeat 5] [--vec 2,4,8] [--json PATH]

Every side runs the default trot on the built-in model (models/quadruped.xml) with the same
pre-drawn random actions (uniform in [-1, 1], so the policy costs nothing), 20 ms per step,
10 control ticks of 2 ms each, and resets when an episode ends. The Python loop does per tick
what quadcpg's does for the trot: the CPG's RK4 step (four Stuart-Landau oscillators, the
designed chain coupling from quadcpg.design, the action's amplitude and frequency modulation,
load feedback from the feet's contact forces); the heading hold (yaw from the trunk's
quaternion), Raibert placement (the heading-frame speed) and the hind pair's footfall shift
(touchdowns against LF's); each leg's foot path and two-link IK; the PD law clamped to the torque
limits; one mj_step; the divergence check (MuJoCo's warnings, joint speeds); the feet's contact
forces (mj_contactForce) with the analyzer's touchdown/liftoff hysteresis, body contact and the
fall rule; the mechanical power. Per step: the 50-number observation and the reward. quadcpg
keeps statistics on top (the gait analyzer's stride records and sums) that this loop does not.
Pure Python scalar code (math), which is faster than NumPy on arrays of four.
"""

import argparse
import cmath
import json
import math
import os
import pathlib
import statistics
import sys
import time

# NumPy's OpenBLAS threads busy-wait after a call and would take a core from whichever side runs
# next (on this 2-core machine): one BLAS thread for every side alike.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
TAU = 2 * math.pi


# Steps run before each timed stretch, on every side (first-touch page faults, a vector env's
# worker threads starting): 50 steps, 1 s of simulated time.
WARMUP = 50


def actions(n, seed=0):
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (n, 8))


def bench_quadcpg(steps, acts):
    import quadcpg

    env = quadcpg.CpgEnv(gait="trot")
    env.reset(seed=0)
    for k in range(WARMUP):
        env.step(acts[k])
    t0 = time.perf_counter()
    for k in range(steps):
        _, _, term, trunc, _ = env.step(acts[k])
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t0)


def bench_vec(n, steps, acts):
    import quadcpg

    env = quadcpg.CpgVecEnv(n, gait="trot")
    env.reset(seed=0)
    batch = [acts[(k * n) % (len(acts) - n) : (k * n) % (len(acts) - n) + n] for k in range(steps // n)]
    for a in batch[: max(1, WARMUP // n)]:
        env.step(a)
    t0 = time.perf_counter()
    for a in batch:
        env.step(a)
    return len(batch) * n / (time.perf_counter() - t0)


def _process_worker(steps, start, out):
    acts = actions(steps + 64, seed=1)
    start.wait()
    out.put(bench_quadcpg(steps, acts))


def bench_processes(k, steps):
    """k independent processes, each stepping one CpgEnv, started together: their summed rate
    is what this machine gives k parallel copies with nothing shared (the vector env's ceiling)."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    start, out = ctx.Event(), ctx.Queue()
    procs = [ctx.Process(target=_process_worker, args=(steps, start, out)) for _ in range(k)]
    for p in procs:
        p.start()
    time.sleep(1.0)  # every process imported quadcpg and built its env
    start.set()
    rates = [out.get() for _ in procs]
    for p in procs:
        p.join()
    return sum(rates)


class PythonLoop:
    """The control loop in Python over the official bindings."""

    def __init__(self):
        import mujoco
        import quadcpg

        self.mj = mujoco
        self.m = mujoco.MjModel.from_xml_path(str(ROOT / "models" / "quadruped.xml"))
        self.d = mujoco.MjData(self.m)
        d = quadcpg.design(gait="trot")
        self.mu, self.b = d["mu"], d["b"]
        self.omega = list(d["omega"])
        self.k = list(d["k"])
        self.r0 = list(d["amplitudes"])
        self.rhythm = d["locked_frequency"]
        self.locked = [complex(*z) for z in d["locked_state"]]
        # The trot preset of the built-in model (src/gait/table.rs).
        self.duty, self.step_len, self.step_h, self.body_h = 0.5, 0.15, 0.05, 0.26
        self.kp, self.kd, self.load_gain = 200.0, 3.0, 0.2
        self.heading_gain, self.placement_gain, self.footfall_gain = 1.0, 0.3, 0.1
        self.footfall_target = [0.0, 0.5, 0.5, 0.0]
        self.on_n, self.off_n, self.max_joint_speed = 5.0, 1.0, 200.0
        legs = ["LF", "RF", "LH", "RH"]
        m = self.m
        jid = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)
        self.qadr = [m.jnt_qposadr[jid(f"{l}_{j}")] for l in legs for j in ("abd", "hip", "knee")]
        self.dadr = [m.jnt_dofadr[jid(f"{l}_{j}")] for l in legs for j in ("abd", "hip", "knee")]
        self.act = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{l}_{j}_motor") for l in legs for j in ("abd", "hip", "knee")]
        self.lim = [tuple(m.actuator_ctrlrange[a]) for a in self.act]
        self.feet = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{l}_foot") for l in legs]
        self.foot_r = float(m.geom_size[self.feet[0]][0])
        self.thigh, self.calf = 0.213, 0.213
        self.mass = float(sum(m.body_mass))
        self.weight = self.mass * 9.81
        self.trunk = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "trunk")
        self.force = np.zeros(6)
        self.floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        self.foot_set = set(self.feet)
        self.trunk_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] == self.trunk}
        self.reset(0)

    def reset(self, seed):
        self.mj.mj_resetData(self.m, self.d)
        rng = np.random.default_rng(seed)
        self.z = [0.1 * abs(z) * cmath.exp(1j * (cmath.phase(z) + 0.2 * (rng.random() - 0.5))) for z in self.locked]
        self.load = [0.0] * 4
        self.stance = [False] * 4
        self.lf_touchdown = None
        self.hind_shift = 0.0
        self.fell = False
        self.yaw0 = 0.0
        self.v_fwd = 0.0
        self.t = 0.0
        # Start from the first targets (a standing pose), as quadcpg does.
        for l in range(4):
            a = min(abs(self.z[l]) / self.r0[l], 1.0)
            x, z, _, _ = self.foot(cmath.phase(self.z[l]), a)
            q1, q2, _, _ = self.ik(x, z, 0.0, 0.0)
            for j, q in enumerate((0.0, q1, q2)):
                self.d.qpos[self.qadr[3 * l + j]] = q
        self.mj.mj_forward(self.m, self.d)

    def field(self, z, dmu, dom, sigma):
        mu, b, om, k = self.mu, self.b, self.omega, self.k
        dz = [complex(mu + dmu[n], om[n] + dom[n]) * z[n] - complex(1.0, b) * (z[n].real ** 2 + z[n].imag ** 2) * z[n] for n in range(4)]
        for e in range(3):
            diff = k[e] * (z[e + 1] - z[e])
            dz[e] += diff
            dz[e + 1] -= diff
        phi_c = math.pi * self.duty
        for n in range(4):
            if sigma[n] != 0.0:
                r = abs(z[n])
                if r > 0.0:
                    dz[n] += complex(0.0, -sigma[n] * math.sin(cmath.phase(z[n]) - phi_c)) * z[n]
        return dz

    def rk4(self, dt, dmu, dom, sigma):
        z = self.z
        k1 = self.field(z, dmu, dom, sigma)
        k2 = self.field([z[n] + 0.5 * dt * k1[n] for n in range(4)], dmu, dom, sigma)
        k3 = self.field([z[n] + 0.5 * dt * k2[n] for n in range(4)], dmu, dom, sigma)
        k4 = self.field([z[n] + dt * k3[n] for n in range(4)], dmu, dom, sigma)
        self.z = [z[n] + dt / 6.0 * (k1[n] + 2 * k2[n] + 2 * k3[n] + k4[n]) for n in range(4)]

    def foot(self, phi, a):
        s = (phi % TAU) / TAU
        d = self.duty
        ln, h = self.step_len * a, self.step_h * a
        z0 = -(self.body_h - self.foot_r)
        if s < d:
            u = s / d
            return ln * (0.5 - u), z0, -ln / (d * TAU), 0.0
        u = (s - d) / (1 - d)
        du = 1 / ((1 - d) * TAU)
        sh, ch = math.sin(math.pi * u), math.cos(math.pi * u)
        return ln * (-0.5 + u - math.sin(TAU * u) / TAU), z0 + h * sh, ln * (1 - math.cos(TAU * u)) * du, h * math.pi * ch * du

    def ik(self, x, z, vx, vz):
        l1, l2 = self.thigh, self.calf
        dd = min(max(math.hypot(x, z), 1e-6), l1 + l2 - 1e-6)
        c2 = max(-1.0, min(1.0, (dd * dd - l1 * l1 - l2 * l2) / (2 * l1 * l2)))
        q2 = -math.acos(c2)
        q1 = math.atan2(-x, -z) - math.atan2(l2 * math.sin(q2), l1 + l2 * c2)
        s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q1 + q2), math.cos(q1 + q2)
        j00, j01, j10, j11 = -l1 * c1 - l2 * c12, -l2 * c12, l1 * s1 + l2 * s12, l2 * s12
        det = j00 * j11 - j01 * j10
        if abs(det) < 1e-9:
            return q1, q2, 0.0, 0.0
        return q1, q2, (j11 * vx - j01 * vz) / det, (-j10 * vx + j00 * vz) / det

    def yaw(self):
        w, x, y, z = self.d.qpos[3:7]
        return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)), w, x, y, z

    def tick(self, dmu, dom, scale):
        dt = self.m.opt.timestep
        omega = self.rhythm
        d = self.d
        qpos, qvel, ctrl = d.qpos, d.qvel, d.ctrl
        sigma = [self.load_gain * omega * n for n in self.load]
        self.rk4(dt, dmu, dom, sigma)
        # Heading hold and Raibert placement from the measured yaw and heading-frame speed.
        yaw, *_ = self.yaw()
        sy, cy = math.sin(yaw), math.cos(yaw)
        v = qvel[0] * cy + qvel[1] * sy
        turn = max(-0.5, min(0.5, self.heading_gain * (yaw - self.yaw0)))
        v_nom = self.step_len * omega / (TAU * self.duty)
        place_x = self.placement_gain * math.sqrt(self.body_h / 9.81) * (v - v_nom)
        power = 0.0
        for l in range(4):
            zl = self.z[l]
            a = min(max(abs(zl) / self.r0[l], 0.0), max(1.0, scale[l]))
            side = 1.0 + turn if l % 2 == 0 else 1.0 - turn
            phi = cmath.phase(zl) - (TAU * self.hind_shift if l >= 2 else 0.0)
            x, z, vx, vz = self.foot(phi, a * side)
            sph = (phi % TAU) / TAU
            w = 1.0 if sph < self.duty else 0.5 * (1 - math.cos(math.pi * (sph - self.duty) / (1 - self.duty)))
            x += w * a * place_x
            q1, q2, r1, r2 = self.ik(x, z, vx * omega, vz * omega)
            for j, (qd, rd) in enumerate(((0.0, 0.0), (q1, r1), (q2, r2))):
                i = 3 * l + j
                tau = self.kp * (qd - qpos[self.qadr[i]]) + self.kd * (rd - qvel[self.dadr[i]])
                lo, hi = self.lim[i]
                tau = min(max(tau, lo), hi)
                ctrl[self.act[i]] = tau
        self.mj.mj_step(self.m, d)
        # Divergence: MuJoCo's instability warnings, runaway joint speeds.
        if d.warning[self.mj.mjtWarning.mjWARN_BADQACC].number > 0 or max(abs(qvel[a]) for a in self.dadr) > self.max_joint_speed:
            raise RuntimeError(f"physics diverged at t = {d.time:.3f} s")
        for i in range(12):
            power += abs(ctrl[self.act[i]] * qvel[self.dadr[i]])
        load = [0.0] * 4
        normal = [0.0] * 4
        body = False
        for c in range(d.ncon):
            con = d.contact[c]
            g1, g2 = con.geom1, con.geom2
            for l in range(4):
                if g1 == self.feet[l] or g2 == self.feet[l]:
                    self.mj.mj_contactForce(self.m, d, c, self.force)
                    normal[l] += self.force[0]
                    break
            else:
                if (g1 in self.trunk_geoms) != (g2 in self.trunk_geoms):
                    body = True
        # The analyzer's touchdowns and liftoffs (hysteresis), the footfall shift, the fall rule.
        stride = TAU / omega
        for l in range(4):
            f = normal[l]
            load[l] = f / self.weight
            now = f >= self.off_n if self.stance[l] else f > self.on_n
            if now and not self.stance[l]:
                if l == 0:
                    self.lf_touchdown = d.time
                elif l >= 2 and self.lf_touchdown is not None and d.time > 8 * stride:
                    err = ((d.time - self.lf_touchdown) / stride - self.footfall_target[l]) % 1.0
                    err = err - 1.0 if err > 0.5 else err
                    self.hind_shift = max(-0.25, min(0.25, self.hind_shift - self.footfall_gain * err))
            self.stance[l] = now
        self.load = load
        roll, pitch = self.roll_pitch()
        if body or qpos[2] < 0.5 * self.body_h or abs(roll) > 1.0 or abs(pitch) > 1.0:
            self.fell = True
        self.v_fwd += v
        self.power += power

    def roll_pitch(self):
        w, x, y, z = self.d.qpos[3:7]
        return math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)), math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))

    def step(self, action):
        scale = [1.0 + 0.5 * max(-1.0, min(1.0, float(action[l]))) for l in range(4)]
        dmu = [self.r0[l] ** 2 * (scale[l] ** 2 - 1.0) for l in range(4)]
        dom = [0.3 * self.rhythm * max(-1.0, min(1.0, float(action[4 + l]))) for l in range(4)]
        self.v_fwd, self.power = 0.0, 0.0
        for _ in range(10):
            self.tick(dmu, dom, scale)
            if self.fell:
                break
        v, power = self.v_fwd / 10, self.power / 10
        d = self.d
        R = d.xmat[self.trunk]
        yaw, *_ = self.yaw()
        sy, cy = math.sin(yaw), math.cos(yaw)
        obs = [-R[6], -R[7], -R[8], d.qvel[0] * cy + d.qvel[1] * sy, -d.qvel[0] * sy + d.qvel[1] * cy, d.qvel[2], d.qvel[3], d.qvel[4], d.qvel[5]]
        obs += [d.qpos[a] for a in self.qadr] + [d.qvel[a] for a in self.dadr]
        obs += [1.0 if x else 0.0 for x in self.stance]
        obs += [abs(self.z[l]) / self.r0[l] for l in range(4)]
        for l in range(4):
            p = cmath.phase(self.z[l])
            obs += [math.cos(p), math.sin(p)]
        obs.append(0.5)
        reward = math.exp(-(((v - 0.5) / 0.25) ** 2)) - 0.1 * power / (self.weight * 0.5)
        self.t += 0.02
        return np.asarray(obs, np.float32), reward, self.fell, self.t >= 20.0

    def run(self, steps, acts):
        self.reset(0)
        for k in range(WARMUP):
            self.step(acts[k])
        self.reset(0)
        dist0 = float(self.d.qpos[0])
        resets = 0
        t0 = time.perf_counter()
        for k in range(steps):
            _, _, fell, trunc = self.step(acts[k])
            if fell or trunc:
                resets += 1
                self.reset(k)
        rate = steps / (time.perf_counter() - t0)
        return rate, resets, float(self.d.qpos[0]) - dist0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--python-steps", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--vec", default="1,2,4,8")
    ap.add_argument("--processes", default="2", help="also k independent processes of one env each, summed (comma-separated k; empty: none)")
    ap.add_argument("--json", type=pathlib.Path)
    args = ap.parse_args()
    acts = actions(max(args.steps, args.python_steps) + 64)
    loop = PythonLoop()
    rows = {"quadcpg_single": [], "python_mujoco_loop": []}
    vec_ns = [int(x) for x in args.vec.split(",") if x]
    for n in vec_ns:
        rows[f"quadcpg_vec_{n}"] = []
    proc_ns = [int(x) for x in args.processes.split(",") if x]
    for k in proc_ns:
        rows[f"processes_{k}_summed"] = []
    python_check = None
    for r in range(args.repeat):
        # Interleaved, so that neither side always runs on a quieter machine.
        rows["quadcpg_single"].append(bench_quadcpg(args.steps, acts))
        rate, resets, dist = loop.run(args.python_steps, acts)
        rows["python_mujoco_loop"].append(rate)
        python_check = {"episodes_ended": resets, "distance_m": dist}
        for n in vec_ns:
            rows[f"quadcpg_vec_{n}"].append(bench_vec(n, args.steps, acts))
        for k in proc_ns:
            rows[f"processes_{k}_summed"].append(bench_processes(k, args.steps))
        print(f"repeat {r + 1}/{args.repeat}: " + ", ".join(f"{k} {v[-1]:.0f}" for k, v in rows.items()), file=sys.stderr)
    med = {k: statistics.median(v) for k, v in rows.items()}
    out = {
        "steps_per_s_median": med,
        "samples": rows,
        "single_over_python": med["quadcpg_single"] / med["python_mujoco_loop"],
        # Each vector size's rate over one copy's (vec_1), and over k free processes' where run.
        "vec_scaling": {k: v / med[f"quadcpg_vec_{vec_ns[0]}"] for k, v in med.items() if k.startswith("quadcpg_vec_")} if vec_ns else {},
        "processes_scaling": {k: v / med["quadcpg_single"] for k, v in med.items() if k.startswith("processes_")},
        "python_loop_last_run": python_check,
        "cpus": os.cpu_count(),
        "load_average": os.getloadavg(),
    }
    text = json.dumps(out, indent=2)
    if args.json:
        args.json.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
