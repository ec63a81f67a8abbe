"""The range-only detector wired into the episode (``[sensor] detector = "cluster"``): the
stage that gates and confirms its candidates, the relabelled scan perception is handed, the
detection metrics, and a short episode on a bundled world."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest

from aerial_vantage.experiment.detection_truth import detection_on_mover
from aerial_vantage.experiment.episode import EpisodeStepper
from aerial_vantage.experiment.metrics import StepRecord, detection_metrics, episode_metrics
from aerial_vantage.perception import TrackerState
from aerial_vantage.perception.candidates import clipped, detect_clusters
from aerial_vantage.perception.confirmation import TrackConfirmation
from aerial_vantage.perception.connected import DetectorConfig
from aerial_vantage.perception.detector import ClusterDetector
from aerial_vantage.perception.pipeline import Perception
from aerial_vantage.perception.tracks import ObjectTrackConfig
from aerial_vantage.world.world_file import load_world, parse_world
from aerial_vantage.world.world_writer import world_to_toml

FAR_WALL = ((20.0, -15.0, 0.0), (21.0, 15.0, 15.0))
DECOY = ((9.5, -6.5, 4.5), (10.5, -5.5, 5.5))
"""A target-sized box in the air: the detector's candidate as much as the target is."""


def _state(t: float = 0.0) -> TrackerState:
    return TrackerState(np.array([0.0, 0.0, 5.0]), np.zeros(3), 0.0, t)


def test_the_track_is_confirmed_after_n_scans_and_only_then_handed_out(raycast):
    """A target first seen after the first scan is handed out on its ``confirm_scans``-th
    consecutive candidate; one seen at the cue on the first scan at once (the cue, the
    target's designation, confirms it)."""
    empty = raycast((0.0, 0.0, 5.0), [FAR_WALL])
    scan = raycast((0.0, 0.0, 5.0), [FAR_WALL], target=((10.0, 3.0, 5.0), 0.5))
    det = ClusterDetector((10.0, 3.0, 5.0), 3.0, confirmation=TrackConfirmation(confirm_scans=3))
    masks = [det(empty if k == 0 else scan, None, 0.1 * k).mask for k in range(5)]
    assert [m.any() for m in masks] == [False, False, False, True, True]
    np.testing.assert_array_equal(masks[3], scan.target_mask)
    det = ClusterDetector((10.0, 3.0, 5.0), 3.0, confirmation=TrackConfirmation(confirm_scans=3))
    masks = [det(scan, None, 0.1 * k).mask for k in range(3)]
    assert [m.any() for m in masks] == [True, True, True]
    np.testing.assert_array_equal(masks[0], scan.target_mask)


def test_the_targets_own_fragments_are_handed_out_with_its_candidate(raycast):
    """The target seen as two fragments 0.6 m apart (more than merge_gap: two candidates):
    the one in the gate is the detection, and the other, which fits in one target-sized box
    with it and starts no track of its own, is handed out with it (else it would stand as an
    obstacle beside the target); a look-alike 5 m away is not."""
    a, b, c = _box((10.0, 0.0, 5.0), 0.4), _box((10.0, 1.0, 5.0), 0.4), _box((10.0, 5.0, 5.0), 0.4)
    scan = raycast((0.0, 0.0, 5.0), [FAR_WALL, a, b, c])
    det = ClusterDetector((10.0, 0.0, 5.0), 3.0)
    found = det(scan, None, 0.0)
    cand = found.candidates
    assert len(cand) == 3 and found.association.confirmed
    part = [int(cand.labels[scan.geom_ids == g][0]) for g in (1, 2, 3)]  # the boxes' candidates
    assert found.association.index == part[0] and found.tracks.track[part[1]] == -1
    np.testing.assert_array_equal(found.mask, cand.mask(part[0]) | cand.mask(part[1]))
    assert not (found.mask & cand.mask(part[2])).any()


def test_a_piece_running_out_of_view_is_not_the_targets_fragment(raycast, ring_laser):
    """A one-row ring: the target at 5 m, and beside it, 0.9 m away, a wall's piece cut by
    the edge of the 180 deg view (clipped: only its visible part is known to fit in the
    target's box). The piece is not handed out with the target's rays, and starts a track
    of its own (it is no fragment of the target: its size is not known)."""
    centre = (0.87, 4.92, 5.0)
    piece = ((-0.5, 5.5, 0.0), (0.3, 5.9, 10.0))  # x < 0 lies past the view's edge
    scan = raycast((0.0, 0.0, 5.0), [piece], target=(centre, 0.3), **ring_laser)
    det = ClusterDetector(centre, 3.0)
    found = det(scan, None, 0.0)
    cand = found.candidates
    part = int(cand.labels[scan.geom_ids == 0][0])  # the piece's candidate
    assert len(cand) == 2 and clipped(scan, cand, det.config).tolist() == [
        k == part for k in range(2)
    ]
    assert found.association.confirmed and found.association.index == 1 - part
    np.testing.assert_array_equal(found.mask, scan.target_mask)
    assert found.tracks.track[part] >= 0


def test_a_candidate_seen_in_part_is_not_taken_while_searching(raycast):
    """Searching (the cue's first scan empty): a target-sized candidate at the edge of a
    180 deg laser's view, in the gate, is not taken, since what lies past the edge is not
    seen; the same object in full view is."""
    empty = raycast((0.0, 0.0, 5.0), fov_deg=180.0)

    def handed_out(heading):
        scan = raycast(
            (0.0, 0.0, 5.0), target=((0.0, 10.0, 5.0), 0.5), fov_deg=180.0, heading=heading
        )
        det = ClusterDetector(
            (0.0, 10.0, 5.0), 3.0, confirmation=TrackConfirmation(confirm_scans=2)
        )
        return [det(empty if k == 0 else scan, None, 0.1 * k).mask.any() for k in range(6)]

    assert handed_out(0.0) == [False] * 6  # the target's rays reach the view's last column
    assert handed_out(0.5) == [False, False, True, True, True, True]


def test_the_finer_pass_runs_only_when_the_first_leaves_the_gate_empty(raycast, monkeypatch):
    """Coarse to fine: a target in the open is found by the first segmentation pass alone;
    one 0.2 m in front of a wall (linked to it at link_rel) only by the finer second pass,
    which the detector then runs -- and finds it."""
    import aerial_vantage.perception.detector as detector_module

    passes = []
    real = detector_module.detect_clusters

    def counted(scan, config=None, *, fine=True):
        passes.append(fine)
        return real(scan, config, fine=fine)

    monkeypatch.setattr(detector_module, "detect_clusters", counted)
    open_scan = raycast((0.0, 0.0, 5.0), [FAR_WALL], target=((10.0, 3.0, 5.0), 0.5))
    det = ClusterDetector((10.0, 3.0, 5.0), 3.0, confirmation=TrackConfirmation(confirm_scans=1))
    assert det(open_scan, None, 0.0).mask.any() and passes == [False]
    wall = ((10.7, -15.0, 0.0), (11.7, 15.0, 15.0))
    near_wall = raycast((0.0, 0.0, 5.0), [wall], target=((10.0, 3.0, 5.0), 0.5))
    passes.clear()
    det = ClusterDetector((10.0, 3.0, 5.0), 3.0, confirmation=TrackConfirmation(confirm_scans=1))
    found = det(near_wall, None, 0.0)
    assert passes == [False, True]
    np.testing.assert_array_equal(found.mask, near_wall.target_mask)


