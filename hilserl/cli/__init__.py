"""``hilserl`` command line. The only module that parses arguments: every command builds its
typed config (hilserl.config) and calls a plain function, so tests and notebooks do the same.

Bad input ends with one ``hilserl <cmd>: error: ...`` line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import types
import typing

import hilserl  # noqa: F401  (registers the env, sets MUJOCO_GL on headless Linux)
from hilserl.cli.commands import (  # noqa: F401  (_config: tests and benchmarks build configs)
    CliError,
    _config,
    cmd_baseline,
    cmd_export,
    cmd_export_onnx,
    cmd_grade,
    cmd_render,
    cmd_report,
    cmd_run,
    cmd_sweep,
    cmd_tasks,
)
from hilserl.config import PRESETS, BaselineConfig, RunConfig

EXIT_USAGE, EXIT_INTERRUPTED = 2, 130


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


def add_dataclass_args(
    p: argparse.ArgumentParser, cls, skip: tuple[str, ...] = (), multi: bool = False
) -> None:
    """One ``--flag-name`` per dataclass field, typed from its annotation, help from metadata.
    With ``multi`` every non-boolean flag takes one or more values (a sweep's swept flag)."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        flag = "--" + f.name.replace("_", "-")
        kind = hints[f.name]
        optional = typing.get_origin(kind) in (typing.Union, types.UnionType) and type(None) in (
            typing.get_args(kind)
        )
        if optional:
            kind = next(a for a in typing.get_args(kind) if a is not type(None))
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        help_ = f.metadata.get("help", "")
        flags = (flag, *f.metadata.get("aliases", ()))
        if kind is bool:
            p.add_argument(flag, action=argparse.BooleanOptionalAction, default=default, help=help_)
        elif kind is list:
            p.add_argument(
                flag,
                nargs=f.metadata.get("nargs", "+"),
                type=f.metadata.get("type", str),
                default=default,
                help=f"{help_} (default: {' '.join(map(str, default))})",
            )
        else:
            conv = _finite_float if kind is float else kind
            shown = "" if default is None else f" (default: {default})"
            p.add_argument(
                *flags,
                dest=f.name,
                type=conv,
                default=default,
                nargs="+" if multi and f.metadata.get("sweep", True) else None,
                help=f"{help_}{shown}",
            )


# ---- parser ------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="hilserl", description=__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"hilserl {hilserl.__version__}")
    sub = p.add_subparsers(dest="cmd", required=True, parser_class=_Parser)

    r = sub.add_parser(
        "run",
        help="the experiment: corrections, AWAC prior, HIL-SERL vs scratch",
        description=RunConfig.__doc__,
    )
    add_dataclass_args(r, RunConfig)
    r.set_defaults(fn=cmd_run)

    b = sub.add_parser(
        "baseline",
        help="calibration figures of the random or expert policy",
        description=BaselineConfig.__doc__,
    )
    add_dataclass_args(b, BaselineConfig)
    b.set_defaults(fn=cmd_baseline)

    rep = sub.add_parser("report", help="ledgers and figures from finished run directories")
    rep.add_argument("dirs", nargs="*", help="run directories, or folders holding them")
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
    rep.set_defaults(fn=cmd_report)

    g = sub.add_parser(
        "grade",
        help="any policy on a task's held-out test seeds: success with its Wilson CI",
        description="Grade any policy on a task's held-out test seeds (the seeds every "
        "hilserl run reports its success on), with the ledgers' intervals.",
    )
    g.add_argument("--env", dest="env_id", default="pusher_reach", help="task (name or id)")
    g.add_argument(
        "--policy",
        required=True,
        help="a run directory or actor .pt, module:attr (act(obs) -> action), an .onnx file, "
        "an SB3 .zip, expert or random",
    )
    g.add_argument("--against", default="", help="a second policy: the Newcombe difference CI")
    g.add_argument("--episodes", type=int, default=None, help="test episodes [task default]")
    g.add_argument("--name", default="", help="the policy's name on the leaderboard")
    g.add_argument("--json", default="", metavar="FILE", help="write the grade here")
    g.add_argument("--leaderboard", default="", metavar="FILE", help="append it here (JSONL)")
    g.set_defaults(fn=cmd_grade)

    x = sub.add_parser(
        "export", help="a run's actor as an ONNX graph (pip install 'hilserl[onnx]')"
    )
    x.add_argument("--run", required=True, help="a finished run directory")
    x.add_argument("--policy", default="hil", choices=["hil", "scratch", "prior"])
    x.add_argument("--final", action="store_true", help="the final online actor, not the best")
    x.add_argument("--out", required=True, help="output .onnx file")
    x.add_argument("--force", action="store_true", help="overwrite --out")
    x.set_defaults(fn=cmd_export_onnx)

    s = sub.add_parser(
        "sweep",
        help="`hilserl run` over seeds (and one swept flag), then report",
        description="Run flags take several values to sweep one of them, e.g. "
        "--corr-episodes 5 60.",
    )
    s.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2], help="training seeds")
    s.add_argument("--workers", type=int, default=2, help="parallel runs (local backend)")
    s.add_argument(
        "--backend",
        choices=["local", "ray"],
        default="local",
        help="local process pool, or Ray tasks",
    )
    s.add_argument(
        "--ray-address",
        default=None,
        help="ray.init(address=...): omit for a local Ray, 'auto' for a cluster",
    )
    add_dataclass_args(s, RunConfig, skip=("seed", "swept", "resume", "video"), multi=True)
    s.set_defaults(fn=cmd_sweep)

    v = sub.add_parser("render", help="offscreen rollouts to an H.264 MP4")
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
    v.set_defaults(fn=cmd_render)

    e = sub.add_parser(
        "export-corrections",
        help="a run's corrections as a Minari dataset (pip install 'hilserl[minari]')",
    )
    e.add_argument("--run", required=True, help="run directory holding corrections.pt")
    e.add_argument(
        "--dataset-id", required=True, help="Minari id, e.g. hilserl/pusher_push-expert-v0"
    )
    e.add_argument("--root", default="", help="datasets folder (default RUN/minari)")
    e.set_defaults(fn=cmd_export)

    t = sub.add_parser("tasks", help="the suite: each task's threshold, radius, horizon, figures")
    t.add_argument(
        "--measure",
        type=int,
        default=0,
        metavar="N",
        help="also roll out random and expert on N fresh seeds of each task and print them",
    )
    t.set_defaults(fn=cmd_tasks)
    return p


