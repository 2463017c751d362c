"""The face detector's settings (``DetectionConfig``) and its second looks' table: what
``core.detection.detection`` searches, with which proposal stage, which copies and which
second looks.  Validated on construction (``core.errors.InvalidInput``)."""

from dataclasses import dataclass, replace

from ..errors import InvalidInput

__all__ = ["DetectionConfig", "PROPOSALS", "SECOND_LOOKS", "HOG_LOOKS", "with_hog_look"]

#: The proposal stages DetectionConfig.proposals names.
PROPOSALS = ("auto", "haar", "cascade", "hog")

#: The second looks (``DetectionConfig.second_look``), by name (the key): after which proposal
#: stage, which stage looks second, and when: "no face" where the first look found no face at
#: all (none of ``threshold``), "no confident face" where it found none of ``second_look``.
#: ``DetectionConfig.second_look_after`` names the looks taken (at most one after a stage).
#: "hog_below" is the HOG path again with its filter threshold lowered by
#: ``hog_proposals.SECOND_BELOW`` (``DetectionConfig.hog_below``).
SECOND_LOOKS = {"haar": ("haar", "hog", "no face"),
                "hog": ("hog", "cascade", "no confident face"),
                "hog_below": ("hog", "hog_below", "no confident face")}
#: The second looks after the HOG path by their stage (the key; the command lines'
#: ``--hog-second-look STAGE``): the key of ``SECOND_LOOKS``; "none": no second look after
#: the HOG path (None).
HOG_LOOKS = {**{v[1]: k for k, v in SECOND_LOOKS.items() if v[0] == "hog"}, "none": None}


def with_hog_look(config, stage):
    """``config`` with the HOG path's second look by ``stage`` (a key of ``HOG_LOOKS``:
    "cascade", "hog_below" or "none"), the Haar path's kept: the command lines'
    ``--hog-second-look``."""
    name = HOG_LOOKS[stage]
    return replace(config, second_look_after=("haar",) + ((name,) if name else ()))