def test_a_helicopter_hovering_against_a_wall_is_found_at_the_finer_constant_link():
    """The helicopter model 0.4 m (centre to wall) in front of a building, 5 m from the
    laser -- an evasive target hiding against it: with the first pass's constant link part
    in the second pass its rotor's rays tie it to the wall; at fine_link_abs = 0.15 m it is
    a candidate of its own, with its rays."""
    import tomllib

    from aerial_vantage.perception.candidates import detect_clusters
    from aerial_vantage.perception.connected import DetectorConfig
    from aerial_vantage.sim.simulation import Simulation

    raw = tomllib.loads(
        """
name = "against_a_wall"
[[buildings]]
center = [10.0, 0.0]
size = [4.0, 20.0, 20.0]
[tracker]
start = [2.6, 0.0, 5.0]
max_speed = 3.0
[target]
start = [7.6, 0.0, 5.0]
max_speed = 2.0
motion = "waypoints"
waypoints = [[7.6, 0.0, 5.0]]
"""
    )
    scan = Simulation(parse_world(raw, "against_a_wall"), seed=0).sweep()
    target = scan.target_mask

    def found(config):
        d = detect_clusters(scan, config)
        return any(np.count_nonzero(d.mask(i) & target) > 0.8 * target.sum() for i in range(len(d)))

    assert not found(DetectorConfig(fine_link_abs=0.3))
    assert found(DetectorConfig())


def test_the_gate_follows_the_estimate_and_grows_with_the_time_since_the_detection(raycast):
    scan = raycast((0.0, 0.0, 5.0), [FAR_WALL], target=((10.0, 3.0, 5.0), 0.5))
    det = ClusterDetector((10.0, 3.0, 5.0), 2.0, confirmation=TrackConfirmation(confirm_scans=1))
    perception = Perception()
    found = det(scan, None, 1.0)
    assert found.mask.any() and found.spread == pytest.approx(0.3)  # the cue, at dt = 0
    estimate = perception(scan.relabelled(found.mask), _state(1.0)).target
    centre, spread = det.predict(estimate, 1.5)
    np.testing.assert_array_equal(centre, estimate.position)  # no velocity yet
    assert spread == pytest.approx(0.3 + 2.0 * 0.5)
    moving = dataclasses.replace(estimate, velocity=np.array([4.0, 0.0, 0.0]), velocity_sigma=1.0)
    centre, _ = det.predict(moving, 1.5)  # on by the velocity, clipped to V = 2 m/s
    np.testing.assert_allclose(centre, estimate.position + [1.0, 0.0, 0.0])


def test_an_object_seen_beside_the_target_is_not_taken_for_it_when_the_target_hides(raycast):
    """The decoy, 3 m from the target, was another candidate when the target was taken; when
    the target is gone the grown gate holds the decoy, but the decoy explains it better than
    the prediction: no detection. The target, back, is taken again."""
    beside = ((9.5, 5.5, 4.5), (10.5, 6.5, 5.5))
    both = raycast((0.0, 0.0, 5.0), [FAR_WALL, beside], target=((10.0, 3.0, 5.0), 0.5))
    decoy_only = raycast((0.0, 0.0, 5.0), [FAR_WALL, beside])
    det = ClusterDetector((10.0, 3.0, 5.0), 3.0, confirmation=TrackConfirmation(confirm_scans=1))
    perception = Perception()
    first = det(both, None, 0.0)
    assert len(first.candidates) == 2 and np.array_equal(first.mask, both.target_mask)
    estimate = perception(both.relabelled(first.mask), _state(0.0)).target
    hidden = det(decoy_only, estimate, 0.5)
    assert len(hidden.candidates) == 1 and hidden.association.d2[0] <= det.confirmation.gate
    assert hidden.association.index == -1 and not hidden.mask.any()
    estimate = perception(decoy_only.relabelled(hidden.mask), _state(0.5)).target
    back = det(both, estimate, 1.0)
    np.testing.assert_array_equal(back.mask, both.target_mask)


RING_ORIGIN = (0.0, 0.0, 1.0)
RING_FAR = ((7.5, -8.0, -1.0), (7.8, 8.0, 3.0))
"""The ring laser's place and the wall 7.5 m in front of it, behind every ring scene."""


def _ring_flight(raycast, ring_laser, det, target, scene_at, scans):
    """Run ``det`` and perception in the ring from ``RING_ORIGIN``: the target at ``target``
    in the first scan, then ``scene_at(k)`` -> (boxes, target or None) in scans 1 ..
    ``scans - 1``, ``RING_FAR`` behind; yield each (k, detection, scan) of those."""
    perception = Perception()

    def state(t):
        return TrackerState(np.array(RING_ORIGIN), np.zeros(3), 0.0, t)

    scan = raycast(RING_ORIGIN, [RING_FAR], target=(target, 0.5), **ring_laser)
    found = det(scan, None, 0.0)
    estimate = perception(scan.relabelled(found.mask), state(0.0)).target
    for k in range(1, scans):
        boxes, shown = scene_at(k)
        scan = raycast(RING_ORIGIN, [RING_FAR, *boxes], target=shown, time=0.1 * k, **ring_laser)
        found = det(scan, estimate, 0.1 * k)
        yield k, found, scan
        estimate = perception(scan.relabelled(found.mask), state(0.1 * k)).target


def test_a_wall_end_once_seen_running_on_into_its_wall_is_never_the_hidden_target(
    raycast, ring_laser
):
    """In the ring of section 3.8's laser (one row, 180 deg, 0.5 deg, 8 m), the target stands
    at (3, -1) and is gone after the first scan. A wall seen end-on 1.7 m from it is a
    target-sized candidate: its end face and the first 1.9 m of its side, the rest of the
    side beyond a grazing step. Seen so for 2 s, and then without the rest of its side (as
    when that has turned out of view), it is never taken for the hidden target: its track
    was seen running on into a surface (``grazing_ends``). The same piece never seen so is
    taken within half a second."""
    target = (3.0, -1.0, 1.0)
    wall = ((1.0, 0.15, -1.0), (20.0, 0.45, 3.0))
    piece = ((1.0, 0.15, -1.0), (2.9, 0.45, 3.0))  # the part of the wall seen as one object

    def first_detection(boxes_at):
        det = ClusterDetector(target, 2.0, confirmation=TrackConfirmation(confirm_scans=1))
        flight = _ring_flight(raycast, ring_laser, det, target, lambda k: ([boxes_at(k)], None), 60)
        return next((0.1 * k for k, found, _ in flight if found.mask.any()), None)

    assert first_detection(lambda k: wall if k < 20 else piece) is None
    assert first_detection(lambda k: piece) == pytest.approx(0.4)


