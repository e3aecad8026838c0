"""The layout is the architecture, and one way in: checks on the package's shape and on the one
place every entry point's settings come from."""

import ast
import dataclasses
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from hilserl import tasks
from hilserl.api import run_config
from hilserl.cli import build_parser
from hilserl.cli.commands import _config
from hilserl.config import RunConfig

PACKAGE = Path(__file__).resolve().parents[1] / "hilserl"
MODULES = sorted(PACKAGE.rglob("*.py"))


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
    return out


def test_modules_and_functions_stay_readable():
    for path in MODULES:
        src = path.read_text()
        assert len(src.splitlines()) <= 350, f"{path} has {len(src.splitlines())} lines"
        for node in ast.walk(ast.parse(src)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                assert n <= 80, f"{path}:{node.lineno} {node.name} has {n} lines"


def test_learners_import_nothing_from_the_run_config_or_the_cli():
    for path in sorted((PACKAGE / "learners").glob("*.py")):
        ours = {m for m in _imports(path) if m.split(".")[0] == "hilserl"}
        bad = [m for m in ours if not m.startswith(("hilserl.learners", "hilserl.core"))]
        assert not bad, f"{path.name} imports {bad}"


def test_no_arm_is_told_apart_by_its_name():
    """Arms differ by their ArmKind's data, never by a string check in the pipeline."""
    pat = re.compile(r"""==\s*["'](hil|scratch)["']|["'](hil|scratch)["']\s*==""")
    for path in sorted((PACKAGE / "experiment").glob("*.py")):
        assert not pat.search(path.read_text()), f"{path.name} checks an arm's name"


@pytest.mark.parametrize("name", list(tasks.SUITE))
def test_the_api_and_the_cli_resolve_the_same_run_for_every_task(name):
    cli = _config(RunConfig, build_parser().parse_args(["run", "--env", name, "--out", "o"]))
    api = run_config(name, out="o")
    assert dataclasses.asdict(api.resolved()) == dataclasses.asdict(cli.resolved())


def test_the_config_json_of_the_api_equals_the_clis_on_push(tmp_path):
    """The check of the defect: a push run through hilserl.api.run and `hilserl run` write the
    same config.json (the recommended preset, for both)."""
    from hilserl.api import run

    flags = ["--smoke", "--quiet", "--arms", "hil", "--no-parallel-arms"]
    p = subprocess.run(
        [sys.executable, "-m", "hilserl.cli", "run", "--env", "pusher_push", *flags, "--out",
         str(tmp_path / "cli")], capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    run("pusher_push", tmp_path / "api", smoke=True, quiet=True, arms="hil", parallel_arms=False)
    cli = json.loads((tmp_path / "cli" / "config.json").read_text())
    api = json.loads((tmp_path / "api" / "config.json").read_text())
    assert cli.pop("out") != api.pop("out")
    assert cli == api
    assert cli["preset"] == "recommended" and cli["utd"] == 10 and cli["interventions"] is True
    assert cli["update"] == "eager"  # the preset's compiled update gives way under --smoke


def test_a_config_file_sets_a_research_variant_and_flags_beside_it_win(tmp_path):
    variant = tmp_path / "utd10.toml"
    variant.write_text('env_id = "pusher_push"\n[online]\nutd = 10\nn_critics = 10\n')
    ns = build_parser().parse_args(["run", "--config", str(variant), "--n-critics", "4"])
    from hilserl.cli import with_config_file

    ns = with_config_file(build_parser(), ["run", "--config", str(variant), "--n-critics", "4"], ns)
    cfg = _config(RunConfig, ns).resolved()
    assert (cfg.env_id, cfg.utd, cfg.n_critics, cfg.gamma) == ("pusher_push", 10, 4, 0.97)
    assert run_config("pusher_push", "o", config=str(variant)).resolved().utd == 10
    bad = tmp_path / "bad.toml"
    bad.write_text("[online]\nreward = 'sparse'\n")
    with pytest.raises(ValueError, match=r"\[online\] has no field 'reward'"):
        run_config("pusher_push", "o", config=str(bad))
