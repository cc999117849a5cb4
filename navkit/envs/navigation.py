"""A navkit scenario as a Gymnasium environment: the robot's commands are the actions.

Each step is one control tick of :class:`navkit.sim.episode.Episode`, the episode that
``navkit run`` drives with a local planner, so the motion, sensors, contact tests, time
limit and metrics are navkit's own rules, written once. The environment keeps a local
planner of its own (``planner``, default ``enhanced``) and runs it every tick. It gives
the tick's dynamic window and candidates, which the actions are read against, and its
decision is what the episode's metrics and contact records describe. ``info`` carries
the planner's own command, so the planner can act as a baseline policy.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navkit.assembly.loading import load_plugins
from navkit.assembly.registry import ComponentRegistry
from navkit.errors import ConfigError
from navkit.experiments.compare import local_planner_for
from navkit.local_planner import LocalPlanner
from navkit.plugin.components import MAX_CANDIDATES
from navkit.plugin.explanation import Decision
from navkit.plugin.obstacles import ObstacleObservations
from navkit.plugin.robot import RobotState
from navkit.sim.episode import Episode, check_truth
from navkit.sim.scenario import Scenario, load_scenario

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as exc:  # pragma: no cover - the message is the point
    raise ImportError(
        'navkit.envs needs gymnasium, the optional extra navkit[gym]: pip install ".[gym]" (from the checkout)'
    ) from exc

#: The id :func:`navkit.envs.register` gives the environment.
ENV_ID = "navkit/Navigation-v0"
#: What each obstacle slot of an observation holds, in order.
OBSTACLE_FIELDS = ("dx_m", "dy_m", "vx_m_s", "vy_m_s", "radius_m", "present")
#: The robot's part of an observation, in order.
ROBOT_FIELDS = ("x_m", "y_m", "theta_rad", "v_m_s", "omega_rad_s", "goal_x_m", "goal_y_m")
ACTIONS = ("velocity", "candidate")


def observation_layout(max_obstacles: int) -> list[str]:
    """The name of each entry of an observation vector, in order:
    :data:`ROBOT_FIELDS`, then :data:`OBSTACLE_FIELDS` for each of ``max_obstacles`` slots
    (``obstacle0.dx_m``, ...)."""
    return [*ROBOT_FIELDS, *(f"obstacle{k}.{name}" for k in range(max_obstacles) for name in OBSTACLE_FIELDS)]


@dataclass(frozen=True)
class RewardInputs:
    """What a reward function reads after a step.

    episode: the episode (its ``metrics``, ``state``, ``goal``, ``now_s``); before: the
    robot's state before the step; command: the (v [m/s], omega [rad/s]) executed;
    nearest_m: the least surface distance [m] to any obstacle or wall over the step;
    outcome: ``"goal"``, ``"collision"`` or ``"timeout"`` if the step ended the episode
    (``"collision"`` also for a contact that did not end it), else ``""``.
    """

    episode: Episode
    before: RobotState
    command: tuple[float, float]
    nearest_m: float
    outcome: str


def crowdnav_reward(inputs: RewardInputs) -> float:
    """CrowdNav's reward (Chen et al. 2019, ``crowd_sim.py``): +1 on reaching the goal,
    -0.25 on a collision, and while closer than 0.2 m to someone (surface to surface)
    (d - 0.2) x 0.5 x dt; 0 otherwise."""
    if inputs.outcome == "goal":
        return 1.0
    if inputs.outcome == "collision":
        return -0.25
    if inputs.nearest_m < 0.2:
        return (inputs.nearest_m - 0.2) * 0.5 * inputs.episode.dt
    return 0.0


class NavigationEnv(gymnasium.Env):  # type: ignore[misc]
    """A navkit scenario as a Gymnasium environment.

    scenario: a scenario name or file; planner: the local planner (a preset or composition
    file) whose window and candidates the actions are read against; action: ``"velocity"``
    (a Box of (v [m/s], omega [rad/s]) over the robot's limits, clipped each tick into the
    dynamic window) or ``"candidate"`` (a Discrete index into the tick's candidates, an
    index past this tick's last read as the last); reward: a function of
    :class:`RewardInputs` (default :func:`crowdnav_reward`); max_obstacles: the obstacle
    slots of an observation (default: the scenario's obstacle count, at least 1);
    registry: the components (default: every installed plugin's).

    Seeding: ``reset(seed=s)`` runs the trial of seed s, the obstacle motion of ``navkit
    run SCENARIO --seed s`` and of the ``compare`` trial with that seed; a ``reset()``
    without a seed draws the next trial's seed from the environment's generator, so a
    sequence of resets after one seeded reset is the same for every policy.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        scenario: str | Path = "case_ii",
        planner: str | Path = "enhanced",
        *,
        action: str = "velocity",
        reward: Callable[[RewardInputs], float] | None = None,
        max_obstacles: int | None = None,
        registry: ComponentRegistry | None = None,
    ) -> None:
        if action not in ACTIONS:
            raise ConfigError("NavigationEnv", "action", f"expected one of {', '.join(ACTIONS)}, found {action!r}")
        self.registry = registry if registry is not None else load_plugins().registry
        self.scenario: Scenario = load_scenario(scenario, self.registry)
        limits = self.scenario.robot.limits
        self.planner: LocalPlanner = local_planner_for(str(planner), self.scenario, self.registry)
        self.action_mode = action
        self.reward_function = reward if reward is not None else crowdnav_reward
        count = sum(len(g.positions) or (g.count or 0) for g in self.scenario.obstacles)
        self.max_obstacles = max_obstacles if max_obstacles is not None else max(1, count)
        if not (isinstance(self.max_obstacles, int) and self.max_obstacles >= 1):
            raise ConfigError("NavigationEnv", "max_obstacles", f"expected an integer >= 1, found {max_obstacles!r}")
        size = len(ROBOT_FIELDS) + len(OBSTACLE_FIELDS) * self.max_obstacles
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float64)
        if action == "velocity":
            low = np.array([limits.v_min, -limits.omega_max])
            high = np.array([limits.v_max, limits.omega_max])
            self.action_space = spaces.Box(low, high, dtype=np.float64)
        else:  # the generator's most candidates, where it says (dwa_grid does), else navkit's bound
            most = getattr(self.planner.trajectory_generator, "most_candidates", MAX_CANDIDATES)
            self.action_space = spaces.Discrete(int(most))
        self.episode: Episode | None = None
        self.decision: Decision | None = None
        self._previous: ObstacleObservations | None = None

    # --- the Gymnasium API ------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float64], dict[str, Any]]:
        super().reset(seed=seed)
        trial_seed = seed if seed is not None else int(self.np_random.integers(0, 2**31 - 1))
        self.episode = Episode(self.scenario, self.registry, seed=trial_seed, record=False)
        self.planner.reset(trial_seed)
        check_truth(self.planner, self.episode)
        self._previous = None
        return self._observe(), self._info()

    def step(self, action: Any) -> tuple[NDArray[np.float64], float, bool, bool, dict[str, Any]]:
        episode, decision = self.episode, self.decision
        if episode is None or decision is None:
            raise RuntimeError("call reset() before step()")
        command = self._command(action, decision)
        before = episode.state
        episode.step(command, decision)
        metrics = episode.metrics
        outcome = metrics.outcome if episode.done else ("collision" if metrics.in_contact else "")
        reward = float(self.reward_function(RewardInputs(episode, before, command, episode.last_nearest_m, outcome)))
        terminated = episode.done and metrics.outcome in ("goal", "collision")
        truncated = episode.done and not terminated
        if episode.done:
            observation = self._observation(episode.state, self._previous or ObstacleObservations.empty(episode.now_s))
            self.decision = None
            info = {"outcome": metrics.outcome, "metrics": metrics.as_dict(), "command": np.array(command)}
        else:
            observation = self._observe()
            info = {**self._info(), "command": np.array(command)}
        return observation, reward, terminated, truncated, info

    # --- the parts ----------------------------------------------------------------------------

    def _observe(self) -> NDArray[np.float64]:
        """Sense this tick, let the environment's planner plan on it, and build the observation."""
        episode = self.episode
        assert episode is not None
        observed = episode.observe()
        self.decision = self.planner.plan(episode.state, episode.goal, observed, now_s=episode.now_s)
        observation = self._observation(episode.state, observed)
        self._previous = observed
        return observation

    def _observation(self, state: RobotState, observed: ObstacleObservations) -> NDArray[np.float64]:
        """The vector of :func:`observation_layout`: the robot and goal, then the nearest
        ``max_obstacles`` observed obstacles (by centre distance), each relative to the
        robot, with its velocity from its last two observations (0 when first seen)."""
        episode = self.episode
        assert episode is not None
        out = np.zeros(self.observation_space.shape, dtype=np.float64)
        out[: len(ROBOT_FIELDS)] = (state.x, state.y, state.theta, state.v, state.omega, *episode.goal)
        if len(observed) == 0:
            return out
        offsets = observed.positions - np.array([state.x, state.y])
        order = np.argsort(np.hypot(offsets[:, 0], offsets[:, 1]), kind="stable")[: self.max_obstacles]
        velocities = np.zeros_like(observed.positions)
        previous = self._previous
        if previous is not None and len(previous) and observed.time_s > previous.time_s:
            # ids are unique per tick: match them without a loop over obstacles
            _, now_rows, then_rows = np.intersect1d(observed.ids, previous.ids, return_indices=True)
            step = observed.positions[now_rows] - previous.positions[then_rows]
            velocities[now_rows] = step / (observed.time_s - previous.time_s)
        slots = np.column_stack([offsets[order], velocities[order], observed.radii[order], np.ones(len(order))])
        start = len(ROBOT_FIELDS)
        out[start : start + slots.size] = slots.ravel()
        return out

    def _info(self) -> dict[str, Any]:
        decision, episode = self.decision, self.episode
        assert decision is not None and episode is not None
        return {
            "planner_command": np.array(decision.command, dtype=np.float64),
            "planner_index": decision.index,
            "candidates": np.array(decision.explanation.candidates),
            "admissible": np.array(decision.explanation.admissible),
            "window": np.array(
                [decision.window.v_low, decision.window.v_high, decision.window.omega_low, decision.window.omega_high]
            ),
            "now_s": episode.now_s,
        }

    def _command(self, action: Any, decision: Decision) -> tuple[float, float]:
        """The (v, omega) an action stands for this tick: a velocity clipped into the
        dynamic window, or a candidate's first command."""
        if self.action_mode == "velocity":
            v, omega = (float(a) for a in np.asarray(action, dtype=np.float64).reshape(2))
            if not (math.isfinite(v) and math.isfinite(omega)):
                raise ValueError(f"action {action!r}: expected a finite (v, omega)")
            window = decision.window
            return (min(max(v, window.v_low), window.v_high), min(max(omega, window.omega_low), window.omega_high))
        candidates = decision.explanation.candidates
        index = min(int(action), len(candidates) - 1)
        return (float(candidates[index, 0]), float(candidates[index, 1]))
