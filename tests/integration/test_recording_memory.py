"""InMemoryRecorder: preallocated arrays trimmed to the samples recorded."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.errors import RecordingError
from cosim.observer import STATE_FIELDS_PREFIX, STATE_TOPIC, Channel, Event, RunInfo
from cosim.recording import InMemoryRecorder


def _info(n_steps: int = 10) -> RunInfo:
    return RunInfo(
        name="mem",
        t0=1.5,
        dt=0.05,
        n_steps=n_steps,
        epoch_ns=1_700_000_000_000_000_000,
        channels=(Channel(STATE_TOPIC, STATE_FIELDS_PREFIX), Channel("/auv/control", ("X", "N"))),
        metadata={"scenario": {"name": "mem"}},
    )


def test_memory_recorder_trims_to_recorded_samples() -> None:
    rec = InMemoryRecorder()
    info = _info(10)
    rec.start(info)
    rows = []
    for k in range(4):  # run ends early: 4 of 11 samples
        state = np.arange(12.0) + k
        control = np.array([k * 2.0, np.nan if k == 2 else -k])
        rows.append((state, control))
        rec.sample(k, [state, control])
        state[:] = -99.0  # the recorder must have copied the row
    rec.event(Event(k=2, t=1.6, level="info", message="rule added"))
    rec.finish("interrupted", "SIGINT")
    data = rec.data()
    assert data.t.shape == (4,)
    np.testing.assert_array_equal(data.t, 1.5 + np.arange(4) * 0.05)
    assert data.signals[STATE_TOPIC].shape == (4, 12)
    np.testing.assert_array_equal(data.signals[STATE_TOPIC][:, 0], np.arange(4.0))
    np.testing.assert_array_equal(data.column("/auv/control", "N"), [0.0, -1.0, np.nan, -3.0])
    assert data.fields["/auv/control"] == ("X", "N")
    assert data.events == [Event(k=2, t=1.6, level="info", message="rule added")]
    assert data.metadata == {"scenario": {"name": "mem"}}
    assert (data.status, data.message) == ("interrupted", "SIGINT")


def test_memory_recorder_rejects_out_of_order_and_overflow() -> None:
    rec = InMemoryRecorder()
    rec.start(_info(1))
    row = [np.zeros(12), np.zeros(2)]
    rec.sample(0, row)
    with pytest.raises(RecordingError, match="after k=0"):
        rec.sample(0, row)
    rec.sample(1, row)
    with pytest.raises(RecordingError, match="more than n_steps"):
        rec.sample(2, row)
    with pytest.raises(RecordingError, match="before start"):
        InMemoryRecorder().sample(0, row)


def test_memory_recorder_names_the_channel_of_a_bad_row() -> None:
    rec = InMemoryRecorder()
    rec.start(_info(3))
    with pytest.raises(RecordingError, match=r"/auv/control expects shape \(2,\), got \(3,\)"):
        rec.sample(0, [np.zeros(12), np.zeros(3)])
    with pytest.raises(RecordingError, match="expected 2 channel rows, got 1"):
        rec.sample(0, [np.zeros(12)])
    rec.sample(0, [np.zeros(12), np.ones(2)])  # a refused sample left nothing behind
    assert rec.n_samples == 1
    np.testing.assert_array_equal(rec.data().signals["/auv/control"], [[1.0, 1.0]])
