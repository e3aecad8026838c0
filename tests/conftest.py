import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# keep every cache inside the project's ignored folders
os.environ.setdefault("MPLCONFIGDIR", str(ROOT / ".cache" / "matplotlib"))


@pytest.fixture
def hilserl_cmd():
    """The CLI as a subprocess, exactly as a user runs it."""
    return [sys.executable, "-m", "hilserl.cli"]