@pytest.mark.parametrize(("min_slice_width", "taken"), [(0.3, False), (0.0, True)])
def test_a_wall_end_face_seen_from_a_doorway_is_never_the_hidden_target(
    raycast, ring_laser, min_slice_width, taken
):
    """The ring of section 3.8's laser stands on the line of a 0.2 m wall running away from
    it, as in a doorway; the target stands at (3, -1.8) and is gone after the first scan, and
    the wall comes into view then. Its end face, 2.5 m away and 1.9 m from where the target
    was, is its only part seen: a target-sized candidate at rest, seen whole, 0.2 m wide. It
    is never taken for the hidden target, since no slice of the target seen whole is that
    thin (``too_slim``); with the test off (``min_slice_width = 0``) it is taken within half
    a second."""
    target = (3.0, -1.8, 1.0)
    jamb = ((2.5, -0.1, -1.0), (7.5, 0.1, 3.0))
    config = DetectorConfig(min_slice_width=min_slice_width)
    det = ClusterDetector(
        target, 2.0, config=config, confirmation=TrackConfirmation(confirm_scans=1)
    )
    first = None
    for k, found, scan in _ring_flight(
        raycast, ring_laser, det, target, lambda k: ([jamb], None), 40
    ):
        if found.mask.any() and first is None:
            first = 0.1 * k
            assert (found.mask == (scan.geom_ids == 1)).all()  # the face's rays, all of them
    assert (first is not None) == taken and (first is None or first <= 0.5)


def test_perception_takes_the_detectors_labels_not_the_oracles(raycast):
    """Cued on the decoy, the detector labels the decoy; the oracle labels the target. The
    scan handed to perception carries the detector's mask and no geom labels, and the
    estimate lands on the decoy: perception read the detector's labels."""
    scan = raycast((0.0, 0.0, 5.0), [FAR_WALL, DECOY], target=((10.0, 3.0, 5.0), 0.5))
    det = ClusterDetector((10.0, -6.0, 5.0), 1.0, confirmation=TrackConfirmation(confirm_scans=1))
    found = det(scan, None, 0.0)
    seen = scan.relabelled(found.mask)
    assert found.mask.any() and not (found.mask & scan.target_mask).any()
    np.testing.assert_array_equal(seen.target_mask, found.mask)
    assert (seen.geom_ids == -1).all() and seen.validated == scan.validated
    estimate = Perception()(seen, _state()).target
    assert np.linalg.norm(estimate.position - [10.0, -6.0, 5.0]) < 1.0
    # Its rays are transparent to the discontinuity search in the oracle's place.
    oracle_est = Perception()(scan, _state()).target
    assert np.linalg.norm(oracle_est.position - [10.0, 3.0, 5.0]) < 1.0


def test_relabelled_refuses_a_mask_of_another_shape(raycast):
    scan = raycast((0.0, 0.0, 5.0), [FAR_WALL])
    with pytest.raises(ValueError, match="target_mask"):
        scan.relabelled(np.zeros((3, 3), dtype=bool))
    with pytest.raises(ValueError, match="target_mask"):
        scan.relabelled(np.zeros(scan.shape, dtype=np.int32))


def _record(
    k: int, seen: bool, detected: bool, right: bool, tracked: bool, mover: bool = False
) -> StepRecord:
    z = (0.0, 0.0, 0.0)
    return StepRecord(
        k, 0.1 * k, z, z, z, z, z, True, detected, tracked, False, True, math.nan, False, "",
        math.nan, math.nan, 0, 0.0, 0.0, 0.0, oracle_detected=seen, detection_on_target=right,
        detection_on_mover=mover,
    )  # fmt: skip


def test_detection_metrics_count_recall_precision_false_tracks_and_time_on_a_wrong_object():
    # (oracle sees it, detected, detection on the target, estimate tracked)
    steps = [
        (True, False, False, False),  # a miss
        (True, True, True, True),
        (True, True, False, True),  # a false track ...
        (False, False, False, True),  # ... held while the target is hidden
        (True, True, True, True),
        (False, False, False, False),
    ]
    records = [_record(k, *s) for k, s in enumerate(steps)]
    m = detection_metrics(records, 0.1)
    assert m["detection_recall"] == pytest.approx(2 / 4)
    assert m["detection_precision"] == pytest.approx(2 / 3)
    assert m["false_track_steps"] == 1
    assert m["wrong_object_s"] == pytest.approx(0.2)
    assert {k: m[k] for k in m} == {k: episode_metrics(records, dt=0.1)[k] for k in m}
    empty = detection_metrics([], 0.1)
    assert math.isnan(empty["detection_recall"]) and math.isnan(empty["detection_precision"])


def test_a_lock_is_the_longest_unbroken_stretch_on_a_wrong_object_and_on_a_mover():
    """``wrong_object_s`` sums every step on a wrong object; a lock is one stretch without a
    break: a detection back on the target or a step not tracked ends it. On a mover: the
    stretches whose latest detection lay on a moving obstacle."""
    # (oracle sees it, detected, on the target, tracked, on a mover)
    steps = [
        (True, True, False, True, False),  # one scan on a wall's piece
        (True, True, True, True, False),
        (True, True, False, True, True),  # a mover taken for the target ...
        (False, False, False, True, False),  # ... held while nothing is detected
        (False, True, False, True, True),
        (False, True, False, True, False),  # on from the mover to a wall: still wrong
        (False, False, False, False, False),  # not tracked: the stretch ends
        (False, True, False, True, True),
        (True, True, True, True, False),
    ]
    m = detection_metrics([_record(k, *s) for k, s in enumerate(steps)], 0.1)
    assert m["wrong_object_s"] == pytest.approx(0.6)
    assert m["longest_lock_s"] == pytest.approx(0.4)
    assert m["longest_mover_lock_s"] == pytest.approx(0.3)
    clean = detection_metrics([_record(k, True, True, True, True) for k in range(3)], 0.1)
    assert (clean["longest_lock_s"], clean["longest_mover_lock_s"]) == (0.0, 0.0)


