import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# keep every cache inside the project's ignored folders
os.environ.setdefault("MPLCONFIGDIR", str(ROOT / ".cache" / "matplotlib"))


def pytest_collection_modifyitems(config, items):
    """The long real-training regression tests first, so that with a worker per core they run
    beside the rest rather than after it; `slow` tests run only when asked for: `pytest -m slow`
    (CI runs the rest)."""
    items.sort(key=lambda item: "regression" not in item.keywords)  # stable: order kept otherwise
    if "slow" in (config.getoption("-m") or ""):
        return
    skip = pytest.mark.skip(reason="slow: run with -m slow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@pytest.fixture
def hilserl_cmd():
    """The CLI as a subprocess, exactly as a user runs it."""
    return [sys.executable, "-m", "hilserl.cli"]


@pytest.fixture(scope="session")
def load_benchmark():
    """``load_benchmark("imitation")``: ``benchmarks/imitation.py`` as a module (benchmarks are
    scripts, not a package)."""
    import importlib.util

    def load(name: str):
        spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod

    return load
