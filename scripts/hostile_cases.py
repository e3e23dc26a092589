#!/usr/bin/env python3
"""Write tests/data/hostile.jsonl: hostile and edge inputs over every subcommand, one JSON object a
line ({"args": [...], "files": {name: content}}), for tests/it/reliability/hostile.rs, which runs
each through the real binary under a memory limit and a time limit and checks that it ends
without a crash, a hang or an abort: exit 0, 1 or 2, one stderr line for a refusal.

The list states inputs, not outcomes: whether each is accepted is the gate's business (its rules
are tested in tests/it/gate.rs); here the point is that nothing a user or a script can type
brings the process down. Run durations are kept short (`--duration 0.5`, or `-d` below) so that
the accepted cases finish in a fraction of a second.

    python3 scripts/hostile_cases.py    # rewrites tests/data/hostile.jsonl
"""
import json
import pathlib

OUT = pathlib.Path(__file__).resolve().parent.parent / "tests" / "data" / "hostile.jsonl"
RUN = ["run", "--no-record", "-q"]
SHORT = ["--duration", "0.5"]
cases = []


def add(args, files=None):
    cases.append({"args": args, "files": files or {}})


NUMBERS = ["", "nan", "NaN", "inf", "-inf", "-1", "0", "-0", "1e308", "-1e308", "1e-320", "abc", "0x10", "1,5",
           "999999999999999999999", "1e400", " 3", "3 ", "+2", "½"]
# Numeric flags of `run` (a duration of 1e6 s is valid and would take hours: --duration gets its
# own list).
for flag in ["--omega1", "--seed", "--timestep", "--substeps", "--transition-tau", "--speed", "--payload",
             "--friction", "--gait-hysteresis"]:
    for v in NUMBERS:
        add(RUN + SHORT + [flag, v])
for v in ["", "nan", "inf", "-inf", "-1", "0", "-0", "1e7", "1e308", "1e-320", "abc", "0.0001", "0.001", "1e6x"]:
    add(RUN + ["--duration", v])
PAIRS = ["", ":", "1:", ":1", "a:b", "nan:1", "1:inf", "-1:5", "5:-1", "0:0", "1e308:1e308", "1:2:3", "1e-320:1",
         "0.2:9", "0.2:1e6", "1;2"]
for flag in ["--omega1-ramp", "--speed-ramp"]:
    for v in PAIRS:
        add(RUN + SHORT + [flag, v])
for v in PAIRS[:8] + ["0.2:1"]:
    add(RUN + SHORT + ["--speed-ramp", v, "--auto-gait", "--map", "map.json"],
        {"map.json": (pathlib.Path(__file__).resolve().parent.parent / "tests/data/map-builtin.json").read_text()})
PUSHES = ["", "1", "1:", ":1", "0:1", "1e-12:1:1e-13", "1:1:0", "1:1:2", "1:1000", "1:-1", "nan:1", "1:nan",
          "inf:1", "1e308:1:1", "0.002:1:0.001", "0.004:1:0.002", "1:1:1", "2:0.5", "2:0.5:0.1:9", "a:b:c"]
for v in PUSHES:
    add(RUN + SHORT + ["--push", v])
TERRAINS = ["", "flat:1", "slope", "slope:", "slope:90", "slope:-89", "slope:30", "slope:-30.0001", "slope:nan",
            "rough", "rough:-1", "rough:0", "rough:0.5", "rough:0.6", "rough:0.01:-1", "rough:0.01:x",
            "stairs:0.1", "stairs:0.1:0", "stairs:10:0.3", "stairs:0:0.3", "stairs:-0.5:0.05", "stairs:0.1:1e308",
            "stairs:nan:0.3", "moon", "slope:10:10", "SLOPE:10", "stairs:0.1:0.3:1"]
for v in TERRAINS:
    add(RUN + SHORT + ["--terrain", v])
add(RUN + SHORT + ["--terrain", "slope:10", "--terrain", "slope:-10"])
CMDS = ["", ",", "1,", "a", "100", "3", "3.0001", "0,2.5", "0,0,4", "1,2,3,4", "nan", "inf,0,0", "-3,-2,-3", "1e308"]
for v in CMDS:
    add(RUN + SHORT + ["--cmd", v])
for v in ["", "@", "trot", "trot@", "@13", "trot@x", "nosuch@13", "trot@nan", "trot@-1", "trot@1e308"]:
    add(RUN + SHORT + ["--transition", v])
    add(RUN + SHORT + ["--omega1-ramp", "11:15", "--transition", v])
for v in ["", "TROT", "trot ", "gallop", "walk,trot", "pronkk", "-", "paper"]:
    add(RUN + SHORT + ["--gait", v])
