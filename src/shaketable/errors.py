"""The project's exception types.

Every message names the value received, what was expected, and the fix, so that the CLI can
print it as one line and exit with code 2 (a user mistake), without a traceback.
"""


# The exit codes beyond a user mistake's 2, the same for every command: a safety stop (the
# limit switch or any interlock; the results are kept, marked partial) and an interruption
# (SIGINT or SIGTERM; what was kept is said).
EXIT_SAFETY_STOP = 3
EXIT_INTERRUPTED = 130


class ShaketableError(Exception):
    """Base class of every error caused by the user's input or configuration."""


class ConfigError(ShaketableError):
    """A parameter or configuration file is invalid (unknown key, bad value, wrong type)."""


class MotionError(ShaketableError):
    """A ground-motion record is missing, malformed, or cannot be used."""


class RecordFormatError(MotionError):
    """A record file's format is not the one its extension says (or it has no known one).

    Commands with a format option add how to give it; the message itself does not name one.
    """


class LimitError(ShaketableError):
    """A reference cannot fit the table's envelope, even scaled."""


class VisionError(ShaketableError):
    """A video cannot be read or measured."""


class RunInterruptedError(ShaketableError):
    """Ctrl-C or SIGTERM stopped a command; the message says what was kept (exit code 130)."""

    exit_code = EXIT_INTERRUPTED