def apply_preset(parser, argv: list[str], ns: argparse.Namespace) -> argparse.Namespace:
    """``run``/``sweep``: the task's preset (``--preset``, else the task's ``default_preset``).
    ``recommended`` parses the task's recommended flags *before* the given ones, so any flag
    given explicitly wins; ``reference`` is the flag defaults. The namespace records which."""
    from hilserl import tasks

    env = ns.env_id[0] if isinstance(ns.env_id, list) else ns.env_id
    spec = tasks.get(env)
    preset = ns.preset or spec.default_preset
    if preset not in PRESETS:
        raise CliError(f"--preset must be one of {', '.join(PRESETS)}, got {preset!r}")
    if preset == "recommended" and spec.recommended:
        ns = parser.parse_args([argv[0], *spec.recommended, *argv[1:]])
    ns.preset = preset
    return ns


def _interventions_shorthand(argv: list[str]) -> list[str]:
    """``--interventions human`` (or ``scripted``) -> ``--interventions --intervener human``."""
    out: list[str] = []
    for i, a in enumerate(argv):
        if i and argv[i - 1] == "--interventions" and a in ("human", "scripted"):
            out += ["--intervener", a]
        else:
            out.append(a)
    return out


def main(argv: list[str] | None = None) -> int:
    from hilserl.experiment import Interrupted, NumericalFault
    from hilserl.experiment.sweep import SweepFailed

    # `--env mymodule:SPEC` finds modules beside the user, as `python -m` would
    if os.getcwd() not in sys.path and "" not in sys.path:
        sys.path.insert(0, os.getcwd())
    parser = build_parser()
    argv = _interventions_shorthand(list(sys.argv[1:] if argv is None else argv))
    ns = parser.parse_args(argv)
    prog = f"hilserl {ns.cmd}"
    try:
        if ns.cmd in ("run", "sweep"):
            ns = apply_preset(parser, argv, ns)
        return ns.fn(ns)
    except Interrupted as e:
        print(f"{prog}: {e}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # `| head` closed stdout: the results are written, stop printing
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except NumericalFault as e:
        print(f"{prog}: error: {e}; the last good checkpoint is kept", file=sys.stderr)
        return 1
    except (CliError, ValueError, OSError, SweepFailed) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"{prog}: error: {msg}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
