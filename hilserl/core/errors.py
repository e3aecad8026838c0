"""The exception types a run or sweep raises besides ValueError/OSError (no heavy imports, so
the CLI can catch them before it loads torch)."""


class NumericalFault(RuntimeError):
    """A loss or action went non-finite; training stopped."""


class Interrupted(RuntimeError):
    """SIGINT/SIGTERM arrived; the run stopped at a safe point."""


class SweepFailed(RuntimeError):
    """Some runs of a sweep failed; the others finished and were reported."""
