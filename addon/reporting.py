"""Core raises, the add-on reports: an operator reports a user-fixable error in one line and
cancels. Anything else is a bug and propagates."""

from __future__ import annotations

import functools

from ..core.errors import ErgoReachError


def reports_errors(execute):
    """Decorate an operator's ``execute``: :class:`ErgoReachError` becomes an error report and
    ``{'CANCELLED'}``."""

    @functools.wraps(execute)
    def wrapper(self, context):
        try:
            return execute(self, context)
        except ErgoReachError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}

    return wrapper
