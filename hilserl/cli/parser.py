"""The ``hilserl`` parser: one subcommand each, the run's flags built from ``RunConfig``'s fields
(typed from their annotations, ``Literal`` fields as choices, one ``--help`` group per config
group), and ``--config FILE.toml`` under the flags given beside it."""

from __future__ import annotations

import argparse
import dataclasses
import types
import typing

import hilserl
from hilserl.cli.commands import (
    cmd_baseline,
    cmd_export,
    cmd_export_onnx,
    cmd_grade,
    cmd_render,
    cmd_report,
    cmd_run,
    cmd_suite,
    cmd_sweep,
    cmd_tasks,
)
from hilserl.config import BaselineConfig, RunConfig
from hilserl.core.checks import literal_choices

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, not usage + traceback-looking noise
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see --help)\n")


def _finite_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if v != v or v in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return v


def _add_field(p, f, kind, multi: bool) -> None:
    """One ``--flag-name`` for a dataclass field, typed from its annotation."""
    flag = "--" + f.name.replace("_", "-")
    optional = typing.get_origin(kind) in (typing.Union, types.UnionType) and type(None) in (
        typing.get_args(kind)
    )
    choices = literal_choices(kind)
    if optional:
        kind = next(a for a in typing.get_args(kind) if a is not type(None))
    if choices is not None:
        kind = type(choices[0])
    default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
    help_ = f.metadata.get("help", "")
    if "reference" in f.metadata:
        r = f.metadata["reference"]
        shown = " ".join(map(str, r)) if isinstance(r, list) else r
        shown = "none" if shown in ("", None) else shown
        help_ += f" (reference: {shown}; default: the task's preset)"
    elif default not in (None, [], ""):
        shown = " ".join(map(str, default)) if isinstance(default, list) else default
        help_ += f" (default: {shown})"
    flags = (flag, *f.metadata.get("aliases", ()))
    if kind is bool:
        p.add_argument(flag, action=argparse.BooleanOptionalAction, default=default, help=help_)
    elif kind is list:
        p.add_argument(flag, nargs=f.metadata.get("nargs", "+"), type=f.metadata.get("type", str),
                       default=default, help=help_)  # fmt: skip
    else:
        p.add_argument(
            *flags, dest=f.name, type=_finite_float if kind is float else kind, default=default,
            nargs="+" if multi and f.metadata.get("sweep", True) else None,
            choices=choices, help=help_,
        )  # fmt: skip


def add_dataclass_args(
    p: argparse.ArgumentParser, cls, skip: tuple[str, ...] = (), multi: bool = False
) -> None:
    """One ``--flag-name`` per dataclass field (help from its metadata), in ``--help`` groups
    for ``RunConfig`` (one per config group). With ``multi`` every non-boolean flag takes one or
    more values (a sweep's swept flag)."""
    from hilserl.config import GROUPS, group_of

    hints = typing.get_type_hints(cls)
    sections = {}
    if cls is RunConfig:
        sections = {
            g: p.add_argument_group(g, c.__doc__.partition(": ")[2]) for g, c in GROUPS.items()
        }
    for f in dataclasses.fields(cls):
        if f.name in skip or not f.metadata.get("cli", True):
            continue
        where = sections.get(group_of(f.name), p)
        _add_field(where, f, hints[f.name], multi)


# ---- parser ------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="hilserl", description=__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"hilserl {hilserl.__version__}")
    sub = p.add_subparsers(dest="cmd", required=True, parser_class=_Parser)

    for add in (_run_parser, _baseline_parser, _report_parser, _grade_parser, _export_parser,
                _sweep_parser, _suite_parser, _render_parser, _export_corrections_parser,
                _tasks_parser):  # fmt: skip
        add(sub)
    return p


def _command(sub, fn, name: str, **kw) -> argparse.ArgumentParser:
    """A subcommand's parser, calling ``fn(namespace)``."""
    p = sub.add_parser(name, **kw)
    p.set_defaults(fn=fn)
    return p


CONFIG_HELP = ("a research variant's settings (fields at top level or in [group] tables); "
               "flags given beside it win")  # fmt: skip
BOUND_HELP = ("a third-party env whose episodes may last longer than N steps is refused "
              "[10000]; raise it for a longer time limit (changes no number)")  # fmt: skip


