"""The Python package against the command line: the same fields, the same numbers bit for bit,
the CLI's errors as exceptions, determinism."""

import json
import math
import os
import pathlib
import subprocess
import tempfile

import pytest

import quadcpg

ROOT = pathlib.Path(__file__).resolve().parents[2]


def cli():
    """The quadcpg binary of this checkout's release build."""
    target = os.environ.get("CARGO_TARGET_DIR", str(ROOT / "target"))
    exe = pathlib.Path(target) / "release" / "quadcpg"
    if not exe.exists():
        pytest.skip(f"no CLI build at {exe}")
    return str(exe)


def test_run_returns_the_summary_fields():
    s = quadcpg.run(gait="trot", duration=3)
    for key in ["gait", "omega1", "mean_forward_speed_mps", "cost_of_transport", "footfall_phase", "gait_ok", "segments", "robot"]:
        assert key in s, key
    assert s["gait"] == "trot" and not s["fell"]
    assert len(s["footfall_phase"]) == 4


def test_run_equals_the_cli_bit_for_bit():
    with tempfile.TemporaryDirectory() as d:
        path = pathlib.Path(d) / "s.json"
        subprocess.run([cli(), "run", "--gait", "trot", "--duration", "5", "--no-record", "-q", "--summary-json", str(path)], check=True)
        c = json.loads(path.read_text())
    p = quadcpg.run(gait="trot", duration=5)
    assert p["mean_forward_speed_mps"] == c["mean_forward_speed_mps"]
    assert p["cost_of_transport"] == c["cost_of_transport"]
    assert p["footfall_phase"] == c["footfall_phase"]


def test_config_fields_and_flags_reach_the_run():
    a = quadcpg.run(gait="walk", duration=3, seed=2)
    b = quadcpg.run(gait="walk", duration=3, seed=2, config={"gait": {"kp": 150.0}})
    assert a["mean_forward_speed_mps"] != b["mean_forward_speed_mps"]


def test_same_seed_same_run():
    a = quadcpg.run(gait="pace", duration=3, seed=4)
    b = quadcpg.run(gait="pace", duration=3, seed=4)
    for k in ["mean_forward_speed_mps", "distance_m", "footfall_phase", "duty_factor", "sim_steps"]:
        assert a[k] == b[k], k


def test_bad_input_names_the_keyword():
    # The gate names the spec's field, which is the keyword (the CLI alone says --duration).
    with pytest.raises(ValueError, match=r"^duration must be in \(0, "):
        quadcpg.run(gait="trot", duration=-1)
    with pytest.raises(ValueError, match=r"^speed cannot be combined with `speed_ramp`"):
        quadcpg.run(gait="trot", speed=0.5, speed_ramp="0.2:1")
    with pytest.raises(ValueError, match=r"^terrain: .*the slope must be within"):
        quadcpg.run(gait="trot", terrain="slope:90")
    with pytest.raises(ValueError, match="unknown gait"):
        quadcpg.run(gait="gallopp")
    with pytest.raises(TypeError, match="durration"):
        quadcpg.run(gait="trot", durration=3)
    with pytest.raises(TypeError, match="rrd"):
        quadcpg.run(gait="trot", rrd="s.rrd")
    with pytest.raises(ValueError, match="duration"):
        quadcpg.run(gait="trot", duration=False)
    with pytest.raises(ValueError, match="config"):
        quadcpg.run(gait="trot", duration=1, config={"gait": {"kpp": 1}})


def test_sweep_tune_design():
    rows = quadcpg.sweep(gait="trot", omega1="14:16:1", duration=3, jobs=2)
    assert [r["omega1"] for r in rows] == [14.0, 15.0, 16.0]
    assert all("cost_of_transport" in r and "gait_ok" in r for r in rows)
    d = quadcpg.design(gait="walk")
    assert len(d["k"]) == 3 and all(math.isfinite(k) for k in d["k"])
    d = quadcpg.design(target="pi,pi/2,pi")
    assert "other_locks" in d
    t = quadcpg.tune(gait="trot", speed=0.8, duration=8, points=7)
    assert abs(t["achieved_speed_mps"] - 0.8) <= 0.05 * 0.8