SCHEDULES = ["", "t,vx,vy,yaw_rate\n", "\ufefft,vx,vy,yaw_rate\n0,0.3,0,0\n", "0,0.3,0\n", "0,0.3,0,0,0\n",
             "-5,1e300,0,0\n", "1,0.3,0,0\n0.5,0.3,0,0\n", "0,nan,0,0\n", "x,y,z,w\n", "0,0.3,0,0\n0,0.4,0,0\n",
             "# only a comment\n", "0;0.3;0;0\n", "t,vx\n0,0.3\n"]
for s in SCHEDULES:
    add(RUN + SHORT + ["--cmd-schedule", "s.csv"], {"s.csv": s})
    add(RUN + SHORT + ["--cmd-schedule", "s.csv", "--cmd-ramp"], {"s.csv": s})
add(RUN + SHORT + ["--cmd-ramp"])
add(RUN + SHORT + ["--cmd", "0.3", "--cmd-schedule", "s.csv"], {"s.csv": "0,0.3,0,0\n"})
add(RUN + SHORT + ["--cmd-schedule", "missing.csv"])
add(RUN + SHORT + ["--cmd-schedule", "."])
MODELS = {"empty.xml": "", "garbage.xml": "not xml at all", "ball.xml": "<mujoco><worldbody><body><freejoint/><geom type='sphere' size='0.1'/></body></worldbody></mujoco>",
          "unclosed.xml": "<mujoco><worldbody>", "nojoint.xml": "<mujoco><worldbody><geom type='plane' size='1 1 1'/></worldbody></mujoco>",
          "bad.urdf": "<robot name='x'><link name='a'/></robot>"}
for name, text in MODELS.items():
    add(RUN + SHORT + ["--model", name], {name: text})
for m in ["missing.xml", ".", "/dev/null"]:
    add(RUN + SHORT + ["--model", m])
add(RUN + SHORT + ["--robot", "r.toml"], {"r.toml": "base = 'trunk'\n"})
add(RUN + SHORT + ["--model", "ball.xml", "--robot", "r.toml"], {"ball.xml": MODELS["ball.xml"], "r.toml": "garbage = = 1\n"})
TOMLS = ["", "[sim\n", "[sim]\nduration = 'x'\n", "[sim]\nduration = -1\n", "[sim]\nduration = 1e7\n", "[sim]\ntimestep = 0\n",
         "[sim]\ntimestep = 1\n", "[sim]\nsubsteps = 0\n", "[sim]\nsubsteps = 100000\n", "[sim]\nseed = -1\n",
         "[gait]\nbody_height = 5.0\n", "[gait]\nbody_height = -1\n", "[gait]\nkp = 1e308\n", "[gait]\nkp = -1\n",
         "[gait]\nkd = nan\n", "[gait]\nduty_factor = 1\n", "[gait]\nstep_length = 5\n", "[gait]\nomega1 = 1e6\n",
         "[gait]\nomega1 = -3\n", "[cpg]\nmu = 0\n", "[cpg]\nkmax = -1\n", "[cpg]\nmethod = 'magic'\n",
         "[cpg]\ninitial_amplitude = 0\n", "[record]\nrate_hz = 0\n", "[record]\nrate_hz = 1e9\n", "[feedback]\nnope = 1\n",
         "[gait]\nspeed_anchors = 3\n", "unknown = 1\n", "[gait]\nfootfall_gain = 0.99\n", "[gait]\nsway = 0.5\n",
         "[sim]\nduration = 0.5\n[sim]\nduration = 0.6\n", "\ufeff[sim]\nduration = 0.5\n"]
for t in TOMLS:
    add(RUN + SHORT + ["--config", "c.toml"], {"c.toml": t})
