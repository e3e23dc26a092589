"""The type stubs, the signatures and the docstrings against the extension's keyword table
(``quadcpg.keywords``), which is what the functions accept: the same names in the same order,
types and defaults, in both directions; every keyword taken (a bad value of another keyword is
then a ValueError, not a TypeError); the docstrings carry the CLI flags' help texts."""

import ast
import inspect
import pathlib
import subprocess

import pytest

import quadcpg

PKG = pathlib.Path(quadcpg.__file__).resolve().parent
FUNCS = ["run", "sweep", "tune", "design"]


def stub_params(name):
    """(name, annotation, default) of the stub's keyword-only arguments; default None when the
    argument is required."""
    tree = ast.parse((PKG / "_core.pyi").read_text())
    fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == name)
    out = []
    for a, d in zip(fn.args.kwonlyargs, fn.args.kw_defaults):
        out.append((a.arg, ast.unparse(a.annotation), None if d is None else ("value", ast.literal_eval(d))))
    return out


def table_params(name):
    out = []
    for k, ty, default, _doc in quadcpg.keywords(name):
        out.append((k, ast.unparse(ast.parse(ty, mode="eval").body), ("value", ast.literal_eval(default)) if default else None))
    return out


@pytest.mark.parametrize("fn", FUNCS)
def test_stub_equals_the_table(fn):
    assert stub_params(fn) == table_params(fn)


@pytest.mark.parametrize("fn", FUNCS)
def test_signature_and_docstring(fn):
    f = getattr(quadcpg, fn)
    sig = inspect.signature(f)
    assert [p.name for p in sig.parameters.values()] == [k for k, *_ in quadcpg.keywords(fn)]
    assert all(p.kind is inspect.Parameter.KEYWORD_ONLY for p in sig.parameters.values())
    for k, _ty, _default, doc in quadcpg.keywords(fn):
        assert doc.strip(), (fn, k)
        assert f"\n{k} : " in f.__doc__, (fn, k)


def cli_help(cmd):
    # The binary the tests of the workspace built (cargo test --release), else skip.
    import os

    root = pathlib.Path(__file__).resolve().parents[2]
    target = os.environ.get("CARGO_TARGET_DIR") or str(root / "target")
    exe = pathlib.Path(target) / "release" / "quadcpg"
    if not exe.exists():
        pytest.skip(f"no quadcpg binary at {exe}")
    return subprocess.run([str(exe), cmd, "--help"], capture_output=True, text=True, check=True).stdout


def test_docstrings_are_the_cli_help():
    # `omega1`'s text is `run --help`'s for --omega1, word for word (whitespace aside).
    doc = " ".join(quadcpg.run.__doc__.split())
    help_text = " ".join(cli_help("run").split())
    for k in ("omega1", "terrain", "push", "seed"):
        text = next(d for n, _t, _d, d in quadcpg.keywords("run") if n == k)
        assert " ".join(text.split()) in doc
        assert " ".join(text.split()) in help_text, k


# A call that fails on a value (ValueError) once its keywords are accepted.
BAD = {
    "run": {"duration": -1.0},
    "sweep": {"omega1": "1:0:1"},
    "tune": {"speed": -1.0},
    "design": {"method": "no-such-method"},
}


@pytest.mark.parametrize("fn", FUNCS)
def test_every_keyword_is_accepted(fn):
    names = [k for k, *_ in quadcpg.keywords(fn)]
    assert names, fn
    for k in names:
        kwargs = dict(BAD[fn])
        kwargs.setdefault(k, None)  # None: the keyword is taken and left at its default
        with pytest.raises(ValueError):
            getattr(quadcpg, fn)(**kwargs)
    with pytest.raises(TypeError, match="not_a_keyword"):
        getattr(quadcpg, fn)(not_a_keyword=1, **BAD[fn])


def test_rerun_keywords_say_what_to_use():
    with pytest.raises(TypeError, match="rrd.*mcap=PATH"):
        quadcpg.run(rrd="x.rrd")


def test_the_package_is_typed():
    assert (PKG / "py.typed").exists()
    assert (PKG / "__init__.pyi").exists() and (PKG / "_core.pyi").exists()
