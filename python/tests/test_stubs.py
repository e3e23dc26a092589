"""The type stubs against the extension: every keyword a stub declares is one the function takes
(a bad value of another keyword is then a ValueError, not a TypeError), and the package ships
``py.typed`` and the stubs."""

import ast
import pathlib

import pytest

import quadcpg

PKG = pathlib.Path(quadcpg.__file__).resolve().parent


def stub_keywords(name):
    tree = ast.parse((PKG / "_core.pyi").read_text())
    fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == name)
    return [a.arg for a in fn.args.kwonlyargs]


# A call that fails on a value (ValueError) once its keywords are accepted.
BAD = {
    "run": {"duration": -1.0},
    "sweep": {"omega1": "1:0:1"},
    "tune": {"speed": -1.0},
    "design": {"method": "no-such-method"},
}


@pytest.mark.parametrize("fn", ["run", "sweep", "tune", "design"])
def test_every_stub_keyword_is_accepted(fn):
    names = stub_keywords(fn)
    assert names, fn
    for k in names:
        kwargs = dict(BAD[fn])
        kwargs.setdefault(k, None)  # None: the keyword is taken and left at its default
        with pytest.raises(ValueError):
            getattr(quadcpg, fn)(**kwargs)
    with pytest.raises(TypeError, match="not_a_keyword"):
        getattr(quadcpg, fn)(not_a_keyword=1, **BAD[fn])


def test_the_package_is_typed():
    assert (PKG / "py.typed").exists()
    assert (PKG / "__init__.pyi").exists() and (PKG / "_core.pyi").exists()
