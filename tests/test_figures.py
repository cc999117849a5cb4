"""Figures (navkit.experiments.figures): what a reader of a trajectory plot or an episode GIF is told.

The hand-built episode EPISODE, in case_i1 (control period 0.1 s, robot radius 0.1 m, goal
tolerance 0.2 m): four ticks at t = 0, 0.1, 0.2, 0.3 s, the robot driving along y = 2 at
1 m/s from x = 2.0 (so x = 2 + t, and 2.4 after the last tick); three obstacles with ids
4, 7, 9 (not their row numbers, so a label must come from ``obstacle_ids``):
- #4 standing at (5, 5);
- #7 descending at 1 m/s along x = 2.25 from y = 2.5 (y = 2.5 - t), radius 0.15;
- #9 absent at t = 0, then standing at (8, 8), radius 0.2.
A contact with #7 at t = 0.26 s falls in the tick from 0.2 to 0.3 s, 0.6 of the way: the
robot at (2.2 + 0.6 * 0.1, 2) = (2.26, 2.0), #7 at (2.25, 2.3 - 0.6 * 0.1) = (2.25, 2.24).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.text import Annotation, Text
from PIL import Image

from conftest import SHORT_ROOM_FILE
from navkit.cli.main import main
from navkit.experiments.figure_style import DPI, paper_style
from navkit.experiments.figures import (
    OBSTACLE_PALETTE,
    contact_positions,
    draw_contact_zoom,
    draw_outcome_counts,
    draw_trajectory,
    episode_frames,
    obstacle_colours,
    outcome_text,
    save_animation,
    save_sensitivity,
    save_trajectory,
    save_trial_chart,
    sensitivity_figure,
)
from navkit.sim.scenario import load_scenario

T = 4
PERIOD_S = 0.1
CONTACT = {"time_s": 0.26, "obstacle_id": 7, "bearing_rad": math.pi / 2}


@pytest.fixture
def scenario(registry):
    scenario = load_scenario("case_i1", registry)
    assert (scenario.control_period_s, scenario.robot.radius_m, scenario.goal_tolerance_m) == (0.1, 0.1, 0.2)
    return scenario


def _episode(command=(1.0, 0.0)):
    time_s = PERIOD_S * np.arange(T)
    robot = np.zeros((T, 5))
    robot[:, 0] = 2.0 + time_s
    robot[:, 1] = 2.0
    robot[:, 3] = 1.0
    truth = np.full((T, 3, 2), np.nan)
    truth[:, 0] = (5.0, 5.0)
    truth[:, 1, 0] = 2.25
    truth[:, 1, 1] = 2.5 - time_s
    truth[1:, 2] = (8.0, 8.0)
    predicted = np.repeat(truth[:, :, None, :], 2, axis=2)  # (T, M, H = 2, 2)
    predicted[:, :, 1, 1] -= 0.5  # each track ends 0.5 m below its obstacle
    return {
        "time_s": time_s,
        "robot": robot,
        "command": np.tile(command, (T, 1)),
        "true_positions": truth,
        "predicted_positions": predicted,
        "nearest_surface_m": np.full(T, 5.0),
        "final_robot": np.array([2.4, 2.0, 0.0, 1.0, 0.0]),
        "obstacle_ids": np.array([4, 7, 9]),
        "obstacle_radii": np.array([0.15, 0.15, 0.2]),
    }


def _by_gid(ax, gid):
    return [a for a in ax.get_children() if a.get_gid() == gid]


def _visible_texts(ax):
    return [t.get_text() for t in ax.texts if t.get_visible()] + [ax.get_title()]


# Where a contact happened


def test_a_contact_is_placed_at_the_trace_interpolated_at_its_instant():
    robot, obstacle, row = contact_positions(_episode(), [CONTACT], PERIOD_S, 0.1)
    np.testing.assert_allclose(robot, [[2.26, 2.0]])
    np.testing.assert_allclose(obstacle, [[2.25, 2.24]])
    assert row.tolist() == [1]  # id 7 is the trace's second obstacle


def test_a_contact_in_the_last_tick_puts_the_obstacle_at_its_bearing_the_two_radii_away():
    # At 0.35 s the robot is at (2.35, 2); heading 0, bearing +90 deg: #7 straight to its left, 0.1 + 0.15 m.
    robot, obstacle, _ = contact_positions(
        _episode(), [{"time_s": 0.35, "obstacle_id": 7, "bearing_rad": math.pi / 2}], PERIOD_S, 0.1
    )
    np.testing.assert_allclose(robot, [[2.35, 2.0]])
    np.testing.assert_allclose(obstacle, [[2.35, 2.25]], atol=1e-12)


def test_a_last_tick_contact_without_bearing_holds_the_obstacle_at_its_previous_velocity():
    # #7 moved (0, -0.1) over the tick before; half a tick on from (2.25, 2.2): (2.25, 2.15).
    _, obstacle, _ = contact_positions(_episode(), [{"time_s": 0.35, "obstacle_id": 7}], PERIOD_S, 0.1)
    np.testing.assert_allclose(obstacle, [[2.25, 2.15]])


def test_a_contact_with_static_geometry_has_no_obstacle_position():
    robot, obstacle, row = contact_positions(_episode(), [{"time_s": 0.1, "obstacle_id": None}], PERIOD_S, 0.1)
    np.testing.assert_allclose(robot, [[2.1, 2.0]])
    assert np.isnan(obstacle).all() and row.tolist() == [-1]


# The trajectory plot


def test_the_plot_marks_the_collision_where_it_happened_naming_the_obstacle(scenario):
    ax = Figure().subplots()
    draw_trajectory(ax, scenario, _episode(), "t", 5.0, "collision", contacts=[CONTACT])
    (robot_disc,) = _by_gid(ax, "collision-robot")
    (obstacle_disc,) = _by_gid(ax, "collision-obstacle")
    np.testing.assert_allclose(robot_disc.center, (2.26, 2.0))
    np.testing.assert_allclose(obstacle_disc.center, (2.25, 2.24))
    assert (robot_disc.radius, obstacle_disc.radius) == (0.1, 0.15)
    (text,) = _by_gid(ax, "collision-text")
    assert text.get_text() == "collision with #7 at 0.3 s"
    np.testing.assert_allclose(text.xy, (2.26, 2.0))
    assert "collision: where robot and obstacle touched" in ax.get_legend_handles_labels()[1]


def test_a_collision_with_static_geometry_says_so(scenario):
    ax = Figure().subplots()
    draw_trajectory(ax, scenario, _episode(), contacts=[{"time_s": 0.1, "obstacle_id": None}])
    assert [t.get_text() for t in _by_gid(ax, "collision-text")] == ["collision with static geometry at 0.1 s"]
    assert _by_gid(ax, "collision-obstacle") == []


def test_every_contact_of_an_episode_that_went_on_is_marked(scenario):
    ax = Figure().subplots()
    contacts = [{"time_s": 0.05, "obstacle_id": 4}, {"time_s": 0.26, "obstacle_id": 7}]
    draw_trajectory(ax, scenario, _episode(), contacts=contacts)
    assert [t.get_text() for t in _by_gid(ax, "collision-text")] == [
        "collision with #4 at 0.1 s",
        "collision with #7 at 0.3 s",
    ]


def test_each_obstacle_has_its_own_colour_and_its_id_at_its_first_position(scenario):
    ax = Figure().subplots()
    draw_trajectory(ax, scenario, _episode())
    colours = [line.get_color() for line in _by_gid(ax, "obstacle-path")]
    assert len(colours) == 3 and len(set(map(tuple, colours))) == 3
    labels = {t.get_text(): t.xy for t in ax.texts if t.get_text().startswith("#")}
    assert set(labels) == {"#4", "#7", "#9"}
    np.testing.assert_allclose(labels["#7"], (2.25, 2.5))
    np.testing.assert_allclose(labels["#9"], (8.0, 8.0))  # absent at t = 0: labelled where first seen


def test_sixteen_obstacles_get_sixteen_distinct_colours_and_the_seventeenth_repeats_the_first():
    colours = obstacle_colours(17)
    assert len(set(colours[:16])) == 16 and colours[16] == colours[0] and len(OBSTACLE_PALETTE) == 16


def test_the_robot_footprint_is_drawn_to_scale_at_start_markers_and_end(scenario):
    ax = Figure().subplots()
    draw_trajectory(ax, scenario, _episode(), marker_interval_s=0.2)  # markers at ticks 0 and 2
    footprints = _by_gid(ax, "robot-footprint")
    assert {f.radius for f in footprints} == {scenario.robot.radius_m}
    centres = sorted(tuple(np.round(f.center, 9)) for f in footprints)
    assert centres == [(2.0, 2.0), (2.0, 2.0), (2.2, 2.0), (2.4, 2.0)]


def test_time_marks_carry_their_unit_and_obstacles_are_marked_only_near_the_robot(scenario):
    # Marks at ticks 0 and 2 (0 and 0.2 s). The robot is at (2, 2), then (2.2, 2). #7 is at
    # (2.25, 2.5), then (2.25, 2.3): its surface 0.41 m and 0.15 m from the robot's centre,
    # the nearest and within 2 m, so labelled; #4 at (5, 5) is 4.1 m away and #9 (8, 8) 8.3 m.
    ax = Figure().subplots()
    draw_trajectory(ax, scenario, _episode(), marker_interval_s=0.2)
    marks = sorted((t.get_text(), tuple(np.round(t.xy, 9))) for t in _by_gid(ax, "time-mark"))
    assert marks == [("t=0 s", (2.0, 2.0)), ("t=0 s", (2.25, 2.5)), ("t=0.2 s", (2.2, 2.0)), ("t=0.2 s", (2.25, 2.3))]
    assert "t=k s: robot (and nearest obstacle, if within 2 m) then, every 0.2 s" in ax.get_legend_handles_labels()[1]


def test_only_the_nearest_obstacle_gets_a_time_mark_when_several_are_near(scenario):
    # #4 moved next to #7: at t = 0 #7's surface is 0.41 m from the robot at (2, 2), #4's at
    # (2.0, 2.8) 0.8 - 0.15 = 0.65 m: both within 2 m, only #7 (the nearer) is labelled.
    episode = _episode()
    episode["true_positions"][:, 0] = (2.0, 2.8)
    ax = Figure().subplots()
    draw_trajectory(ax, scenario, episode, marker_interval_s=10.0)  # one mark, at t = 0
    marks = sorted((t.get_text(), tuple(np.round(t.xy, 9))) for t in _by_gid(ax, "time-mark"))
    assert marks == [("t=0 s", (2.0, 2.0)), ("t=0 s", (2.25, 2.5))]


def test_time_marks_and_obstacle_ids_cannot_be_mistaken_for_each_other(scenario):
    ax = Figure().subplots()
    draw_trajectory(ax, scenario, _episode(), marker_interval_s=0.1)
    ids = [t for t in _by_gid(ax, "obstacle-id")]
    marks = _by_gid(ax, "time-mark")
    assert sorted(t.get_text() for t in ids) == ["#4", "#7", "#9"]
    assert marks and all(t.get_text().startswith("t=") and t.get_text().endswith(" s") for t in marks)
    assert {t.get_fontstyle() for t in marks} == {"italic"} and {t.get_fontweight() for t in ids} == {"bold"}


def test_a_robot_time_mark_moves_above_left_when_below_right_would_cover_an_id(scenario):
    # #7's label hangs below its start (2.25, 2.5), 0.25 m right of and 0.5 m above the robot
    # at t = 0 (2, 2): a few points at the panel's scale (an arena of about 21 m across 5 in),
    # where the robot's mark would sit below right. #4 (5, 5) and #9 (8, 8) are metres away.
    def robot_marks(episode):
        ax = Figure().subplots()
        draw_trajectory(ax, scenario, episode, marker_interval_s=0.2)
        return {
            t.get_text(): (t.xyann, t.get_horizontalalignment())
            for t in _by_gid(ax, "time-mark")
            if tuple(np.round(t.xy, 9)) in {(2.0, 2.0), (2.2, 2.0)}
        }

    near = robot_marks(_episode())
    assert near["t=0 s"] == ((-3, 3), "right")
    far = _episode()
    far["true_positions"][:, 1, 0] += 10.0  # #7 10 m to the right: nothing under the mark
    assert robot_marks(far)["t=0 s"] == ((3, -3), "left")


def test_the_contact_point_is_on_the_robot_rim_towards_the_obstacle(scenario):
    # At the contact the robot is at (2.26, 2.0), #7 at (2.25, 2.24): 0.2402 m apart along
    # (-0.01, 0.24); the rim point is 0.1 m (the robot's radius) along it from the robot.
    ax = Figure().subplots()
    draw_trajectory(ax, scenario, _episode(), contacts=[CONTACT])
    (marker,) = _by_gid(ax, "contact-point")
    distance = math.hypot(-0.01, 0.24)
    expected = (2.26 - 0.1 * 0.01 / distance, 2.0 + 0.1 * 0.24 / distance)
    np.testing.assert_allclose(np.ravel(marker.get_data()), expected)
    assert "contact point" in ax.get_legend_handles_labels()[1]


def test_the_goal_tolerance_circle_is_drawn_bold_and_named_in_the_legend(scenario):
    ax = Figure().subplots()
    draw_trajectory(ax, scenario, _episode())
    (circle,) = _by_gid(ax, "goal-tolerance")
    assert circle.radius == scenario.goal_tolerance_m and tuple(circle.center) == scenario.robot.goal
    assert circle.get_linewidth() >= 1.5 and circle.get_linestyle() == "solid"
    assert "goal and its tolerance circle (0.2 m)" in ax.get_legend_handles_labels()[1]


def test_the_zoom_is_centred_on_the_robot_at_the_contact(scenario):
    fig = Figure()
    ax, zoom = fig.subplots(1, 2)
    draw_trajectory(ax, scenario, _episode(), contacts=[CONTACT], zoom_ax=zoom)
    np.testing.assert_allclose(zoom.get_xlim(), (1.26, 3.26))
    np.testing.assert_allclose(zoom.get_ylim(), (1.0, 3.0))
    assert "collision with #7 at 0.3 s" in zoom.get_title()


def test_draw_contact_zoom_alone_draws_both_discs(scenario):
    zoom = Figure().subplots()
    draw_contact_zoom(zoom, scenario, _episode(), CONTACT)
    assert len(_by_gid(zoom, "collision-robot")) == len(_by_gid(zoom, "collision-obstacle")) == 1


def test_save_trajectory_takes_panels_with_and_without_contacts(scenario, tmp_path):
    path = save_trajectory(
        tmp_path / "t.png", scenario, [("a", _episode(), "collision", [CONTACT]), ("b", _episode(), "goal")]
    )
    assert path.stat().st_size > 0


# The animation


def test_the_last_frame_states_the_collision_and_earlier_frames_do_not(scenario):
    ax = Figure().subplots()
    draw = episode_frames(ax, scenario, _episode(), title="g", contacts=[CONTACT], outcome="collision")
    draw(0)
    assert not any("collision with" in t for t in _visible_texts(ax))
    assert not any(a.get_visible() for a in _by_gid(ax, "collision-robot"))  # the contact has not begun at t = 0
    draw(T - 1)
    assert "collision with #7 at 0.3 s" in _visible_texts(ax)
    (disc,) = _by_gid(ax, "collision-robot")
    assert disc.get_visible()
    np.testing.assert_allclose(disc.center, (2.26, 2.0))


@pytest.mark.parametrize(
    ("outcome", "text"), [("goal", "goal reached (episode ends at 0.4 s)"), ("timeout", "timeout at 0.4 s")]
)
def test_the_last_frame_states_goal_or_timeout_with_the_episode_end(scenario, outcome, text):
    assert outcome_text(outcome, _episode(), PERIOD_S) == text
    ax = Figure().subplots()
    episode_frames(ax, scenario, _episode(), outcome=outcome)(T - 1)
    assert text in _visible_texts(ax)


def test_the_chosen_rollout_holds_the_last_command_over_the_time_axis(scenario):
    # From (2.3, 2) heading 0 with v = 1, omega = 1 over steps of 0.1 s: move 0.1 m along
    # heading 0 to (2.4, 2), turn to 0.1 rad, move 0.1 m along it.
    ax = Figure().subplots()
    draw = episode_frames(ax, scenario, _episode(command=(1.0, 1.0)), time_axis=np.array([0.1, 0.2]))
    draw(T - 1)
    (line,) = [ln for ln in ax.get_lines() if ln.get_label().startswith("chosen rollout")]
    np.testing.assert_allclose(
        np.column_stack(line.get_data()),
        [[2.3, 2.0], [2.4, 2.0], [2.4 + 0.1 * math.cos(0.1), 2.0 + 0.1 * math.sin(0.1)]],
        atol=1e-12,
    )
    assert line.get_label() == "chosen rollout: the command held 0.2 s"


def test_the_last_frame_labels_each_predicted_track_end_with_its_id(scenario):
    ax = Figure().subplots()
    draw = episode_frames(ax, scenario, _episode())  # H = 2 steps of the control period: the horizon is 0.2 s
    draw(0)
    assert not any(t.get_visible() and "+0.2 s" in t.get_text() for t in ax.texts)
    draw(T - 1)
    ends = {
        t.get_text(): t.xy
        for t in ax.texts
        if isinstance(t, Annotation) and t.get_visible() and "+0.2 s" in t.get_text()
    }
    assert set(ends) == {"#4 +0.2 s", "#7 +0.2 s", "#9 +0.2 s"}
    np.testing.assert_allclose(ends["#7 +0.2 s"], (2.25, 2.2 - 0.5))


def test_obstacle_discs_carry_their_radius_and_their_id_moves_with_them(scenario):
    ax = Figure().subplots()
    draw = episode_frames(ax, scenario, _episode())
    draw(0)
    discs = _by_gid(ax, "obstacle")
    assert [d.radius for d in discs] == [0.15, 0.15, 0.2]
    assert [d.get_visible() for d in discs] == [True, True, False]  # #9 absent at t = 0
    (robot,) = _by_gid(ax, "robot-footprint")
    assert robot.radius == scenario.robot.radius_m
    draw(2)
    (label,) = [t for t in ax.texts if t.get_text() == "#7"]
    np.testing.assert_allclose(label.xy, (2.25, 2.3))  # #7 at t = 0.2 s
    np.testing.assert_allclose(discs[1].center, (2.25, 2.3))


def test_a_time_axis_of_another_length_than_the_predictions_is_refused(scenario):
    with pytest.raises(ValueError, match="time_axis has 3 steps, the trace's predictions 2"):
        episode_frames(Figure().subplots(), scenario, _episode(), time_axis=np.array([0.1, 0.2, 0.3]))


def test_save_animation_reports_progress_up_to_the_total(scenario, tmp_path):
    calls = []
    path = save_animation(
        tmp_path / "e.gif",
        scenario,
        _episode(),
        "g",
        frame_every=2,
        fps=2,
        contacts=[CONTACT],
        outcome="collision",
        progress=lambda done, total: calls.append((done, total)),
    )
    # Ticks 0 and 2, then the last tick, 3, held for 2 s at 2 frames per second: 1 + 4 more.
    assert calls == [(k, 7) for k in range(1, 8)]
    assert path.read_bytes()[:6] == b"GIF89a"


def test_a_collision_without_its_contacts_states_only_when_the_episode_ended():
    assert outcome_text("collision", _episode(), PERIOD_S) == "collision (episode ends at 0.4 s)"


def test_contacts_of_an_episode_that_went_on_follow_its_outcome():
    assert (
        outcome_text("goal", _episode(), PERIOD_S, [CONTACT])
        == "goal reached (episode ends at 0.4 s); collision with #7 at 0.3 s"
    )


# Sizes for a paper: the inches of navkit.experiments.figure_style at 300 dpi


def _pixels(path):
    with Image.open(path) as image:
        return image.size


def _results(outcomes_by_planner):
    """results.json's part trials.png reads: each trial's outcome, 12 s arrivals for goals."""
    planners = {
        label: {"episodes": [{"outcome": o, "arrival_time_s": 12.0 if o == "goal" else None} for o in outcomes]}
        for label, outcomes in outcomes_by_planner.items()
    }
    return {"scenario": "case_ii", "seed": 5, "trials": 3, "planners": planners}


def test_trials_png_is_two_columns_wide_and_no_strip(tmp_path):
    # 7.0 x 2.4 in at 300 dpi: 2100 x 720 px, an aspect of 2.9 (the old strip was 5.75).
    results = _results({"a": ["goal", "collision", "goal"], "b": ["timeout", "goal", "goal"]})
    path = save_trial_chart(tmp_path / "trials.png", results, ["a", "b"])
    assert DPI == 300 and _pixels(path) == (2100, 720)


def test_the_outcome_panel_counts_successes_collisions_and_timeouts_per_planner():
    ax = Figure().subplots()
    results = _results({"a": ["goal", "collision", "goal"], "b": ["timeout", "goal", "collision"]})
    draw_outcome_counts(ax, results["planners"], ["a", "b"])
    widths = {
        outcome: [bar.get_width() for bar in ax.patches if bar.get_gid() == f"outcome-{outcome}"]
        for outcome in ("goal", "collision", "timeout")
    }
    assert widths == {"goal": [2, 1], "collision": [1, 1], "timeout": [0, 1]}  # a, then b
    assert {t.get_text() for t in ax.texts} == {"1", "2"}  # counts in their segments, none for an empty one


@pytest.mark.parametrize(
    ("panels", "with_contact", "pixels"),
    [
        # Two panels across 7 in: each arena (case_i1 is square) 3.5 - 0.45 in (the y labels' side)
        # = 3.05 in high, + 0.7 in margins, + 1.3 in zoom row, + 0.75 in legend = 5.8 in:
        # 2100 x 1740 px; without the zoom 4.5 in, 1350 px.
        (2, True, (2100, 1740)),
        (2, False, (2100, 1350)),
        # One panel in one column, 3.5 in: 3.05 + 0.7 + 1.3 + 1.45 (a one-column legend) = 6.5 in.
        (1, True, (1050, 1950)),
    ],
)
def test_trajectory_figures_have_the_column_widths_at_300_dpi(scenario, tmp_path, panels, with_contact, pixels):
    contacts = [CONTACT] if with_contact else []
    traces = [(f"p{k}", _episode(), "collision" if contacts else "goal", contacts) for k in range(panels)]
    assert _pixels(save_trajectory(tmp_path / "t.png", scenario, traces)) == pixels


@pytest.mark.parametrize("panels", [1, 2])
def test_trajectory_panel_titles_sit_below_the_figure_title(scenario, tmp_path, monkeypatch, panels):
    import navkit.experiments.figures as figures

    drawn = []
    monkeypatch.setattr(figures, "save_figure", lambda fig, path: drawn.append(fig) or path)
    # Close approaches at all three levels, so that the legend has every entry a collision brings.
    episode = _episode()
    episode["nearest_surface_m"] = np.linspace(0.3, 0.02, len(episode["time_s"]))
    traces = [(f"p{k}: collision", episode, "collision", [CONTACT]) for k in range(panels)]
    save_trajectory(tmp_path / "t.png", scenario, traces)
    (fig,) = drawn
    with paper_style():
        renderer = FigureCanvasAgg(fig).get_renderer()
        fig.draw(renderer)
        top = fig.get_suptitle() and fig._suptitle.get_window_extent(renderer)
        titles = [ax.title.get_window_extent(renderer) for ax in fig.axes if ax.get_title().startswith("p")]
    assert len(titles) == panels and top.y1 <= fig.bbox.y1
    assert all(box.y1 <= top.y0 for box in titles)  # none reaches into the figure's title


def _sweep(axes_count):
    """A one-at-a-time sweep of two planners over ``axes_count`` axes with a base point,
    with a long path name, the kind that was clipped."""
    axes = [
        {"name": f"axis_{k}", "paths": [f"cost_terms.future_clearance.weight_{k}", "robot.v_max"]}
        for k in range(axes_count)
    ]
    document = {
        "axes": axes,
        "planners": [{"label": "conventional"}, {"label": "enhanced"}],
        "seed": 7,
        "trials": 2,
        "scenario": "case_ii_paper_scale",
        "include_base": True,
    }
    summary = []
    for planner in ("conventional", "enhanced"):
        summary.append(
            {
                "planner": planner,
                "axis": "base",
                "value": None,
                "mean_arrival_time_s": 20.0,
                "ci95_arrival_time_s": [19.0, 21.0],
                "collision_rate": 0.5,
                "ci95_collision_rate": [0.1, 0.9],
            }
        )
        for axis in axes:
            for value in (0.2, 0.8):
                summary.append(
                    {
                        "planner": planner,
                        "axis": axis["name"],
                        "value": value,
                        "mean_arrival_time_s": 18.0 + value,
                        "ci95_arrival_time_s": [17.0, 19.0 + value],
                        "collision_rate": value / 2,
                        "ci95_collision_rate": [0.0, value],
                    }
                )
    return document, summary


@pytest.mark.parametrize(
    ("axes_count", "pixels"),
    # One axis in one column: 3.5 x (2.1 + 0.9) in; four in two columns, three a row: 7.0 x (2 x 2.1 + 0.9) in.
    [(1, (1050, 900)), (4, (2100, 1530))],
)
def test_summary_png_has_the_column_widths_at_300_dpi(tmp_path, axes_count, pixels):
    assert _pixels(save_sensitivity(tmp_path / "summary.png", *_sweep(axes_count))) == pixels


@pytest.mark.parametrize("axes_count", [1, 4])
def test_summary_png_titles_fit_inside_the_figure(axes_count):
    with paper_style():
        fig = sensitivity_figure(*_sweep(axes_count))
        renderer = FigureCanvasAgg(fig).get_renderer()
        fig.draw(renderer)
        wanted = {fig.get_suptitle()} | {ax.get_title() for ax in fig.axes if ax.get_visible() and ax.get_title()}
        titles = [t for t in fig.findobj(Text) if t.get_text() in wanted]
        assert len(titles) == len(wanted) >= 2
        for text in titles:
            box = text.get_window_extent(renderer)
            assert fig.bbox.x0 <= box.x0 and box.x1 <= fig.bbox.x1 and box.y1 <= fig.bbox.y1, text.get_text()


def test_summary_png_draws_the_base_unlike_any_planner(tmp_path):
    with paper_style():
        fig = sensitivity_figure(*_sweep(1))
    lines = [line for ax in fig.axes for line in ax.get_lines()]
    base = [line for line in lines if line.get_gid() == "base-line"]
    planners = [line for line in lines if line.get_gid() != "base-line" and len(line.get_xdata()) > 0]
    assert len(base) == 4  # arrival time and collision rate, for each of the two planners
    base_styles = {(line.get_linestyle(), line.get_linewidth()) for line in base}
    assert base_styles.isdisjoint({(line.get_linestyle(), line.get_linewidth()) for line in planners})
    assert "base point's value" in [t.get_text() for t in fig.legends[0].get_texts()]


# navkit compare --figure-trials


def _compare(out, *extra):
    return [
        "compare",
        str(SHORT_ROOM_FILE),  # what is tested is which figures are drawn and their size
        "--planners",
        "conventional",
        "enhanced",
        "--trials",
        "2",
        "--seed",
        "5",
        "--out",
        str(out),
        "--quiet",
        "--no-external-plugins",
        *extra,
    ]


def test_figure_trials_draws_each_trial_named_two_columns_wide(tmp_path):
    out = tmp_path / "run"
    assert main(_compare(out, "--figure-trials", "2,1")) == 0
    assert sorted(p.name for p in out.glob("trajectories_trial*.png")) == [
        "trajectories_trial1.png",
        "trajectories_trial2.png",
    ]
    for name in ("trajectories_trial1.png", "trajectories_trial2.png", "trials.png"):
        assert _pixels(out / name)[0] == 2100  # 7 in at 300 dpi: two planners, two columns


def test_figure_trials_all_draws_every_trial_and_the_default_only_the_first(tmp_path):
    out = tmp_path / "run"
    assert main(_compare(out, "--trials", "3", "--figure-trials", "all")) == 0
    assert sorted(p.name for p in out.glob("trajectories_trial*.png")) == [
        f"trajectories_trial{t}.png" for t in (1, 2, 3)
    ]
    assert main(_compare(out, "--trials", "3")) == 0  # the same run, resumed; the others' figures removed
    assert [p.name for p in out.glob("trajectories_trial*.png")] == ["trajectories_trial1.png"]


@pytest.mark.parametrize(
    ("chosen", "message"),
    [
        (
            "3",
            "--figure-trials 3: no trial 3 in a run of --trials 2; expected trial numbers 1 to 2, "
            "comma-separated, or all",
        ),
        (
            "1,2,5,0",
            "--figure-trials 1,2,5,0: no trials 5, 0 in a run of --trials 2; expected trial numbers 1 to 2, "
            "comma-separated, or all",
        ),
        ("2,2", "--figure-trials 2,2: trial 2 given more than once; name each trial once"),
    ],
)
def test_a_figure_trial_the_run_does_not_have_is_refused_before_any_work(tmp_path, capsys, chosen, message):
    out = tmp_path / "run"
    assert main(_compare(out, "--figure-trials", chosen)) == 2
    err = capsys.readouterr().err
    assert err == f"navkit: error: {message}\n"
    assert not out.exists()  # refused before the run folder


@pytest.mark.parametrize("chosen", ["1;3", "first", "1,,2", "1 3"])
def test_figure_trials_that_are_not_numbers_are_refused_by_the_parser(tmp_path, capsys, chosen):
    with pytest.raises(SystemExit) as stop:
        main(_compare(tmp_path / "run", "--figure-trials", chosen))
    assert stop.value.code == 2
    assert (
        f"argument --figure-trials: expected trial numbers separated by commas (e.g. 1,3,5) or all, found '{chosen}'"
        in capsys.readouterr().err
    )
    assert not (tmp_path / "run").exists()
