"""Track and reference layer: closed race lines with widths and speed, formats, projection, planner."""

from asnmpc.track.library import TrackLibrary
from asnmpc.track.projection import Projection, Projector
from asnmpc.track.reference import Planner, ReferenceWindow
from asnmpc.track.track import Track

__all__ = ["TrackLibrary", "Projection", "Projector", "Planner", "ReferenceWindow", "Track"]