@dataclass(frozen=True)
class DetectionConfig:
    """Settings of :func:`detect_faces`.

    min_face: smallest face box side searched, original px (the box is the reported one,
      about brow to chin; below 24 px a face has too little detail for the later stages).
    min_face_fraction: the smallest face searched is also at least this fraction of the
      image's shorter side (0 = off): a 1920x1080 photo is searched from 65 px up, which
      keeps large photos fast (measured: 0.05 took 0.37 s, 0.06 0.29 s for a
      1080p group photo); a face that small in a large photo is useless for a 3D head.
    max_face: largest face box side searched, original px; 0 = the image's shorter side.
    scale_step: ratio between pyramid levels (> 1); smaller finds more, slower.
    threshold: smallest calibrated probability (0..1) reported as a face; 0.1 was chosen
      on the calibration people as the highest threshold with the best detection rate at
      fewer than 0.05 wrong boxes per photo ("calibration_sweep" in
      core/weights/detector.json; Haar proposals with minNeighbors 1).
    overlap: intersection-over-union (0..1) above which two boxes are one face.
    scale_step applies to the numpy cascade only (the Haar proposals use OpenCV's 1.1, the
      HOG proposals core.detection.hog.STEP).
    max_faces: at most this many faces are returned (best first); 0 = all.
    proposals: where candidate windows come from: "haar" = OpenCV's Haar cascade
      (haarcascade_frontalface_alt2, needs cv2 at run time), whose boxes the SVM then scores
      over a small neighbourhood of positions and scales; "cascade" = the pure-numpy
      linear + RBF cascade over the whole pyramid (no cv2); "hog" = numpy HOG pose
      filters over the pyramid (``core.detection.hog``, no cv2) proposing boxes that the
      SVM scores as it scores Haar boxes; "auto" = "haar" when cv2 can be imported (and
      the weights have the Haar stage), else "hog" (else "cascade" for weights without it).
    Copies of the image searched as well (beyond the paper), one face found in several
    keeping its most confident detection:
    roll_angles: degrees at which the image is also searched turned: the detector, like the
      paper's, finds faces within about 15 degrees of upright; a head rolled further is
      found in a copy turned by about that much, and its Detection then carries the angle
      (its crop is turned with it).  () searches upright only.
    mirror: also search the image's mirror image: the detector is not mirror-symmetric (a
      head turned 30 degrees one way scores 0.19, the other way 0.68), and a face the
      mirror shows is as much a face.  Its box is mirrored back (the crop rule's small
      horizontal offset, 0.8% of the box, is not).
    copies_below: the copies are searched only when the image as it is holds no face at
      least this probable (above 1: always).  The reconstruction takes the most confident
      face, and a confident upright one is what it takes; the copies cost about three times
      the search of the image itself, which a photo with a clear upright face is spared.
    copies_threshold: smallest probability at which a face found only in a copy is reported
      (at least ``threshold``): more probable than not.  The copies add windows where false
      faces can come from, and they are searched exactly when the image holds no clear
      face, where a false one is likeliest to win: einstein.jpg's wall scores 0.23 as it is
      and 0.44 mirrored (its rolled head is found in no copy).  Searching the turned copies
      always, every third faces68 validation photo got 14 false boxes from them at 0.1 (9
      from the image itself), 2 from 0.5 on.
    second_look: None (off) or a probability in (0, 1]: where the Haar path ("haar", or
      "auto" resolved to it) finds no face at all (none of ``threshold``, in the image or
      its copies), the HOG path (proposals "hog", the same settings otherwise) searches
      the same image, and its most probable face is returned alone if its probability is
      at least this.  The Haar cascade misses faces turned far from the camera that the
      HOG pose filters find; the HOG search runs only where the first look found nothing
      (a face-free photo pays for it).  0.7: the 0.05 step above the most probable HOG
      face of any face-free crop of the faces68 training and calibration people's photos
      (0.652; docs/detection.md, session 17).
    second_look_after: the second looks taken (keys of ``SECOND_LOOKS``, at most one after
      each stage; a search takes one only where the stage ``proposals`` resolves to is the
      one it follows): "haar" as above; "hog": where the HOG path finds no face of
      ``second_look`` (in the image or its copies), the numpy cascade (proposals
      "cascade") searches the same image, and its most probable face, if at least that
      probable, is added to the HOG faces (one face per place, so it comes first).  The
      HOG filters propose no box for some turned faces the cascade's windows score; on a
      face-free picture the cascade can also score a wrong face that probable, such as a
      flat dark patch (docs/detection.md, session 24: an option, off).  "hog_below" (taken
      by default since session 25, docs/detection.md): where
      the HOG path finds no face of ``second_look``, the HOG path searches the same image
      again with its filter threshold lowered by ``hog_proposals.SECOND_BELOW`` (its
      ``hog_below``), and its most probable face, if at least that probable, is added as
      the cascade's is: faces whose filter response is just under the threshold, which the
      later stages score as faces once proposed (docs/detection.md, sessions 24 and 25: on
      the calibration people two faces more, image only, no wrong box more).  Stages not
      named, and "cascade", take no second look; a second look takes none itself.
      ``("haar",)``: the HOG path without a second look (as before session 25).
    second_look_copies: the second look also searches the mirror image and turned copies
      the config asks for (False: the image as it is: on the calibration side's face-free
      crops the HOG path's false faces reach lower probabilities, 0.65 against 0.94, and
      it costs a tenth; docs/detection.md, session 17).
    hog_below: the HOG path's filter threshold (hog_t, less ``hog_proposals.CNN_BELOW`` with
      the verifier on) lowered by this much more for the search (>= 0; the second look
      "hog_below" searches with ``hog_proposals.SECOND_BELOW``).
    """

    min_face: float = 24.0
    min_face_fraction: float = 0.06
    max_face: float = 0.0
    scale_step: float = 1.2
    threshold: float = 0.1
    overlap: float = 0.3
    max_faces: int = 0
    proposals: str = "auto"
    roll_angles: tuple = (-30.0, 30.0)
    mirror: bool = True
    copies_below: float = 0.9
    copies_threshold: float = 0.5
    second_look: float = 0.7
    second_look_after: tuple = ("haar", "hog_below")
    second_look_copies: bool = False
    hog_below: float = 0.0

    def __post_init__(self):
        if self.proposals not in PROPOSALS:
            raise InvalidInput('proposals must be "auto", "haar", "cascade" or "hog"; got '
                               f'{self.proposals!r}.')
        if not self.min_face >= 8:
            raise InvalidInput(f"min_face must be at least 8 px; got {self.min_face}.")
        if not 0.0 <= self.min_face_fraction <= 0.5:
            raise InvalidInput("min_face_fraction must be in [0, 0.5]; got "
                               f"{self.min_face_fraction}.")
        if not (self.max_face == 0 or self.max_face >= self.min_face):
            raise InvalidInput("max_face must be 0 (no limit) or at least min_face; got "
                               f"{self.max_face}.")
        if not 1.02 <= self.scale_step <= 2.0:
            raise InvalidInput(f"scale_step must be between 1.02 and 2; got {self.scale_step}.")
        if not 0.0 <= self.threshold < 1.0:
            raise InvalidInput(f"threshold is a probability in [0, 1); got {self.threshold}.")
        if not 0.0 < self.overlap < 1.0:
            raise InvalidInput(f"overlap must be in (0, 1); got {self.overlap}.")
        if not all(-90.0 <= float(a) <= 90.0 and float(a) != 0.0 for a in self.roll_angles):
            raise InvalidInput("roll_angles must be non-zero degrees in [-90, 90] (upright is "
                               f"always searched); got {self.roll_angles}.")
        if not self.copies_below > 0.0:
            raise InvalidInput("copies_below must be positive (above 1: always search the "
                               f"copies); got {self.copies_below}.")
        if not 0.0 <= self.copies_threshold < 1.0:
            raise InvalidInput("copies_threshold is a probability in [0, 1); got "
                               f"{self.copies_threshold}.")
        if not (self.second_look is None or 0.0 < self.second_look <= 1.0):
            raise InvalidInput("second_look is None (off) or a probability in (0, 1]; got "
                               f"{self.second_look}.")
        if not (isinstance(self.second_look_after, tuple)
                and set(self.second_look_after) <= set(SECOND_LOOKS)):
            raise InvalidInput("second_look_after is a tuple of the second looks taken, among "
                               f"{tuple(SECOND_LOOKS)}; got {self.second_look_after!r}.")
        after = [SECOND_LOOKS[k][0] for k in self.second_look_after]
        if len(set(after)) < len(after):
            raise InvalidInput("second_look_after names at most one second look after each "
                               f"stage; got {self.second_look_after!r}.")
        if not self.hog_below >= 0.0:
            raise InvalidInput(f"hog_below must be at least 0; got {self.hog_below}.")
