"""The exit-code contract shared by every command line, and its argument checks.

Every ``python -m graspopt.*`` / ``llm_frontend.*`` command exits with

* 0: the work was done;
* 2: a user mistake, nothing valid to do (bad flag value, missing or all-bad input, an ``--out``
  that cannot be written, a request too large for memory): one ``error: ...`` line on stderr
  (bad input lines are also reported, one line each, with their line numbers) and no output file;
* 1: a bug; the traceback is printed.

Argument values are range-checked at parse time by the ``type=`` functions below (argparse turns
their ``ArgumentTypeError`` into a usage line and exit 2); ``--out`` is checked for writability
by `check_output_path` before any work starts, so a long run never fails at its last step.
"""

from __future__ import annotations

import argparse
import functools
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any, Callable, Literal, Mapping


class UserError(ValueError):
    """A mistake of the caller; `run_main` prints its one-line message and exits 2."""


def run_main(main: Callable[..., int]) -> Callable[..., int]:
    """Decorate a command's ``main(argv)`` so that it returns its exit code: a `UserError`
    becomes ``error: <message>`` on stderr and 2; argparse's exit (usage error 2, ``--help`` 0)
    becomes its code; anything else (a bug) propagates with its traceback (exit 1)."""

    @functools.wraps(main)
    def wrapper(*args, **kwargs) -> int:
        try:
            return main(*args, **kwargs)
        except UserError as error:
            fail(error)
            return 2
        except SystemExit as exit_:
            if exit_.code is None or isinstance(exit_.code, int):
                return exit_.code or 0
            raise

    return wrapper


def configure_logging(quiet: bool = False) -> None:
    """The commands' log lines on stderr ("INFO graspopt.objects.importer: ..."): INFO and up, or
    with ``quiet`` (``--quiet``) warnings and errors only."""
    import logging

    logging.basicConfig(level=logging.WARNING if quiet else logging.INFO, format="%(levelname)s %(name)s: %(message)s")


def fail(error: BaseException | str) -> int:
    """Print ``error: <first line of the message>`` on stderr; returns 2 (the user-mistake code)."""
    text = str(error).strip()
    message = text.splitlines()[0] if text else type(error).__name__
    print(f"error: {message}", file=sys.stderr)
    return 2


# ----------------------------------------------------------------------------- argparse types


