"""Every candidate's own track (perception/tracks.py): identities kept through a crossing, a
merge and a growth past the signature, fragments that start no track, and a new identity for
a track that comes back where a hidden (excluded) track could be, and a candidate barred from
the kept (target's) track."""

from __future__ import annotations

import numpy as np
import pytest

from aerial_vantage.perception.candidates import Detections
from aerial_vantage.perception.track_state import TrackState, motion_cost, motion_d2
from aerial_vantage.perception.tracks import ObjectTrackConfig, ObjectTracks

DT = 0.1


def _detections(*objects) -> Detections:
    """Candidates from ``(centroid, side, area)``: a cube of that side around each centroid."""
    c = np.asarray([o[0] for o in objects], dtype=np.float64).reshape(-1, 3)
    side = np.asarray([o[1] for o in objects], dtype=np.float64)
    return Detections(
        centroid=c,
        extent=np.repeat(side[:, None], 3, axis=1).reshape(-1, 3),
        n_rays=np.full(len(c), 10),
        labels=np.full((2, 2), -1, dtype=np.int32),
        n_components=len(c),
        area=np.asarray([o[2] for o in objects], dtype=np.float64),
        lower=c - 0.5 * side[:, None],
    )


def _at(t: float, start, velocity) -> np.ndarray:
    return np.asarray(start, dtype=np.float64) + t * np.asarray(velocity, dtype=np.float64)


def test_two_objects_crossing_keep_their_identities():
    """Two look-alikes cross 1 m apart at right angles: the joint assignment on their
    predictions keeps each on its own track (nearest-to-the-last-position would not tell)."""
    tracks = ObjectTracks(3.0)
    a0, va = (0.0, -3.0, 5.0), (0.0, 2.0, 0.0)
    b0, vb = (-3.0, 1.0, 5.0), (2.0, 0.0, 0.0)
    ids = []
    for k in range(31):
        t = k * DT
        step = tracks.step(_detections((_at(t, a0, va), 1.0, 0.4), (_at(t, b0, vb), 1.0, 0.4)), t)
        ids.append(tuple(step.track))
    assert set(ids) == {ids[0]} and ids[0][0] != ids[0][1]
    row = tracks.index(ids[0][0])
    np.testing.assert_allclose(tracks.velocity[row], va, atol=0.3)


def test_a_merged_candidate_updates_neither_track_and_both_come_out_themselves():
    """A and B meet and are seen as one candidate for half a second (its box holds both
    predictions): it is shared, neither track takes its centroid, and when they part each
    candidate goes back to its own track."""
    tracks = ObjectTracks(3.0)
    a0, va = (0.0, -2.0, 5.0), (0.0, 1.0, 0.0)  # A along +y
    b0, vb = (0.0, 2.0, 5.0), (0.0, -1.0, 0.0)  # B along -y, meeting at t = 2
    first = None
    for k in range(41):
        t = k * DT
        pa, pb = _at(t, a0, va), _at(t, b0, vb)
        if np.linalg.norm(pa - pb) < 1.0:  # one candidate over both
            step = tracks.step(_detections((0.5 * (pa + pb), 1.8, 0.8)), t)
            assert step.shared.tolist() == [True] and set(step.merged) == set(first)
            assert (tracks.misses[[tracks.index(i) for i in first]] > 0).all()
        else:
            step = tracks.step(_detections((pa, 0.8, 0.4), (pb, 0.8, 0.4)), t)
            assert not step.shared.any()
            if first is None:
                first = tuple(int(i) for i in step.track)
            assert tuple(step.track) == first


@pytest.mark.parametrize(("merge_time", "shared"), [(1.0, True), (0.5, False)])
def test_an_object_unseen_a_while_that_comes_out_merged_with_another_is_shared(merge_time, shared):
    """B, seen for 1 s, goes unseen for 0.8 s (behind A, say) and comes out as one candidate
    with A, its prediction inside the candidate's box: within ``merge_time`` of its last
    candidate it is merged (the candidate shared, A not updated with it); past it, A takes
    the candidate as its own."""
    tracks = ObjectTracks(3.0, ObjectTrackConfig(merge_time=merge_time))
    a0, va = (-2.0, 0.0, 5.0), (2.0, 0.0, 0.0)  # A along +x
    b0, vb = (0.0, 3.0, 5.0), (0.0, -1.6, 0.0)  # B along -y, towards A's course
    for k in range(11):
        t = k * DT
        step = tracks.step(_detections((_at(t, a0, va), 0.8, 0.4), (_at(t, b0, vb), 0.8, 0.4)), t)
    a, b = (int(i) for i in step.track)
    for k in range(11, 18):  # B unseen
        step = tracks.step(_detections((_at(k * DT, a0, va), 0.8, 0.4)), k * DT)
    t = 1.8
    pa, pb = _at(t, a0, va), _at(t, b0, vb)
    step = tracks.step(_detections((0.5 * (pa + pb), 1.6, 0.6)), t)
    assert step.track[0] == a
    assert bool(step.shared[0]) is shared
    assert (b in step.merged) is shared


