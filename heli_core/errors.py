"""The one shape of a validation error: a ValueError that names the offending field and says
where it sits in a request (``loc``), so the CLI, the API's 422s and the forms read it the same way."""

from __future__ import annotations

import copy
from typing import Any

Loc = tuple[Any, ...]  # ("options", "dt"), ("hyperparameters", "w0"), ("algorithms", 1): str and int parts


class FieldError(ValueError):
    """``str(err)`` is "field: message" (the message alone where the class's ``field_in_text`` is
    False: its messages name the field themselves); ``err.field`` names the field and ``err.loc``
    its place in a request (by default the class's ``loc_prefix`` and then the field)."""

    loc_prefix: Loc = ()
    field_in_text = True

    def __init__(self, field: str, message: str, loc: Loc | None = None) -> None:
        super().__init__(f"{field}: {message}" if self.field_in_text else message)
        self.field = field
        self.message = message
        self.loc: Loc = tuple(loc) if loc is not None else (*self.loc_prefix, field)

    def with_prefix(self, *prefix: Any) -> "FieldError":
        """The same error one level down: its loc under ``prefix`` (a campaign's algorithm, say)."""
        nested = copy.copy(self)
        nested.loc = (*prefix, *self.loc)
        return nested

    def at(self, *loc: Any) -> "FieldError":
        """The same error at another place of a request (loc replaced)."""
        moved = copy.copy(self)
        moved.loc = tuple(loc)
        return moved

    def __reduce__(self):  # picklable across worker processes despite the two-argument __init__
        return (_rebuild, (type(self), ValueError.__str__(self), self.__dict__))


def _rebuild(cls: type, text: str, state: dict[str, Any]) -> FieldError:
    """Unpickle any FieldError subclass whatever its __init__ takes: its text and attributes as they were."""
    err = cls.__new__(cls)
    ValueError.__init__(err, text)
    err.__dict__.update(state)
    return err
