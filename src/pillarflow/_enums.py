"""The one parser of named choices (a string from the CLI or a file → an Enum member).

Every ``Enum.parse`` of the package calls :func:`parse_enum`, so every such error reads
``<name> = 'x' is not valid; valid choices: a, b, c`` (DESIGN §3: a string is checked
against an Enum and the error lists the valid choices).
"""

from __future__ import annotations

import enum
from typing import TypeVar

from .errors import ParameterError, ParameterTypeError

E = TypeVar("E", bound=enum.Enum)


def choice_name(member: enum.Enum) -> str:
    """The text a user types for ``member``: its value for text enums, else its name."""
    return member.value if isinstance(member.value, str) else member.name.lower()


def choices(cls: type[enum.Enum]) -> tuple[str, ...]:
    """The valid texts of ``cls``, in declaration order."""
    return tuple(choice_name(m) for m in cls)


def parse_enum(cls: type[E], value: object, name: str) -> E:
    """The member of ``cls`` named by ``value`` (case and surrounding blanks ignored).

    Parameters
    ----------
    cls : Enum subclass
    value : str or member of ``cls``
    name : str
        Parameter name for the message (``friction``, ``limiter``, ...).

    Raises
    ------
    ParameterError
        ``value`` names no member; the message lists the valid choices.
    ParameterTypeError
        ``value`` is neither a string nor a member (a number, bytes, None, ...).
    """
    if isinstance(value, cls):
        return value
    valid = ", ".join(choices(cls))
    if not isinstance(value, str) or isinstance(value, enum.Enum):
        raise ParameterTypeError(
            f"{name} = {value!r} is not valid (not text); valid choices: {valid}")
    key = value.strip().lower()
    for member in cls:
        if key in (choice_name(member).lower(), member.name.lower()):
            return member
    raise ParameterError(f"{name} = {str(value)!r} is not valid; valid choices: {valid}")
