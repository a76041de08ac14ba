"""The error hierarchy every layer raises and the CLI maps to exit codes.

* :class:`PasskitError`: a user mistake (bad file, prim, setting, profile,
  plugin): one line, exit status 2.
* :class:`CapabilityError`: the pipeline needs something the declared device
  profile does not have: one line naming pass, resource, capability and
  profile, exit status 3.
* :class:`Interrupted`: SIGINT or SIGTERM stopped a render: one line saying how
  many frames were written (each whole), exit status 130 or 143.
* :class:`NoGLError`: this machine gives no OpenGL context at all (no EGL, no
  driver): one line naming what is missing and how to install it, exit status 3.

Anything else escaping passkit is a bug and shows its traceback (``--debug``).
"""

from __future__ import annotations

__all__ = ["CapabilityError", "PasskitError"]


class PasskitError(Exception):
    """A user-facing error; ``str(err)`` is the whole one-line message."""

    exit_code = 2


class CapabilityError(PasskitError):
    """A resource or shader the active device profile cannot support."""

    exit_code = 3

    def __init__(self, message: str, *, profile: str = "", pass_name: str = "", capability: str = "", resource: str = ""):
        super().__init__(message)
        self.profile = profile
        self.pass_name = pass_name
        self.capability = capability
        self.resource = resource

    @classmethod
    def refuse(cls, *, profile: str, pass_name: str, capability: str, resource: str = "", detail: str) -> "CapabilityError":
        """Build the canonical message: ``pass P: resource R: needs C (detail); profile X ...``."""
        where = f"pass '{pass_name}'" + (f", resource '{resource}'" if resource else "")
        return cls(
            f"{where}: needs capability '{capability}' ({detail}), which profile '{profile}' does not have",
            profile=profile,
            pass_name=pass_name,
            capability=capability,
            resource=resource,
        )


class NoGLError(PasskitError):
    """No headless OpenGL context on this machine: the capability every render needs is missing."""

    exit_code = 3


class Interrupted(PasskitError):
    """A signal stopped a render; the frames already written are whole, the one in flight was finished or never started."""

    def __init__(self, message: str, *, exit_code: int, frames_written: int):
        super().__init__(message)
        self.exit_code = exit_code
        self.frames_written = frames_written


class Terminated(BaseException):
    """Raised in the main thread when SIGTERM arrives during a render (as KeyboardInterrupt is for SIGINT)."""

