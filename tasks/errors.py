"""Domain exceptions (DESIGN.md section 4). Expected failures get their own type; only
``TransientError`` (and network-like built-ins) are retried by the stage framework."""

from __future__ import annotations

__all__ = ["AeroplaceError", "TaskFormatError", "ConfigError", "RegistrationFailed", "SegmentationFailed",
           "NoSupportFound", "GroundingInconsistent", "PlanningFailed", "UnsafeTrajectory", "TransientError",
           "TRANSIENT_ERRORS", "is_transient"]


class AeroplaceError(Exception):
    """Base of every expected pipeline failure."""


class TaskFormatError(AeroplaceError, ValueError):
    """The task folder is malformed; the message names the file and the field."""


class ConfigError(AeroplaceError, ValueError):
    """A configuration file is malformed; the message names the file and the field."""


class RegistrationFailed(AeroplaceError):
    """The goal image could not be mapped onto the scene image."""


class SegmentationFailed(AeroplaceError):
    """No object mask could be found."""


class NoSupportFound(AeroplaceError):
    """No support surface matches the placed object's contact candidates."""


class GroundingInconsistent(AeroplaceError):
    """The object in the goal image and the real object disagree (e.g. in height): one of the masks is
    not the object, and placing by it would put the object somewhere the image does not show."""


class PlanningFailed(AeroplaceError):
    """No collision-free path or flow was found."""


class UnsafeTrajectory(AeroplaceError):
    """A trajectory violates clearance or the AM's limits."""


class TransientError(AeroplaceError):
    """A failure worth retrying: network, rate limit, link loss."""


TRANSIENT_ERRORS: tuple[type[BaseException], ...] = (TransientError, ConnectionError, TimeoutError)


def is_transient(exc: BaseException | None) -> bool:
    """Whether ``exc`` is of a type the stage framework retries."""
    return isinstance(exc, TRANSIENT_ERRORS)