SPECS = ['', '{', '[]', 'null', '1', '{"gait": "nosuch"}', '{"duraton": 1}', '{"duration": -1}', '{"duration": 1e7}',
         '{"duration": "1"}', '{"duration": 0.5, "push": {"period_s": 0, "dv_mps": 1, "duration_s": 0.1}}',
         '{"duration": 0.5, "push": {"period_s": 1e-12, "dv_mps": 1, "duration_s": 1e-13}}',
         '{"duration": 0.5, "push": {"period_s": 1, "dv_mps": 1000, "duration_s": 0}}',
         '{"duration": 0.5, "push": {"period_s": 1, "dv_mps": 1, "duration_s": 2}}',
         '{"duration": 0.5, "cmd_timeline": {"source": "x", "ramped": false, "rows": []}}',
         '{"duration": 0.5, "cmd_timeline": {"source": "x", "ramped": false, "rows": [[-5, {"vx_mps": 1e300, "vy_mps": 0, "yaw_rate_radps": 0}]]}}',
         '{"duration": 0.5, "cmd_timeline": {"source": "x", "ramped": true, "rows": [[2, {"vx_mps": 0.3, "vy_mps": 0, "yaw_rate_radps": 0}], [1, {"vx_mps": 0.3, "vy_mps": 0, "yaw_rate_radps": 0}]]}}',
         '{"duration": 0.5, "cmd": {"vx_mps": 100, "vy_mps": 0, "yaw_rate_radps": 0}}',
         '{"duration": 0.5, "terrain": {"kind": "slope", "deg": 90}}', '{"duration": 0.5, "terrain": {"kind": "slope", "deg": -89}}',
         '{"duration": 0.5, "terrain": {"kind": "stairs", "rise_m": 10, "tread_m": 0.3}}',
         '{"duration": 0.5, "terrain": {"kind": "stairs", "rise_m": 0.1, "tread_m": 0}}',
         '{"duration": 0.5, "terrain": {"kind": "rough", "amplitude_m": -1, "seed": 1}}',
         '{"duration": 0.5, "terrain": {"kind": "moon"}}', '{"duration": 0.5, "omega1": 1e6}', '{"duration": 0.5, "omega1": -1}',
         '{"duration": 0.5, "speed": 100}', '{"duration": 0.5, "speed": 0.5, "speed_ramp": {"start": 0.2, "end": 1}}',
         '{"duration": 0.5, "speed_ramp": {"start": 0.2, "end": 1e308}}', '{"duration": 0.5, "auto_gait": true}',
         '{"duration": 0.5, "gait_map": "nosuch.json"}', '{"duration": 0.5, "transitions": [{"gait": "trot", "omega1": 13}]}',
         '{"duration": 0.5, "omega1_ramp": {"start": 11, "end": 15}, "transitions": [{"gait": "trot", "omega1": 20}]}',
         '{"duration": 0.5, "payload": 0}', '{"duration": 0.5, "payload": 1e308}', '{"duration": 0.5, "friction": -1}',
         '{"duration": 0.5, "timestep": 0.5}', '{"duration": 0.5, "timestep": 0}', '{"duration": 0.5, "substeps": 0}',
         '{"duration": 0.5, "substeps": 4294967295}', '{"duration": 0.5, "seed": -1}', '{"duration": 0.5, "robot": "map.toml"}',
         '{"duration": 0.5, "model": "nosuch.xml"}', '{"duration": 0.5, "overrides": {"gait": {"kp": -1}}}',
         '{"duration": 0.5, "overrides": {"gait": {"body_height": 5}}}', '{"duration": 0.5, "overrides": {"nope": {}}}',
         '{"duration": 0.5, "transition_tau": 0}', '{"duration": 0.5, "gait_hysteresis": 2, "auto_gait": true}',
         '{"duration": 0.5, "cmd_ramp": true}', '{"duration": 0.5}']
for s in SPECS:
    add(["eval", "--spec", "spec.json"], {"spec.json": s})
add(["eval"])
add(["eval", "--spec", "missing.json"])
OUTPUTS = [["--summary-json", "x", "--mcap", "x"], ["--summary-json", "x", "--rrd", "x"], ["--mcap", "x", "--rrd", "./x"],
           ["--mcap", "-"], ["--rrd", "-"], ["--summary-json", "-"], ["--summary-json", ""], ["--mcap", ""],
           ["--summary-json", "no/such/dir/s.json"], ["--mcap", "."], ["--summary-json", "/dev/full"]]
for o in OUTPUTS:
    add(["run", "-q"] + SHORT + o)
GRIDS = ["", "1", "1:2", "1:2:0", "2:1:1", "1:2:-1", "nan:2:1", "0:2:1", "-5:5:1", "1:1e9:1", "1:40:1e-9", "15:15:1",
         "15:16:0.5", "1e308:1e308:1", "a:b:c"]
for g in GRIDS:
    add(["sweep", "-q", "--duration", "0.3", "--omega1", g])
for v in ["", "-1/2", "2/2", "5/10", "0/0", "a/b", "1", "0/1"]:
    add(["sweep", "-q", "--duration", "0.3", "--omega1", "15:16:1", "--shard", v])
for v in ["0", "-1", "abc", "1000000"]:
    add(["sweep", "-q", "--duration", "0.3", "--omega1", "15:16:1", "--jobs", v])
add(["sweep", "-q", "--duration", "0.3", "--omega1", "15:16:1", "--csv", "x", "--plot", "x"])
add(["sweep", "-q", "--duration", "0.3", "--omega1", "15:16:1", "--plot", "x.txt"])
add(["sweep", "-q", "--duration", "0.3", "--omega1", "15:16:1", "--resume"])
for v in ["", "0", "-1", "nan", "100", "1e308"]:
    add(["tune", "--duration", "1", "--points", "3", "--speed", v])
