#!/usr/bin/env python3
"""Optimise the trot's cost of transport at 1 m/s over its gait parameters with Optuna, through
the Python package (docs/python.md).

    pip install ./python optuna
    python3 scripts/optuna_trot.py [--trials 40] [--speed 1.0] [--duration 12] [--seed 0] [--json PATH]

Each trial is one `quadcpg.run(gait="trot", speed=S, config={"gait": {...}})`: speed control
(`--speed`) finds the ω₁ that holds the commanded speed for the trial's step length, duty
factor, step height and PD gains, and the trial's value is the run's `cost_of_transport`
(Σ|τ·q̇| / (m g d) over the analysis window). A trial that falls, misses the gait's footfall
table (`gait_ok` false) or does not reach the speed within 5 % is pruned with the reason in its
user attributes, so the best trial is always a steady trot at the commanded speed. The preset
(trial 0, enqueued) is the baseline. Optuna's TPE sampler is seeded: the same seed gives the
same study.
"""

import argparse
import json
import pathlib
import sys

import optuna

import quadcpg

# The search box: the trot preset of the built-in model sits inside it (src/gait/table.rs).
SPACE = {
    "step_length": (0.08, 0.24),
    "duty_factor": (0.4, 0.7),
    "step_height": (0.03, 0.08),
    "kp": (80.0, 300.0),
    "kd": (1.0, 8.0),
}
PRESET = {"step_length": 0.15, "duty_factor": 0.5, "step_height": 0.05, "kp": 200.0, "kd": 3.0}


def objective(trial, speed, duration):
    gait = {k: trial.suggest_float(k, lo, hi) for k, (lo, hi) in SPACE.items()}
    try:
        s = quadcpg.run(gait="trot", speed=speed, duration=duration, config={"gait": gait})
    except (ValueError, RuntimeError) as e:
        trial.set_user_attr("reason", str(e))
        raise optuna.TrialPruned(str(e))
    trial.set_user_attr("speed_mps", s["mean_forward_speed_mps"])
    trial.set_user_attr("omega1", s["omega1"])
    trial.set_user_attr("gait_ok", s["gait_ok"])
    if s["fell"]:
        reason = f"fell at {s['fell_at_s']:.2f} s"
    elif not s["gait_ok"]:
        reason = "footfalls off the trot's table: " + "; ".join(s.get("gait_warnings") or [])
    elif abs(s["mean_forward_speed_mps"] - speed) > 0.05 * speed:
        reason = f"speed {s['mean_forward_speed_mps']:.3f} m/s, not {speed}"
    else:
        return s["cost_of_transport"]
    trial.set_user_attr("reason", reason)
    raise optuna.TrialPruned(reason)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=40)
    ap.add_argument("--speed", type=float, default=1.0)
    ap.add_argument("--duration", type=float, default=12.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=pathlib.Path)
    args = ap.parse_args()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="minimize", sampler=optuna.samplers.TPESampler(seed=args.seed))
    study.enqueue_trial(PRESET)

    def report(study, trial):
        value = f"CoT {trial.value:.4f}" if trial.value is not None else f"pruned ({trial.user_attrs.get('reason', '')})"
        best = f"best {study.best_value:.4f}" if any(t.value is not None for t in study.trials) else "no steady trot yet"
        print(f"trial {trial.number:3d}: {value}; {best}", file=sys.stderr)

    study.optimize(lambda t: objective(t, args.speed, args.duration), n_trials=args.trials, callbacks=[report])
    done = [t for t in study.trials if t.value is not None]
    if not done:
        print("no trial trotted steadily at the commanded speed", file=sys.stderr)
        sys.exit(1)
    preset = study.trials[0]
    best = study.best_trial
    out = {
        "speed_mps": args.speed,
        "trials": len(study.trials),
        "steady_trials": len(done),
        "preset": {"params": preset.params, "cost_of_transport": preset.value, **preset.user_attrs},
        "best": {"number": best.number, "params": best.params, "cost_of_transport": best.value, **best.user_attrs},
    }
    if preset.value is not None:
        out["improvement"] = 1.0 - best.value / preset.value
    text = json.dumps(out, indent=2)
    if args.json:
        args.json.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
