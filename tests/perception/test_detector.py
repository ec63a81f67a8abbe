"""The range-only target detector (perception/connected.py, candidates.py, detector.py) on
analytic scans, and the track confirmation that associates its candidates with a predicted
target position."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import chi2

from aerial_vantage.perception.candidates import Detections, clipped, detect_clusters
from aerial_vantage.perception.confirmation import TrackConfirmation
from aerial_vantage.perception.connected import DetectorConfig, connected_returns

FAR_WALL = ((20.0, -15.0, 0.0), (21.0, 15.0, 15.0))
DECOY = ((9.5, -6.5, 4.5), (10.5, -5.5, 5.5))
"""A target-sized box in the air, away from the target."""


def test_a_target_in_the_open_is_one_candidate_with_exactly_its_rays(raycast):
    scan = raycast((0.0, 0.0, 5.0), [FAR_WALL], target=((10.0, 3.0, 5.0), 0.5))
    d = detect_clusters(scan)
    assert len(d) == 1
    np.testing.assert_array_equal(d.mask(0), scan.target_mask)
    # The centroid of the visible (near) half lies within the radius of the centre.
    assert np.linalg.norm(d.centroid[0] - [10.0, 3.0, 5.0]) < 0.5
    assert np.all(d.extent[0] <= 1.0 + 1e-9) and d.n_rays[0] == scan.target_mask.sum()


def test_the_detector_reads_no_labels(raycast):
    scan = raycast((0.0, 0.0, 5.0), [FAR_WALL], target=((10.0, 3.0, 5.0), 0.5))
    blind = dataclasses.replace(
        scan,
        target_mask=np.zeros_like(scan.target_mask),
        geom_ids=np.full_like(scan.geom_ids, -1),
    )
    a, b = detect_clusters(scan), detect_clusters(blind)
    np.testing.assert_array_equal(a.labels, b.labels)
    np.testing.assert_array_equal(a.centroid, b.centroid)


def test_a_target_across_the_azimuth_seam_stays_one_candidate(raycast):
    # Straight ahead (azimuth 0): its rays fall in the first and the last columns.
    scan = raycast((0.0, 0.0, 5.0), [FAR_WALL], target=((10.0, 0.0, 5.0), 0.5))
    w = scan.shape[1]
    assert scan.target_mask[:, 0].any() and scan.target_mask[:, w - 1].any()
    d = detect_clusters(scan)
    assert len(d) == 1
    np.testing.assert_array_equal(d.mask(0), scan.target_mask)
    labels, _ = connected_returns(scan, DetectorConfig())
    assert np.unique(labels[scan.target_mask]).size == 1


def test_buildings_and_the_ground_are_not_candidates(raycast, city_boxes):
    scan = raycast((0.0, 0.0, 6.0), city_boxes)
    assert len(detect_clusters(scan)) == 0


def test_a_box_on_the_ground_is_left_out_and_the_same_box_in_the_air_kept(raycast):
    on_ground = ((10.0, -0.5, 0.0), (11.0, 0.5, 1.0))
    flying = ((10.0, -0.5, 4.0), (11.0, 0.5, 5.0))
    assert len(detect_clusters(raycast((0.0, 0.0, 5.0), [FAR_WALL, on_ground]))) == 0
    d = detect_clusters(raycast((0.0, 0.0, 5.0), [FAR_WALL, flying]))
    assert len(d) == 1 and d.centroid[0, 0] == pytest.approx(10.0)


def test_a_target_just_in_front_of_a_wall_separates_at_the_finer_link(raycast):
    """0.2 m in front of a wall, the target's rim rays link with the wall at link_rel; the
    second pass over the wall's component, at fine_link_rel, separates them."""
    wall = ((10.7, -15.0, 0.0), (11.7, 15.0, 15.0))
    scan = raycast((0.0, 0.0, 5.0), [wall], target=((10.0, 3.0, 5.0), 0.5))
    one_pass = DetectorConfig(fine_link_rel=0.06, fine_link_abs=0.3)
    assert len(detect_clusters(scan, one_pass)) == 0
    d = detect_clusters(scan)
    assert len(d) == 1 and np.array_equal(d.mask(0), scan.target_mask)


def test_a_box_standing_taller_than_the_target_is_left_out(raycast):
    tall = ((10.0, -0.4, 4.0), (10.8, 0.4, 6.0))  # 2 m tall, its diagonal target-sized
    scan = raycast((0.0, 0.0, 5.0), [FAR_WALL, tall], target=((10.0, 4.0, 5.0), 0.5))
    d = detect_clusters(scan)
    assert len(d) == 1 and np.array_equal(d.mask(0), scan.target_mask)
    assert len(detect_clusters(scan, DetectorConfig(max_height=2.5))) == 2


