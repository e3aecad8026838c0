"""Seeing a run: offscreen video, Rerun recordings, the human-in-the-loop window."""
