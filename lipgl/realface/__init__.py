"""Real faces: mediapipe landmarks (extra ``lipgl[track]``) and base sets chosen from clips."""