def _window_scene():
    """A near wall at x = 8 with a 1 m square window; the far wall seen through it."""
    near = [
        ((8.0, -10.0, 0.0), (8.3, -0.5, 12.0)),
        ((8.0, 0.5, 0.0), (8.3, 10.0, 12.0)),
        ((8.0, -0.5, 0.0), (8.3, 0.5, 4.5)),
        ((8.0, -0.5, 5.5), (8.3, 0.5, 12.0)),
    ]
    return [FAR_WALL, *near]


def test_background_seen_through_a_gap_lies_behind_its_border_and_is_left_out(raycast):
    scan = raycast(
        (0.0, 0.0, 5.0), _window_scene(), azimuth_resolution_deg=0.5, elevation_resolution_deg=0.5
    )
    assert len(detect_clusters(scan)) == 0
    # The border test is what leaves it out: without it (and the height bound: the patch,
    # 12 m behind the window, is 2.5 m tall), the patch is target-sized.
    loose = detect_clusters(scan, DetectorConfig(max_occluded_border=1.0, max_height=3.0))
    assert len(loose) == 1 and loose.centroid[0, 0] == pytest.approx(20.0)


def test_noise_and_dropouts_keep_the_target(raycast):
    rng = np.random.default_rng(5)
    scan = raycast(
        (0.0, 0.0, 5.0),
        [FAR_WALL],
        target=((12.0, -4.0, 6.0), 0.5),
        noise_sigma=0.02,
        dropout=0.05,
        rng=rng,
    )
    d = detect_clusters(scan)
    true = [k for k in range(len(d)) if (d.mask(k) & scan.target_mask).sum() >= d.n_rays[k] / 2]
    assert len(true) == 1 and len(d) == 1


def test_bad_config_is_refused():
    with pytest.raises(ValueError, match="min_extent"):
        DetectorConfig(min_extent=4.0, max_extent=3.0)
    with pytest.raises(ValueError, match="link_rel"):
        DetectorConfig(link_rel=-0.1)


def _detections(*centroids) -> Detections:
    c = np.asarray(centroids, dtype=np.float64).reshape(-1, 3)
    return Detections(
        centroid=c,
        extent=np.ones_like(c),
        n_rays=np.full(len(c), 10),
        labels=np.full((2, 2), -1, dtype=np.int32),
        n_components=len(c),
    )


def test_gate_is_the_chi_square_quantile_of_the_mahalanobis_distance():
    tc = TrackConfirmation(gate_probability=0.99)
    assert tc.gate == pytest.approx(chi2.ppf(0.99, 3))
    cov = np.diag([1.0, 4.0, 0.25])
    # Along y the prediction is loose (2 m), along z tight (0.5 m); measurement sigma 0.
    a = tc.update(_detections([0.0, 5.0, 0.0], [0.0, 0.0, 2.0]), np.zeros(3), cov, 0.0)
    np.testing.assert_allclose(a.d2, [25.0 / 4.0, 4.0 / 0.25])
    assert a.index == 0  # 6.25 < 11.34 < 16
    # a candidate at the gate's radius (isotropic spread 0.4, centroid noise 0.3) is on it
    edge = tc.update(_detections([tc.radius(0.4), 0.0, 0.0]), np.zeros(3), 0.16 * np.eye(3))
    assert edge.d2[0] == pytest.approx(tc.gate)


def test_nearest_consistent_candidate_is_taken_and_the_track_confirmed_after_n_scans():
    tc = TrackConfirmation(confirm_scans=3, drop_scans=2)
    predicted, cov = np.array([10.0, 0.0, 5.0]), np.eye(3)
    both = _detections([13.0, 0.0, 5.0], [10.4, 0.2, 5.0])
    states = [tc.update(both, predicted, cov) for _ in range(3)]
    assert [s.index for s in states] == [1, 1, 1]
    assert [s.confirmed for s in states] == [False, False, True]
    far = _detections([20.0, 0.0, 5.0])
    assert tc.update(far, predicted, cov).confirmed  # one miss: kept
    assert not tc.update(far, predicted, cov).confirmed  # two: dropped
    # An interrupted run starts over.
    tc.reset()
    tc.update(both, predicted, cov)
    tc.update(far, predicted, cov)
    tc.update(both, predicted, cov)
    assert not tc.update(both, predicted, cov).confirmed
    assert tc.update(both, predicted, cov).confirmed


