"""The metrics-only run path gives today's metrics bit for bit, with no rows in memory.

``run_scenario(keep="metrics")`` computes the metrics as the run goes
(:class:`cosim.analysis.MetricsRecorder`); ``keep="all"`` keeps every sample and
:func:`cosim.analysis.compute_metrics` of those arrays is the reference. Each case runs the
same scenario both ways (and in the general and the compiled loop) and compares the floats
with ``==``: a full-length paper run, runs that add rules in Python, a run that fails
mid-way, one shorter than the min window. ``keep=K`` keeps the rows figures use: every K-th
sample and the last.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from faulty_parts import NaNCurrentAfter

from controllers import jit
from controllers.adaptive import AdaptiveFNNController
from cosim.analysis import MetricsRecorder, compute_metrics
from cosim.errors import RecordingError
from cosim.observer import Channel, Event, RunInfo
from cosim.paper import make_scenario
from cosim.recording import InMemoryRecorder
from cosim.run import run_scenario
from cosim.scenario import StartSpec
from cosim.study import RunTask, run_task


@pytest.fixture(scope="module", autouse=True)
def compiled_kernels() -> None:
    jit.compile_kernels()


def _same_metrics(scenario, *, compiled=True, **kwargs):
    """Run ``scenario`` keeping all rows and keeping none; assert the same metrics."""
    extra = {k: (v() if callable(v) else v) for k, v in kwargs.items()}
    full = run_scenario(scenario, compiled=compiled, **extra)
    extra = {k: (v() if callable(v) else v) for k, v in kwargs.items()}
    lean = run_scenario(scenario, compiled=compiled, keep="metrics", **extra)
    assert lean.data is None
    assert full.data is not None
    reference = compute_metrics(full.data)  # what every result was computed from before
    assert full.metrics == reference
    assert lean.metrics == reference, (lean.metrics, reference)
    assert (lean.status, lean.message) == (full.status, full.message)
    assert lean.events == full.data.events == full.events
    assert lean.compiled_samples == full.compiled_samples
    return full, lean


def test_full_length_paper_run_adaptive():
    full, lean = _same_metrics(make_scenario("rectangle", "rounded", "adaptive"))
    assert lean.metrics.n_samples == 224_919  # the whole 2249.18 s path
    assert lean.metrics.final_rules > 0
    assert lean.compiled_samples > 224_000


@pytest.mark.parametrize("compiled", [False, True])
def test_pd_run_both_loops(compiled):
    _, lean = _same_metrics(make_scenario("3d", "rounded", "pd", 150.0), compiled=compiled)
    assert lean.metrics.min_from_s == 100.0
    assert lean.metrics.final_rules == 0


def test_rules_added_in_python_steps():
    # off the path with a small distance threshold: many steps go to the general loop
    scenario = dataclasses.replace(
        make_scenario("comb", "sharp", "adaptive", 40.0),
        start=StartSpec(eta0=(20.0, -15.0, 5.0, 0.0, 0.0, 1.0)),
    )
    _, lean = _same_metrics(
        scenario, controller=lambda: AdaptiveFNNController(k_md=0.005, max_rules=300))
    assert lean.metrics.final_rules == 300
    assert sum("rule(s) added" in e.message for e in lean.events) > 10
    assert lean.metrics.min_from_s == 20.0  # a 40 s run: the min over its second half


def test_failed_run(monkeypatch):
    import cosim.run as run_module

    original = run_module.build_current
    monkeypatch.setattr(run_module, "build_current",
                        lambda spec: NaNCurrentAfter(original(spec), 7.5))
    full, lean = _same_metrics(make_scenario("triangle", "rounded", "adaptive", 20.0))
    assert lean.status == "failed"
    assert lean.metrics.n_samples == 751
    assert lean.events[-1].level == "error"


@pytest.mark.parametrize("every", [1, 7, 10, 1024, 5000])
def test_keep_every_kth_sample_and_the_last(every):
    scenario = make_scenario("triangle", "rounded", "adaptive", 30.0)  # 3001 samples
    full = run_scenario(scenario)
    some = run_scenario(scenario, keep=every)
    assert some.metrics == full.metrics
    idx = np.arange(0, full.data.t.size, every)
    if idx[-1] != full.data.t.size - 1:
        idx = np.append(idx, full.data.t.size - 1)
    np.testing.assert_array_equal(some.data.t, full.data.t[idx])
    for topic, values in full.data.signals.items():
        np.testing.assert_array_equal(some.data.signals[topic], values[idx], err_msg=topic)
    assert some.data.events == full.data.events


def test_study_task_rows_equal_with_and_without_rows():
    scenario = make_scenario("comb", "rounded", "adaptive", 120.0)
    lean = run_task(RunTask("a", scenario))
    kept = run_task(RunTask("a", scenario, keep_every=10))
    full = run_scenario(scenario)
    assert lean["data"] is None
    assert kept["data"].t.size == 1201
    assert lean["metrics"] == kept["metrics"] == compute_metrics(full.data).as_dict()


def test_bad_keep_is_refused():
    scenario = make_scenario("triangle", "rounded", "pd", 1.0)
    for bad in ("some", 0, -3, 2.5, True):
        with pytest.raises(ValueError, match="keep must be"):
            run_scenario(scenario, keep=bad)


class _BlockSpy:
    """Keeps the /auv/error rows of every block; ``fields_read`` as given (None: every field)."""

    def __init__(self, fields_read=None):
        if fields_read is not None:
            self.fields_read = fields_read
        self.rows = []

    def start(self, info):
        from cosim.channels import ERROR_TOPIC, RowLayout

        layout = RowLayout(info.channels)
        self._cols = slice(layout.start(ERROR_TOPIC), layout.stop(ERROR_TOPIC))

    def sample_block(self, k0, block):
        self.rows.append(block[:, self._cols].copy())

    def sample(self, k, values):
        self.rows.append(values[3][None, :].copy())

    def event(self, event):
        pass

    def finish(self, status, message=""):
        pass


def test_the_compiled_loop_skips_s_norm_when_no_recorder_reads_it():
    scenario = make_scenario("triangle", "rounded", "pd", 30.0)
    reference = run_scenario(scenario).data.signals["/auv/error"]
    lean = _BlockSpy({"/auv/error": ("position_error",)})
    alone = run_scenario(scenario, recorders=[lean], keep="metrics")
    rows = np.concatenate(lean.rows)
    assert alone.compiled_samples == rows.shape[0] == reference.shape[0]
    np.testing.assert_array_equal(rows[:, :7], reference[:, :7])  # e and the position error
    assert not rows[:, 7].any()  # |s| left uncomputed: nobody reads it
    full, lean = _BlockSpy(), _BlockSpy({"/auv/error": ("position_error",)})
    run_scenario(scenario, recorders=[lean, full], keep="metrics")
    for spy in (full, lean):  # one recorder without fields_read: every field computed
        np.testing.assert_array_equal(np.concatenate(spy.rows), reference)


# -- the recorders alone ------------------------------------------------------------------

_CHANNELS = (Channel("/auv/state", ("x",)), Channel("/auv/error", ("e_x", "position_error")),
             Channel("/controller/fnn", ("n_rules",)))


def _info(n_steps):
    return RunInfo(name="m", t0=0.5, dt=0.1, n_steps=n_steps, epoch_ns=0, channels=_CHANNELS)


def _rows(n, seed=3):
    rows = np.random.default_rng(seed).random((n, 4))
    rows[:, 3] = np.arange(n) // 3
    return rows


def test_metrics_recorder_samples_and_blocks_agree():
    rows = _rows(251)
    by_sample, by_block = MetricsRecorder(), MetricsRecorder()
    for rec in (by_sample, by_block):
        rec.start(_info(250))
    for k, row in enumerate(rows):
        by_sample.sample(k, [row[0:1], row[1:3], row[3:4]])
    for k0 in range(0, 251, 64):
        by_block.sample_block(k0, np.ascontiguousarray(rows[k0 : k0 + 64]))
    ev = Event(3, 0.8, "info", "x")
    by_block.event(ev)
    by_block.finish("completed")
    assert by_sample.metrics() == by_block.metrics()
    m = by_block.metrics()
    assert m.final_rules == 250 // 3 and m.n_samples == 251
    e = rows[:, 2]
    assert m.max_m == e.max()
    assert m.min_m == e[0.5 + np.arange(251) * 0.1 >= 0.5 + 12.5].min()  # second half of 25 s
    assert by_block.events == [ev] and by_block.status == "completed"


def test_metrics_recorder_refuses_what_a_recorder_refuses():
    rec = MetricsRecorder()
    with pytest.raises(RecordingError, match="before start"):
        rec.sample_block(0, _rows(2))
    rec.start(_info(3))
    assert math.isnan(rec.metrics().rms_m)  # no sample yet: NaN statistics, no exception
    rec.sample_block(0, _rows(2))
    with pytest.raises(RecordingError, match="after k=1"):
        rec.sample_block(1, _rows(2))
    with pytest.raises(RecordingError, match="shape"):
        rec.sample_block(2, np.zeros((2, 5)))
    with pytest.raises(RecordingError, match="more than n_steps"):
        rec.sample_block(2, _rows(3))
    assert rec.n_samples == 4  # the ones that fit are kept
    with pytest.raises(RecordingError, match="no field position_error"):
        rec.start(RunInfo(name="m", t0=0.0, dt=0.1, n_steps=1, epoch_ns=0,
                          channels=(Channel("/auv/state", ("x",)),)))


def test_strided_memory_recorder_samples_and_blocks_agree():
    rows = _rows(100)
    for every in (2, 3, 99, 100, 150):
        one, blocks = InMemoryRecorder(every), InMemoryRecorder(every)
        for rec in (one, blocks):
            rec.start(_info(99))
        for k, row in enumerate(rows):
            one.sample(k, [row[0:1], row[1:3], row[3:4]])
        for k0 in range(0, 100, 17):
            blocks.sample_block(k0, np.ascontiguousarray(rows[k0 : k0 + 17]))
        idx = sorted({*range(0, 100, every), 99})
        for rec in (one, blocks):
            d = rec.data()
            np.testing.assert_array_equal(d.t, 0.5 + np.array(idx) * 0.1)
            np.testing.assert_array_equal(d.signals["/auv/error"], rows[idx, 1:3])
            assert rec.n_samples == len(idx)
        with pytest.raises(RecordingError, match="more than n_steps"):
            blocks.sample_block(100, np.ascontiguousarray(rows[:1]))
    with pytest.raises(RecordingError, match="every must be"):
        InMemoryRecorder(0)
