"""The dynamic window: the velocities reachable within one control period.

Fox, Burgard and Thrun (1997): the window is the box of (v, omega) reachable from the
current velocity under the acceleration limits in one control period, intersected with
the robot's speed and turn-rate bounds. Candidates are a grid over that box, with the
current velocity and omega = 0 added where reachable (see DynamicWindow.sample).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from navkit.plugin.robot import RobotLimits, RobotState


@dataclass(frozen=True)
class DynamicWindow:
    """The reachable velocity box for one tick.

    v_low, v_high [m/s]; omega_low, omega_high [rad/s]. Always non-empty:
    ``v_low <= v_high`` and ``omega_low <= omega_high``.
    """

    v_low: float
    v_high: float
    omega_low: float
    omega_high: float

    @classmethod
    def reachable(cls, state: RobotState, limits: RobotLimits, control_period_s: float) -> DynamicWindow:
        """The window reachable from ``state`` in ``control_period_s`` seconds.

        A state whose velocity lies further outside the limits than one period can
        mend (a robot placed moving too fast) gets a window collapsed onto the nearest
        bound on that axis: commands always respect the limits, and the window is
        never empty.
        """
        if not (control_period_s > 0 and np.isfinite(control_period_s)):
            raise ValueError(f"control_period_s: expected a positive number of seconds, found {control_period_s!r}")
        dv = limits.linear_acceleration * control_period_s
        dw = limits.angular_acceleration * control_period_s
        v_low, v_high = _intersect(state.v - dv, state.v + dv, limits.v_min, limits.v_max)
        w_low, w_high = _intersect(state.omega - dw, state.omega + dw, -limits.omega_max, limits.omega_max)
        return cls(v_low, v_high, w_low, w_high)

    @classmethod
    def whole_box(cls, limits: RobotLimits) -> DynamicWindow:
        """Every velocity the limits allow, [v_min, v_max] x [-omega_max, omega_max], with
        no acceleration bound: Hahn 2025's Eq. 4 as printed (an ideal actuator that reaches
        any command within one control period)."""
        return cls(limits.v_min, limits.v_max, -limits.omega_max, limits.omega_max)

    def sample(
        self, linear_samples: int, angular_samples: int, current: tuple[float, float] | None = None
    ) -> NDArray[np.float64]:
        """Candidate velocity pairs on a grid over the window.

        Each axis holds ``linear_samples`` (``angular_samples``) evenly spaced values with
        the endpoints (one sample: the window's middle), plus, where the window contains
        them, the current velocity ``current`` = (v, omega) and omega = 0, so that keeping
        the present command and driving straight are always candidates whatever the
        sample counts. Returns (K, 2) [v m/s, omega rad/s], rows ordered by v then omega,
        no duplicates; read-only, and shared by the calls with the same window, counts and
        current velocity (the last few grids are cached: a window that stays put, such as
        the whole box of the limits, is sampled once).
        """
        if linear_samples < 1 or angular_samples < 1:
            raise ValueError(f"samples per axis must be at least 1, found {linear_samples} x {angular_samples}")
        now = (None, None) if current is None else (float(current[0]), float(current[1]))
        return _grid(self.v_low, self.v_high, self.omega_low, self.omega_high, linear_samples, angular_samples, *now)

    def brake(self) -> tuple[float, float]:
        """The emergency command: slow towards standstill and stop turning as fast as the
        limits allow, i.e. the speed and the turn rate in the window nearest 0 (a reversing
        robot brakes towards 0 too, never faster backwards)."""
        return float(np.clip(0.0, self.v_low, self.v_high)), float(np.clip(0.0, self.omega_low, self.omega_high))

    def contains(self, v: float, omega: float, tolerance: float = 1e-9) -> bool:
        """Whether (v, omega) lies in the window, within ``tolerance``."""
        return (self.v_low - tolerance <= v <= self.v_high + tolerance) and (
            self.omega_low - tolerance <= omega <= self.omega_high + tolerance
        )


@functools.lru_cache(maxsize=8)
def _grid(
    v_low: float,
    v_high: float,
    w_low: float,
    w_high: float,
    linear_samples: int,
    angular_samples: int,
    v_now: float | None,
    w_now: float | None,
) -> NDArray[np.float64]:
    v = _axis(v_low, v_high, linear_samples, [] if v_now is None else [v_now])
    w = _axis(w_low, w_high, angular_samples, [0.0] + ([] if w_now is None else [w_now]))
    vv, ww = np.meshgrid(v, w, indexing="ij")
    grid = np.column_stack([vv.ravel(), ww.ravel()])
    grid.setflags(write=False)
    return grid


def _axis(low: float, high: float, samples: int, extra: list[float]) -> NDArray[np.float64]:
    grid = np.linspace(low, high, samples) if samples > 1 else np.array([(low + high) / 2])
    inside = [x for x in extra if low <= x <= high]
    return np.unique(np.concatenate([grid, inside]))


def _intersect(low: float, high: float, bound_low: float, bound_high: float) -> tuple[float, float]:
    lo, hi = max(low, bound_low), min(high, bound_high)
    if lo <= hi:
        return lo, hi
    # The current velocity is further outside the limits than one period can mend:
    # a command must still respect the limits, so the window collapses onto the bound.
    nearest = bound_high if low > bound_high else bound_low
    return nearest, nearest