def test_only_eligible_candidates_are_taken():
    tc = TrackConfirmation(confirm_scans=1)
    both = _detections([10.4, 0.2, 5.0], [11.0, 0.0, 5.0])
    a = tc.update(both, np.array([10.0, 0.0, 5.0]), np.eye(3), eligible=np.array([False, True]))
    assert a.index == 1 and a.d2[0] < a.d2[1]
    a = tc.update(both, np.array([10.0, 0.0, 5.0]), np.eye(3), eligible=np.zeros(2, bool))
    assert a.index == -1


def test_no_candidates_is_a_miss():
    tc = TrackConfirmation()
    a = tc.update(_detections(), np.zeros(3), np.eye(3))
    assert a.index == -1 and a.d2.shape == (0,) and not a.confirmed


def test_measurement_script_scores_real_scans():
    root = Path(__file__).parent.parent.parent
    proc = subprocess.run(
        [sys.executable, str(root / "scripts" / "measure_detector.py"), "two_buildings"]
        + ["--steps", "12", "--every", "3"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    line = proc.stdout.strip()
    assert line.startswith("two_buildings: 4 scans (4 with the target in view)")
    recall = float(line.split("recall ")[1].split(",")[0])
    assert recall == 1.0  # the target hovers in the open, in front of the building


def test_measurement_script_compares_the_detectors_in_episodes():
    root = Path(__file__).parent.parent.parent
    proc = subprocess.run(
        [sys.executable, str(root / "scripts" / "measure_detector.py"), "two_buildings"]
        + ["--episodes", "servo", "--steps", "12"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    header, rule, line = proc.stdout.strip().splitlines()
    assert header.startswith("| world | tracker | visible % oracle") and rule.startswith("|---")
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[:2] == ["two_buildings", "servo"] and float(cells[5]) > 0.5


def test_a_candidate_is_crowded_by_a_surface_just_behind_it_not_by_one_far_behind(raycast):
    """The search against a surface runs for a candidate with a return of something else
    within ``surface_touch`` of its box: a target 0.2 m before a wall is crowded by it; the
    same target 10 m before the far wall is not."""
    from aerial_vantage.perception.against_surface import crowded

    near_wall = ((10.7, -15.0, 0.0), (11.7, 15.0, 15.0))
    for boxes, near in (([near_wall], True), ([FAR_WALL], False)):
        scan = raycast((0.0, 0.0, 5.0), boxes, target=((10.0, 3.0, 5.0), 0.5))
        d = detect_clusters(scan)
        assert len(d) == 1
        assert crowded(scan, d, 0, DetectorConfig().surface_touch) == near


def test_joined_and_subset_renumber_the_candidates_and_their_rays(raycast):
    scan = raycast((0.0, 0.0, 5.0), [FAR_WALL, DECOY], target=((10.0, 3.0, 5.0), 0.5))
    d = detect_clusters(scan)
    assert len(d) == 2
    first, second = d.subset(np.array([True, False])), d.subset(np.array([False, True]))
    assert len(first) == 1 and np.array_equal(first.mask(0), d.mask(0))
    both = second.joined(first)
    np.testing.assert_array_equal(both.centroid, d.centroid[::-1])
    assert np.array_equal(both.mask(0), d.mask(1)) and np.array_equal(both.mask(1), d.mask(0))
    np.testing.assert_array_equal(both.area, d.area[::-1])


def test_fragments_merge_only_while_they_stay_target_sized():
    """Boxes within merge_gap are joined nearest first, and only while the joined box stays
    within max_extent and max_height: a rotor and a fuselage 0.3 m apart are one object; a
    target-sized object and a wall's 1.2 m sliver 0.2 m beside it stay two (joined, they
    would stand 1.4 m tall); three boxes in a row join the nearer pair only when all three
    together would be too long."""
    from aerial_vantage.perception.candidates import _merge_fragments

    def groups(boxes, **limits):
        lo = np.array([b[0] for b in boxes], dtype=float)
        hi = np.array([b[1] for b in boxes], dtype=float)
        return _merge_fragments(lo, hi, 0.5, **limits).tolist()

    rotor, fuselage = ((0.0, 0.0, 1.0), (1.5, 1.5, 1.1)), ((0.5, 0.5, 0.3), (1.0, 1.9, 0.7))
    assert groups([rotor, fuselage], max_extent=3.0, max_height=1.0) == [0, 0]
    target, sliver = ((0.0, 0.0, 0.0), (1.8, 0.6, 0.6)), ((2.0, 0.0, -0.2), (2.05, 0.05, 1.2))
    assert groups([target, sliver], max_extent=3.0, max_height=1.0) == [0, 1]
    assert groups([target, sliver]) == [0, 0]  # without the limits, one group
    row = [
        ((0.0, 0, 0), (1.0, 0.2, 0.2)),
        ((1.2, 0, 0), (2.2, 0.2, 0.2)),
        ((2.6, 0, 0), (3.6, 0.2, 0.2)),
    ]
    assert groups(row, max_extent=3.0, max_height=1.0) == [0, 0, 1]


def test_a_lone_return_is_a_candidate_only_where_a_whole_target_may_return_no_more(raycast):
    """A 1 deg laser: a target-sized object 50 m away may fall between rows and columns but
    one (0.87 m apart there, more than ``min_side``), so its lone return is a candidate; a
    lone return 20 m away (0.35 m apart) is a fragment of something, not a target."""
    far = raycast((0.0, 0.0, 5.0), target=((50.0, 0.0, 5.0), 0.2))
    near = raycast((0.0, 0.0, 5.0), target=((20.0, 0.0, 5.0), 0.2))
    assert far.target_mask.sum() == 1 and near.target_mask.sum() == 1
    found = detect_clusters(far)
    assert len(found) == 1
    np.testing.assert_array_equal(found.mask(0), far.target_mask)
    assert len(detect_clusters(near)) == 0
    # the target's smallest side decides: one larger than the spacing at 50 m keeps it out
    assert len(detect_clusters(far, DetectorConfig(min_side=1.0))) == 0


def test_a_candidate_running_off_the_view_or_past_the_range_is_clipped(raycast):
    """``clipped``: a candidate at the edge of a 180 deg laser's view, or beside rays with no
    return within the link distance of the range limit, may go on out of sight; one in full
    view, or across the seam of a 360 deg laser, does not."""
    cfg = DetectorConfig()

    def clip(scan):
        found = detect_clusters(scan, cfg)
        assert len(found) == 1
        return bool(clipped(scan, found, cfg)[0])

    at_edge = raycast((0.0, 0.0, 5.0), target=((0.0, 10.0, 5.0), 0.5), fov_deg=180.0)
    inside = raycast((0.0, 0.0, 5.0), target=((0.0, 10.0, 5.0), 0.5), fov_deg=180.0, heading=0.5)
    seam = raycast((0.0, 0.0, 5.0), target=((10.0, 0.0, 5.0), 0.5))
    assert at_edge.target_mask[:, -1].any() and not inside.target_mask[:, [0, -1]].any()
    assert seam.target_mask[:, 0].any() and seam.target_mask[:, -1].any()
    assert clip(at_edge) and not clip(inside) and not clip(seam)
    patch = ((9.8, -0.5, 4.5), (11.0, 0.5, 5.5))  # an object's face 9.8 m away
    assert not clip(raycast((0.0, 0.0, 5.0), [patch], ground=False))
    assert clip(raycast((0.0, 0.0, 5.0), [patch], ground=False, max_range=10.3))


def test_a_wall_end_whose_side_runs_on_at_grazing_incidence_is_clipped(raycast, ring_laser):
    """In a scan of one row (the ring of section 3.8's laser), a wall seen end-on is its end
    face and the first metres of its side, receding at grazing incidence until the range
    step exceeds the link distance: 1.9 m by 0.3 m, target-sized. The returns beyond lie on
    the side's line, so the candidate runs on (``clipped``); a box ending where that
    candidate ends, with a far wall behind it, does not, nor a target with a wall behind."""
    cfg = DetectorConfig()

    def candidates(boxes, target=None):
        scan = raycast((0.0, 0.0, 1.0), boxes, target=target, **ring_laser)
        found = detect_clusters(scan, cfg)
        assert len(found) == 1
        return found, clipped(scan, found, cfg)

    found, clip = candidates([((1.0, 0.15, -1.0), (20.0, 0.45, 3.0))])  # the wall's end
    assert found.extent[0][0] == pytest.approx(1.86, abs=0.01) and clip[0]
    far_wall = ((7.0, -5.0, -1.0), (7.3, 5.0, 3.0))
    short, clip = candidates([((1.0, 0.15, -1.0), (2.9, 0.45, 3.0)), far_wall])
    assert short.extent[0][0] == pytest.approx(1.86, abs=0.05) and not clip[0]
    for centre in ((4.0, 1.0, 1.0), (3.0, -0.5, 1.0)):
        _, clip = candidates([far_wall], target=(centre, 0.5))
        assert not clip[0]
