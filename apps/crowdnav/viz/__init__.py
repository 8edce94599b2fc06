"""Pictures of episodes, drawn from `EpisodeRecord`s only (never from an env or a planner).

- `scene`: the drawing helpers shared by the animations and the snapshot strips (walls, goal,
  robot with its heading, humans with their ids, MPC plan, predicted human trajectories);
- `story`: what is happening at a state, in words ("t = 2.0 s: waits for human 1 at the door");
- `snapshots`: the paper-style strip of a few panels along an episode, and strips of several
  policies stacked (Figs. 5 and 6);
- `animation`: the animated GIF (and MP4 where `imageio-ffmpeg` is installed);
- `style`: the one home of colours, sizes and the user-facing names of policies and scenarios;
- `replay`: the self-contained HTML replay (``crowdnav replay RECORD.json``);
"""

from .animation import animation_frames, write_gif, write_mp4
from .replay import write_replay
from .snapshots import (
    choose_snapshots,
    comparison_figure,
    comparison_strips,
    snapshot_figure,
    snapshot_strip,
)
from .story import describe_state

__all__ = [
    "animation_frames",
    "choose_snapshots",
    "comparison_figure",
    "comparison_strips",
    "describe_state",
    "snapshot_figure",
    "snapshot_strip",
    "write_gif",
    "write_mp4",
    "write_replay",
]