def _config_flag(p) -> None:
    p.add_argument("--config", default="", metavar="FILE.toml", help=CONFIG_HELP)


def _run_parser(sub) -> None:
    r = _command(
        sub,
        cmd_run,
        "run",
        help="the experiment: corrections, AWAC prior, HIL-SERL vs scratch",
        description=RunConfig.__doc__,
    )
    _config_flag(r)
    add_dataclass_args(r, RunConfig)
    _episode_bound_flag(r)


def _episode_bound_flag(p) -> None:
    p.add_argument("--episode-bound", type=int, default=None, metavar="N", help=BOUND_HELP)


def _baseline_parser(sub) -> None:
    b = _command(
        sub,
        cmd_baseline,
        "baseline",
        help="calibration figures of the random or expert policy",
        description=BaselineConfig.__doc__,
    )
    add_dataclass_args(b, BaselineConfig)


def _report_parser(sub) -> None:
    rep = _command(
        sub, cmd_report, "report", help="ledgers and figures from finished run directories"
    )
    rep.add_argument(
        "dirs",
        nargs="*",
        help="run directories, or folders holding them; a saved suite report (suite.json) "
        "merges into the suite table",
    )
    rep.add_argument("--out", default="", help="report folder (default DIR/report)")
    rep.add_argument(
        "--ablation",
        action="store_true",
        help="each DIR is one variant's folder of seed runs: the online fine-tuning "
        "ablation table (online policy vs the prior alone)",
    )
    rep.add_argument(
        "--leaderboard", default="", metavar="FILE", help="print a `hilserl grade` leaderboard"
    )
    rep.add_argument(
        "--seeds", type=int, nargs="+", metavar="SEED",
        help="with --ablation: only these training seeds of each variant (tuning seeds apart "
        "from confirmation seeds)",
    )  # fmt: skip


def _grade_parser(sub) -> None:
    g = _command(
        sub,
        cmd_grade,
        "grade",
        help="any policy on a task's held-out test seeds: success with its Wilson CI",
        description="Grade any policy on a task's held-out test seeds (the seeds every "
        "hilserl run reports its success on), with the ledgers' intervals.",
    )
    g.add_argument("--env", dest="env_id", default="pusher_reach", help="task (name or id)")
    what = ("a run directory or actor .pt, module:attr (act(obs) -> action), an .onnx file, an "
            "SB3 .zip, expert or random")  # fmt: skip
    g.add_argument("--policy", required=True, help=what)
    for flag, help_ in (
        ("--against", "a second policy: the Newcombe difference CI"),
        ("--name", "the policy's name on the leaderboard"),
        ("--json", "write the grade here (FILE)"),
        ("--leaderboard", "append it here (FILE, JSONL)"),
    ):
        g.add_argument(flag, default="", help=help_)
    g.add_argument("--episodes", type=int, default=None, help="test episodes [task default]")
    _episode_bound_flag(g)


def _export_parser(sub) -> None:
    onnx = "a run's actor as an ONNX graph (pip install 'hilserl[onnx]')"
    x = _command(sub, cmd_export_onnx, "export", help=onnx)
    x.add_argument("--run", required=True, help="a finished run directory")
    x.add_argument("--policy", default="hil", choices=["hil", "scratch", "prior"])
    x.add_argument("--final", action="store_true", help="the final online actor, not the best")
    x.add_argument("--out", required=True, help="output .onnx file")
    x.add_argument("--force", action="store_true", help="overwrite --out")


def _sweep_parser(sub) -> None:
    what = "`hilserl run` over seeds (and one swept flag), then report"
    eg = "Run flags take several values to sweep one of them, e.g. --corr-episodes 5 60."
    s = _command(sub, cmd_sweep, "sweep", help=what, description=eg)
    _pool_flags(s)
    _config_flag(s)
    add_dataclass_args(s, RunConfig, skip=("seed", "resume", "video"), multi=True)


def _pool_flags(p) -> None:
    """A sweep's seeds and where its runs go (``sweep`` and ``suite``)."""
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2], help="training seeds")
    p.add_argument("--workers", type=int, default=2, help="parallel runs (local backend)")
    backend = "local process pool, or Ray tasks"
    p.add_argument("--backend", choices=["local", "ray"], default="local", help=backend)
    ray = "ray.init(address=...): omit for a local Ray, 'auto' for a cluster"
    p.add_argument("--ray-address", default=None, help=ray)