def _integer(text: str) -> int:
    try:
        return int(str(text).strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


def _float(text: str) -> float:
    try:
        value = float(str(text).strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def _bounded(parse, low: float, inclusive: bool, rule: str, doc: str):
    """An argparse ``type=`` that parses with ``parse`` and refuses values below ``low`` (or at it,
    unless ``inclusive``), saying ``must be <rule>``."""

    def check(text: str):
        value = parse(text)
        if value < low or (value == low and not inclusive):
            raise argparse.ArgumentTypeError(f"must be {rule}, got {value:g}")
        return value

    check.__doc__ = doc
    return check


positive_int = _bounded(_integer, 1, True, "a positive integer (>= 1)", "argparse ``type=``: an integer >= 1.")
non_negative_int = _bounded(_integer, 0, True, "an integer >= 0", "argparse ``type=``: an integer >= 0.")
positive_float = _bounded(_float, 0.0, False, "> 0", "argparse ``type=``: a finite number > 0.")
non_negative_float = _bounded(_float, 0.0, True, ">= 0", "argparse ``type=``: a finite number >= 0.")


def non_negative_float_or_none(text: str) -> float | None:
    """argparse ``type=``: a finite number >= 0, or "none" (any case) for None (the test is off)."""
    if str(text).strip().lower() == "none":
        return None
    try:
        return non_negative_float(text)
    except argparse.ArgumentTypeError as error:
        raise argparse.ArgumentTypeError(f"{error} (or 'none' to turn the test off)") from None


def margin_or_none(text: str) -> tuple[float, float] | None:
    """argparse ``type=``: "METRES,DEGREES" (each a finite number > 0), e.g. "0.01,10", or "none"."""
    if str(text).strip().lower() == "none":
        return None
    parts = str(text).split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected METRES,DEGREES (e.g. 0.01,10) or 'none', got {text!r}")
    try:
        return positive_float(parts[0]), positive_float(parts[1])
    except argparse.ArgumentTypeError as error:
        raise argparse.ArgumentTypeError(f"{text!r}: each of METRES,DEGREES {error}") from None


def existing_dir(text: str) -> Path:
    """argparse ``type=``: a folder that exists (e.g. ``--hand-dir``)."""
    path = Path(text)
    if not path.is_dir():
        raise argparse.ArgumentTypeError(f"{'not a folder' if path.exists() else 'folder not found'}: {text}")
    return path


def read_config(path: str | Path) -> dict[str, Any]:
    """The mapping in a ``--config`` YAML file ({} for an empty file); `UserError` if the file is
    missing, is not YAML or is not a mapping."""
    import yaml

    path = Path(path)
    if not path.is_file():
        raise UserError(f"config file not found: {path}")
    try:
        values = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        raise UserError(f"{path}: not valid YAML ({str(error).splitlines()[0]})") from None
    if values is None:
        return {}
    if not isinstance(values, dict):
        raise UserError(f"{path}: a config file must map option names to values, got a {type(values).__name__}")
    return values


def check_typed_values(parser: argparse.ArgumentParser, values: Mapping[str, Any], source: str) -> None:
    """Apply the parser's ``type=`` and ``choices=`` checks to values that bypass parsing (keys of
    a ``--config`` YAML file, set as defaults). Raises `UserError` naming ``source`` and the key."""
    actions = {action.dest: action for action in parser._actions}
    for key, value in values.items():
        action = actions.get(key)
        if action is None or value is None:
            continue
        items = value if isinstance(value, list) and action.nargs is None and isinstance(action, argparse._AppendAction) else [value]
        for item in items:
            if action.type in _CHECKED_TYPES:
                if isinstance(item, bool) or not isinstance(item, (int, float, str)):
                    raise UserError(f"{source}: {key}: expected a number, got {item!r}")
                _check(action.type, item, f"{source}: {key}")
            elif action.type is existing_dir:
                _check(existing_dir, item, f"{source}: {key}")
            if action.choices is not None and item not in action.choices:
                raise UserError(f"{source}: {key}: {item!r} is not one of {', '.join(map(str, action.choices))}")


def _check(kind: Callable[[str], Any], value: Any, where: str) -> None:
    try:
        kind(str(value))
    except argparse.ArgumentTypeError as error:
        raise UserError(f"{where}: {error}") from None


_CHECKED_TYPES = (positive_int, non_negative_int, positive_float, non_negative_float, non_negative_float_or_none)


# ----------------------------------------------------------------------------- output paths


def check_output_path(path: str | Path, kind: Literal["file", "dir"] = "file", flag: str = "--out") -> Path:
    """Check, before any work, that ``path`` can be written as a ``kind`` ("file" or "dir").

    A file must not be an existing folder; a folder must not be an existing file; the nearest
    existing ancestor must be a folder in which a file can really be created (probed with a
    temporary file that is removed at once, so read-only mounts and /proc are caught even as
    root). Nothing is left behind. Returns ``path``; raises `UserError` with one line otherwise.
    """
    path = Path(path)
    if kind == "file" and path.is_dir():
        raise UserError(f"{flag} {path}: is a folder; give a file name")
    if kind == "dir" and path.exists() and not path.is_dir():
        raise UserError(f"{flag} {path}: exists and is not a folder")
    ancestor = path if (kind == "dir" and path.is_dir()) else path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise UserError(f"{flag} {path}: {ancestor} is a file, not a folder")
    try:
        descriptor, probe = tempfile.mkstemp(prefix=".graspopt-write-check.", dir=ancestor)
    except OSError as error:
        raise UserError(f"{flag} {path}: cannot write in {ancestor} ({error.strerror or error})") from None
    os.close(descriptor)
    os.unlink(probe)
    return path
