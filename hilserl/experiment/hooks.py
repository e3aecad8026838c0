"""Side channels of a run: progress bars, the optional Rerun recording, signal handling, and
stopping child process pools."""

from __future__ import annotations

import signal
import sys
from pathlib import Path

from hilserl.config import RunConfig
from hilserl.core.errors import Interrupted
from hilserl.core.evaluate import EvalResult
from hilserl.core.system import stop_pool


class Hooks:
    """Side channels of a run: progress bars, the optional Rerun recording, signal handling."""

    def __init__(self, cfg: RunConfig, out: Path):
        self.cfg = cfg
        self.quiet = cfg.quiet or not sys.stderr.isatty()
        self.stop = False
        self.rec = None
        self.children: list = []  # process pools to stop on interrupt
        if cfg.rerun:
            from hilserl.viewing.recording import RerunRecorder

            self.rec = RerunRecorder(out / "serl.rrd")

    def progress(self, desc: str, total: int, initial: int = 0):
        from tqdm import tqdm

        return tqdm(
            total=total,
            initial=initial,
            desc=f"{desc:>11}",
            disable=self.quiet,
            file=sys.stderr,
            leave=False,
            dynamic_ncols=True,
        )

    def on_prior(self, step: int, info: dict) -> None:
        if self.rec is not None:
            self.rec.log_prior(step, float(info["critic_loss"]), float(info["actor_loss"]))

    def on_eval(
        self,
        arm: str,
        step: int,
        r: EvalResult,
        success_rate: float | None = None,
        diag: dict | None = None,
    ) -> None:
        if self.rec is not None:
            rate = r.success_rate if success_rate is None else success_rate
            self.rec.log_eval(arm, step, r.mean_metric, rate)
            if diag:
                self.rec.log_diag(arm, step, diag)

    def check_interrupt(self) -> None:
        if self.stop:
            raise Interrupted("interrupted")

    def stop_children(self, interrupted: bool = True) -> None:
        """Interrupted: SIGTERM each child (it stops at its next step, its last eval state
        kept), then wait. Otherwise the children's work is done: shut their pools down."""
        for pool in self.children:
            if interrupted:
                stop_pool(pool)
            else:
                pool.shutdown(wait=True)
        self.children.clear()

    def install_signals(self):
        def handler(signum, frame):
            self.stop = True

        old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
        return lambda: [signal.signal(s, h) for s, h in old.items()]
