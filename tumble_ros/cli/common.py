"""Command-line plumbing shared by the ``tumble-*`` tools.

Every refusal is one line on stderr, ``PROG: error: ...``, with exit status 2: a bad flag or
value (:class:`UsageError`, argparse's own errors included, see :class:`ArgumentParser`).
Anything else is a bug, reported on one line with exit status 1, never as a traceback
(:func:`run_main`).

Imports no ROS module, and nothing of the bag tools (rosbags): ``tumble-forecast`` and
``tumble-sweep`` build on it.
"""

from __future__ import annotations

import argparse
import contextlib
import difflib
import math
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import NoReturn

from tumble_ros.parameters import (
    PARAMETERS,
    ParameterError,
    ParameterValue,
    default_parameters,
    parse_assignment,
    read_parameter_file,
)

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class UsageError(Exception):
    """A flag, value, parameter or file the command cannot use; the message names it."""


def one_line(text: object) -> str:
    """Collapse a (possibly multi-line) message into one line.

    Parameters
    ----------
    text : object
        The message, or an exception (its ``str``).

    Returns
    -------
    str
        The words of ``text`` joined by single spaces.
    """
    return " ".join(str(text).split())


class ArgumentParser(argparse.ArgumentParser):
    """argparse, but its errors become :class:`UsageError` (one line, exit 2 in :func:`run_main`).

    ``argument --x: ...`` becomes ``--x: ...``, so that the message starts with the flag.
    """

    def error(self, message: str) -> NoReturn:
        message = one_line(message)
        if message.startswith("argument "):  # "argument --x: ..." -> "--x: ..."
            message = message[len("argument ") :]
        raise UsageError(message)


def finite_float(
    minimum: float | None = None,
    maximum: float | None = None,
    *,
    exclusive_minimum: bool = False,
    exclusive_maximum: bool = False,
    unit: str = "",
) -> Callable[[str], float]:
    """An argparse type: a finite float within the given bounds.

    Parameters
    ----------
    minimum, maximum : float, optional
        The bounds; None for none.
    exclusive_minimum, exclusive_maximum : bool
        Whether the bound itself is refused (``> minimum``, ``< maximum``).
    unit : str
        Shown after the bounds in the message, e.g. ``must be > 0 s (got -1)``.

    Returns
    -------
    callable
        Parses one flag value; raises :class:`argparse.ArgumentTypeError` for text that is not
        a finite number or a number out of bounds.
    """

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"expected a finite number (got {text!r})")
        low = minimum is not None and (value <= minimum if exclusive_minimum else value < minimum)
        high = maximum is not None and (value >= maximum if exclusive_maximum else value > maximum)
        if low or high:
            bounds = []
            if minimum is not None:
                bounds.append(f"{'>' if exclusive_minimum else '>='} {minimum:g}")
            if maximum is not None:
                bounds.append(f"{'<' if exclusive_maximum else '<='} {maximum:g}")
            raise argparse.ArgumentTypeError(
                f"must be {' and '.join(bounds)} {unit}".rstrip() + f" (got {text})"
            )
        return value

    return parse


def _integer(text: str, expected: str) -> int:
    """``int(text)``, or ``argparse.ArgumentTypeError("expected EXPECTED (got 'text')")``."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {expected} (got {text!r})") from None


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1.

    Raises
    ------
    argparse.ArgumentTypeError
        ``expected an integer`` or ``must be >= 1``.
    """
    value = _integer(text, "an integer")
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1 (got {text})")
    return value


def whole_number(text: str) -> int:
    """An argparse type: any integer.

    Raises
    ------
    argparse.ArgumentTypeError
        ``expected a whole number``.
    """
    return _integer(text, "a whole number")


def ensemble_size(text: str) -> int:
    """An argparse type: a whole number within the range of the parameter ``ensemble.size``.

    Raises
    ------
    argparse.ArgumentTypeError
        ``expected a whole number`` or ``must be in [LOW, HIGH]``.
    """
    spec = PARAMETERS["ensemble.size"]
    value = whole_number(text)
    low, high = int(spec.minimum or 1), int(spec.maximum or 100000)
    if not low <= value <= high:
        raise argparse.ArgumentTypeError(f"must be in [{low}, {high}] (got {value})")
    return value


def _unknown_parameter_hint(message: str) -> str:
    """Append the closest known name to an ``unknown parameter 'x'`` message."""
    name = message.partition("'")[2].rpartition("'")[0]
    close = difflib.get_close_matches(name, list(PARAMETERS), n=1)
    return message + (f" (did you mean {close[0]!r}?)" if close else "")


