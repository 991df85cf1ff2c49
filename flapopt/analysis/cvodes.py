"""CVODES calls that fail in one line: SUNDIALS' and CasADi's C-level messages are captured, not printed.

CVODES reports through its own error handler, which CasADi's Python bindings route to ``sys.stderr``
(and C code writes to file descriptor 2 directly): a stiff or diverging integration printed hundreds
of thousands of lines ("Internal t = … h = …", "Inf detected for output ode") before CasADi raised a
many-line
``RuntimeError``. :func:`call` runs one evaluation with both redirected to temporary buffers,
and on failure raises :class:`~flapopt.errors.ComputeError` with one line: CVODES's return flag, its
first own message and how many it wrote. Messages of a successful call (CVODES's "t + h = t"
warnings on a call that still met its tolerances) are dropped. :data:`OPTIONS` switches off CasADi's
per-evaluation warnings at the source.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import sys
import tempfile

from flapopt.errors import ComputeError

__all__ = ["OPTIONS", "call"]

OPTIONS = {"show_eval_warnings": False}
"""CasADi integrator options added to every CVODES integrator of flapopt (no per-evaluation warnings)."""

_MAX_READ = 1 << 16
_FLAG = re.compile(r'returned "([A-Z_]+)"')


@contextlib.contextmanager
def _captured_fd2():
    """Redirect file descriptor 2 to a temporary file within the block; the box gets the first 64 KiB."""
    box: list[str] = []
    py_stderr, text = sys.stderr, io.StringIO()
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):  # no descriptor 2 (a daemon): nothing to capture
        yield box
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        sys.stderr = text  # CasADi's Python bindings send its C++ streams through sys.stderr
        try:
            yield box
        finally:
            sys.stderr = py_stderr
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            box.append(text.getvalue()[:_MAX_READ] + tmp.read(_MAX_READ).decode("utf-8", errors="replace"))


def _summary(exc: RuntimeError, captured: str) -> str:
    text = str(exc)
    flag = _FLAG.search(text)
    lines = [ln.strip() for ln in captured.splitlines() if ln.strip()]
    own = [ln for ln in lines if not ln.startswith("CasADi -")]
    first = (own or lines or [text.strip().splitlines()[-1] if text.strip() else "no message"])[0]
    what = flag.group(1) if flag else "failed"
    more = f"; {len(lines)} solver messages" if len(lines) > 1 else ""
    return f"CVODES {what}: {first[:200]}{more}"


def call(fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` (a CasADi Function containing a CVODES integrator), quietly.

    Raises
    ------
    flapopt.errors.ComputeError
        The integration failed (too much work, a non-finite right-hand side, convergence failures):
        one line naming CVODES's flag and its first message.
    """
    with _captured_fd2() as box:
        try:
            out = fn(*args, **kwargs)
            failure = None
        except RuntimeError as exc:
            out, failure = None, exc
    if failure is not None:
        raise ComputeError(_summary(failure, box[0] if box else "")) from None
    return out