def _world(detector: str):
    w = load_world("two_buildings")
    return dataclasses.replace(w, sensor=dataclasses.replace(w.sensor, detector=detector))


def test_a_cluster_episode_finds_the_target_from_the_ranges_alone():
    """40 steps on a bundled world: perception is handed, every step, the detector's mask
    and no geom labels; the target is found in nearly every step the oracle sees it, and
    never anything else."""
    stepper = EpisodeStepper(_world("cluster"), "servo", steps=40, seed=0)
    assert stepper.detector is not None
    inner, masks = stepper.detector, []

    def spy(scan, estimate, time):
        found = inner(scan, estimate, time)
        masks.append(found.mask)
        return found

    stepper.detector = spy  # type: ignore[assignment]
    while not stepper.done:
        scene = stepper.perceive()
        seen = stepper.perceived_scan
        assert seen is not None and seen is not stepper.scan
        np.testing.assert_array_equal(seen.target_mask, masks[-1])
        assert (seen.geom_ids == -1).all()
        stepper.advance(*stepper.plan(scene))
    m = stepper.result().metrics
    assert len(masks) == 40
    assert m["detection_recall"] >= 0.9
    assert m["detection_precision"] == 1.0
    assert m["false_track_steps"] == 0 and m["wrong_object_s"] == 0.0


def test_the_detector_is_the_default_and_the_oracle_scores_perfectly():
    assert load_world("two_buildings").sensor.detector == "cluster"
    assert EpisodeStepper("two_buildings", "servo", steps=10, seed=0).detector is not None
    stepper = EpisodeStepper(_world("oracle"), "servo", steps=10, seed=0)
    assert stepper.detector is None and stepper.world.sensor.detector == "oracle"
    while not stepper.done:
        scene = stepper.perceive()
        assert stepper.perceived_scan is stepper.scan
        stepper.advance(*stepper.plan(scene))
    m = stepper.result().metrics
    assert (m["detection_recall"], m["detection_precision"], m["false_track_steps"]) == (1, 1, 0)


def test_the_detector_key_round_trips_through_the_world_file():
    w = _world("oracle")
    text = world_to_toml(w)
    assert 'detector = "oracle"' in text
    assert parse_world(__import__("tomllib").loads(text), w.source).sensor.detector == "oracle"
    assert "detector" not in world_to_toml(_world("cluster"))  # the default


def _fly(raycast, scenes, det):
    """Run ``det`` and perception over ``scenes`` [(time, boxes, target or None)]; the
    masks handed out and the scans."""
    perception, estimate, out = Perception(), None, []
    for t, boxes, target in scenes:
        scan = raycast((0.0, 0.0, 5.0), [FAR_WALL, *boxes], target=target, time=t)
        found = det(scan, estimate, t)
        estimate = perception(scan.relabelled(found.mask), _state(t)).target
        out.append((t, found, scan))
    return out


def _box(centre, size):
    c, h = np.asarray(centre, dtype=np.float64), 0.5 * np.asarray(size, dtype=np.float64)
    return (tuple(c - h), tuple(c + h))


def _on_target(found, scan) -> bool:
    """Whether ``found`` handed out rays, at least half of them the target's."""
    n = np.count_nonzero(found.mask)
    return bool(n) and 2 * np.count_nonzero(found.mask & scan.target_mask) >= n


def _flight(k: int) -> np.ndarray:
    """The target's centre at scan k: 2 m/s along +y, 10 m in front of the laser."""
    return np.array([10.0, -3.0 + 0.2 * k, 5.0])


@pytest.mark.parametrize(
    ("size", "velocity", "first", "offset"),
    [
        # target-sized, at rest on the target's path, in view beside it from the start
        ((0.6, 1.8, 0.6), (0.0, 0.0, 0.0), 0, 0.0),
        # never seen before, moving as the target would 2 m above its path, twice its area
        ((0.6, 1.8, 1.0), (0.0, 2.0, 0.0), 14, 2.0),
    ],
)
def test_a_look_alike_in_the_hidden_targets_gate_is_not_taken(
    raycast, size, velocity, first, offset
):
    """The target flies 1 s in view, then hides; a look-alike lies on its predicted path
    when the gate has grown over it. It is not taken for the target -- seen beside the
    target before (another object), or never seen but twice its apparent area (signature)
    -- and the target, back on its path, is."""
    det = ClusterDetector(_flight(0), 3.0, confirmation=TrackConfirmation(confirm_scans=3))
    appear = 14  # where the target would be at scan 14; it hides from scan 11
    decoy0 = _flight(appear) + [0.0, 0.0, offset]
    scenes = []
    for k in range(30):
        decoy = decoy0 + (k - appear) * 0.1 * np.asarray(velocity)
        boxes = [_box(decoy, size)] if k >= first else []
        target = (tuple(_flight(k)), 0.5) if k <= 10 or k >= 26 else None
        scenes.append((0.1 * k, boxes, target))
    runs = _fly(raycast, scenes, det)
    for k, (_, found, scan) in enumerate(runs):
        taken = found.mask.any()
        if k <= 10:
            assert not taken or np.array_equal(found.mask, scan.target_mask)
        elif k < 26:
            assert not taken, f"scan {k}: the look-alike was taken"
    assert any(np.array_equal(f.mask, s.target_mask) and f.mask.any() for _, f, s in runs[26:])


def test_a_passer_by_merging_with_the_target_is_not_followed(raycast):
    """A target-sized box, seen beside the target, comes across it (one candidate with it
    for a few scans) and flies on: while they are one, nothing is handed out as the
    target's; after, the target is -- never the box."""
    det = ClusterDetector(_flight(0), 3.0, confirmation=TrackConfirmation(confirm_scans=3))
    scenes = []
    for k in range(36):
        # from y = +4 towards -y at 2 m/s, 1 m nearer the laser: over the target at k ~ 17
        box = _box((9.0, 4.0 - 0.2 * k, 5.0), (0.6, 1.8, 0.6))
        scenes.append((0.1 * k, [box], (tuple(_flight(k)), 0.5)))
    runs = _fly(raycast, scenes, det)
    for k, (_, found, scan) in enumerate(runs):
        if found.mask.any():
            on = np.count_nonzero(found.mask & scan.target_mask)
            assert 2 * on >= found.mask.sum(), f"scan {k}: the box was taken"
    assert all(np.array_equal(f.mask, s.target_mask) for _, f, s in runs[-5:])


