"""The pusher_precise expert: the push expert, unchanged.

pusher_precise is push's env held to a 0.02 m success radius, and the push expert already
places the puck far inside it: it pushes along the recomputed puck -> goal line with a lead that
never runs past the goal, then holds once the puck is within 2 mm (``HOLD_TOL``), so its mean
final distance is about 2 mm (``scripted_expert.push`` documents its rules). Kept as its own
class so that the task's expert can change without touching push's.
"""

from __future__ import annotations

from scripted_expert.push import PushExpert

__all__ = ["PreciseExpert"]


class PreciseExpert(PushExpert):
    """``act(obs) -> action`` for one observation (18,) or a batch (N, 18): ``PushExpert``."""
