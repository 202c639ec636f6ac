"""TransferDriver: one person's motion carried onto another's base set (experiment B).

The motion is made on the *source* base set (by any driver: a track of the
source person, keyframes, ...), written as Eq. 2's base weights and carried to
the driven base set's bases of the same labels (:meth:`ShapeModel.transfer`):
a frame equal to the source's base "U" becomes the target's base "U".
"""

from __future__ import annotations

from lipgl.drive.base import Driver, Motion
from lipgl.errors import InputError

# check_same_labels lives with ShapeModel.transfer (one label check for models and base
# sets); re-exported here, where the drivers and the Synthesizer import it.
from lipgl.model.shape import ShapeModel, check_same_labels

__all__ = ["TransferDriver", "check_same_labels"]


class TransferDriver:
    """Drive a base set with a motion made on another person's base set.

    Parameters
    ----------
    source : BaseSet
        The base set ``driver`` drives (for a track: the one whose points it indexes).
        Same set of labels as the driven base set.
    driver : Driver
        Makes the motion on ``source``, e.g. a :class:`~lipgl.drive.track.TrackDriver`.
    k : int or float, optional
        Components of the driven base set's model; default all (the carried
        shape is a combination of the target's bases, which all components
        represent exactly).
    method : {"paper", "joint"}, optional
        The driven model's variant; default that of the source motion's model.

    Examples
    --------
    >>> from lipgl.drive.track import TrackDriver
    >>> from lipgl.model.track import Track
    >>> from lipgl.synth import Synthesizer
    >>> from lipgl.testing import LIP_INDICES, tiny_baseset
    >>> face_a, face_b = tiny_baseset(seed=1), tiny_baseset(seed=2)  # the same labels
    >>> track_of_a = Track(face_a.points[:4, LIP_INDICES], LIP_INDICES, fps=25)
    >>> drive = TransferDriver(face_a, TrackDriver(track_of_a, method="joint"))
    >>> with Synthesizer(face_b) as synth_of_face_b:
    ...     frames = list(synth_of_face_b.frames(drive))  # face B, moving as A did
    >>> len(frames), frames[0].shape
    (4, (64, 64, 3))
    """

    def __init__(
        self,
        source,
        driver: Driver,
        k: int | float | None = None,
        method: str | None = None,
    ) -> None:
        if not isinstance(driver, Driver):
            raise InputError(
                f"driver must have a motion(baseset) method (a Driver), got {type(driver).__name__}"
            )
        self.source = source
        self.driver = driver
        self.k = k
        self.method = method

    def __repr__(self) -> str:
        return f"TransferDriver(driver={self.driver!r}, k={self.k!r}, method={self.method!r})"

    def source_motion(self) -> Motion:
        """The motion on the source base set, before the transfer."""
        return self.driver.motion(self.source)

    def target_model(self, baseset, method: str) -> ShapeModel:
        """The driven base set's model (``k`` as given, ``method`` as resolved)."""
        return ShapeModel.from_baseset(baseset, k=self.k, method=method)

    def motion(self, baseset) -> Motion:
        """The source motion, carried onto ``baseset`` by label.

        Returns
        -------
        Motion
            On ``baseset``'s model, same frame count and fps as the source motion.

        Raises
        ------
        InputError
            The label sets differ.
        """
        check_same_labels(self.source, baseset)
        source = self.source_motion()
        method = self.method if self.method is not None else source.model.method
        return source.transfer(self.target_model(baseset, method))
