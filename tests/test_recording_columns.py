"""The recordings' column buffer against rerun's own ``log``: the same rows at the same
``step`` and ``sim_time`` for every archetype the sink draws, read back with
``rerun.chunk.RrdReader``; and a recorder closed after an error keeps the steps it saw."""

from __future__ import annotations

import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from aerial_vantage.experiment import run_episode
from aerial_vantage.recording import RerunRecorder
from aerial_vantage.recording.columns import ColumnBuffer
from aerial_vantage.recording.readback import read_recording


def temporal_rows(path) -> dict[tuple[str, int, str], list]:
    """(entity, step, component column) -> [(sim_time ns, value), ...] of every temporal
    row in the file."""
    out: dict[tuple[str, int, str], list] = {}
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if chunk.is_static or "step" not in names:
            continue
        steps = batch.column("step").to_pylist()
        times = batch.column("sim_time").cast("int64").to_pylist()
        for name in names:
            if ":" not in name or name.startswith("rerun."):
                continue
            for s, t, v in zip(steps, times, batch.column(name).to_pylist(), strict=True):
                if v is not None:
                    out.setdefault((chunk.entity_path, s, name), []).append((t, v))
    return out


def emit(rng: np.random.Generator, log, clear, set_time) -> None:
    """A few steps of the kinds of rows the sink writes."""
    for k in range(25):
        set_time(k, 0.1 * k + 1.0)  # 1.1 s is 1,099,999,999.9... ns: rounding matters
        n = int(rng.integers(1, 5))
        log("pts", rr.Points3D, positions=rng.random((n, 3)), colors=[(1, 2, 3)], radii=0.6)
        log("pts/one", rr.Points3D, positions=[tuple(rng.random(3))], labels=["tracker"])
        log(
            "arrows",
            rr.Arrows3D,
            origins=np.repeat(rng.random((1, 3)), 3, axis=0),
            vectors=rng.random((3, 3)),
            colors=[(255, 0, 0), (0, 255, 0), (0, 0, 255)],
            radii=0.05,
            labels=[f"v{i} = {x:+.2f}" for i, x in enumerate(rng.random(3))],
        )
        strips = [rng.random((int(rng.integers(2, 7)), 3)) for _ in range(int(rng.integers(1, 4)))]
        log("strips", rr.LineStrips3D, strips=strips, colors=[(5, 6, 7, 8)], radii=0.03)
        log("strips/edges", rr.LineStrips3D, strips=rng.random((2, 2, 3)), colors=[(9, 9, 9)])
        m = int(rng.integers(3, 9))
        tris = rng.integers(0, m, (m - 2, 3))
        log(
            "zone/mesh",
            rr.Mesh3D,
            vertex_positions=rng.random((m, 3)),
            triangle_indices=tris,
            albedo_factor=(200, 40, 40, 90),
        )
        log(
            "planes",
            rr.Mesh3D,
            vertex_positions=rng.random((m, 3)),
            triangle_indices=tris,
            vertex_colors=rng.integers(0, 256, (m, 4)).astype(np.uint8),
        )
        log("series", rr.Scalars, scalars=float(rng.normal()))
        if k % 4 == 1:
            clear("zone")


def test_columns_hold_the_rows_that_log_writes(tmp_path):
    logged, buffered = tmp_path / "logged.rrd", tmp_path / "buffered.rrd"
    rec = rr.RecordingStream("columns_test")
    rec.save(str(logged))

    def set_time(step: int, t: float) -> None:
        rec.set_time("step", sequence=step)
        rec.set_time("sim_time", duration=t)

    emit(
        np.random.default_rng(3),
        lambda path, arch, **f: rec.log(path, arch(**f)),
        lambda path: rec.log(path, rr.Clear(recursive=True)),
        set_time,
    )
    rec.disconnect()

    rec2 = rr.RecordingStream("columns_test")
    rec2.save(str(buffered))
    buf = ColumnBuffer(rec2)
    emit(np.random.default_rng(3), buf.log, buf.clear, buf.set_time)
    assert len(buf) == 25 * 8 + 6  # eight rows a step, a clear every fourth
    buf.flush()
    assert len(buf) == 0
    rec2.disconnect()

    a, b = temporal_rows(logged), temporal_rows(buffered)
    assert len(a) > 25 * 8
    assert a.keys() == b.keys()
    for key in a:
        assert a[key] == b[key], key
    assert a[("/series", 1, "Scalars:scalars")][0][0] == 1_100_000_000


def test_column_buffer_refuses_what_it_cannot_lay_out(tmp_path):
    rec = rr.RecordingStream("columns_test")
    rec.save(str(tmp_path / "x.rrd"))
    buf = ColumnBuffer(rec)
    with pytest.raises(ValueError, match="no column layout for the field 'fill_mode'"):
        buf.log("boxes", rr.Boxes3D, fill_mode="solid")
    with pytest.raises(ValueError, match="colors must be 0-255 integers"):
        buf.log("pts", rr.Points3D, positions=[(0, 0, 0)], colors=[(0.5, 0.5, 0.5)])
    rec.disconnect()


class FailAt:
    """An observer that raises at one step."""

    def __init__(self, step: int) -> None:
        self.at = step

    def start(self, world, info) -> None:
        pass

    def step(self, record, scan, scene, output) -> None:
        if record.step == self.at:
            raise RuntimeError("stopped on purpose")

    def finish(self, result) -> None:
        pass


def test_a_recorder_closed_after_an_error_keeps_the_steps_it_saw(tmp_path):
    path = tmp_path / "stopped.rrd"
    recorder = RerunRecorder(path)
    with pytest.raises(RuntimeError, match="stopped on purpose"):
        run_episode("single_wall", "vantage", steps=30, seed=0, observers=[recorder, FailAt(12)])
    recorder.close()
    recorder.close()  # idempotent
    contents = read_recording(path)
    assert contents.steps["/world/tracker"] == list(range(13))
    assert contents.steps["/metrics/visible"] == list(range(13))
