"""Figures: which limits are drawn, file names and titles, measured and event overlays."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.axes  # noqa: E402
import matplotlib.figure  # noqa: E402

from rtcore.cli import main  # noqa: E402
from rtcore.plot import joint_stem, joint_title, unbounded_quantities  # noqa: E402
from runtime_helpers import write_config  # noqa: E402

CART = "cartesian_tss"


def test_ac_tss_does_not_bound_the_jerk():
    assert unbounded_quantities([{"type": CART, "params": {"mode": "accel"}}]) == {"jerk": "not bounded by AC-TSS"}
    assert unbounded_quantities([{"type": CART, "params": {"mode": "jerk"}}]) == {}
    assert unbounded_quantities([{"type": CART}]) == {}  # the block's default is JC-TSS
    assert set(unbounded_quantities([{"type": CART, "params": {"mode": "none"}}])) == {"jerk", "acceleration",
                                                                                      "velocity"}


def test_no_doubled_words_in_file_names_and_titles():
    assert joint_stem(0, "theta1") == "joint_0_theta1" and joint_title("theta1") == "joint theta1"
    assert joint_stem(0, "joint_1") == "joint_1" and joint_title("joint_1") == "joint_1"
    assert joint_stem(3, "Joint4") == "Joint4"


def test_plot_marks_events_limits_and_the_deadline(tmp_path, capsys, monkeypatch):
    p = write_config(tmp_path, """
period: 0.001
pipeline: [{type: joint_filter, params: {waypoints: [{q: [0.5, 0.5]}]}}]
commands:
  - {at: 0.05, cmd: {type: speed, factor: 0.5, id: slow}}
  - {at: 0.08, cmd: {type: speed, factor: 7}}
""")
    assert main(["run", str(p), "--duration", "0.3", "--record", str(tmp_path / "runs"), "-q"]) == 0
    run_dir = Path(capsys.readouterr().out.strip().splitlines()[-1])
    vlines, hlines, titles = [], [], []
    orig_v, orig_h, orig_s = matplotlib.axes.Axes.axvline, matplotlib.axes.Axes.axhline, matplotlib.figure.Figure.suptitle

    def axvline(self, x=0, *a, **k):
        vlines.append((x, k.get("label")))
        return orig_v(self, x, *a, **k)

    def axhline(self, y=0, *a, **k):
        hlines.append((self.get_ylabel(), y))
        return orig_h(self, y, *a, **k)

    def suptitle(self, t, *a, **k):
        titles.append(t)
        return orig_s(self, t, *a, **k)

    monkeypatch.setattr(matplotlib.axes.Axes, "axvline", axvline)
    monkeypatch.setattr(matplotlib.axes.Axes, "axhline", axhline)
    monkeypatch.setattr(matplotlib.figure.Figure, "suptitle", suptitle)
    assert main(["plot", str(run_dir)]) == 0
    names = {Path(x).name for x in capsys.readouterr().out.split()}
    assert names == {"joint_0_theta1.png", "joint_1_theta2.png", "timing.png"}
    # the two commands (accepted at k = 50, rejected at k = 80) are marked on every panel
    xs = {round(x, 6) for x, _ in vlines}
    assert {0.05, 0.08} <= xs
    assert any(lbl == "rejected" for _, lbl in vlines) and any(lbl == "cmd" for _, lbl in vlines)
    # the jerk limits of the jerk filter are drawn (it bounds the jerk)
    assert {3000.0, -3000.0, -2000.0} <= {y for _, y in hlines}  # the target's jerk limits (no other is 2000/3000)
    # an unpaced run has no deadline (tests/test_plot_readability.py: a paced one draws it)
    assert not any(lbl and lbl.startswith("deadline") for x, lbl in vlines)
    assert any("cycle 0, the first after the warm-up" in t and "left out" in t for t in titles)
    assert all(" ".join(t.split()[i:i + 2]) != "joint joint" for t in titles for i in range(len(t.split())))
