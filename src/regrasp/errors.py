"""The one family of errors that reject an object, with a one-line reason.

A stage that raises :class:`Rejected` (or a subclass) rejects the object it
works on: its status records the message, its outputs are written empty,
and the other objects go on (:mod:`regrasp.pipeline.status`). Any other exception in
a stage is a bug; it rejects the object too, but with its traceback logged.

- :class:`Rejected`     the base: the object cannot go on, and why
- :class:`ObjectError`  the object file cannot be used (unreadable, NaN, no volume ...)
- :class:`PolygonError` a 2D object file that is not one simple polygon

One error is not the object's fault and never rejects it: :class:`WriteError`, an output
that cannot be written (a full disk, a read-only folder). The job fails, naming the file,
and a rerun once the folder is writable does the work.

The message is one line and names the file when there is one:
``"<file>: <reason>"``.
"""


class Rejected(ValueError):
    """An object that cannot go on through the pipeline.

    Parameters
    ----------
    reason : str
        What is wrong, one line (later lines are dropped).
    path : str, optional
        The file at fault; the message then reads ``"<path>: <reason>"``.
    """

    def __init__(self, reason, path=None):
        reason = str(reason).splitlines()[0] if str(reason) else ""
        self.reason = reason
        self.path = None if path is None else str(path)
        super().__init__(f"{self.path}: {reason}" if self.path is not None else reason)

    def at(self, path):
        """The same rejection, naming ``path`` (kept when one is already named)."""
        if self.path is not None:
            return self
        return type(self)(self.reason, path)


class ObjectError(Rejected):
    """An object file that cannot be used (its message is ``"<file>: <reason>"``)."""


class PolygonError(ObjectError):
    """A 2D object file that does not hold one simple polygon."""


class WriteError(OSError):
    """An output the pipeline cannot write (full disk, read-only folder, no permission).

    Raised by :func:`regrasp.pipeline.io.artifacts.atomic_write` as ``"cannot write <path>: <reason>"``,
    with the errno of the failure; the stage's guard lets it through (the job fails, no
    object is rejected for it, and nothing half-written is left).
    """
