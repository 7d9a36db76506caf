"""Seeing it: a live meshcat view of the runs, recorded replays, headless checks.

One concept per module:

- :mod:`wbc.viz.snapshot`: what the views are fed (a run's description, its instants);
- :mod:`wbc.viz.feed`: snapshots from a running ``CarryController`` and the world's
  truth (:class:`Watch`);
- :mod:`wbc.viz.scene`: what is drawn and how (the one place that decides);
- :mod:`wbc.viz.robot`: the robot's URDF meshes on its links;
- :mod:`wbc.viz.shapes`: meshes, marker transforms and colour codes;
- :mod:`wbc.viz.live`: :class:`LiveView`, the live page (never slows the loop);
- :mod:`wbc.viz.drawer`: the live view's drawing process;
- :mod:`wbc.viz.record`: :class:`Recorder`, a run as a self-contained HTML replay;
- :mod:`wbc.viz.window`: where meshcat commands go (a server, or a page);
- :mod:`wbc.viz.server`: a meshcat server of our own;
- :mod:`wbc.viz.browser`: headless Chromium screenshots (tests, CI).

See ``docs/viz.md``.
"""

import warnings

with warnings.catch_warnings():
    # meshcat imports pyzmq's deprecated tornado shim at import time
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat  # noqa: F401

from wbc.viz.feed import Watch  # noqa: E402
from wbc.viz.live import LiveView  # noqa: E402
from wbc.viz.record import Recorder  # noqa: E402

__all__ = ["LiveView", "Recorder", "Watch"]