def test_the_targets_own_fragments_are_not_taken_for_other_objects(raycast):
    """The target, seen whole for three scans, is seen next as its two ends (the tail and
    the rotor's tip, background between them): two candidates 1.8 m apart, within one
    target-sized box. The end not taken is the target's fragment, not another object seen
    beside it -- while a box 3.5 m away, seen in the same scan, is."""
    det = ClusterDetector(_flight(0), 3.0, confirmation=TrackConfirmation(confirm_scans=3))
    whole = [(0.1 * k, [_box(_flight(k), (0.6, 1.8, 0.6))], None) for k in range(3)]
    c = _flight(3)
    ends = [_box(c + [0.0, -0.9, 0.0], (0.3, 0.3, 0.3)), _box(c + [0.0, 0.9, 0.0], (0.3, 0.3, 0.3))]
    far = _box(c + [0.0, 3.5, 0.0], (0.6, 0.6, 0.6))
    runs = _fly(raycast, [*whole, (0.3, [*ends, far], None)], det)
    found = runs[-1][1]
    assert len(found.candidates) == 3 and found.association.index >= 0
    tracks = {int(t) for t in found.tracks.track}
    end_tracks = {
        int(found.tracks.track[k]) for k in range(3) if found.candidates.centroid[k, 1] < c[1] + 2.0
    }
    far_track = (tracks - end_tracks).pop()
    assert far_track in det.others
    assert not (end_tracks & det.others)


def _against_a_wall(target_x: float, laser=(4.0, -4.0)):
    """A scan of the helicopter model at (``target_x``, 0, 5) before a building's wall at
    x = 8, from a laser at ``laser`` (x, y) and 5 m up (the wall seen obliquely)."""
    import tomllib

    from aerial_vantage.sim.simulation import Simulation

    raw = tomllib.loads(
        f"""
name = "against_a_wall"
[[buildings]]
center = [10.0, 0.0]
size = [4.0, 20.0, 20.0]
[tracker]
start = [{laser[0]}, {laser[1]}, 5.0]
max_speed = 3.0
[target]
start = [{target_x}, 0.0, 5.0]
max_speed = 2.0
motion = "waypoints"
waypoints = [[{target_x}, 0.0, 5.0]]
"""
    )
    return Simulation(parse_world(raw, "against_a_wall"), seed=0).sweep()


def _best_cover(d, target) -> float:
    """The largest share of the target's rays one candidate of ``d`` holds."""
    return max([np.count_nonzero(d.mask(i) & target) for i in range(len(d))] + [0]) / target.sum()


def test_a_target_hugging_a_wall_seen_obliquely_stands_out_of_the_walls_plane():
    """The helicopter 0.25 m (centre to wall) before a wall seen at 45 deg: the returns of
    its rim graze the wall, and the range links tie it to the wall at both passes. In front
    of the wall's plane it stands apart: one candidate with (nearly) all its rays and no
    ray of the wall's. Centred on the wall alone, the search finds nothing."""
    from aerial_vantage.perception.against_surface import detect_against_surface
    from aerial_vantage.perception.candidates import detect_clusters

    scan = _against_a_wall(7.75)
    target = scan.target_mask
    assert _best_cover(detect_clusters(scan), target) < 0.5
    found = detect_against_surface(scan, np.array([7.75, 0.0, 5.0]), 2.5)
    assert len(found) == 1 and np.count_nonzero(found.mask(0) & target) >= 0.9 * target.sum()
    assert not (found.mask() & ~target).any()
    wall_only = detect_against_surface(scan, np.array([7.75, 5.0, 5.0]), 2.5)
    assert len(wall_only) == 0


def test_the_detector_follows_a_target_onto_a_wall_by_the_surface_search():
    """The target, found in the open 1.5 m before the wall, moves against it: at the wall
    only a fragment of it stands apart from the wall (the candidate in the gate touches a
    surface), and the detector searches in front of the wall's plane in its gate and hands
    out (nearly) all the target's rays, none of the wall's; with the search off
    (``surface_max_radius = 0``) the fragment alone."""
    from aerial_vantage.perception.connected import DetectorConfig

    scans = [(0.0, _against_a_wall(6.5)), (0.2, _against_a_wall(7.0)), (0.4, _against_a_wall(7.75))]
    cover = {}
    for name, config in (("on", DetectorConfig()), ("off", DetectorConfig(surface_max_radius=0.0))):
        det = ClusterDetector(
            (6.5, 0.0, 5.0), 3.0, config=config, confirmation=TrackConfirmation(confirm_scans=1)
        )
        perception, estimate = Perception(), None
        for t, scan in scans:
            found = det(scan, estimate, t)
            laser = TrackerState(np.array([4.0, -4.0, 5.0]), np.zeros(3), 0.0, t)
            estimate = perception(scan.relabelled(found.mask), laser).target
            assert not (found.mask & ~scan.target_mask).any()
        target = scans[-1][1].target_mask
        cover[name] = np.count_nonzero(found.mask & target) / target.sum()
    assert cover["on"] >= 0.9 and 0.0 < cover["off"] < 0.5


def test_a_stale_size_signature_does_not_bar_the_target_seen_anew_for_ever(raycast):
    """The target, seen small for 1 s (its signature learnt from that view), hides and comes
    back on its path seen whole, six times the area. While the signature is fresh the larger
    object is not taken for the hidden target; once it is older than ``signature_memory``
    it no longer bars it, and the target is taken back."""
    det = ClusterDetector(_flight(0), 3.0, confirmation=TrackConfirmation(confirm_scans=3))
    memory = det.tracks.config.signature_memory
    scenes = []
    for k in range(45):
        if k <= 10:
            boxes = [_box(_flight(k), (0.3, 0.6, 0.3))]
        elif k >= 14:
            boxes = [_box(_flight(k), (0.6, 1.8, 0.6))]
        else:
            boxes = []
        scenes.append((0.1 * k, boxes, None))
    runs = _fly(raycast, scenes, det)
    taken = [k for k, (_, found, _) in enumerate(runs) if k > 10 and found.mask.any()]
    assert taken, "the target seen anew was never taken back"
    assert 0.1 * taken[0] > 1.0 + memory - 0.05  # not before the signature went stale
    assert 0.1 * taken[0] <= 1.0 + memory + 0.5