def _suite_parser(sub) -> None:
    what = "every task x seed x arm, one sweep per task, then the suite table and its score"
    where = "; each task in OUT/<task>/seed<k> at its own budgets and preset; resumable, locked"
    s = _command(sub, cmd_suite, "suite", help=what, description=what + where)
    tags = "task names or tags (easy, medium, hard, dense, sparse, contact) [every task]"
    s.add_argument("--tasks", nargs="+", default=[], metavar="TASK|TAG", help=tags)
    s.add_argument("--arms", default="hil,scratch", help="online arms, comma-separated")
    s.add_argument("--out", required=True, help="the suite folder")
    _pool_flags(s)
    flags = {"--smoke": "tiny budgets (a seconds-long check)", "--force": "redo finished runs",
             "--quiet": "each task's sweep printout to OUT/<task>/sweep.log"}  # fmt: skip
    for flag, help_ in flags.items():
        s.add_argument(flag, action="store_true", help=help_)


def _render_parser(sub) -> None:
    v = _command(sub, cmd_render, "render", help="offscreen rollouts to an H.264 MP4")
    v.add_argument("--run", default=None, help="finished run directory (for prior, hil, scratch)")
    v.add_argument("--env", default="", help="task (default: the run's, else pusher_reach)")
    v.add_argument(
        "--policy",
        default="hil",
        help="expert, prior, hil, scratch or random; comma-separated for side by side",
    )
    v.add_argument("--episodes", type=int, default=3, help="episodes (consecutive seeds)")
    v.add_argument(
        "--seed", type=int, default=4_000_000, help="first env seed (default: test seeds)"
    )
    v.add_argument("--size", type=int, default=320, help="panel width and height in pixels")
    v.add_argument("--out", default="rollouts.mp4", help="output .mp4 file")
    v.add_argument("--force", action="store_true", help="overwrite --out")
    v.add_argument(
        "--classifier",
        nargs="?",
        const="run",
        default=None,
        help="show a success classifier's verdict beside the true success: a classifier.pt "
        "(default: the --run's, from --reward classifier)",
    )


def _export_corrections_parser(sub) -> None:
    minari = "a run's corrections as a Minari dataset (pip install 'hilserl[minari]')"
    e = _command(sub, cmd_export, "export-corrections", help=minari)
    e.add_argument("--run", required=True, help="run directory holding corrections.pt")
    e.add_argument(
        "--dataset-id", required=True, help="Minari id, e.g. hilserl/pusher_push-expert-v0"
    )
    e.add_argument("--root", default="", help="datasets folder (default RUN/minari)")


def _tasks_parser(sub) -> None:
    t = _command(
        sub, cmd_tasks, "tasks", help="the suite: each task's threshold, radius, horizon, figures"
    )
    t.add_argument("--measure", type=int, default=None, metavar="N",
                   help="also roll out random and expert on N (1 to 100000) fresh seeds of each "
                   "task and print them")  # fmt: skip
    t.add_argument("--bc", action="store_true",
                   help="with --measure: also clone 60 expert episodes per task (3 training "
                   "seeds, 100 test seeds; minutes) and print its success")  # fmt: skip
    t.add_argument("--tag", nargs="+", default=[], metavar="TAG",
                   help="only the tasks with every tag given (easy, medium, hard, dense, sparse, "
                   "contact)")  # fmt: skip


def with_config_file(parser, argv: list[str], ns: argparse.Namespace) -> argparse.Namespace:
    """``run``/``sweep --config FILE.toml``: the file's values become the flag defaults, and the
    command line is parsed again, so a flag given beside the file wins."""
    if not getattr(ns, "config", ""):
        return ns
    from hilserl.config.presets import load_toml

    values = load_toml(ns.config)
    sub = parser._subparsers._group_actions[0].choices[ns.cmd]
    if ns.cmd == "sweep":  # a sweep's flags hold lists of values
        multi = {a.dest for a in sub._actions if a.nargs == "+"}
        values = {
            k: [v] if k in multi and not isinstance(v, list) else v for k, v in values.items()
        }
    sub.set_defaults(**values)
    return parser.parse_args(argv)