def test_a_candidate_grown_past_its_tracks_signature_is_shared():
    """An object's apparent area is learnt; a candidate of more than area_ratio times it
    (another object merged into it, never tracked on its own) is shared and teaches
    nothing; one within the ratio is its own."""
    cfg = ObjectTrackConfig(area_ratio=2.0)
    tracks = ObjectTracks(3.0, cfg)
    p0, v = (0.0, 0.0, 5.0), (1.0, 0.0, 0.0)
    for k in range(10):
        step = tracks.step(_detections((_at(k * DT, p0, v), 1.0, 0.4)), k * DT)
    tid = int(step.track[0])
    signature = tracks.signature[0]
    assert np.exp(signature) == pytest.approx(0.4, rel=0.05)
    step = tracks.step(_detections((_at(1.0, p0, v), 1.0, 0.9)), 1.0)
    assert step.shared.tolist() == [True] and tid in step.merged
    assert tracks.signature[0] == signature  # a merge teaches nothing
    step = tracks.step(_detections((_at(1.1, p0, v), 1.0, 0.7)), 1.1)
    assert not step.shared.any() and step.track[0] == tid


def test_a_candidate_seen_in_part_goes_only_to_a_followed_track_and_starts_none():
    """A candidate seen in part (past a nearer edge): the track followed until now takes it;
    one far from every track starts no track; and a track unseen for more than
    ``coast_scans`` scans, no longer followed, does not take it."""
    tracks = ObjectTracks(3.0)
    p0, v = (0.0, 0.0, 5.0), (1.0, 0.0, 0.0)
    for k in range(10):
        step = tracks.step(_detections((_at(k * DT, p0, v), 1.0, 0.4)), k * DT)
    a = int(step.track[0])
    step = tracks.step(_detections((_at(1.0, p0, v), 0.5, 0.2)), 1.0, in_part=np.array([True]))
    assert step.track.tolist() == [a]
    far = _detections((_at(1.1, p0, v), 1.0, 0.4), ((9.0, 9.0, 5.0), 0.5, 0.2))
    step = tracks.step(far, 1.1, in_part=np.array([False, True]))
    assert step.track.tolist() == [a, -1] and len(tracks) == 1
    for k in range(12, 12 + tracks.config.coast_scans + 1):  # unseen: no longer followed
        tracks.step(_detections(((9.0, -9.0, 5.0), 1.0, 0.4)), k * DT)
    t = (12 + tracks.config.coast_scans + 1) * DT
    step = tracks.step(_detections((_at(t, p0, v), 0.5, 0.2)), t, in_part=np.array([True]))
    assert step.track.tolist() == [-1] and a in tracks.ids
    step = tracks.step(_detections((_at(t + DT, p0, v), 1.0, 0.4)), t + DT)
    assert step.track.tolist() == [a]  # seen whole, it is taken back as ever


def test_a_fragment_beside_a_tracked_candidate_starts_no_track():
    tracks = ObjectTracks(3.0)
    tracks.step(_detections(((0.0, 0.0, 5.0), 1.0, 0.4)), 0.0)
    step = tracks.step(_detections(((0.0, 0.0, 5.0), 1.0, 0.4), ((0.8, 0.0, 5.0), 0.3, 0.1)), DT)
    assert step.track[1] == -1 and len(tracks) == 1
    far = tracks.step(_detections(((0.0, 0.0, 5.0), 1.0, 0.4), ((4.0, 0.0, 5.0), 1.0, 0.4)), 0.2)
    assert far.track[1] >= 0 and len(tracks) == 2


def test_a_clipped_candidate_beside_a_tracked_one_starts_a_track_of_its_own():
    """The same candidate 0.8 m from a tracked one is a fragment when seen whole, but starts a
    track of its own when seen running on out of sight (``clipped``): its size is not known,
    and a wall's piece beside the target would otherwise be taken for a part of it."""
    pair = _detections(((0.0, 0.0, 5.0), 1.0, 0.4), ((0.8, 0.0, 5.0), 0.3, 0.1))
    for clipped, started in (([False, False], False), ([False, True], True)):
        tracks = ObjectTracks(3.0)
        tracks.step(_detections(((0.0, 0.0, 5.0), 1.0, 0.4)), 0.0)
        step = tracks.step(pair, DT, clipped=np.array(clipped))
        assert bool(step.track[1] >= 0) is started and len(tracks) == 1 + started


