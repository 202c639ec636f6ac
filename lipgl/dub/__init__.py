"""Dubbing real footage: new lip motion rendered into a video with its own head motion.

``footage`` decodes the footage and finds the face per frame, ``region`` builds the
mouth region's mesh and feather, ``composite`` colour-matches and pastes it, and
``run`` streams the whole pipeline (:func:`dub`).
"""

from lipgl.dub.run import DubFrame, DubResult, DubStats, dub, dub_frames

__all__ = ["DubFrame", "DubResult", "DubStats", "dub", "dub_frames"]