@pytest.mark.parametrize(
    ("review_time", "side", "gives_way"),
    [
        (1.0, 0.8, True),
        (0.0, 0.8, False),  # the choice final
        (1.0, 0.4, False),  # the target over twice the look-alike's area: never handed to it
    ],
)
def test_a_look_alike_taken_for_the_hidden_target_gives_way_when_the_target_comes_out(
    raycast, review_time, side, gives_way
):
    """The target flies in view for 1 s, then hides for 0.5 s; while it is hidden a
    look-alike (a box of ``side``) never seen before comes out 2 m behind it on its path, at
    its speed, and is taken for it once it has had ``reacquire_scans`` candidates. Then the
    target comes out where its course leads. Its young track could not be tested when the
    choice was made; within ``review_time`` it fits the hidden target's prediction better,
    and the target's identity passes to it (the look-alike is then another object) -- but
    with the choice final (``review_time = 0``), or to an object larger than the chosen one
    (by more than ``area_ratio``), it does not."""
    det = ClusterDetector(
        _flight(0), 3.0, confirmation=TrackConfirmation(confirm_scans=3), review_time=review_time
    )
    behind = np.array([0.0, -2.0, 0.0])
    scenes = []
    for k in range(30):
        boxes = [_box(_flight(k) + behind, (side, side, side))] if k >= 12 else []
        target = (tuple(_flight(k)), 0.5) if k <= 10 or k >= 16 else None
        scenes.append((0.1 * k, boxes, target))
    runs = _fly(raycast, scenes, det)

    hidden = [k for k, (_, f, s) in enumerate(runs) if 11 <= k < 16 and f.mask.any()]
    assert hidden, "the look-alike was never taken for the hidden target: nothing to review"
    back = [_on_target(f, s) for _, f, s in runs[20:]]
    if gives_way:
        assert all(back), back
        assert any(t in det.others for t in {int(i) for i in runs[-1][1].tracks.track})
    else:
        assert not any(back), back


@pytest.mark.parametrize(("review", "gives_way"), [({}, True), ({"review_time": 1.0}, False)])
def test_the_target_out_again_seconds_later_takes_its_identity_back(raycast, review, gives_way):
    """The target flies in view for 1 s at 2 m/s and hides; 0.5 s later a look-alike comes
    out 0.6 m from where it hid, drifting across its course at 0.5 m/s, and is taken for it
    at 1.7 s (its young track's velocity cannot tell it from the target's yet). The target
    comes out on its course 2.5 s after it hid, 1.8 s after the choice: within the default
    ``review_time`` of 3 s it fits the hidden target's prediction better and takes its
    identity back; with a review of 1 s, over by then, it does not (``movers_cluster-013``:
    a mover came out where the target hid behind a building)."""
    det = ClusterDetector(
        _flight(0), 3.0, confirmation=TrackConfirmation(confirm_scans=3), **review
    )
    out_at = _flight(10) + [0.0, 0.6, 0.0]
    scenes = []
    for k in range(45):
        boxes = [_box(out_at + [0.05 * (k - 15), 0.0, 0.0], (0.8, 0.8, 0.8))] if k >= 15 else []
        target = (tuple(_flight(k)), 0.5) if k <= 10 or k >= 35 else None
        scenes.append((0.1 * k, boxes, target))
    runs = _fly(raycast, scenes, det)
    taken = [k for k, (_, f, s) in enumerate(runs) if 11 <= k < 35 and f.mask.any()]
    assert taken and not any(_on_target(f, s) for _, f, s in runs[11:35]), "nothing to review"
    back = [_on_target(f, s) for _, f, s in runs[40:]]
    assert all(back) if gives_way else not any(back), back


@pytest.mark.parametrize(("size_sigma", "gives_way"), [(0.69, True), (math.inf, False)])
def test_the_review_weighs_size_once_the_signature_is_stale(raycast, size_sigma, gives_way):
    """The target (a sphere of 0.5 m) flies in view for 1 s and hides for 2.5 s, longer than
    ``signature_memory``: its signature no longer bars a larger object. A box of 1.2 m, never
    seen before and nearly twice its apparent area, comes out on its predicted course and is
    taken for it; then the target comes out 2 m off that course. By motion alone the box fits
    the hidden target's prediction better, and keeps the identity (``size_sigma = inf``);
    weighing size as well, the review hands the identity back to the target."""
    det = ClusterDetector(
        _flight(0), 3.0, confirmation=TrackConfirmation(confirm_scans=3), size_sigma=size_sigma
    )
    scenes = []
    for k in range(50):
        boxes = [_box(_flight(k), (1.2, 1.2, 1.2))] if k >= 33 else []
        target = (tuple(_flight(k) + [0.0, 0.0, 2.0]), 0.5) if k >= 37 else None
        if k <= 10:
            target = (tuple(_flight(k)), 0.5)
        scenes.append((0.1 * k, boxes, target))
    runs = _fly(raycast, scenes, det)

    taken = [k for k, (_, f, s) in enumerate(runs) if 33 <= k < 37 and f.mask.any()]
    assert taken, "the box was never taken for the hidden target: nothing to review"
    assert all(not _on_target(f, s) for _, f, s in runs[taken[0] : 37])
    back = [_on_target(f, s) for _, f, s in runs[45:]]
    assert all(back) if gives_way else not any(back), back


def test_the_review_does_not_weigh_size_in_a_scan_of_one_row(raycast):
    """The same flight seen by a laser of one row: a wall-like box 2.4 m wide comes out on
    the hidden target's course and is taken for it, and the target comes out 3 m behind it.
    In one row an area is pi r times the width and grows with the range, so it tells no
    size: the review weighs motion alone, and the box keeps the identity (weighing its
    area, 2.4 times the target's, would hand the identity back to the target)."""
    ring = functools.partial(raycast, elevation_min_deg=0.0, elevation_max_deg=0.0, ground=False)
    det = ClusterDetector(
        _flight(0), 3.0, confirmation=TrackConfirmation(confirm_scans=3), size_sigma=0.69
    )
    scenes = []
    for k in range(50):
        boxes = [_box(_flight(k), (0.3, 2.4, 0.3))] if k >= 33 else []
        target = (tuple(_flight(k) + [0.0, -3.0, 0.0]), 0.5) if k >= 37 else None
        if k <= 10:
            target = (tuple(_flight(k)), 0.5)
        scenes.append((0.1 * k, boxes, target))
    runs = _fly(ring, scenes, det)
    assert runs[0][2].shape[0] == 1
    assert all(f.mask.any() and not (f.mask & s.target_mask).any() for _, f, s in runs[45:])
    assert len(runs[-1][1].candidates) == 2  # the target in view, beside the box


