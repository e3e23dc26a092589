#!/usr/bin/env python3
"""The same trot controller as `quadcpg run --gait trot`, as a plain Python loop over the official
`mujoco` bindings (pip install mujoco==3.17.0 numpy): for BENCHMARKS.md's comparison.

CPG (four Stuart-Landau oscillators, RK4 at the control step, parameters from
`quadcpg design --gait trot --json`), foot path (stance line, cycloid swing with a half-sine lift),
planar two-link IK with joint rates, PD clamped to the torque limits, heading correction; the
built-in model. Prints steps per second, and the forward speed as a sanity check.

    python3 scripts/python_baseline.py DESIGN.json [DURATION_S]
"""
import json, math, sys, time

import mujoco
import numpy as np

design = json.load(open(sys.argv[1]))
duration = float(sys.argv[2]) if len(sys.argv) > 2 else 10.0
# Trot preset of quadcpg (src/gait/table.rs).
L, H, HB, D, KP, KD, HEADING = 0.15, 0.05, 0.26, 0.5, 200.0, 3.0, 1.0

model = mujoco.MjModel.from_xml_path("models/quadruped.xml")
data = mujoco.MjData(model)
mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
legs = ["LF", "RF", "LH", "RH"]
qadr = [model.jnt_qposadr[model.joint(f"{l}_{j}").id] for l in legs for j in ("abd", "hip", "knee")]
dadr = [model.jnt_dofadr[model.joint(f"{l}_{j}").id] for l in legs for j in ("abd", "hip", "knee")]
act = [model.actuator(f"{l}_{j}_motor").id for l in legs for j in ("abd", "hip", "knee")]
lo, hi = model.actuator_ctrlrange[act, 0], model.actuator_ctrlrange[act, 1]
l1 = l2 = 0.213
rfoot = 0.023

mu, b, omega, k = design["mu"], design["b"], np.array(design["omega"]), design["k"]
amp = np.array(design["amplitudes"])
z = np.array([complex(*s) for s in design["locked_state"]]) * 0.1
big_omega = design["locked_frequency"]
dt = model.opt.timestep


def field(z):
    f = (mu + 1j * omega) * z - (1 + 1j * b) * np.abs(z) ** 2 * z
    for e in range(3):
        c = k[e] * (z[e + 1] - z[e])
        f[e] += c
        f[e + 1] -= c
    return f


def foot(phi, a):
    s = (phi % (2 * math.pi)) / (2 * math.pi)
    ln, h, z0 = L * a, H * a, -(HB - rfoot)
    if s < D:
        return ln * (0.5 - s / D), z0, -ln / (D * 2 * math.pi), 0.0
    u, du = (s - D) / (1 - D), 1 / ((1 - D) * 2 * math.pi)
    w = 2 * math.pi * u
    return (ln * (-0.5 + u - math.sin(w) / (2 * math.pi)), z0 + h * math.sin(math.pi * u),
            ln * (1 - math.cos(w)) * du, h * math.pi * math.cos(math.pi * u) * du)


def ik(x, zz, vx, vz):
    d = min(max(math.hypot(x, zz), 1e-6), l1 + l2 - 1e-6)
    c2 = max(-1.0, min(1.0, (d * d - l1 * l1 - l2 * l2) / (2 * l1 * l2)))
    q2 = -math.acos(c2)
    q1 = math.atan2(-x, -zz) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
    j = [[-l1 * math.cos(q1) - l2 * math.cos(q1 + q2), -l2 * math.cos(q1 + q2)],
         [l1 * math.sin(q1) + l2 * math.sin(q1 + q2), l2 * math.sin(q1 + q2)]]
    det = j[0][0] * j[1][1] - j[0][1] * j[1][0]
    return q1, q2, (j[1][1] * vx - j[0][1] * vz) / det, (-j[1][0] * vx + j[0][0] * vz) / det


qd_des = np.zeros(12)
q_des = np.zeros(12)
n = int(round(duration / dt))
x0 = data.qpos[0]
t0 = time.perf_counter()
for _ in range(n):
    k1 = field(z); k2 = field(z + k1 * dt / 2); k3 = field(z + k2 * dt / 2); k4 = field(z + k3 * dt)
    z = z + (k1 + 2 * k2 + 2 * k3 + k4) * dt / 6
    w, x, y, zq = data.qpos[3:7]
    yaw = math.atan2(2 * (w * zq + x * y), 1 - 2 * (y * y + zq * zq))
    turn = max(-0.5, min(0.5, HEADING * yaw))
    for l in range(4):
        a = min(1.0, abs(z[l]) / amp[l]) * (1 + turn if l % 2 == 0 else 1 - turn)
        fx, fz, dx, dz = foot(math.atan2(z[l].imag, z[l].real), a)
        q1, q2, r1, r2 = ik(fx, fz, dx * big_omega, dz * big_omega)
        q_des[3 * l + 1], q_des[3 * l + 2], qd_des[3 * l + 1], qd_des[3 * l + 2] = q1, q2, r1, r2
    tau = KP * (q_des - data.qpos[qadr]) + KD * (qd_des - data.qvel[dadr])
    data.ctrl[act] = np.clip(tau, lo, hi)
    mujoco.mj_step(model, data)
wall = time.perf_counter() - t0
print(json.dumps({"steps": n, "wall_s": wall, "steps_per_s": n / wall,
                  "mean_forward_speed_mps": (data.qpos[0] - x0) / duration}))