def test_a_track_back_on_a_fragment_of_an_object_in_view_does_not_take_it():
    """An object seen once 2 m from the target goes unseen; 0.5 s later the target is seen
    in two fragments, one where that object's loose prediction reaches. The fragment within
    fragment_radius of the target's candidate is the target's: the coasting track does not
    take it (and so cannot take the whole target's candidate next); with fragment_radius
    0, it does."""
    for radius, taken in ((1.5, False), (0.0, True)):
        tracks = ObjectTracks(3.0, ObjectTrackConfig(fragment_radius=radius))
        objects = (((0.0, 0.0, 5.0), 1.0, 0.4), ((0.0, 2.0, 5.0), 0.5, 0.1))
        target, other = (int(i) for i in tracks.step(_detections(*objects), 0).track)
        for k in range(1, 5):  # the target seen, the other object not
            tracks.step(_detections(objects[0]), k * DT)
        parts = (((0.0, 0.0, 5.0), 0.8, 0.3), ((0.0, 1.0, 5.0), 0.4, 0.1))
        step = tracks.step(_detections(*parts), 0.5)
        assert step.track[0] == target
        assert bool(step.track[1] == other) is taken


def test_a_track_back_where_a_hidden_track_could_be_is_a_new_identity():
    """A mover unseen for longer than coast_scans comes back on a candidate: with the target
    hidden (excluded) and able to explain it, it may be the target -- a new identity; with
    nothing hidden there, the same one."""
    for hidden, same in ((False, True), (True, False)):
        tracks = ObjectTracks(3.0)
        step = tracks.step(_detections(((0.0, 0.0, 5.0), 1.0, 0.4), ((3.0, 0, 5.0), 1.0, 0.4)), 0)
        mover, target = (int(i) for i in step.track)
        exclude = (target,) if hidden else ()
        for k in range(1, 5):  # both unseen
            tracks.step(_detections(), k * DT, exclude=exclude, keep=(target,))
        back = tracks.step(_detections(((0.5, 0.0, 5.0), 1.0, 0.4)), 0.5, exclude=exclude)
        assert bool(back.track[0] == mover) is same


def test_tracks_unseen_past_the_timeout_are_dropped_but_for_those_kept():
    tracks = ObjectTracks(3.0, ObjectTrackConfig(timeout=0.5))
    step = tracks.step(_detections(((0.0, 0.0, 5.0), 1.0, 0.4), ((5.0, 0.0, 5.0), 1.0, 0.4)), 0)
    kept = int(step.track[0])
    tracks.step(_detections(), 1.0, keep=(kept,))
    assert tracks.ids.tolist() == [kept]


def test_motion_d2_tells_a_mover_from_the_object_it_was():
    tracks = ObjectTracks(3.0)
    for k in range(20):
        t = k * DT
        tracks.step(
            _detections(
                (_at(t, (0.0, 0.0, 5.0), (2.0, 0.0, 0.0)), 1.0, 0.4),
                (_at(t, (0.0, 3.0, 5.0), (2.0, 0.0, 0.0)), 1.0, 0.4),
                (_at(t, (0.0, 6.0, 5.0), (-2.0, 0.0, 0.0)), 1.0, 0.4),
            ),
            t,
        )
    a, b, c = tracks.ids.tolist()
    assert tracks.motion_d2(a, a) == 0.0
    assert tracks.motion_d2(a, c) > tracks.motion_d2(a, b)


def test_a_state_copied_out_predicts_on_as_its_track_does():
    """:meth:`ObjectTracks.state` copies a track out; predicted on by itself it is where the
    track, unseen, is predicted to be -- position, velocity and covariance."""
    tracks = ObjectTracks(3.0)
    for k in range(10):
        tracks.step(_detections((_at(k * DT, (0.0, 0.0, 5.0), (2.0, 1.0, 0.0)), 1.0, 0.4)), k * DT)
    (tid,) = tracks.ids.tolist()
    copied = tracks.state(tid)
    tracks.step(_detections(), 1.6, keep=(tid,))  # unseen: the track is only predicted
    later, predicted = tracks.state(tid), copied.predicted(1.6, tracks.config.accel_sigma)
    assert predicted.time == later.time == 1.6
    np.testing.assert_allclose(predicted.position, later.position, rtol=0, atol=1e-12)
    np.testing.assert_allclose(predicted.velocity, later.velocity, rtol=0, atol=1e-12)
    np.testing.assert_allclose(predicted.covariance, later.covariance, rtol=0, atol=1e-12)
    assert later.covariance[0, 0] > copied.covariance[0, 0]


def test_bad_config_is_refused():
    with pytest.raises(ValueError, match="timeout"):
        ObjectTrackConfig(timeout=-1.0)
    with pytest.raises(ValueError, match="area_ratio"):
        ObjectTrackConfig(area_ratio=0.5)
    with pytest.raises(ValueError, match="coast_scans"):
        ObjectTrackConfig(coast_scans=0)
    with pytest.raises(ValueError, match="speed_bound"):
        ObjectTracks(-1.0)


