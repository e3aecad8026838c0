"""The exception types a run raises besides ValueError/OSError."""


class NumericalFault(RuntimeError):
    """A loss or action went non-finite; training stopped."""


class Interrupted(RuntimeError):
    """SIGINT/SIGTERM arrived; the run stopped at a safe point."""
