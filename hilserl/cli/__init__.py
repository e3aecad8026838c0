"""``hilserl`` command line. The only package that parses arguments: every command builds its
typed config (hilserl.config) and calls a plain function, so tests and notebooks do the same.

Bad input ends with one ``hilserl <cmd>: error: ...`` line on stderr and exit status 2.
"""

from __future__ import annotations

import os
import sys

import hilserl  # noqa: F401  (registers the env, sets MUJOCO_GL on headless Linux)
from hilserl.cli.commands import CliError, _config  # noqa: F401  (tests build configs)
from hilserl.cli.parser import (  # noqa: F401  (the parser's pieces, for tests and benchmarks)
    EXIT_USAGE,
    add_dataclass_args,
    build_parser,
    with_config_file,
)

EXIT_INTERRUPTED = 130


def _interventions_shorthand(argv: list[str]) -> list[str]:
    """``--interventions human`` (or ``scripted``) -> ``--interventions --intervener human``."""
    out: list[str] = []
    for i, a in enumerate(argv):
        if i and argv[i - 1] == "--interventions" and a in ("human", "scripted"):
            out += ["--intervener", a]
        else:
            out.append(a)
    return out


def import_user_modules(ns) -> None:
    """Import the user's modules an ``--env``/``--policy`` names (``module:attr``) up front, so
    one that raises or has a SyntaxError is one line naming it, whichever command reads it."""
    import importlib

    from hilserl.cli.commands import CliError
    from hilserl.core.envguard import first_line

    for flag in ("env_id", "env", "policy", "against"):
        ref = getattr(ns, flag, None)
        module, sep, _ = ref.partition(":") if isinstance(ref, str) else ("", "", "")
        if not sep or not module.replace(".", "").replace("_", "").isalnum():
            continue  # not an import path (a run folder, a file, a suite task)
        try:
            importlib.import_module(module)
        except (Exception, SystemExit) as e:  # anyone's module: anything may come out of it
            name = "--" + flag.replace("_id", "").replace("_", "-")
            raise CliError(f"{name} {ref}: cannot import {module!r} ({first_line(e)})") from None


def main(argv: list[str] | None = None) -> int:
    from hilserl.core.errors import Interrupted, NumericalFault, SweepFailed

    # `--env mymodule:SPEC` finds modules beside the user, as `python -m` would
    if os.getcwd() not in sys.path and "" not in sys.path:
        sys.path.insert(0, os.getcwd())
    parser = build_parser()
    argv = _interventions_shorthand(list(sys.argv[1:] if argv is None else argv))
    ns = parser.parse_args(argv)
    prog = f"hilserl {ns.cmd}"
    try:
        ns = with_config_file(parser, argv, ns)
        import_user_modules(ns)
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
    except (CliError, ValueError, OSError, ImportError, SweepFailed) as e:  # a missing extra too
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        if isinstance(e, OSError) and e.strerror and e.filename:  # not "[Errno 17] ..."
            msg = f"{e.filename}: {e.strerror.lower()}"
        print(f"{prog}: error: {msg}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