def test_motion_cost_is_d2_plus_the_log_determinant_and_charges_a_vague_state():
    """Of two states as far from a prediction, the vaguer fits it more easily (smaller d^2)
    but is the less likely: :func:`motion_cost` is d^2 plus the 6-dof covariance's
    log-determinant, twice the negative log-likelihood up to a constant."""
    prior = TrackState(np.zeros(3), np.zeros(3), np.diag([1.0, 1.0]), 0.0)
    sharp = TrackState(np.array([1.0, 0.0, 0.0]), np.zeros(3), np.diag([0.01, 0.01]), 0.0)
    vague = TrackState(np.array([1.0, 0.0, 0.0]), np.zeros(3), np.diag([30.0, 30.0]), 0.0)
    for s in (sharp, vague):
        cov = prior.covariance + s.covariance
        expected = motion_d2(s, prior) + 3.0 * np.log(np.linalg.det(cov))
        assert motion_cost(s, prior) == pytest.approx(expected)
    assert motion_d2(vague, prior) < motion_d2(sharp, prior)
    assert motion_cost(vague, prior) > motion_cost(sharp, prior)
    assert motion_d2(sharp, prior) == pytest.approx(1.0 / 1.01)


def test_the_assignment_leaves_a_far_pair_unmade_rather_than_complete_the_match():
    """The joint assignment may leave a track and a candidate apart (tracks._assign), each
    at the cost gate/2: a young track next to its own candidate keeps it, though a new
    candidate (a wall's piece turned into view) lies in its gate too and an older, looser
    track could take the first one from afar. A square match of the two candidates to the
    two tracks, which linear_sum_assignment alone makes, handed the young track to the new
    candidate (planar_diffdrive-010: the target's track on a wall piece). The numbers are
    that scan's: d^2 and 3 ln S of three tracks, the oldest out of reach."""
    from scipy.optimize import linear_sum_assignment

    from aerial_vantage.perception.tracks import _assign

    gate = 11.34
    d2 = np.array([[np.inf, np.inf], [8.42, np.inf], [1.49, 9.84]])
    log_det = np.array([5.8, -1.16, -5.84])
    rows, cols = _assign(d2, log_det, gate)
    assert list(zip(rows, cols, strict=True)) == [(2, 0)]
    # the square match it replaces: both candidates taken, the young track on the far one
    square = np.where(np.isfinite(d2), d2 + log_det[:, None], 1e9)
    r, c = linear_sum_assignment(square)
    assert sorted(zip(r, c, strict=True)) == [(1, 0), (2, 1)]
    # near pairs are made when nothing competes; none outside the gate (inf) ever is
    rows, cols = _assign(np.array([[0.5, np.inf], [np.inf, 2.0]]), np.array([-3.0, -3.0]), gate)
    assert list(zip(rows, cols, strict=True)) == [(0, 0), (1, 1)]
    assert _assign(np.array([[np.inf]]), np.array([-9.0]), gate)[0].size == 0
    # a loose track (3 ln S = 8.7, a 4 m spread) does not take the candidate of a tight
    # one (corner_hug-011: the target's candidate, seen in part, and an old track 2.5 m
    # off), and alone takes a candidate only when that is likelier than leaving both
    # alone, d^2 + 3 ln S < gate
    rows, cols = _assign(np.array([[1.44], [0.34]]), np.array([-6.03, 8.7]), gate)
    assert list(zip(rows, cols, strict=True)) == [(0, 0)]
    assert _assign(np.array([[0.34]]), np.array([8.7]), gate)[0].size == 1
    assert _assign(np.array([[3.0]]), np.array([8.7]), gate)[0].size == 0


def test_a_barred_candidate_is_never_assigned_to_a_kept_track():
    """The target tracked for three scans, then a candidate 0.4 m off, in its gate: it is
    assigned to the target's (kept) track, unless it is barred (seen whole and slimmer than
    the target can be), when it starts a track of its own."""
    free, barred = ObjectTracks(3.0), ObjectTracks(3.0)
    for tracks in (free, barred):
        for k in range(3):
            step = tracks.step(_detections(((6.0, 0.0, 5.0), 0.8, 0.6)), DT * k)
    (a,) = step.track.tolist()
    nearby = _detections(((6.0, 0.4, 5.0), 0.8, 0.6))
    assert free.step(nearby, 3 * DT, keep=(a,)).track.tolist() == [a]
    (other,) = barred.step(nearby, 3 * DT, keep=(a,), barred=np.array([True])).track.tolist()
    assert other not in (a, -1)
