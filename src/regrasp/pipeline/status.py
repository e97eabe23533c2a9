"""Object statuses and the rejection guard of the pipeline stages.

Every stage writes a small JSON status beside its outputs:
``{"status": "ok", ...what the stage found}`` or ``{"status": "rejected",
"reason": <one line>, ...what earlier stages found}``. :func:`guard` runs a
stage's work for an accepted object and turns any failure into a rejection
of that object only (docs/design.md §3).
"""

import sys
import traceback

from ..errors import Rejected, WriteError
from .io.artifacts import write_json


def ok(status):
    """Whether a status says the object is still accepted."""
    return status.get("status") == "ok"


def rejected(reason, **extra):
    """A rejection status with a one-line reason (and what was known before)."""
    return dict(extra, status="rejected", reason=str(reason).splitlines()[0] if reason else "")


def known(status):
    """What earlier stages found (size, faces ...), kept when a later one rejects."""
    return {k: v for k, v in status.items() if k not in ("status", "reason")}


def guard(stage, status, work, write_empty, out_json):
    """Run ``work()`` for an accepted object; reject it on any failure.

    ``work`` writes the stage's outputs and returns the new status. When the
    object was rejected upstream, or ``work`` raises, ``write_empty()``
    writes valid empty outputs and the rejection goes on downstream. A
    :class:`~regrasp.errors.Rejected` becomes the object's reason as it is;
    any other error is logged with its traceback (the job's log) and
    becomes the reason ``"<stage> failed: <type>: <message>"``, so one bad
    object never stops the run. A :class:`~regrasp.errors.WriteError` (an output
    that cannot be written) is raised as it is: the job fails and nothing is rejected.
    """
    if ok(status):
        try:
            write_json(out_json, work())
            return
        except WriteError:
            raise  # the results folder's fault, not the object's: the job fails
        except Rejected as exc:
            status = rejected(str(exc), **known(status))
        except Exception as exc:  # noqa: BLE001 - any failure rejects this object only
            traceback.print_exc(file=sys.stderr)
            status = rejected(f"{stage} failed: {type(exc).__name__}: {exc}", **known(status))
    write_empty()
    write_json(out_json, status)