def parameters_from_flags(
    params_file: str | None, assignments: Sequence[str]
) -> dict[str, ParameterValue]:
    """The parameters of ``--params FILE`` and ``--set KEY=VALUE``, validated.

    Parameters
    ----------
    params_file : str or None
        The ROS 2 parameter file of ``--params`` (predictor layout), if any.
    assignments : sequence of str
        The ``KEY=VALUE`` of each ``--set``, applied in order.

    Returns
    -------
    dict
        The packaged defaults, updated by the file, then by each assignment.

    Raises
    ------
    UsageError
        Naming ``--params`` and the file's problem, or the bad assignment (``--set: unknown
        parameter 'x' (did you mean 'y'?)`` for a misspelt name).
    """
    params = default_parameters()
    if params_file is not None:
        try:
            params.update(read_parameter_file(params_file))
        except ParameterError as exc:
            raise UsageError(f"--params: {exc}") from None
        except UnicodeDecodeError:
            raise UsageError(f"--params: {params_file} is not UTF-8 text") from None
        except (AttributeError, TypeError) as exc:
            # a section of the wrong shape (a list where a mapping belongs, ...)
            raise UsageError(f"--params: {params_file} is malformed ({exc})") from None
    for assignment in assignments:
        try:
            name, value = parse_assignment(assignment)
        except ParameterError as exc:
            message = str(exc)
            if message.startswith("unknown parameter"):
                message = "--set: " + _unknown_parameter_hint(message)
            raise UsageError(message) from None
        params[name] = value
    return params


def check_output_path(flag: str, path: str | None) -> None:
    """Refuse an output file whose directory does not exist, before any work is spent on it.

    Parameters
    ----------
    flag : str
        The flag that names the file, for the message (``--csv``).
    path : str or None
        The file; None (the flag not given) passes.

    Raises
    ------
    UsageError
        For an empty name, a directory, or a file in a directory that does not exist.
    """
    if path is None:
        return
    if not path.strip():
        raise UsageError(f"{flag}: expected a file name (got {path!r})")
    target = Path(path)
    if target.is_dir():
        raise UsageError(f"{flag}: {path} is a directory")
    if not target.parent.is_dir():
        raise UsageError(f"{flag}: directory {str(target.parent)!r} does not exist")


@contextlib.contextmanager
def refusing_unwritable(flag: str, path: str) -> Iterator[None]:
    """Turn an OSError in the block into ``UsageError("FLAG: cannot write PATH: why")``."""
    try:
        yield
    except OSError as exc:
        raise UsageError(f"{flag}: cannot write {path}: {exc.strerror or exc}") from None


@contextlib.contextmanager
def refusing_plot_errors(path: str) -> Iterator[None]:
    """Turn the ways drawing ``--plot PATH`` fails into a :class:`UsageError` naming ``--plot``.

    Covers the block's import of the plotting module as well: matplotlib missing, the file not
    writable, or a suffix matplotlib has no format for.
    """
    try:
        with refusing_unwritable("--plot", path):
            yield
    except ModuleNotFoundError as exc:
        raise UsageError(f"--plot: needs {exc.name} (pip install matplotlib)") from None
    except ValueError as exc:  # unknown format (suffix)
        raise UsageError(f"--plot: {one_line(exc)}") from None


def run_main(
    prog: str,
    run: Callable[[Sequence[str] | None], int],
    argv: Sequence[str] | None,
    *,
    user_errors: tuple[type[Exception], ...] = (),
    broken_pipe_ok: bool = False,
) -> int:
    """Call ``run(argv)`` and turn every way out of it into an exit status.

    Parameters
    ----------
    prog : str
        The command's name, first on every message.
    run : callable
        The command: parses ``argv`` and returns the exit status.
    argv : sequence of str or None
        The arguments (None: ``sys.argv[1:]``, as argparse reads it).
    user_errors : tuple of exception types
        Raised for something the user must fix, besides :class:`UsageError`.
    broken_pipe_ok : bool
        Whether stdout closed early (piped into ``head``, say) ends the command with 0 and no
        message, instead of as an internal error.

    Returns
    -------
    int
        ``run``'s status; 2 (:data:`EXIT_USAGE`) for a user error, reported as one line
        ``PROG: error: ...`` on stderr; argparse's own status (0 for ``--help``); 130 for
        Ctrl-C; 1 (:data:`EXIT_FAILED`) for any other exception, reported on one line as an
        internal error, never as a traceback.
    """
    refusals: tuple[type[Exception], ...] = (UsageError, *user_errors)
    try:
        return run(argv)
    except refusals as exc:
        print(f"{prog}: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except SystemExit as exc:  # --help, or argparse leaving on its own
        return exc.code if isinstance(exc.code, int) else EXIT_OK
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    except BrokenPipeError as exc:
        if not broken_pipe_ok:
            return _internal_error(prog, exc)
        # nothing left to report, and the interpreter must not complain when it flushes
        # stdout at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except Exception as exc:  # a bug, not a user error: still one line, never a traceback
        return _internal_error(prog, exc)


def _internal_error(prog: str, exc: Exception) -> int:
    print(f"{prog}: error: internal error: {type(exc).__name__}: {one_line(exc)}", file=sys.stderr)
    return EXIT_FAILED
