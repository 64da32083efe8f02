"""Known distractors: the look-alikes seen at init, followed so that no search takes them.

The network answers "a tip" more than "this template": the guiding catheter's tip, the
coil's other end, a vessel's branching score nearly as high as the tip itself. While the
tip is visible the motion window keeps the track on it; once the tip is lost (hidden by a
contrast injection, a dark frame) the re-detection takes the strongest peak around, often
the catheter's tip, and stays there with a high score for the rest of the run.

KeepTrack's lesson (Mayer et al., ICCV 2021) is to know what not to track. At ``init`` the
runtime scans the re-detection region (or a wider one, ``scan_tiles``) with the network and
hands the strong peaks away from the confirmed tip to ``Distractors``. Each is followed frame
to frame by normalised cross-correlation of the patch around it (a catheter's end is a
large, contrasted structure, easier to follow by its surroundings than the 12 px tip), with
the patch taken at init (``retake_patch``: taken again at each good match, as before stop 21;
such a patch slides along the catheter, 13-18 px off its tip within 20-38 frames, or onto
the tip) and the position held over weak matches (the frames of an injection). While the tip is lost,
every search of the network ignores the cells whose regressed centre lies within
``mask_px`` of a distractor.

Only while it is lost: while the tip is tracked, the motion window keeps the track on it,
and the tip's own path may lead onto a distractor (a branching the tip moves into, the
catheter's tip coming close to the wire's), where a mask would hide it. Nor, when patches
are taken again, is one taken while it holds the last confident tip position: it would
slide onto the tip.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from annotations.boxes import Box
from tracker.baselines.ncc import TemplateMatcher


@dataclass(frozen=True)
class DistractorPolicy:
    min_score: float = 0.5  # a peak of the init scan this strong is a look-alike
    min_separation_px: float = 30.0  # ... when it lies this far from the confirmed tip (its
    # patch must not hold the tip: half the patch and half a tip box)
    max_count: int = 4  # the strongest this many are followed
    scan_tiles: int = 3  # odd: the scan at init is scan_tiles x scan_tiles search crops spaced as the
    # re-detection's 3 x 3 tiles (3: the +-128 px re-detection region; 5: +-208 px). A lost tip's
    # held position moves with its surroundings, so the re-detection may reach a look-alike that lay
    # beyond +-128 px at init (50756: the catheter's tip, 175 px away at init, 118 px from the held
    # position when it took the track; with 5 x 5 it is known and the run is kept). Not the
    # default: on 1000 fresh runs (seeds 70000-70999) 5 x 5 changed no run's failed frames (one
    # run's mean error 116 -> 76 px), and it costs 16 more network calls at each init
    patch_px: int = 48  # the surroundings matched by normalised cross-correlation
    reach_px: int = 32  # how far a distractor may move in one frame (the heart: <= ~22 px)
    min_match: float = 0.5  # a weaker match holds the position and keeps the old patch
    max_misses: int = 10  # weak matches in a row after which a distractor is forgotten
    mask_px: float = 8.0  # cells whose centre lies this close to a distractor are ignored
    retake_patch: bool = False  # True: the patch is taken again at each good match far from the
    # tip (before stop 21); False: the patch taken at init follows the distractor through the run.
    # Taken again, it drifted (30082 and 30076: the catheter's tip, 13-18 px from its patch, was
    # taken 100 px from the lost tip). On 599 fresh runs (seeds 60000-60599, tracker/weights/HISTORY.md)
    # the patch of init changed one run, by one frame fewer failed; a 16 px mask instead was worse on
    # 1000 runs

    def __post_init__(self) -> None:
        if self.scan_tiles < 1 or self.scan_tiles % 2 == 0:
            raise ValueError(f"scan_tiles must be odd and positive (a scan centred on the tip), got {self.scan_tiles}")


@dataclass
class _Distractor:
    center: tuple[float, float]
    matcher: TemplateMatcher
    misses: int = 0


class Distractors:
    """Look-alikes followed through a run."""

    def __init__(self, frame: np.ndarray, centers: list[tuple[float, float]], policy: DistractorPolicy) -> None:
        self.policy = policy
        self._items = [_Distractor(c, self._patch(frame, c)) for c in centers[: policy.max_count]]

    def __len__(self) -> int:
        return len(self._items)

    @property
    def centers(self) -> list[tuple[float, float]]:
        return [item.center for item in self._items]

    @property
    def patches(self) -> list[np.ndarray]:
        """The surroundings each distractor is matched with now (taken at init or again since)."""
        return [item.matcher.template for item in self._items]

    def _patch(self, frame: np.ndarray, center: tuple[float, float]) -> TemplateMatcher:
        side = float(self.policy.patch_px)
        return TemplateMatcher(frame, Box.from_center(center[0], center[1], side, side), context=0)

    def carry(self, frame: np.ndarray, tip: tuple[float, float]) -> None:
        """Find each distractor again in ``frame`` near where it was, with its patch of init
        (``retake_patch``: taken again from ``frame``, but only while it does not hold the
        ``tip``: a patch that holds it would slide onto the tip, and the mask would then hide it)."""
        kept = []
        for item in self._items:
            match = None
            if float(item.matcher.template.std()) >= 2.0:  # a flat patch matches anything
                match = item.matcher.match(frame, item.center, self.policy.reach_px)
            if match is not None and match.score >= self.policy.min_match:
                retake = (self.policy.retake_patch and math.hypot(match.center[0] - tip[0], match.center[1] - tip[1])
                          > self.policy.min_separation_px)
                kept.append(_Distractor(match.center, self._patch(frame, match.center) if retake else item.matcher))
            elif item.misses + 1 < self.policy.max_misses:
                kept.append(_Distractor(item.center, item.matcher, item.misses + 1))
        self._items = kept

    def mask(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """True where a centre (x, y) lies within ``mask_px`` of a distractor."""
        hidden = np.zeros(np.shape(x), bool)
        for cx, cy in self.centers:
            hidden |= np.hypot(x - cx, y - cy) < self.policy.mask_px
        return hidden
