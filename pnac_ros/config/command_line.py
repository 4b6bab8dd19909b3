"""
What every `pnac` subcommand shares: the error type, argument types, output folders.

Errors.  ``CommandError`` (and OSError, e.g. a file that cannot be written) become one line
``pnac NAME: error: ...`` on stderr and exit status 1, without a traceback; usage errors exit
with 2 (argparse), Ctrl-C with 130.  Anything else is a bug and keeps its traceback.

Output directories (``add_out_dir_arguments`` / ``open_out_dir``).  Results are never
overwritten.  If --out already holds one of the command's files, the default
(--if-exists new) writes into the first fresh numbered sibling, ``runs/toy_1``,
``runs/toy_2``, ..., says so on stderr and reports the directory it used (in the table and
as "out" in JSON), so re-running a command just works, like a new log directory per launch;
--if-exists fail stops with an error instead.  Files are created exclusively (never
replaced), even if another run races for the same directory.
"""

import argparse
from collections.abc import Callable, Iterable, Iterator
import contextlib
import math
import os
from pathlib import Path
import sys
from typing import Any, BinaryIO, cast

__all__ = ['CommandError', 'add_out_dir_arguments', 'open_out_dir', 'positive_float',
           'positive_int', 'quiet_stdout', 'write_json_and_report', 'write_new_file']


class CommandError(Exception):
    """A user-facing failure: reported as one line on stderr, exit status 1."""


def positive_int(text: str) -> int:
    """Argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected an integer, got {text!r}') from None
    if value < 1:
        raise argparse.ArgumentTypeError(f'must be >= 1, got {value}')
    return value


def positive_float(text: str) -> float:
    """Argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a number, got {text!r}') from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f'must be a finite number > 0, got {text!r}')
    return value


def add_out_dir_arguments(parser: argparse.ArgumentParser, default: str,
                          artefacts: Iterable[str]) -> None:
    """Add --out and --if-exists; ``artefacts`` are the file names the command writes."""
    parser.add_argument('--out', default=default, metavar='DIR',
                        help=f'output directory, created if needed (default {default})')
    parser.add_argument('--if-exists', choices=('new', 'fail'), default='new',
                        help='when DIR already holds results: write into a fresh numbered '
                             'sibling DIR_1, DIR_2, ... (new, the default) or stop (fail)')
    parser.set_defaults(artefacts=tuple(artefacts))


def _holds_results(path: Path, artefacts: Iterable[str]) -> bool:
    return any((path / name).exists() for name in artefacts)


def open_out_dir(args: argparse.Namespace) -> Path:
    """Return the directory to write into, following the policy in the module docstring."""
    path = Path(args.out)
    if path.exists() and not path.is_dir():
        raise CommandError(f'--out {path} exists and is not a directory')
    if not _holds_results(path, args.artefacts):
        path.mkdir(parents=True, exist_ok=True)
        return path
    taken = ', '.join(a for a in args.artefacts if (path / a).exists())
    if args.if_exists == 'fail':
        raise CommandError(f'{path} already holds {taken}; choose another --out, remove '
                           'the old results, or use --if-exists new')
    base = path.absolute() if path.name in ('', '.', '..') else path
    for i in range(1, 10000):
        candidate = base.with_name(f'{base.name}_{i}')
        try:
            candidate.mkdir()
        except FileExistsError:
            continue
        print(f'note: {path} already holds {taken}; writing to {candidate}', file=sys.stderr)
        return candidate
    raise CommandError(f'no free numbered sibling of {path} (tried {base.name}_1 .. _9999)')


def write_new_file(path: str | os.PathLike[str], writer: Callable[[BinaryIO], object]) -> Path:
    """Create ``path`` exclusively and call ``writer(binary_file)``; never replaces a file."""
    path = Path(path)
    try:
        handle = open(path, 'xb')
    except FileExistsError:
        raise CommandError(f'{path} appeared while writing (another run?); not replaced') \
            from None
    try:
        with handle:
            writer(handle)
    except BaseException:
        path.unlink(missing_ok=True)
        raise
    return path


def write_json_and_report(path: str | os.PathLike[str], result: Any, as_json: bool,
                          table: str, note: str) -> Path:
    """Write `result` as JSON to `path` (a new file); print it (--json) or `table` + `note`."""
    import json
    text = json.dumps(result, indent=2) + '\n'
    written = write_new_file(path, lambda f: f.write(text.encode()))
    if as_json:
        print(json.dumps(result))
    else:
        print(table)
        print(note)
    return written


def _flush_c_stdio() -> None:
    """Flush C stdio buffers (a C library's printf output may still sit in them)."""
    try:
        import ctypes
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError, TypeError):
        pass


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Send everything written to stdout, by Python or by C libraries, to stderr meanwhile."""
    sys.stdout.flush()
    try:
        fd = sys.stdout.fileno()
        saved = os.dup(fd)
    except (AttributeError, OSError, ValueError):
        fd = saved = None               # stdout is not a real file (e.g. captured by a test)
    try:
        if fd is not None:
            os.dup2(sys.stderr.fileno(), fd)
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        _flush_c_stdio()
        if fd is not None:
            saved = cast(int, saved)        # set together with fd
            os.dup2(saved, fd)
            os.close(saved)
