"""The toolkit's user-facing error, a leaf every layer may import.

A :class:`ConfigError` carries one line that names the field, the value and what is allowed; the
CLI prints it as ``error: <message>`` and exits with code 2. It is the one root of every
configuration error: each layer's own (``PlantConfigError``, ``TaskConfigError``,
``ReferenceConfigError``, ``CaseLineError``, ``ControllerConfigError``, ``CurriculumError``,
``ZooError``, ``CheckpointError``, ...) subclasses it, so ``except ConfigError`` catches them all.
It subclasses :class:`ValueError`, so an ``except ValueError`` written before keeps working.
"""

from __future__ import annotations


class ConfigError(ValueError):
    """A configuration value is not allowed; the message is one line naming field and value."""


class CheckpointError(ConfigError):
    """A checkpoint or state file is missing, malformed or names a path outside its run dir."""
