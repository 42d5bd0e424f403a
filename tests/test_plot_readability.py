"""Figures of ``rtcore plot`` that read at a glance, measured on the drawn figures (matplotlib's
own extents after layout): no empty panel (an unpaced run's timing figure has only what was
measured), histograms whose range shows the distribution with the cycles beyond it counted,
legends that cover no axes, event labels that never overlap each other or a legend, titles that
say which window of the run the record holds."""
from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np
import pytest

from rtcore import plot
from rtcore.cli import main
from rtcore.recording import load_record
from runtime_helpers import write_config

BODY = """
period: 0.001
pipeline: [{type: joint_filter, params: {waypoints: [{q: [0.8, -0.6], dwell: 0.1}, {q: [-0.7, 0.9]}]}}]
scheduler: {overrun: {max_consecutive: 0}}
"""


def _run(tmp_path: Path, name: str, body: str, *args: str) -> Path:
    cfg = write_config(tmp_path, body, f"{name}.yaml")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["run", str(cfg), "--driver", "none", "--record", str(tmp_path / name), "-q", *args]) == 0
    return Path(buf.getvalue().strip().splitlines()[-1])


def _figures(run_dir: Path, out: Path, monkeypatch) -> list:
    figs: list = []
    plot.plot_record(run_dir, out, keep=figs)
    for f in figs:
        f.canvas.draw()
    return figs


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("figs")
    many = BODY + "commands:\n" + "".join(
        f"  - {{at: {0.1 + 0.03 * i:.3f}, cmd: {{type: {'speed, factor: 0.5' if i % 3 else 'bogus'}}}}}\n"
        for i in range(40)) + "  - {at: 0.6, cmd: {type: stop}}\n  - {at: 0.8, cmd: {type: resume}}\n"
    stop = BODY + "commands:\n  - {at: 0.4, cmd: {type: stop}}\n  - {at: 0.7, cmd: {type: resume}}\n"
    return {"unpaced": _run(tmp, "unpaced", BODY, "--duration", "0.5"),
            "paced_stop": _run(tmp, "paced", stop, "--duration", "1.2", "--realtime"),
            "many_events": _run(tmp, "many", many, "--duration", "1.6")}


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    import matplotlib.pyplot as plt

    plt.close("all")


def _boxes_overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


@pytest.mark.parametrize("case", ["unpaced", "paced_stop", "many_events"])
def test_no_label_overlaps_another_and_no_legend_covers_an_axes(runs, case, tmp_path, monkeypatch):
    for fig in _figures(runs[case], tmp_path, monkeypatch):
        r = fig.canvas.get_renderer()
        axes_boxes = [ax.get_window_extent(r) for ax in fig.axes]
        legends = [ax.get_legend().get_window_extent(r) for ax in fig.axes if ax.get_legend() is not None]
        for lb in legends:
            assert not any(_boxes_overlap(lb, ab) for ab in axes_boxes), "a legend covers an axes"
        texts = [t for ax in fig.axes for t in ax.texts if t.get_visible()]
        boxes = [t.get_window_extent(r) for t in texts]
        for i, a in enumerate(boxes):
            for b in boxes[i + 1:]:
                assert not _boxes_overlap(a, b), "two labels overlap"
            assert not any(_boxes_overlap(a, lb) for lb in legends), "a label under a legend"
        # event labels (at an event's time, above the axes) stand above the top axes, off the data
        top = max(ab.y1 for ab in axes_boxes)
        events = [b for t, b in zip(texts, boxes) if getattr(t, "xycoords", None) == ("data", "axes fraction")]
        assert all(b.y0 >= top - 0.5 for b in events)


def test_the_many_events_run_labels_each_event_or_says_how_many_it_left_out(runs, tmp_path, monkeypatch):
    fig = _figures(runs["many_events"], tmp_path, monkeypatch)[0]
    shown = sum(t.get_visible() for t in fig.axes[0].texts)
    rec = load_record(runs["many_events"])
    marked = min(plot.MAX_MARKS, sum(e["type"] in plot.EVENT_MARKS for e in rec["events"]))
    title = fig._suptitle.get_text()
    if shown < marked:
        assert f"{marked - shown} event label" in title, title
    assert shown >= 20


def test_an_unpaced_runs_timing_figure_has_only_what_was_measured(runs, tmp_path, monkeypatch):
    figs = _figures(runs["unpaced"], tmp_path, monkeypatch)
    timing = figs[-1]
    assert len(timing.axes) == 1 and "compute" in timing.axes[0].get_xlabel()
    assert "unpaced" in timing._suptitle.get_text()
    for ax in timing.axes:  # no empty panel
        assert sum(p.get_height() for p in ax.patches) > 0
    paced = _figures(runs["paced_stop"], tmp_path, monkeypatch)[-1]
    assert [ax.get_xlabel() for ax in paced.axes] == ["wake-up lateness [µs]", "compute per cycle [µs]"]
    deadline = [ln for ax in paced.axes for ln in ax.get_lines() if ln.get_label().startswith("deadline (period 1000")]
    assert deadline and all(ln.get_xdata()[0] == 1000.0 for ln in deadline)


def test_a_histogram_shows_the_bulk_and_counts_the_outliers(runs, tmp_path, monkeypatch):
    """A compute series with one 545 ms outlier: the range ends near the bulk (not at 545 ms), the
    outlier is counted in an annotation."""
    data = np.concatenate([np.random.default_rng(0).gamma(4.0, 10.0, 5000), [545_000.0]])
    hi, beyond = plot.histogram_range(data, deadline=1000.0)
    assert np.percentile(data, 99.9) <= hi <= 2000.0 and beyond == 1
    hi, beyond = plot.histogram_range(data[:-1], deadline=None)
    assert beyond == 0 and hi == data[:-1].max()
    # a paced run whose cycles all stayed far below the deadline still shows it (the old range
    # ended at the maximum, so the deadline line appeared only on machines slow enough to near it)
    hi, beyond = plot.histogram_range(data[:-1], deadline=1000.0)
    assert hi == 1100.0 and beyond == 0
    for fig in _figures(runs["paced_stop"], tmp_path, monkeypatch)[-1:]:
        rec = load_record(runs["paced_stop"])
        for ax, key in zip(fig.axes, ("lateness_ns", "compute_ns")):
            values = rec[key][1:] / 1e3
            lo, hi = ax.get_xlim()
            assert hi >= np.percentile(values, 99.9)
            if values.max() > hi:
                assert any("beyond" in t.get_text() for t in ax.texts)


def test_titles_say_which_window_of_the_run_the_record_holds(runs, tmp_path, monkeypatch):
    for fig in _figures(runs["paced_stop"], tmp_path, monkeypatch):
        assert "the whole run" in fig._suptitle.get_text()
    kept = {"t": np.arange(30.0, 150.0, 0.001)}
    assert "the last 120.0 s of the run" in plot.run_window(kept)
    assert plot.run_window({"t": np.arange(0.0, 2.0, 0.001)}).endswith("(the whole run)")
