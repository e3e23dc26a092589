"""quadcpg from Python: design CPG gaits and run, sweep and tune them in MuJoCo, at Rust speed.

Every function takes the flags of the quadcpg subcommand of the same name as keyword arguments
(``omega1=18`` is ``--omega1 18``; ``no_floor=True`` is ``--no-floor``) and ``config={...}``
for config-file fields, and returns what the CLI writes as JSON::

    import quadcpg
    s = quadcpg.run(gait="trot", duration=5)
    s["mean_forward_speed_mps"]
    quadcpg.run(gait="walk", config={"gait": {"kp": 150}})
    rows = quadcpg.sweep(gait="trot", omega1="14:22:2", duration=6)
    quadcpg.tune(gait="trot", speed=1.0)["omega1"]
    quadcpg.design(target="pi,pi/2,pi")["k"]

Bad input raises ValueError with the CLI's one-line message; a failed run RuntimeError.
"""

from ._core import __version__, design, run, sweep, tune

__all__ = ["design", "run", "sweep", "tune", "__version__"]
