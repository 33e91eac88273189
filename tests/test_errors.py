"""One root for masctl's errors: every exception class the package defines derives from
`masctl.MasctlError` and from the built-in error it stands for; an interrupt (Ctrl-C with what
a sweep or search kept) stays a `KeyboardInterrupt`, which no ``except Exception`` catches."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import masctl
from masctl.base.errors import MasctlError


def package_exceptions() -> list[type[BaseException]]:
    found = []
    for info in pkgutil.walk_packages(masctl.__path__, "masctl."):
        module = importlib.import_module(info.name)
        for _, obj in inspect.getmembers(module, inspect.isclass):
            if (
                issubclass(obj, BaseException)
                and not issubclass(obj, KeyboardInterrupt)
                and obj.__module__ == info.name
            ):
                found.append(obj)
    return found


def test_every_error_of_the_package_is_a_masctl_error():
    found = package_exceptions()
    assert len(found) >= 15  # the walk saw the package's errors
    outside = [f"{e.__module__}.{e.__qualname__}" for e in found if not issubclass(e, MasctlError)]
    assert outside == []


def test_input_errors_stay_value_errors_and_work_errors_runtime_errors():
    from masctl.files.store.folder import WorkError

    for error in package_exceptions():
        if error is MasctlError:
            continue
        expected = RuntimeError if issubclass(error, WorkError) else ValueError
        assert issubclass(error, expected), error
