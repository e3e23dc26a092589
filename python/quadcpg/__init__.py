"""quadcpg from Python: design CPG gaits and run, sweep and tune them in MuJoCo, at Rust speed.

Every function takes the fields of the library's specification as keyword arguments, named as
the quadcpg subcommand's flags (``omega1=18`` is ``--omega1 18``; ``no_floor=True`` is
``--no-floor``; ``terrain="slope:10"``; ``cmd=(0.5, 0, 0.2)``) and ``config={...}`` for
config-file fields (or the path of a TOML file), and returns what the CLI writes as JSON::

    import quadcpg
    s = quadcpg.run(gait="trot", duration=5)
    s["mean_forward_speed_mps"]
    quadcpg.run(gait="walk", config={"gait": {"kp": 150}})
    rows = quadcpg.sweep(gait="trot", omega1="14:22:2", duration=6)
    quadcpg.tune(gait="trot", speed=1.0)["omega1"]
    quadcpg.design(target="pi,pi/2,pi")["k"]

An unknown keyword raises TypeError naming it; bad input ValueError with the library's one-line
message; a failed run RuntimeError.

``quadcpg.CpgEnv`` and ``quadcpg.CpgVecEnv`` are Gymnasium environments in which an agent
modulates the designed CPG leg by leg (see ``quadcpg.env``; they need ``gymnasium`` and
``numpy``: ``pip install "./python[gym]"``)::

    env = quadcpg.CpgEnv(gait="trot", target_speed=0.8)
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
"""



def _preload_mujoco():
    # The extension links libmujoco.so.3.17.0. Load it first from MUJOCO_DYNAMIC_LINK_DIR, else
    # from the `mujoco==3.17.0` wheel (a dependency; found without importing its bindings), so
    # the installed package does not depend on the clone it was built from; the extension's own
    # rpath (the clone's third_party/) is the last resort.
    import ctypes
    import importlib.util
    import os

    # MUJOCO_DYNAMIC_LINK_DIR: a folder holding the versioned file (as the wheel's folder does)
    # or the plain libmujoco.so, or the library file itself.
    names = ["libmujoco.so.3.17.0", "libmujoco.so"]
    given = os.environ.get("MUJOCO_DYNAMIC_LINK_DIR", "")
    candidates = [given] if os.path.isfile(given) else [os.path.join(given, n) for n in names] if given else []
    spec = importlib.util.find_spec("mujoco")
    if spec is not None and spec.submodule_search_locations:
        candidates += [os.path.join(d, names[0]) for d in spec.submodule_search_locations]
    for path in candidates:
        if os.path.exists(path):
            ctypes.CDLL(path, mode=ctypes.RTLD_GLOBAL)
            return


_preload_mujoco()

from . import _core  # noqa: E402
from ._core import __version__, keywords  # noqa: E402


def _signature(func: str):
    """The signature of ``func`` from the extension's keyword table (the stubs' types and
    defaults), and the docstring's parameter list (the CLI flags' own help texts)."""
    import ast
    import inspect

    params, lines = [], []
    for name, ty, default, doc in keywords(func):
        value = ast.literal_eval(default) if default else inspect.Parameter.empty
        params.append(inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=value, annotation=ty))
        shown = f" = {default}" if default else " (required)"
        lines.append(f"{name} : {ty}{shown}\n    " + " ".join(doc.split()))
    return inspect.Signature(params), "\n".join(lines)


def _documented(func: str, returns: str):
    import functools

    core = getattr(_core, func)
    sig, params = _signature(func)

    @functools.wraps(core)
    def wrapper(**kwargs):
        return core(**kwargs)

    wrapper.__signature__ = sig.replace(return_annotation=returns)
    wrapper.__doc__ = (core.__doc__ or "").strip() + "\n\nParameters\n----------\n" + params + "\n"
    wrapper.__module__ = __name__
    return wrapper


run = _documented("run", "dict[str, Any]")
sweep = _documented("sweep", "list[dict[str, Any]]")
tune = _documented("tune", "dict[str, Any]")
design = _documented("design", "dict[str, Any]")


def _register_with_gymnasium():
    # `import quadcpg; gymnasium.make("quadcpg/Cpg-v0")` (and make_vec_env-style helpers) work
    # without touching quadcpg.env first: register the id when gymnasium is installed. The entry
    # point is a string, so the environment module (and numpy) load only when an env is made.
    import importlib.util

    if importlib.util.find_spec("gymnasium") is None:
        return
    import gymnasium

    if "quadcpg/Cpg-v0" not in gymnasium.registry:
        gymnasium.register(id="quadcpg/Cpg-v0", entry_point="quadcpg.env:CpgEnv")


_register_with_gymnasium()

__all__ = ["design", "run", "sweep", "tune", "keywords", "CpgEnv", "CpgVecEnv", "__version__"]


def __getattr__(name):
    # The environments are imported on first use, so that `import quadcpg` needs no gymnasium.
    if name in ("CpgEnv", "CpgVecEnv", "env"):
        import importlib

        try:
            env = importlib.import_module(".env", __name__)
        except ImportError as e:
            raise ImportError(f"quadcpg.{name} needs gymnasium and numpy: pip install 'gymnasium>=1.0' numpy ({e})") from e
        return env if name == "env" else getattr(env, name)
    raise AttributeError(f"module 'quadcpg' has no attribute {name!r}")
