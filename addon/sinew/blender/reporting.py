"""The one way an operator turns an error into a report: its method raises, and `reported`
(or `report_error`, where a modal operator goes on) tells the user in Blender's status bar
and info log. Only the errors the user can act on (sinew.errors.REPORTED) are caught; any
other exception is a bug and keeps its traceback."""

import functools

from ..errors import REPORTED


def report_error(op, error, failure="", level="ERROR"):
    """Reports `error` on operator `op` as "Sinew: <failure>: <error>"."""
    op.report({level}, f"Sinew: {failure}: {error}" if failure else f"Sinew: {error}")


def reported(failure=""):
    """Decorates an operator's execute or invoke: an error it raises is reported (prefixed
    with `failure`, e.g. "cannot classify") and the operator is cancelled."""
    def wrap(method):
        def guarded(self, *args):
            try:
                return method(self, *args)
            except REPORTED as e:
                report_error(self, e, failure)
                return {"CANCELLED"}

        # Blender checks the argument count of execute (self, context) and invoke (self,
        # context, event), so the wrapper keeps the method's.
        if method.__code__.co_argcount == 3:
            def run(self, context, event):
                return guarded(self, context, event)
        else:
            def run(self, context):
                return guarded(self, context)
        return functools.wraps(method)(run)
    return wrap
