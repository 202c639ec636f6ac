"""Real faces: mediapipe landmarks (extra ``lipgl[track]``) and base sets chosen from clips.

The modules are imported by name (``lipgl.eval.run``, ...); this package re-exports nothing.
"""

__all__: list[str] = []
