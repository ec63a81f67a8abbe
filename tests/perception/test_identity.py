"""The target's identity among the tracks (perception/identity.py): how it passes from track
to track, and what it remembers of the other objects."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from aerial_vantage.perception.candidates import detect_clusters
from aerial_vantage.perception.identity import TargetIdentity
from aerial_vantage.perception.tracks import ObjectTracks

BOXES = (((6.0, -2.0, 4.5), (7.0, -1.0, 5.2)), ((6.0, 1.0, 4.5), (7.0, 2.0, 5.2)))
"""Two target-sized boxes 3 m apart, 6 m in front of the laser."""


@pytest.fixture
def two_tracks(raycast):
    """An identity over the tracks of the two boxes, each seen in three scans, and their ids
    in the order of ``BOXES``."""
    scan = raycast((0.0, 0.0, 5.0), list(BOXES))
    candidates = detect_clusters(scan)
    assert len(candidates) == 2
    tracks = ObjectTracks(3.0)
    for k in range(3):
        step = tracks.step(candidates, 0.1 * k)
    identity = TargetIdentity(
        tracks, 3.0, 2.5, float(chi2.ppf(0.99, df=6)),
        reacquire_scans=3, review_time=3.0, size_sigma=0.69, wait_time=1.0,
    )  # fmt: skip
    by_box = np.argsort(candidates.centroid[:, 1])  # BOXES' order: the first at y < 0
    return identity, step, [int(i) for i in step.track[by_box]]


def test_an_acquisition_opens_no_review_and_a_reacquisition_of_a_hidden_target_does(two_tracks):
    identity, _, (a, b) = two_tracks
    identity.pass_to(a, hidden=False, time=0.2)  # the first acquisition
    assert identity.target == a and identity.review is None
    identity.seen_beside(np.array([b]))
    identity.pass_to(b, hidden=True, time=1.0)  # the hidden target taken back in b's track
    assert identity.target == b
    assert identity.tracks.index(a) < 0  # a's track handed its identity on, and is gone
    review = identity.review
    assert review is not None and review.until == pytest.approx(4.0)
    assert review.known == frozenset({b})  # what was known of the others at the choice


def test_a_reacquisition_of_a_target_in_view_leaves_the_choice_closed(two_tracks):
    identity, _, (a, b) = two_tracks
    identity.pass_to(a, hidden=False, time=0.2)
    identity.pass_to(b, hidden=False, time=0.3)
    assert identity.target == b and identity.review is None


def test_an_overturned_choice_marks_the_track_taken_as_another_object(two_tracks):
    identity, _, (a, _b) = two_tracks
    identity.pass_to(a, hidden=False, time=0.2)
    identity.overturn()
    assert identity.target is None and a in identity.beside


def test_the_tracks_seen_beside_the_target_are_forgotten_once_dropped(two_tracks):
    identity, _, (a, b) = two_tracks
    identity.seen_beside(np.array([a, -1, b]))  # -1: a candidate of no track
    assert identity.beside == {a, b}
    identity.tracks.drop(b)
    identity.seen_beside(np.array([], dtype=np.int64))
    assert identity.beside == {a}


def test_a_track_seen_beside_the_target_is_never_taken_for_it_once_hidden(two_tracks, raycast):
    """The target's box goes out of sight and its track coasts for 1.5 s: the other box's
    track, where the target can have flown by then, may be taken for it, unless it was seen
    beside the target."""
    identity, step, (a, b) = two_tracks
    identity.pass_to(a, hidden=False, time=0.2)
    followed = identity.eligible(step, hidden=False, time=0.2, part=None, sized=True)
    np.testing.assert_array_equal(followed, step.track == a)  # in view: its own candidate
    only_b = detect_clusters(raycast((0.0, 0.0, 5.0), [BOXES[1]]))
    for k in range(3, 18):
        step = identity.tracks.step(only_b, 0.1 * k, exclude=(a,), keep=(a,))
    assert list(step.track) == [b]
    assert identity.eligible(step, hidden=True, time=1.7, part=None, sized=True).all()
    identity.seen_beside(np.array([b]))
    assert not identity.eligible(step, hidden=True, time=1.7, part=None, sized=True).any()
