"""Typed errors shared by the library, the CLI and the service.

Every input problem is an :class:`InvalidInputError` naming the offending ``field`` and
the ``reason``; the CLI turns it into one line on stderr and exit code 2, the service into
HTTP 422. Nothing here imports anything outside the standard library.
"""

from __future__ import annotations


class UavchaosError(Exception):
    """Base class of every error raised on purpose by uavchaos."""


class InvalidInputError(UavchaosError, ValueError):
    """An input value is unusable: ``field`` names it, ``reason`` says why."""

    def __init__(self, field: str, reason: str) -> None:
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}")

    def __reduce__(self) -> tuple[object, ...]:
        # picklable with the subclasses' own __init__ signatures: an error raised in a
        # worker process (analyze race --jobs, tune) reaches the parent as itself
        # instead of breaking the process pool
        return (_restore, (type(self), self.field, self.reason, dict(self.__dict__)))


def _restore(
    cls: type[InvalidInputError], field: str, reason: str, state: dict[str, object]
) -> InvalidInputError:
    exc = cls.__new__(cls)
    InvalidInputError.__init__(exc, field, reason)
    exc.__dict__.update(state)
    return exc


class UnknownSystemError(InvalidInputError):
    """A dynamical-system name that is not in the registry."""

    def __init__(self, name: str, known: list[str], field: str = "system") -> None:
        super().__init__(field, f"unknown system {name!r}; known: {', '.join(sorted(known))}")
        self.name = name
