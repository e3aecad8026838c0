"""``hilserl`` command line. The only module that parses arguments: every command builds its
typed config (hilserl.config) and calls a plain function, so tests and notebooks do the same.

Bad input ends with one ``hilserl <cmd>: error: ...`` line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import types
import typing
from pathlib import Path

import hilserl  # noqa: F401  (registers the env, sets MUJOCO_GL on headless Linux)
from hilserl.config import BaselineConfig, RunConfig

EXIT_USAGE, EXIT_INTERRUPTED = 2, 130


class CliError(Exception):
    """A user-facing failure: printed as one line, exit status 2."""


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
            p.add_argument(
                flag,
                type=conv,
                default=default,
                nargs="+" if multi else None,
                help=f"{help_} (default: {default})",
            )


def _config(cls, ns: argparse.Namespace):
    return cls(
        **{f.name: getattr(ns, f.name) for f in dataclasses.fields(cls) if hasattr(ns, f.name)}
    )


# ---- commands ----------------------------------------------------------------------------------
def cmd_run(ns: argparse.Namespace) -> int:
    from hilserl.experiment import format_summary, run

    cfg = _config(RunConfig, ns)
    m = run(cfg)
    print()
    print(format_summary(m))
    print(f"\nwrote {cfg.resolved().out}/ (metrics.json, config.json, *_actor.pt, curve.png)")
    return 0


def cmd_baseline(ns: argparse.Namespace) -> int:
    from hilserl.baseline import baseline

    cfg = _config(BaselineConfig, ns)
    res = baseline(cfg)
    if cfg.json:
        print(json.dumps(res, sort_keys=True))
    else:
        print(f"{cfg.policy} policy over {res['episodes']} episodes (seeds {res['seed_start']}..):")

        def m(d):  # the expert ends within micrometres: keep its figure readable
            return f"{d:.2e} m" if d < 1e-3 else f"{d:.4f} m"

        print(
            f"  mean final distance {m(res['mean_final_distance'])} "
            f"(std {m(res['std_final_distance'])}, max {m(res['max_final_distance'])})"
        )
        print(f"  mean return         {res['mean_return']:.3f}")
        print(f"  success rate        {res['success_rate']:.3f} at {cfg.success_radius} m")
    return 0


def cmd_report(ns: argparse.Namespace) -> int:
    from eval.ledger import find_runs, write_report

    dirs = [Path(d) for d in ns.dirs]
    missing = [str(d) for d in dirs if not d.is_dir()]
    if missing:
        raise CliError(f"not a directory: {', '.join(missing)}")
    if ns.ablation:
        from eval import ablation
        from hilserl.io import atomic_write_text

        rows = ablation.build(dirs)
        print(ablation.to_text(rows), end="")
        if ns.out:
            atomic_write_text(Path(ns.out) / "ablation.md", ablation.to_text(rows, markdown=True))
            atomic_write_text(Path(ns.out) / "ablation.txt", ablation.to_text(rows))
            print(f"\nwrote {ns.out}/ablation.md, ablation.txt")
        return 0
    if not find_runs(dirs):
        raise CliError(f"no finished runs (metrics.json) under {' '.join(ns.dirs)}")
    out = Path(ns.out) if ns.out else dirs[0] / "report"
    paths = write_report(dirs, out)
    print(paths["txt"].read_text(), end="")
    print(f"\nwrote {', '.join(str(p) for p in paths.values())}")
    return 0


def cmd_sweep(ns: argparse.Namespace) -> int:
    from hilserl.sweep import sweep

    swept, values = "", None
    for f in dataclasses.fields(RunConfig):
        v = getattr(ns, f.name, None)
        if isinstance(v, list) and f.name != "hidden":
            if len(v) > 1:
                if swept:
                    raise CliError(f"sweep one flag at a time (got --{swept} and --{f.name})")
                swept, values = f.name.replace("_", "-"), v
            setattr(ns, f.name, v[0])
    if not ns.out:
        raise CliError("--out DIR is required for a sweep")
    base = _config(RunConfig, ns)
    sweep(
        base,
        seeds=ns.seeds,
        out=Path(ns.out),
        workers=ns.workers,
        backend=ns.backend,
        ray_address=ns.ray_address,
        swept_flag=swept,
        swept_values=values,
    )
    return 0


def cmd_render(ns: argparse.Namespace) -> int:
    from hilserl.io import RunFileError
    from hilserl.policies import load_policy
    from hilserl.render import render_rollouts

    names = [n.strip() for n in ns.policy.split(",") if n.strip()]
    if not names:
        raise CliError("--policy needs at least one name")
    out = Path(ns.out)
    if out.suffix.lower() != ".mp4":
        raise CliError(f"--out must end in .mp4, got {out}")
    if out.exists() and not ns.force:
        raise CliError(f"{out} exists; pass --force to overwrite it")
    if ns.episodes < 1:
        raise CliError("--episodes must be >= 1")
    try:
        policies = {n: load_policy(n, ns.run, seed=ns.seed) for n in names}
    except RunFileError as e:
        raise CliError(str(e)) from None
    seeds = [ns.seed + i for i in range(ns.episodes)]
    info = render_rollouts(policies, seeds, out, width=ns.size, height=ns.size)
    print(
        f"wrote {out}: {info['frames']} frames, {info['seconds']:.1f} s of video, "
        f"{info['bytes'] / 1e6:.2f} MB, rendered at {info['render_fps']:.0f} frames/s"
    )
    for name, per_seed in info["final_distance"].items():
        dists = ", ".join(f"{d:.3f}" for d in per_seed.values())
        print(f"  {name:>8}: final distance {dists} m")
    return 0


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
    rep.add_argument("dirs", nargs="+", help="run directories, or folders holding them")
    rep.add_argument("--out", default="", help="report folder (default DIR/report)")
    rep.add_argument(
        "--ablation",
        action="store_true",
        help="each DIR is one variant's folder of seed runs: the online fine-tuning "
        "ablation table (online policy vs the prior alone)",
    )
    rep.set_defaults(fn=cmd_report)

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
    v.set_defaults(fn=cmd_render)
    return p


def main(argv: list[str] | None = None) -> int:
    from hilserl.experiment import Interrupted, NumericalFault
    from hilserl.sweep import SweepFailed

    parser = build_parser()
    ns = parser.parse_args(argv)
    prog = f"hilserl {ns.cmd}"
    try:
        return ns.fn(ns)
    except Interrupted as e:
        print(f"{prog}: {e}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except NumericalFault as e:
        print(f"{prog}: error: {e}; the last good checkpoint is kept", file=sys.stderr)
        return 1
    except (CliError, ValueError, OSError, SweepFailed) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"{prog}: error: {msg}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
