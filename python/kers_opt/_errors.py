"""The exceptions of kers_opt: one per kind of library error.

Every error of bad input is a :class:`KersInputError` naming the field (``path``: a
problem field such as ``"scenario.cft_index"``, or a keyword argument such as ``"cft"``),
the value as written and what is allowed. ``exit_code`` is the command line's exit code
for the same error (2 bad input, 3 numerical, 1 anything else).
"""

from __future__ import annotations


class KersError(Exception):
    """Base class of every kers_opt error."""

    exit_code: int = 1


def _typed(value: str):
    """``"9"`` -> 9, ``"0.5"`` -> 0.5; any other text unchanged."""
    try:
        return int(value)
    except ValueError:
        pass
    try:
        v = float(value)
    except ValueError:
        return value
    return v if value.strip().lower() not in ("nan", "inf", "-inf", "infinity") else value


class KersInputError(KersError, ValueError):
    """Bad input: a problem field, a ``with_set`` override or a keyword argument.

    Attributes:
        path: the field's JSON path (``"params.mass_kg"``, ``"scenario.cft_index"``) or
            the argument's name (``"cft"``, ``"kp"``); empty for the problem as a whole.
        value: the offending value: an int or float when it was written as a number
            (``9``, ``1e-3``), else the text as written (JSON text for a problem
            field of the wrong type, ``'"770"'`` for the string "770"; ``""`` when there
            is none to show).
        allowed: what would be accepted.

    ``str(e)`` is the message, as the command line prints it after "invalid input: ".

    Example::

        try:
            kers_opt.Problem.builtin("charge").with_set("scenario.cft_index", 9)
        except kers_opt.KersInputError as e:
            print(e.path, e.value, e.allowed)   # scenario.cft_index 9 must be 0 to 7 ...
    """

    exit_code = 2

    def __init__(self, message: str, path: str = "", value: str = "", allowed: str = ""):
        super().__init__(message)
        self.path = path
        self.value = _typed(value)
        self.allowed = allowed

    def __repr__(self) -> str:
        return f"KersInputError(path={self.path!r}, value={self.value!r}, allowed={self.allowed!r})"

    def __reduce__(self):
        return (type(self), (str(self), self.path, str(self.value), self.allowed))


class KersParseError(KersError, ValueError):
    """A problem file that is not JSON (the message gives the line and column)."""

    exit_code = 2


class KersNumericalError(KersError, RuntimeError):
    """A run that failed numerically: the integrator's step budget, a non-finite state,
    a solver that gave up in a way that is not a result. (A solve that does not converge
    is a result, not an error: see ``Solution.converged``.)"""

    exit_code = 3


class KersIOError(KersError, OSError):
    """A file that could not be read."""


class KersOutputError(KersError):
    """A result that could not be written out (a JSON document, a table): not the
    input's fault."""