def test_the_choice_waits_while_the_best_fit_for_the_hidden_target_is_seen_in_part(raycast):
    """The target flies in view for 1 s, hides, and comes out on its course 0.6 m farther
    from the laser, at the edge of its 11 m range: seen in part (clipped: it may run on past
    the range), so not taken. A box of its size then appears at rest 2 m nearer and 1.5 m
    lower than its course, seen whole. The target fits the hidden target's
    prediction best, and the choice waits for it: the box, a worse fit, is not taken while
    the target is seen in part, and the target is taken once it comes back within range
    whole. (Choosing the best fit among the candidates seen whole alone would hand the
    identity to the box.)"""
    laser = functools.partial(raycast, max_range=11.0)
    det = ClusterDetector(_flight(0), 3.0, confirmation=TrackConfirmation(confirm_scans=3))
    box = _box(_flight(22) - [2.0, 0.0, 1.5], (0.6, 0.6, 0.6))
    perception, estimate, fits = Perception(), None, {}
    for k in range(32):
        target = (tuple(_flight(k)), 0.5) if k <= 10 or k >= 24 else None
        if 16 <= k < 24:
            target = (tuple(_flight(k) + [0.6, 0.0, 0.0]), 0.5)
        scan = laser((0.0, 0.0, 5.0), [FAR_WALL, *([box] if k >= 18 else [])], target=target)
        found = det(scan, estimate, 0.1 * k)
        estimate = perception(scan.relabelled(found.mask), _state(0.1 * k)).target
        if k == 21:  # both tracks have had reacquire_scans candidates: both may be taken
            hidden = det.target_track
            assert hidden is not None and int(det.tracks.misses[det.tracks.index(hidden)]) > 2
            c, track = found.candidates, found.tracks.track
            seen_whole = ~clipped(scan, c, det.config)
            for i in range(len(c)):
                on = bool((c.mask(i) & scan.target_mask).any())
                fits[on] = (det.tracks.motion_d2(int(track[i]), hidden), bool(seen_whole[i]))
        if 11 <= k < 24:
            assert not found.mask.any(), f"scan {k}: taken while the best fit is seen in part"
        elif k >= 26:
            assert _on_target(found, scan), f"scan {k}: the target was not taken back"
    # the scene does what it says: the target, seen in part, fitted the hidden target's
    # prediction better than the box, seen whole, and both within the motion gate
    (box_d2, box_whole), (target_d2, target_whole) = fits[False], fits[True]
    assert box_whole and not target_whole
    assert target_d2 < box_d2 <= det.identity.motion_gate, fits


@pytest.mark.parametrize(("wait_time", "taken"), [(1.0, True), (math.inf, False)])
def test_a_piece_seen_in_part_for_longer_than_wait_time_holds_the_choice_no_more(
    raycast, ring_laser, wait_time, taken
):
    """In the ring of a 180 deg laser, the target stands at (3, 1) and is gone after the
    first scan; a wall's piece then stands at the edge of the view, 3.3 m from where the
    target was, seen in part (clipped) for as long as the view stays. The target comes back
    at rest 4 m from where it was, seen whole, at 1.5 s. The piece fits the hidden target's
    prediction better (both at rest, the piece nearer), so while it holds the choice the
    target is not taken; it holds it only for ``wait_time`` after its track began: the
    target is taken 0.2 s after it came back (its track's ``reacquire_scans``), and with
    an unbounded wait never."""
    target = (3.0, 1.0, 1.0)
    piece = ((-0.5, 2.9, -1.0), (0.5, 3.1, 3.0))  # across the view's edge, the +y axis
    det = ClusterDetector(
        target, 2.0, confirmation=TrackConfirmation(confirm_scans=1), wait_time=wait_time
    )

    def scene_at(k):  # the piece from scan 1, the target back at scan 15
        return [piece], ((3.0, -3.0, 1.0), 0.5) if k >= 15 else None

    handed_out = []
    for k, found, scan in _ring_flight(raycast, ring_laser, det, target, scene_at, 30):
        handed_out.append(_on_target(found, scan))
        assert not (found.mask & (scan.geom_ids == 1)).any()  # the piece is never taken
        if k == 20 and not taken:  # the scene does what it says: the piece fits better
            c, track, hidden = found.candidates, found.tracks.track, det.target_track
            part = clipped(scan, c, det.config)
            d2 = {bool(part[i]): det.tracks.motion_d2(int(track[i]), hidden) for i in range(2)}
            assert d2[True] < d2[False] <= det.identity.motion_gate, d2
    assert handed_out == ([False] * 16 + [True] * 13 if taken else [False] * 29)


@pytest.mark.parametrize(("ahead", "taken"), [(8.0, True), (12.0, False)])
def test_the_hidden_target_is_found_again_only_where_it_can_have_flown(raycast, ahead, taken):
    """The target flies in view for 1 s at 2 m/s and hides. 2.5 s later a box of its size,
    never seen before, comes into view ``ahead`` m along its course from where it was last
    seen, flying on as it did: in the 6-dof gate of the hidden target's prediction either
    way (its covariance has grown past the distance). The target cannot have flown farther
    than V dt (V = 3 m/s, the speed bound; V' <= V), plus a target's extent for the
    centroids of what was seen of it: 10.5 m. The box 8 m on is taken for the target, the
    box 12 m on is not."""
    det = ClusterDetector(_flight(0), 3.0, confirmation=TrackConfirmation(confirm_scans=3))
    appear = 35  # t = 3.5 s, 2.5 s after the last detection at scan 10
    last = _flight(10)
    scenes = []
    for k in range(42):
        boxes = []
        if k >= appear:
            centre = last + [0.0, ahead + 0.2 * (k - appear), 0.0]
            boxes = [_box(centre, (0.6, 1.8, 0.6))]
        target = (tuple(_flight(k)), 0.5) if k <= 10 else None
        scenes.append((0.1 * k, boxes, target))
    runs = _fly(raycast, scenes, det)
    assert all(np.array_equal(f.mask, s.target_mask) for _, f, s in runs[:11])
    assert not any(f.mask.any() for _, f, _ in runs[11:appear])
    # the premise: the box's track moves as the hidden target is predicted to
    hidden = det.target_track if not taken else None
    if hidden is not None:
        box = int(runs[-1][1].tracks.track[0])
        assert det.tracks.motion_d2(box, hidden) <= det.identity.motion_gate
    assert any(f.mask.any() for _, f, _ in runs[appear:]) == taken


@pytest.mark.parametrize("follow", [True, False])
def test_the_target_passing_behind_a_nearer_edge_is_followed_seen_in_part(
    raycast, ring_laser, follow
):
    """In the ring, the target flies at 1 m/s past the near end of a pillar 1.5 m from the
    laser and behind it. While the pillar hides a part of it, one of its two border rays is
    nearer: it is no candidate (``detect_clusters``), in some scans seen by none. With
    ``follow_in_part`` its track, followed until then, takes it seen in part in every scan
    it shows rays, under the identity it had; without (the default), it is lost in those
    scans."""
    pillar = ((1.5, 0.0, -1.0), (1.8, 1.2, 3.0))

    def at(k):
        return (3.0, -1.5 + 0.1 * k, 1.0)

    det = ClusterDetector(at(0), 2.0, follow_in_part=follow)
    flight = _ring_flight(raycast, ring_laser, det, at(0), lambda k: ([pillar], (at(k), 0.5)), 20)
    first, lost, in_part, ids = None, 0, 0, set()
    for _, found, scan in flight:
        if not scan.target_mask.any():
            continue
        candidates = detect_clusters(scan, DetectorConfig())
        in_part += int((candidates.labels[scan.target_mask] < 0).all())
        if (found.mask & scan.target_mask).any():
            ids.add(det.target_track)
        else:
            lost += 1
        first = det.target_track if first is None else first
    assert in_part >= 3  # the target seen by no candidate in some scans
    if follow:
        assert lost == 0 and ids == {first}
    else:
        assert lost >= in_part - 1


