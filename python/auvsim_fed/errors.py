"""Failures an outside federate can have, named so that its author finds them.

The launcher quotes a federate's one-line error (`parts/<role>.error`).
Two kinds of failure reach it from Python:

- a `ProtocolError`, `HookError` or `ScenarioKeyError`: the SDK checked
  something and says what (a field of a sample; a hook that returned the
  wrong thing, with the file and line of that hook's definition; a
  scenario key the federate would silently drop);
- any other exception: a bug in the federate's own code. Its message gets
  the exception type and the innermost frame of the user's code (file,
  line, function), not a traceback dump, so the launcher's one message
  points at the line to fix.
"""

import inspect
import os
import traceback

_PACKAGE = os.path.dirname(os.path.abspath(__file__)) + os.sep


class ProtocolError(Exception):
    """A sample that breaks the contract."""


class ScenarioKeyError(Exception):
    """The scenario sets something this federate's role must honour, and the
    federate does not say it does (`Federate.honours`): refused rather than
    silently dropped."""


class HookError(Exception):
    """A federate's hook (e.g. `Ocean.displace`) returned what the SDK cannot use."""

    def __init__(self, hook, what: str):
        super().__init__(f"{where_defined(hook)}: {qualified(hook)} {what}")


def where_defined(fn) -> str:
    """`file:line` of a function's (or bound method's) `def`."""
    fn = getattr(fn, "__func__", fn)
    try:
        return f"{inspect.getsourcefile(fn)}:{fn.__code__.co_firstlineno}"
    except (TypeError, AttributeError):
        return "<unknown file>"


def qualified(fn) -> str:
    """`Class.method` of a bound method, else the function's qualified name."""
    owner = getattr(fn, "__self__", None)
    name = getattr(fn, "__name__", repr(fn))
    return f"{type(owner).__name__}.{name}" if owner is not None else getattr(fn, "__qualname__", name)


def user_frame(e: BaseException):
    """The innermost traceback frame outside this package, or None."""
    frames = [f for f in traceback.extract_tb(e.__traceback__)
              if not os.path.abspath(f.filename).startswith(_PACKAGE)]
    return frames[-1] if frames else None


def describe(e: BaseException) -> str:
    """One line naming a failure: the SDK's own as they are; a bug in the
    federate's code with its type and where in the user's code it was raised."""
    if isinstance(e, (ProtocolError, HookError, ScenarioKeyError)):
        return str(e)
    text = f"{type(e).__name__}: {e}" if str(e) else type(e).__name__
    f = user_frame(e)
    if f is None:
        return text
    return f"{text} (at {f.filename}:{f.lineno}, in {f.name})"
