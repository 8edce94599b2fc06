"""Drawings of episodes, made from `EpisodeRecord`s only (never from the simulator)."""

from crowdnav.viz.replay import write_replay

__all__ = ["write_replay"]
