"""The one error hierarchy of taskgrasp.

Every error a user can cause derives from :class:`TaskGraspError`, so callers can catch one type.
A message says what was expected, what arrived, and the valid choices or the config key.
"""

from __future__ import annotations


class TaskGraspError(Exception):
    """Base class of every error raised on purpose by taskgrasp."""


class ConfigError(TaskGraspError):
    """A configuration value is missing, of the wrong type, or names no known choice."""


class PluginError(TaskGraspError):
    """A plugin failed to import, registered a duplicate name, or no plugin has the asked name."""


class InputError(TaskGraspError):
    """A payload (array, pose, file) does not have the documented shape, range or content."""


class SimulationError(TaskGraspError):
    """The simulator could not build the scene or diverged while running a trial."""


class UnreachableError(SimulationError):
    """A pose is outside the robot's workspace or inside an obstacle."""


class CaptureError(InputError):
    """A recorded capture folder has a missing or malformed file or field (the message names
    both); like a config error, it is the user's to fix (the console exits with code 2)."""
