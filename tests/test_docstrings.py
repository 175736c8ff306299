"""Docstrings of the public API (after python-control's ``control/tests/docstrings_test.py``).

For every module of ``twosr_mpc`` (``twosr_mpc.testing``, test support, aside):

* the module has a docstring, and every name of its ``__all__`` exists;
* every function and class of its ``__all__`` defined in that module, and every public method
  and property defined in such a class, has a docstring;
* a function, method or class whose docstring has a numpydoc ``Parameters`` section documents
  there every parameter of its signature (``self``/``cls``, ``*args`` and ``**kwargs`` aside;
  a class's signature is its constructor's), and documents nothing the signature lacks
  (``a, b : float`` documents ``a`` and ``b``).

Objects re-exported by a package (``twosr_mpc.controllers`` re-exports ``GreedyPlanner``) are
checked once, in the module that defines them; where that module has no ``__all__`` naming them
(``twosr_mpc.errors``), in the module that exports them.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
from collections.abc import Iterator
from types import ModuleType

import pytest

import twosr_mpc

PACKAGE = "twosr_mpc"
#: Test support, not public API.
SKIPPED_PACKAGES = ("twosr_mpc.testing",)
#: A numpydoc section header: a title line, then a line of dashes.
_DASHES = re.compile(r"^-{3,}$")


def _module_names() -> list[str]:
    names = [PACKAGE]
    for info in pkgutil.walk_packages(twosr_mpc.__path__, PACKAGE + "."):
        if not any(info.name == p or info.name.startswith(p + ".") for p in SKIPPED_PACKAGES):
            names.append(info.name)
    return sorted(names)


MODULES = _module_names()


def documented_parameters(doc: str) -> list[str] | None:
    """Names listed in the numpydoc ``Parameters`` section of ``doc`` (a cleaned docstring, as
    from :func:`inspect.getdoc`), ``*`` prefixes stripped; None without such a section."""
    lines = doc.splitlines()
    for i in range(len(lines) - 1):
        if lines[i].strip() == "Parameters" and _DASHES.match(lines[i + 1].strip()):
            break
    else:
        return None
    names: list[str] = []
    body = lines[i + 2:]
    for j, line in enumerate(body):
        if j + 1 < len(body) and line.strip() and _DASHES.match(body[j + 1].strip()):
            break  # the next section
        if not line.strip() or line[0].isspace():
            continue  # a description line
        head = line.split(" :", 1)[0]
        names.extend(n.strip().lstrip("*") for n in head.split(",") if n.strip())
    return names


def _signature_parameters(obj: object, is_method: bool) -> list[str] | None:
    try:
        sig = inspect.signature(obj)  # type: ignore[arg-type]
    except (TypeError, ValueError):  # a builtin without a signature
        return None
    params = list(sig.parameters.values())
    if is_method and params and params[0].name in ("self", "cls"):
        params = params[1:]
    return [p.name for p in params
            if p.kind not in (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)]


def _variadic(obj: object) -> set[str]:
    try:
        sig = inspect.signature(obj)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return set()
    return {p.name for p in sig.parameters.values()
            if p.kind in (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)}


def check_docstring(obj: object, name: str, is_method: bool = False) -> list[str]:
    """Problems of one function, method or class ``obj`` (shown as ``name``): a missing
    docstring, parameters of its signature missing from its ``Parameters`` section, or
    documented parameters it does not have."""
    doc = inspect.getdoc(obj)
    if not doc or not doc.strip():
        return [f"{name}: no docstring"]
    documented = documented_parameters(doc)
    if documented is None:
        return []
    target = obj
    if inspect.isclass(obj):
        is_method = False  # the signature of a class has no self
    actual = _signature_parameters(target, is_method)
    if actual is None:
        return []
    problems = [f"{name}: parameter {p!r} not documented" for p in actual if p not in documented]
    extra = set(actual) | _variadic(target) | {"self", "cls"}
    problems += [f"{name}: documents {p!r}, which is not in the signature"
                 for p in documented if p not in extra]
    return problems


def _methods(cls: type) -> Iterator[tuple[str, object]]:
    """Public methods and properties defined in the body of ``cls`` (static and class methods
    unwrapped)."""
    for attr, value in vars(cls).items():
        if attr.startswith("_"):
            continue
        if isinstance(value, (staticmethod, classmethod)):
            value = value.__func__
        if isinstance(value, property) or inspect.isfunction(inspect.unwrap(value)):
            yield attr, value


def _checked_here(obj: object, module: ModuleType) -> bool:
    """Whether ``module`` is where ``obj`` of its ``__all__`` is checked: the module that defines
    it, or, when that one does not export it (``twosr_mpc.errors`` has no ``__all__``), the
    package module that does."""
    home = getattr(obj, "__module__", None)
    if home == module.__name__:
        return True
    if not isinstance(home, str) or not home.startswith(PACKAGE + ".") or home not in MODULES:
        return False
    return getattr(obj, "__name__", None) not in getattr(importlib.import_module(home),
                                                         "__all__", ())


def _is_api_object(obj: object) -> bool:
    return inspect.isclass(obj) or inspect.isfunction(inspect.unwrap(obj))  # type: ignore[arg-type]


def module_problems(module: ModuleType) -> list[str]:
    """Docstring problems of the ``__all__`` of ``module`` (objects defined in it, and those it
    alone exports)."""
    problems: list[str] = []
    for attr in getattr(module, "__all__", ()):
        obj = getattr(module, attr, None)
        if obj is None or not _is_api_object(obj) or not _checked_here(obj, module):
            continue
        qual = f"{module.__name__}.{attr}"
        problems += check_docstring(obj, qual)
        if inspect.isclass(obj):
            for meth, func in _methods(obj):
                problems += check_docstring(func, f"{qual}.{meth}", is_method=True)
    return problems


@pytest.mark.parametrize("name", MODULES)
def test_module_has_a_docstring(name):
    module = importlib.import_module(name)
    assert module.__doc__ and module.__doc__.strip(), f"{name} has no module docstring"


@pytest.mark.parametrize("name", MODULES)
def test_every_name_of_all_exists(name):
    module = importlib.import_module(name)
    missing = [n for n in getattr(module, "__all__", ()) if not hasattr(module, n)]
    assert not missing, f"{name}.__all__ names what the module lacks: {missing}"


@pytest.mark.parametrize("name", MODULES)
def test_public_api_is_documented(name):
    problems = module_problems(importlib.import_module(name))
    assert not problems, "\n".join(problems)


# ------------------------------------------------------------------ the checker itself


def _documented(a: float, b: float, *args: float, c: int = 0, **kwargs: float) -> float:
    """Sum.

    Parameters
    ----------
    a, b : float
        Addends (m).
    c : int
        Another one.
    *args : float
        More.

    Returns
    -------
    float
    """
    return a + b + c


def _half_documented(a: float, b: float) -> float:
    """Sum.

    Parameters
    ----------
    a : float
        An addend (m).
    z : float
        Not a parameter.
    """
    return a + b


def _undocumented(a: float) -> float:
    return a


class _Documented:
    """A class.

    Parameters
    ----------
    width : float
        Width (m).
    """

    def __init__(self, width: float, height: float) -> None:
        self.width = width

    def scaled(self, factor: float) -> float:
        """Scaled width.

        Parameters
        ----------
        factor : float
        """
        return factor * self.width

    def bare(self) -> None:
        pass

    @property
    def doubled(self) -> float:
        return 2.0 * self.width


def test_checker_accepts_a_complete_docstring():
    assert documented_parameters(inspect.getdoc(_documented) or "") == ["a", "b", "c", "args"]
    assert check_docstring(_documented, "_documented") == []
    assert documented_parameters("Summary only.") is None


def test_checker_reports_undocumented_and_unknown_parameters():
    assert check_docstring(_half_documented, "f") == [
        "f: parameter 'b' not documented", "f: documents 'z', which is not in the signature"]
    assert check_docstring(_undocumented, "g") == ["g: no docstring"]


def test_checker_reports_methods_and_constructor_parameters():
    assert check_docstring(_Documented, "C") == ["C: parameter 'height' not documented"]
    methods = dict(_methods(_Documented))
    assert check_docstring(methods["scaled"], "C.scaled", is_method=True) == []
    assert check_docstring(methods["bare"], "C.bare", is_method=True) == ["C.bare: no docstring"]
    assert check_docstring(methods["doubled"], "C.doubled", is_method=True) == [
        "C.doubled: no docstring"]


def test_module_check_flags_its_own_objects_only():
    fake = ModuleType("fake", "A module.")
    fake.__all__ = ["_half_documented", "_Documented", "inspect"]  # type: ignore[attr-defined]
    for attr in fake.__all__:  # type: ignore[attr-defined]
        setattr(fake, attr, globals()[attr])
    assert module_problems(fake) == []  # none of them is defined in "fake"
    fake.__name__ = __name__
    assert module_problems(fake) == [
        f"{__name__}._half_documented: parameter 'b' not documented",
        f"{__name__}._half_documented: documents 'z', which is not in the signature",
        f"{__name__}._Documented: parameter 'height' not documented",
        f"{__name__}._Documented.bare: no docstring",
        f"{__name__}._Documented.doubled: no docstring",
    ]