@pytest.mark.parametrize("barred", [True, False])
def test_a_mover_coming_out_where_the_target_went_behind_an_edge_is_not_followed(
    raycast, ring_laser, barred
):
    """With ``follow_in_part``, the target flies behind the near end of a wall; as it is
    hidden, a box comes out from behind that end, the other way, at 0.6 m/s: for a second it
    is a group seen in part
    beside the wall, where the target went, in the target's gate. But it grows as it comes
    out, while the target's parts shrank as it went: past ``part_ratio`` times the least
    part the track took it is not taken, and the box's part is handed on as the target in
    one scan at most. Without the bar the track follows the box out."""
    wall = ((1.5, 0.0, -1.0), (1.8, 4.0, 3.0))

    def at(k):
        return (3.0, -1.0 + 0.15 * k, 1.0)

    def box(k):
        low = 0.05 - 0.06 * max(k - 7, 0)  # behind the wall until scan 8, then out
        return ((3.3, low, 0.7), (3.9, low + 0.6, 1.3))

    tracks = None if barred else ObjectTrackConfig(part_ratio=1e9)
    det = ClusterDetector(at(0), 2.0, tracks=tracks, follow_in_part=True)
    flight = _ring_flight(
        raycast, ring_laser, det, at(0), lambda k: ([wall, box(k)], (at(k), 0.5)), 19
    )
    taken, out = 0, 0
    for _, found, scan in flight:
        seen = scan.geom_ids == 2
        in_part = (detect_clusters(scan, DetectorConfig()).labels[seen] < 0).all()
        if seen.any() and in_part:  # the box seen in part: no candidate
            out += 1
            taken += int((found.mask & seen).any())
    assert out >= 8  # out in part for most of a second, a candidate after
    assert taken <= 1 if barred else taken >= out - 1


@pytest.mark.parametrize(("rows", "taken_by"), [(1, 2.0), (3, None)])
def test_in_a_scan_of_one_row_the_signature_does_not_bar_the_target_seen_wider(
    raycast, ring_laser, rows, taken_by
):
    """The target, a sphere 0.3 m across, flies at 2 m/s 3 m in front of the laser for 1 s
    (its size signature learnt), hides for 0.3 s, and comes back on its path seen three times
    as wide (a box 1 m across). In a ring of one row an apparent area is pi r times the
    width, growing with the range, and tells no size (as the review has it): the object is
    taken back once its track has had ``reacquire_scans`` candidates. In a scan of three
    rows the fresh signature bars it until it is older than ``signature_memory``."""
    laser = dict(ring_laser)
    if rows == 3:
        laser.update(elevation_min_deg=-1.0, elevation_max_deg=1.0, elevation_resolution_deg=1.0)

    def centre(k):
        return (3.0, -1.5 + 0.2 * k, 1.0)

    det = ClusterDetector(centre(0), 2.0, confirmation=TrackConfirmation(confirm_scans=1))
    perception, estimate, taken = Perception(), None, []
    for k in range(40):
        shown = (centre(k), 0.15) if k <= 10 else None
        boxes = [_box(centre(k), (0.4, 1.0, 0.4))] if k >= 14 else []
        scan = raycast(RING_ORIGIN, [RING_FAR, *boxes], target=shown, time=0.1 * k, **laser)
        assert scan.shape[0] == rows
        found = det(scan, estimate, 0.1 * k)
        if k >= 14 and found.mask.any():
            taken.append(0.1 * k)
        state = TrackerState(np.array(RING_ORIGIN), np.zeros(3), 0.0, 0.1 * k)
        estimate = perception(scan.relabelled(found.mask), state).target
    memory = det.tracks.config.signature_memory
    if taken_by is not None:
        assert taken and taken[0] <= taken_by, taken  # 1.4 s out, taken after three candidates
    else:
        assert taken and taken[0] > 1.0 + memory - 0.05  # not before the signature went stale


def test_detection_on_mover_is_half_of_the_detection_s_returns_on_a_mover_s_geoms(raycast):
    wall, mover = ((10.0, -8.0, 0.0), (11.0, 8.0, 10.0)), ((6.0, -0.5, 4.5), (6.6, 0.5, 5.5))
    scan = raycast((0.0, 0.0, 5.0), [wall, mover])  # geom ids: the wall 0, the mover 1
    on_mover, on_wall = scan.geom_ids == 1, scan.geom_ids == 0
    assert on_mover.any() and on_wall.any()
    assert detection_on_mover(scan, scan.relabelled(on_mover), True, {1})
    assert not detection_on_mover(scan, scan.relabelled(on_wall), True, {1})
    assert not detection_on_mover(scan, scan.relabelled(on_mover), False, {1})  # none handed on
    assert not detection_on_mover(scan, scan.relabelled(on_mover), True, set())  # no movers
    assert not detection_on_mover(scan, None, True, {1})  # the oracle detects the target only
    # half of the returns or more: the mover's rays and as many of the wall's still count
    some_wall = on_wall & (np.cumsum(on_wall.ravel()).reshape(on_wall.shape) <= on_mover.sum())
    assert detection_on_mover(scan, scan.relabelled(on_mover | some_wall), True, {1})


def test_an_episode_records_a_detection_on_a_mover_and_its_lock():
    """In the bundled crowd, a detector that hands perception a mover's rays (read from the
    geom labels) makes records whose detection lies on a mover, and a lock on it."""
    stepper = EpisodeStepper("crowd", "servo", steps=30, seed=0)
    assert stepper.detector is not None
    inner, movers = stepper.detector, np.fromiter(stepper.sim.mover_geoms, dtype=np.int64)
    assert movers.size

    def on_a_mover(scan, estimate, time):
        found = inner(scan, estimate, time)
        return dataclasses.replace(found, mask=np.isin(scan.geom_ids, movers))

    on_a_mover.config = inner.config  # type: ignore[attr-defined]
    stepper.detector = on_a_mover  # type: ignore[assignment]
    while not stepper.done:
        stepper.advance(*stepper.plan(stepper.perceive()))
    detected = [r for r in stepper.records if r.detected]
    assert detected and all(r.detection_on_mover and not r.detection_on_target for r in detected)
    m = stepper.result().metrics
    assert m["longest_mover_lock_s"] > 1.0
    assert m["longest_lock_s"] >= m["longest_mover_lock_s"]
