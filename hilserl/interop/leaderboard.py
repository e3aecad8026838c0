"""The leaderboard: one JSON line per ``hilserl grade``, each row checked against one schema when
it is written and when it is read, so a merged, hand-edited or foreign line is one error naming
the file and the line, and no row claiming 30 successes of 3, or a NaN rate, is ever ranked."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

GRADE_FORMAT = "hilserl-grade-v1"
# each key a row must have, and what it must be
STR_KEYS = ("format", "hilserl_version", "task", "env_id", "policy")
INT_KEYS = ("episodes", "successes")
FLOAT_KEYS = ("success_radius", "mean_final_distance", "success_rate")
PAIR_KEYS = ("seeds", "success_ci")
KEYS = frozenset((*STR_KEYS, *INT_KEYS, *FLOAT_KEYS, *PAIR_KEYS))


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v) -> bool:
    return (_is_int(v) or isinstance(v, float)) and math.isfinite(v)


def row_problem(row) -> str | None:
    """What is wrong with a leaderboard row, in a few words, or None."""
    if not isinstance(row, dict):
        return "not a JSON object"
    if row.get("format") != GRADE_FORMAT:
        return "not a hilserl grade"
    if missing := sorted(KEYS - set(row)):
        return f"lacks {', '.join(missing)}"
    if unknown := sorted(set(row) - KEYS):
        return f"has unknown keys {', '.join(unknown)}"
    kinds = [(STR_KEYS, lambda v: isinstance(v, str), "a string"),
             (INT_KEYS, _is_int, "an integer"), (FLOAT_KEYS, _is_num, "a finite number"),
             (PAIR_KEYS, lambda v: isinstance(v, list) and len(v) == 2
              and all(map(_is_num, v)), "a pair of finite numbers")]  # fmt: skip
    for keys, ok, what in kinds:
        for k in keys:
            if not ok(row[k]):
                return f"{k} is {json.dumps(row[k])}, not {what}"
    n, k, (lo, hi) = row["episodes"], row["successes"], row["success_ci"]
    first, last = row["seeds"]
    if not (_is_int(first) and _is_int(last) and last - first + 1 == n >= 1):
        return f"seeds {row['seeds']} do not span its {n} episodes"
    if not 0 <= k <= n:
        return f"claims {k} successes of {n} episodes"
    if abs(row["success_rate"] - k / n) > 1e-9:
        return f"success_rate {row['success_rate']} is not {k}/{n}"
    if not 0 <= lo <= row["success_rate"] <= hi <= 1:
        return f"success_ci {row['success_ci']} does not bracket the rate in [0, 1]"
    if not row["success_radius"] > 0:
        return f"success_radius {row['success_radius']} is not > 0"
    return None


def leaderboard_entry(g: dict) -> dict:
    """A grade's leaderboard row (per-episode outcomes and any comparison left out), checked."""
    entry = {k: v for k, v in g.items() if k not in ("outcomes", "comparison")}
    problem = row_problem(entry)
    if problem:
        raise ValueError(f"refusing to append a grade that {problem}")
    return entry


def append_leaderboard(path: str | os.PathLike, g: dict) -> None:
    """One JSON line per grade, appended with one write; a newline first when the file does not
    end with one (a line another program left unfinished stays its own line)."""
    line = (json.dumps(leaderboard_entry(g), sort_keys=True, allow_nan=False) + "\n").encode()
    fd = os.open(path, os.O_RDWR | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        size = os.fstat(fd).st_size
        if size and os.pread(fd, 1, size - 1) != b"\n":
            line = b"\n" + line
        os.write(fd, line)
    finally:
        os.close(fd)


def _reject_constant(name: str):
    raise ValueError(f"{name} is not a number JSON allows")


def read_leaderboard(path: str | os.PathLike) -> list[dict]:
    """Every row of a leaderboard file, each checked; one ValueError naming the file and line."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no such leaderboard: {path}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a text file (not a hilserl leaderboard)") from None
    rows = []
    for i, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line, parse_constant=_reject_constant)
        except ValueError as e:
            first = str(e).splitlines()[0][:80]
            raise ValueError(f"{path}:{i}: not a JSON line ({first})") from None
        problem = row_problem(row)
        if problem:
            raise ValueError(f"{path}:{i}: a row that {problem}")
        rows.append(row)
    if not rows:
        raise ValueError(f"{path}: empty leaderboard")
    return rows


def leaderboard_table(rows: list[dict]) -> str:
    """Per task, best first: success (Wilson 95%), then the lower mean final distance."""
    lines = []
    for task in sorted({r["task"] for r in rows}):
        group = sorted((r for r in rows if r["task"] == task),
                       key=lambda r: (-r["success_rate"], r["mean_final_distance"]))  # fmt: skip
        seeds = {tuple(r["seeds"]) for r in group}
        first, last = group[0]["seeds"]
        where = f"test seeds {first}-{last}" if len(seeds) == 1 else "mixed seed ranges!"
        lines += [f"{task}, success radius {group[0]['success_radius']:g} m, {where}", ""]
        head = ["#", "policy", "success k/N [95% CI]", "mean final dist (m)", "hilserl"]
        body = [[str(i), r["policy"],
                 f"{r['successes']}/{r['episodes']} {r['success_rate']:.2f} "
                 f"[{r['success_ci'][0]:.2f}, {r['success_ci'][1]:.2f}]",
                 f"{r['mean_final_distance']:.4f}", r["hilserl_version"]]
                for i, r in enumerate(group, 1)]  # fmt: skip
        widths = [max(map(len, col)) for col in zip(head, *body, strict=True)]
        fmt = "  ".join(f"{{:<{w}}}" for w in widths)
        lines += [fmt.format(*head), fmt.format(*("-" * w for w in widths))]
        lines += [fmt.format(*b).rstrip() for b in body] + [""]
    return "\n".join(lines).rstrip() + "\n"