def interrupted_after(call, delay):
    """Run `call` (Python source) in a fresh interpreter, send it SIGINT `delay` s after it
    started, and return (whether it raised KeyboardInterrupt, seconds from SIGINT to exit,
    stdout, stderr)."""
    import signal
    import sys
    import time

    code = (
        "import quadcpg\n"
        "print('start', flush=True)\n"
        "try:\n"
        f"    {call}\n"
        "    print('finished')\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted', flush=True)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "start"
    time.sleep(delay)
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    return "interrupted" in out, time.monotonic() - t0, out, err


def test_ctrl_c_during_a_sweep_raises_keyboard_interrupt_promptly():
    # A subprocess sent SIGINT a second into a long sweep: KeyboardInterrupt within 0.5 s.
    raised, elapsed, out, err = interrupted_after("quadcpg.sweep(gait='trot', omega1='10:40:0.25', duration=20, jobs=1)", 1.0)
    assert raised, (out, err)
    assert elapsed < 0.5 + 0.3, f"{elapsed:.2f} s from SIGINT to exit"  # 0.5 s, plus the interpreter's exit


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"push": "1e-12:1:1e-13"}, "push"),  # once an unbounded allocation
        ({"push": "0.5:1:0.4", "duration": 1e6}, "push"),  # 2e6 pushes
        ({"terrain": "stairs:0.1:0"}, "terrain"),  # once a hang
        ({"terrain": "slope:90"}, "terrain"),
        ({"cmd": (100, 0, 0)}, "cmd"),
        ({"omega1": 1e6}, "omega1"),
        ({"speed": 0.5, "cmd": (0.3, 0, 0)}, "speed"),
        ({"payload": -1}, "payload"),
        ({"config": {"gait": {"body_height": 5.0}}}, "gait.body_height"),
    ],
)
def test_the_gate_refuses_through_python_naming_the_keyword(kwargs, field):
    # The same rules as the flags' and eval's (tests/it/gate.rs), named as the keyword.
    with pytest.raises(ValueError) as e:
        quadcpg.run(gait="trot", **{"duration": 1, **kwargs})
    msg = str(e.value)
    assert msg.startswith(field) or f"{field}:" in msg, msg


def test_output_keywords_write_their_files(tmp_path):
    summary, mcap = tmp_path / "s.json", tmp_path / "run.mcap"
    s = quadcpg.run(gait="trot", duration=1, summary_json=summary, mcap=str(mcap))
    assert json.loads(summary.read_text()) == json.loads(json.dumps(s))
    # A finished MCAP file: the magic at both ends, and the CLI reads it back.
    data = mcap.read_bytes()
    assert data[:8] == b"\x89MCAP0\r\n" and data[-8:] == b"\x89MCAP0\r\n"
    out = subprocess.run([cli(), "inspect", str(mcap)], capture_output=True, text=True, check=True).stdout
    assert "/joint_states" in out or "joint" in out
    # An existing file is kept unless force=True; the message says so in Python's words.
    with pytest.raises(ValueError, match="summary_json: file exists.*force=True"):
        quadcpg.run(gait="trot", duration=1, summary_json=summary)
    quadcpg.run(gait="trot", duration=1, summary_json=summary, force=True)
    with pytest.raises(ValueError, match="name the same file"):
        quadcpg.run(duration=1, summary_json=tmp_path / "x", mcap=tmp_path / "x")


def test_sweep_csv_has_the_rows(tmp_path):
    import csv as csvmod

    path = tmp_path / "rows.csv"
    rows = quadcpg.sweep(gait="trot", omega1="16:18:2", duration=2, csv=path)
    with open(path, newline="") as f:
        table = list(csvmod.DictReader(f))
    assert len(table) == len(rows) == 2
    assert [float(r["omega1"]) for r in table] == [r["omega1"] for r in rows]


def test_booleans_and_unknown_keywords():
    with pytest.raises(ValueError, match="duration: expected a number"):
        quadcpg.run(duration=False)
    with pytest.raises(TypeError, match="'help'"):
        quadcpg.run(help=True)
    with pytest.raises(TypeError, match="'durration'"):
        quadcpg.run(durration=3)


def test_ctrl_c_during_a_recorded_run_leaves_a_finished_recording(tmp_path):
    # SIGINT into a long run that records MCAP: KeyboardInterrupt promptly, and the file is
    # complete (the magic at both ends; the CLI reads it back), not a .partial.
    mcap = tmp_path / "long.mcap"
    raised, elapsed, out, err = interrupted_after(f"quadcpg.run(gait='trot', duration=600, mcap={str(mcap)!r})", 1.5)
    assert raised, (out, err)
    assert elapsed < 2.0
    data = mcap.read_bytes()
    assert data[:8] == b"\x89MCAP0\r\n" and data[-8:] == b"\x89MCAP0\r\n"
    assert not list(tmp_path.glob("*.partial"))
    subprocess.run([cli(), "inspect", str(mcap)], capture_output=True, text=True, check=True)
