"""A recorded episode or an evaluation rollout on a Rerun timeline (``autoop view``, ``autoop eval --rrd``).

:mod:`autoop.view.timeline` turns either into one :class:`Timeline` (world-frame poses, the 10 channels,
mode, behavior events, the tracked flag, per 50 Hz frame); :mod:`autoop.view.rrd` writes a timeline to an
``.rrd`` file and opens Rerun's viewer on it where a display exists. See docs/recording-format.md.
"""

from autoop.view.rrd import RrdOptions, check_rrd, has_display, open_viewer, write_rrd
from autoop.view.timeline import Timeline, from_episode, from_rollout
