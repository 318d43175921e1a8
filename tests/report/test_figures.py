"""Figure functions draw on the given axes: lines, labels, thresholds, alarms."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from coopdiag.report import figures as fg
from coopdiag.report.figure_parts import MAX_LABELLED


@pytest.fixture
def ax():
    fig = Figure()
    FigureCanvasAgg(fig)
    return fig.add_subplot()


def _labels(ax) -> list[str]:
    return list(ax.get_legend_handles_labels()[1])


def test_distances_one_line_per_pair(ax, faulty_run) -> None:
    assert fg.plot_distances(ax, faulty_run) is ax
    assert len(ax.get_lines()) == 12
    labels = _labels(ax)
    assert "beacon 0–robot 0" in labels and "robot 1–robot 2" in labels and len(labels) == 12
    y = ax.get_lines()[0].get_ydata()
    np.testing.assert_array_equal(y, faulty_run.ranges[:, 0])  # NaN kept: a gap
    assert ax.get_xlabel() == "time (s)"


def test_trajectories_reference_fixes_beacons(ax, faulty_run) -> None:
    fg.plot_trajectories(ax, faulty_run)
    labels = _labels(ax)
    assert {"robot 0 reference", "robot 0 localization fixes", "beacons"} <= set(labels)
    beacons = next(l for l in ax.get_lines() if l.get_label() == "beacons")
    np.testing.assert_array_equal(beacons.get_xdata(), faulty_run.beacons[:, 0])
    assert [t.get_text() for t in ax.texts] == ["beacon 0", "beacon 1", "beacon 2"]


def test_localization_error_values(ax, faulty_run) -> None:
    fg.plot_localization_error(ax, faulty_run)
    line = next(l for l in ax.get_lines() if l.get_label() == "robot 1 snapshot fix")
    expected = np.linalg.norm(faulty_run.fix_position[:, 1] - faulty_run.fix_true[:, 1], axis=1)
    np.testing.assert_allclose(line.get_ydata(), expected)
    assert "paper's bound 0.1 m" in _labels(ax)
    assert "fault onset robot 0, actuator 0 (t = 10 s)" in _labels(ax)


def test_tracking_marks_fault_onset(ax, faulty_run) -> None:
    fg.plot_tracking(ax, faulty_run, title="Faulty tracking")
    assert ax.get_title() == "Faulty tracking"
    labels = _labels(ax)
    assert "robot 2 actual" in labels and "robot 2 reference" in labels
    assert any(lab.startswith("fault onset robot 0, actuator 0 (t = 10") for lab in labels)


def test_tracking_error_lines_per_run(ax, demo_runs) -> None:
    fg.plot_tracking_error(ax, demo_runs)
    labels = _labels(ax)
    assert labels[:3] == ["nominal (worst robot)", "faulty (robot 0)", "faulty_ftc (robot 0)"]


def test_residuals_threshold_and_alarm(ax, faulty_run) -> None:
    fg.plot_residuals(ax, faulty_run)
    labels = _labels(ax)
    assert "robot 0 residual" in labels and "threshold = 1" in labels and "robot 0 alarm" in labels
    # one threshold line for equal thresholds
    assert sum(lab.startswith("threshold") for lab in labels) == 1
    assert len(ax.patches) >= 1  # the alarm span


def test_fault_estimates_show_estimate_and_injected(ax, faulty_run, demo_runs) -> None:
    fg.plot_fault_estimates(ax, faulty_run)
    labels = _labels(ax)
    assert "estimate f̂0 (actuator 0)" in labels and "injected f0 (actuator 0)" in labels
    assert not any(lab.startswith("injected f1") for lab in labels)
    with pytest.raises(IndexError, match="robot"):
        fg.plot_fault_estimates(ax, faulty_run, robot=7)
    assert fg.faulty_robot(demo_runs["nominal"]) is None
    assert fg.faulty_robot(faulty_run) == 0


def test_render_png_and_figure_sets(demo_runs, faulty_run) -> None:
    specs = fg.figure_set(demo_runs)
    assert [s.name for s in specs] == [
        "distances", "trajectories", "localization_error", "tracking_nominal",
        "tracking_faulty", "tracking_ftc", "tracking_error", "residuals",
        "fault_estimates_nominal", "fault_estimates_faulty",
    ]
    png = fg.render_png(specs[0], dpi=40)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    single = fg.figure_set({"run": faulty_run})
    assert [s.name for s in single] == ["distances", "trajectories", "localization_error",
                                        "tracking", "residuals", "fault_estimates"]
    with pytest.raises(ValueError, match="at least one run"):
        fg.figure_set({})


def test_window_max_is_an_upper_envelope() -> None:
    t = np.array([0.0, 0.5, 1.0, 1.5, 2.0])
    y = np.array([1.0, 3.0, 2.0, np.nan, 5.0])
    tm, ym = fg.window_max(t, y, 1.0)
    np.testing.assert_allclose(tm, [0.5, 1.5, 2.5])
    np.testing.assert_allclose(ym, [3.0, 2.0, 5.0])
    t2, y2 = fg.window_max(t, y, 0.0)
    assert t2 is t and y2 is y


def test_residual_axis_is_logarithmic_when_the_fault_dwarfs_the_threshold(ax, faulty_run):
    import dataclasses

    fig2 = Figure()
    FigureCanvasAgg(fig2)
    ax2 = fig2.add_subplot()
    fg.plot_residuals(ax, faulty_run)
    assert ax.get_yscale() == "linear"
    big = faulty_run.residual.copy()
    big[150, 0] = 500.0
    fg.plot_residuals(ax2, dataclasses.replace(faulty_run, residual=big))
    assert ax2.get_yscale() == "log"


def test_obstacles_are_drawn(ax, faulty_run) -> None:
    import dataclasses

    square = [[2.0, 2.0], [3.0, 2.0], [3.0, 3.0], [2.0, 3.0]]
    sc = faulty_run.scenario.with_overrides({"communication.obstacles": [square]})
    fg.plot_trajectories(ax, dataclasses.replace(faulty_run, scenario=sc))
    assert len(ax.patches) == 1 and "obstacles" in _labels(ax)
    np.testing.assert_allclose(ax.patches[0].get_xy()[:4], square)


def _onset_lines(ax):
    return [ln for ln in ax.get_lines() if ln.get_label().startswith("fault onset")]


def test_onset_line_is_at_each_scenario_fault_start(ax, faulty_run) -> None:
    import dataclasses

    fg.plot_residuals(ax, faulty_run)
    (line,) = _onset_lines(ax)
    assert line.get_xdata()[0] == faulty_run.scenario.faults[0].start == 10.0
    # two faults, at 7.5 s and 12.5 s, not the paper's 40 s: one line each
    second = faulty_run.scenario.faults[0].model_copy(update={"start": 12.5, "robot": 1})
    sc = faulty_run.scenario.with_overrides({"faults.0.start": 7.5})
    sc = sc.model_copy(update={"faults": [sc.faults[0], second]})
    fig = Figure()
    FigureCanvasAgg(fig)
    ax2 = fig.add_subplot()
    fg.plot_fault_estimates(ax2, dataclasses.replace(faulty_run, scenario=sc))
    assert sorted(ln.get_xdata()[0] for ln in _onset_lines(ax2)) == [7.5, 12.5]
    assert "fault onset robot 1, actuator 0 (t = 12.5 s)" in _labels(ax2)


@pytest.mark.parametrize("plot", [fg.plot_trajectories, fg.plot_tracking,
                                  fg.plot_localization_error, fg.plot_residuals,
                                  fg.plot_distances])
def test_a_12_robot_team_has_a_bounded_legend_and_distinct_colours(ax, team_run, plot):
    from matplotlib.colors import to_hex

    plot(ax, team_run)
    labels = _labels(ax)
    assert len(labels) <= 2 * MAX_LABELLED + 6
    if plot is fg.plot_distances:  # 102 pairs: a summary, not 102 legend entries
        assert set(labels) == {"median over the 102 pairs", "min–max over the 102 pairs"}
        return
    assert "robots 10–11: not listed (12 robots)" in labels
    drawn = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 1
             and not ln.get_label().startswith(("fault", "paper", "threshold"))]
    assert len({to_hex(ln.get_color()) for ln in drawn}) >= 12  # tab20: one colour each