for v in ["", "1:1", "2:1", "-1:5", "0:5", "nan:5", "1:1e308"]:
    add(["tune", "--duration", "1", "--points", "3", "--speed", "0.5", "--omega1-range", v])
for v in ["0", "2", "1001", "-1"]:
    add(["tune", "--duration", "1", "--speed", "0.5", "--points", v])
CONDITIONS = ["", "flat", "slope:10+slope:-10", "rough:0.02+rough:0.03", "push:2:0.5+push:3:0.5", "payload:1+payload:10%",
              "payload:200%", "payload:-1", "payload:x%", "friction:0", "friction:x", "cmd:9", "cmd:0.3,0,0.5", "moon",
              "flat+", "+", "stairs:0.1:0.3+push:2:0.5"]
for c in CONDITIONS:
    add(["robustness", "--gait", "trot", "--duration", "0.5", "--seeds", "1", "--condition", c])
for s in ["", "1,1", "-1", "1-100000", "5-1", "a", "1-", "-", "1,,2", "18446744073709551615", "1-2"]:
    add(["robustness", "--gait", "trot", "--duration", "0.5", "--condition", "flat", "--seeds", s])
add(["robustness", "--gait", "trot", "--duration", "0.5", "--seeds", "1", "--condition", "flat", "--condition", "flat"])
for v in ["", "1:1:0", "0:1:0.5", "-1:1:1", "0.3:0.3:0.1", "1:1e9:1e-3"]:
    add(["map", "--gaits", "trot", "--duration", "0.5", "--scan-points", "3", "--speeds", v])
add(["map", "--gaits", "trot", "--duration", "0.5", "--speeds", "0.3:0.3:0.1", "--scan-points", "0"])
add(["map", "--gaits", "nosuch", "--duration", "0.5", "--speeds", "0.3:0.3:0.1"])
add(["map", "--gaits", "trot", "--duration", "0.5", "--speeds", "0.3:0.3:0.1", "--csv", "-", "--json"])
for v in ["", "pi", "pi,pi", "1,2,3,4", "nan,0,0", "inf,0,0", "1e308,1e308,1e308", "a,b,c"]:
    add(["design", "--target", v])
    add(["design", "--gains", v])
for v in ["-1", "0", "1000000000", "x"]:
    add(["design", "--gait", "trot", "--starts", v])
for v in ["-1", "0", "nan", "1e308"]:
    add(["design", "--gait", "trot", "--omega1", v])
    add(["design", "--gait", "trot", "--frequency", v])
for args in [["--duration", "-1"], ["--duration", "1e9"], ["--dt", "0"], ["--dt", "nan"], ["--radius", "-1"], ["--every", "0"],
             ["--csv", "-"], ["--plot", "-"], ["--gait", "nosuch"]]:
    add(["cpg", "--duration", "1"] + args)
MCAPS = {"empty.mcap": "", "magic.mcap": "\u0089MCAP0\r\n", "garbage.mcap": "garbage"}
for name, text in MCAPS.items():
    add(["inspect", name], {name: text})
    add(["recover", name, "-o", "out.mcap"], {name: text})
    add(["replay", name, "--rrd", "out.rrd"], {name: text})
for sub in ["inspect", "replay", "recover"]:
    add([sub, "missing.mcap"])
    add([sub])
add(["merge"])
add(["merge", "missing.jsonl", "--csv", "out.csv"])
add(["merge", "a.jsonl", "--csv", "out.csv"], {"a.jsonl": "{\"key\":\"01"})
add(["merge", "a.jsonl", "--csv", "out.csv"], {"a.jsonl": "not json\n"})
add(["merge", "a.jsonl", "--csv", "a.jsonl", "--force"], {"a.jsonl": ""})
for v in ["0", "-1", "nan", "x"]:
    add(["bench", "--duration", v])
    add(["bench", "--duration", "0.5", "--repeat", v])
for args in [["--model", "missing.xml"], ["--model", "."], ["--json", "--model", "/dev/null"]]:
    add(["robot"] + args)
for args in [[], ["nosuch"], ["--help"], ["--version"], ["run", "--nosuch"], ["run", "--durration", "1"], ["run", "--duration"]]:
    add(args)

OUT.parent.mkdir(parents=True, exist_ok=True)
with OUT.open("w", encoding="utf-8") as f:
    for c in cases:
        f.write(json.dumps(c, ensure_ascii=False) + "\n")
print(f"wrote {len(cases)} cases to {OUT}")
