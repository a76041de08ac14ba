"""The ``gl`` marker's probe in the child processes of a test (``tests/marking.py`` puts this folder on their ``PYTHONPATH``).

While ``PASSKIT_TEST_NODEID`` names a running test, every GL context that
``moderngl.create_standalone_context`` makes in this process is noted as one
JSON line ``{"test", "pid", "argv"}`` (``sys.orig_argv``) appended to the file
``PASSKIT_TEST_GL_PROBE`` names; the test's own process reads it back and
fails a test that made one without the ``gl`` marker. Without those variables
it does nothing but chain to the next ``sitecustomize`` on ``sys.path``.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))


def note_context() -> None:
    """Append this process's context creation to the probe file, when a test is running."""
    probe, test = os.environ.get("PASSKIT_TEST_GL_PROBE"), os.environ.get("PASSKIT_TEST_NODEID")
    if probe and test:
        with open(probe, "a", encoding="utf-8") as out:
            out.write(json.dumps({"test": test, "pid": os.getpid(), "argv": sys.orig_argv}) + "\n")


def wrap(moderngl) -> None:
    """Make ``moderngl.create_standalone_context`` note each context it returns (once per module)."""
    create = moderngl.create_standalone_context
    if getattr(create, "passkit_gl_probe", False):
        return

    def create_standalone_context(*args, **kwargs):
        ctx = create(*args, **kwargs)
        note_context()
        return ctx

    create_standalone_context.passkit_gl_probe = True
    moderngl.create_standalone_context = create_standalone_context


class _ModernglFinder(importlib.abc.MetaPathFinder):
    """Finds nothing itself: wraps the module the other finders load for ``moderngl``."""

    def find_spec(self, name, path=None, target=None):
        if name != "moderngl":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.loader is not None:
            exec_module = spec.loader.exec_module

            def exec_and_wrap(module):
                exec_module(module)
                wrap(module)

            spec.loader.exec_module = exec_and_wrap
        return spec


def _chain() -> None:
    """Run the ``sitecustomize`` this one shadows, if ``sys.path`` has another."""
    for entry in sys.path:
        candidate = os.path.join(os.path.abspath(entry or os.curdir), "sitecustomize.py")
        if os.path.dirname(candidate) != HERE and os.path.isfile(candidate):
            with open(candidate, encoding="utf-8") as src:
                exec(compile(src.read(), candidate, "exec"), {"__name__": "sitecustomize", "__file__": candidate})
            return


if __name__ == "sitecustomize":
    if os.environ.get("PASSKIT_TEST_GL_PROBE"):
        sys.meta_path.insert(0, _ModernglFinder())
    _chain()
