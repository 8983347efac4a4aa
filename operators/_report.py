"""How an operator refuses: a :class:`~core.errors.VideoSpritesError` becomes its error report.

Core and the scene layer raise ``VideoSpritesError`` with a message that
names the file, actor or constraint; an operator shows that message in the
status bar (``self.report({'ERROR'}, ...)``, which a script calling
``bpy.ops`` sees as ``RuntimeError``) and ends ``{'CANCELLED'}``. Every
operator does it through :func:`reports_errors`, so none words it
differently::

    @reports_errors
    def execute(self, context):
        item = libraries.active_library(context)   # may raise VideoSpritesError
        ...
        return {"FINISHED"}

A modal handler that should keep running after an error calls
:func:`report_error` itself.
"""

import functools
import inspect

from ..core.errors import VideoSpritesError

__all__ = ["reports_errors", "report_error"]

CANCELLED = {"CANCELLED"}


def report_error(operator, err, prefix=None):
    """Show ``err`` as ``operator``'s error report; returns ``{'CANCELLED'}`` for the caller to return.

    Parameters
    ----------
    operator : bpy.types.Operator
    err : Exception or str
        The message is ``str(err)``.
    prefix : str, optional
        Put before the message as ``"PREFIX: message"``.
    """
    message = str(err) if prefix is None else f"{prefix}: {err}"
    operator.report({"ERROR"}, message)
    return CANCELLED


def reports_errors(method=None, *, prefix=None, before=None):
    """Decorate an operator method: a ``VideoSpritesError`` it raises is reported and cancels it.

    Parameters
    ----------
    method : callable
        ``execute(self, context)``, ``invoke(self, context, event)`` or ``modal(...)``.
    prefix : callable, optional
        ``prefix(self) -> str``, put before the message (``"cannot add FOLDER: ..."``).
    before : callable, optional
        ``before(context, err)``, called first, e.g. to make the actor the error
        names the active one.

    Examples
    --------
    ``@reports_errors`` or ``@reports_errors(prefix=lambda op: f"cannot add {op.directory}")``.
    """
    def wrap(method):
        def call(self, context, *args):
            try:
                return method(self, context, *args)
            except VideoSpritesError as err:
                if before is not None:
                    before(context, err)
                return report_error(self, err, None if prefix is None else prefix(self))

        # Blender checks a registered method's argument count, so the wrapper spells its arguments out.
        if len(inspect.signature(method).parameters) == 3:
            def wrapped(self, context, event):
                return call(self, context, event)
        else:
            def wrapped(self, context):
                return call(self, context)
        return functools.wraps(method)(wrapped)

    return wrap if method is None else wrap(method)
