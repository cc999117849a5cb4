"""Wall-clock budgets of an episode: a run whose tick or episode takes longer than its
budget stops, naming the part that took the time (``--tick-timeout``,
``--episode-timeout``; docs/sweeps.md, "Time budgets").

A budget never changes a result: it only stops a run that exceeds it. With one set, the
episode times each of its parts, two clock readings per component call
(:attr:`navkit.local_planner.LocalPlanner.stage_clock`, :meth:`EpisodeWatch.call`): the
planner's components, the sensors, the reactive crowds' motion models and the observers'
tick hook; what is left of a tick is navkit's own work (the simulator, the checks of what
components return).

Two ways a budget is enforced:

- after each tick, from the clock: a tick (or the episode so far) longer than its budget
  stops the run. This works everywhere, but only once the tick ends;
- while the tick runs, by a timer signal (``signal.setitimer``, SIGALRM) armed for what is
  left of the budget, which interrupts a component that never returns (a ``time.sleep``,
  a loop in Python). Only where signals reach: an episode run in a process's main thread
  (``navkit run``, ``compare`` and ``sweep`` with one job or with local worker processes)
  on a system with ``setitimer`` (not Windows), and only while no other real-time timer is
  armed. Episodes on Dask run in a worker's thread, where signals do not reach: there the
  budget is checked after each tick only. A component stuck inside C code that does not
  return to the interpreter cannot be interrupted even in the main thread.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from navkit.errors import NavkitError, RunStop

#: The longest budget [s] the timer signal is armed for (about 11 days; setitimer refuses
#: far longer ones); a longer one is checked after each tick only.
LONGEST_TIMER_S = 1e6
#: How navkit's own work in a tick is named: everything no component's call took.
NAVKIT_OWN = "navkit's own work (the simulator and its checks of the components' outputs)"


@dataclass(frozen=True)
class Budget:
    """The wall-clock budgets of one episode [s]: ``tick_s`` for each tick (sensing,
    planning, the reactive crowds' step, the observers and the simulator's step together),
    ``episode_s`` for the whole episode. None: no budget. Each must be finite and > 0."""

    tick_s: float | None = None
    episode_s: float | None = None
    #: The clock [s] the parts are timed with: ``time.perf_counter``, the wall clock. Any
    #: other (a test's own) turns the timer signal off, which runs on the wall clock: a
    #: budget is then checked when each tick ends, and only from this clock.
    clock: Callable[[], float] = field(default=time.perf_counter, compare=False, repr=False)

    def __post_init__(self) -> None:
        for name, flag in (("tick_s", "--tick-timeout"), ("episode_s", "--episode-timeout")):
            value = getattr(self, name)
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise NavkitError(
                    f"Budget: {name} ({flag}): expected a finite number of seconds > 0, or None, found {value!r}"
                )

    @property
    def active(self) -> bool:
        """Whether any budget is set."""
        return self.tick_s is not None or self.episode_s is not None


class BudgetExceeded(NavkitError):
    """A tick or an episode took longer than its budget. The message names the episode, the
    tick's instant, the budget, how long it took and the part that took the most of it."""


class BudgetAlarm(RunStop):
    """Raised by the timer signal inside whatever the episode is running when its budget
    runs out; :func:`navkit.sim.episode.run_episode` turns it into :class:`BudgetExceeded`."""


def _seconds(value: float) -> str:
    return f"{value:.3f} s"


def _add(into: dict[str, float], times: Mapping[str, float]) -> dict[str, float]:
    """``into`` with each part's seconds of ``times`` added to its own (returned)."""
    for name, seconds in times.items():
        into[name] = into.get(name, 0.0) + seconds
    return into


def _planner_parts(planner: Any) -> dict[str, float]:
    """The seconds of ``planner``'s stage times so far, each under its component's name
    (:meth:`~navkit.local_planner.LocalPlanner.stage_component`); its ``checks`` are navkit's
    own work, part of what no component took."""
    parts: dict[str, float] = {}
    for stage, seconds in planner.stage_times.items():
        if stage != "checks":
            _add(parts, {planner.stage_component(stage): seconds})
    return parts


def _can_use_timer_signal() -> bool:
    """Whether a SIGALRM timer can interrupt this episode: the main thread, a system with
    setitimer, and no real-time timer armed already (someone else's)."""

    if not hasattr(signal, "setitimer") or threading.current_thread() is not threading.main_thread():
        return False
    return signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)


class Untimed:
    """The watch of an episode without a budget (:data:`UNTIMED`): each part runs as it is,
    untimed; the methods of :class:`EpisodeWatch` that an episode calls, doing nothing."""

    def call(self, name: str, fn: Callable[..., Any], *args: Any) -> Any:
        """``fn(*args)``."""
        return fn(*args)

    def begin_tick(self, now_s: float) -> None:
        pass

    def planning(self, planner: Any) -> None:
        pass

    def planned(self, planner: Any) -> None:
        pass

    def end_tick(self) -> None:
        pass


UNTIMED = Untimed()


class EpisodeWatch:
    """The clock of one episode under a :class:`Budget` (see the module's docstring).

    episode: how the episode is named in a message (``"case_ii, planner 'enhanced', seed
    10"``). clock: seconds, monotonic (``time.perf_counter``). Use :meth:`start` and
    :meth:`stop` around the episode, :meth:`begin_tick` and :meth:`end_tick` around each
    tick, :meth:`call` around each component call outside the planner, and
    :meth:`planned` after each :meth:`~navkit.local_planner.LocalPlanner.plan`.
    """

    def __init__(self, budget: Budget, episode: str, clock: Callable[[], float] | None = None) -> None:
        self.budget = budget
        self.episode = episode
        self.clock = budget.clock if clock is None else clock
        #: Seconds each part took in this tick, and in the episode before this tick, by name.
        self.tick_times: dict[str, float] = {}
        self.episode_times: dict[str, float] = {}
        self.ticks = 0
        self.tick_now_s: float | None = None
        self._tick_started = 0.0
        self._started = self.clock()
        self._planner: Any = None  # the planner while its plan() runs, for its stage times so far
        self._signal = False  # whether the timer signal is in use
        self._live = False
        self._armed_for = ""
        self._previous_handler: Any = None

    # --- the timer signal -------------------------------------------------------------

    def start(self) -> None:
        """Start the episode's clock; arm the timer signal where it can be used."""

        self._started = self.clock()
        self._signal = self.clock is time.perf_counter and _can_use_timer_signal()
        if self._signal:
            self._previous_handler = signal.signal(signal.SIGALRM, self._on_alarm)
        self._live = True
        if self.budget.episode_s is not None:
            self._arm(self.budget.episode_s, "episode")

    def stop(self) -> None:
        """Disarm the timer and give SIGALRM its previous handler back (idempotent)."""

        self._live = False  # first: an alarm from here on is ignored
        if self._signal:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, self._previous_handler)
            self._signal = False

    def _on_alarm(self, signum: int, frame: Any) -> None:
        if self._live:
            raise BudgetAlarm(self._armed_for)

    def _arm(self, seconds: float, what: str) -> None:
        if not self._signal:
            return

        if seconds > LONGEST_TIMER_S:  # beyond what setitimer takes: the check after each tick only
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            return
        self._armed_for = what
        signal.setitimer(signal.ITIMER_REAL, max(seconds, 1e-6))

    def _episode_left_s(self) -> float:
        return math.inf if self.budget.episode_s is None else self.budget.episode_s - (self.clock() - self._started)

    # --- ticks and parts --------------------------------------------------------------

    def begin_tick(self, now_s: float) -> None:
        """A tick at ``now_s`` [s, simulated] starts."""
        if self.ticks == 0:  # parts timed before the first tick (the obstacle motion, generated) count too
            _add(self.episode_times, self.tick_times)
        self.tick_now_s = now_s
        self.tick_times = {}
        self._tick_started = self.clock()
        if self.budget.tick_s is not None:
            left = self._episode_left_s()
            if left < self.budget.tick_s:
                self._arm(left, "episode")
            else:
                self._arm(self.budget.tick_s, "tick")

    def call(self, name: str, fn: Callable[..., Any], *args: Any) -> Any:
        """``fn(*args)``, its time added to part ``name`` (even when it raises)."""
        started = self.clock()
        try:
            return fn(*args)
        finally:
            self.tick_times[name] = self.tick_times.get(name, 0.0) + self.clock() - started

    def planning(self, planner: Any) -> None:
        """``planner.plan`` is about to run (its stage times count if the budget runs out in it)."""
        self._planner = planner

    def planned(self, planner: Any) -> None:
        """``planner.plan`` returned: its stage times, each under its component's name."""
        self._planner = None
        _add(self.tick_times, _planner_parts(planner))

    def end_tick(self) -> None:
        """The tick ended: raise :class:`BudgetExceeded` if it, or the episode so far, took
        longer than its budget."""
        took = self.clock() - self._tick_started
        self.ticks += 1
        _add(self.episode_times, self.tick_times)
        tick_times, self.tick_times = self.tick_times, {}
        if self.budget.tick_s is not None and took > self.budget.tick_s:
            raise BudgetExceeded(self._tick_text(took, tick_times, stopped=False))
        if self.budget.episode_s is not None and self.clock() - self._started > self.budget.episode_s:
            raise BudgetExceeded(self._episode_text(self.clock() - self._started, self.episode_times, stopped=False))
        if self.budget.tick_s is not None:  # between ticks, only the episode's budget runs
            left = self._episode_left_s()
            if math.isinf(left):
                self._arm_off()
            else:
                self._arm(left, "episode")

    def _arm_off(self) -> None:
        if self._signal:
            signal.setitimer(signal.ITIMER_REAL, 0.0)

    def overrun(self, alarm: BudgetAlarm) -> BudgetExceeded:
        """The error for a timer signal that stopped the episode (call :meth:`stop` first)."""
        now = self.clock()
        tick_times = dict(self.tick_times)
        if self._planner is not None:  # stopped inside plan(): what its components took so far
            _add(tick_times, _planner_parts(self._planner))
        if str(alarm) == "tick":
            return BudgetExceeded(self._tick_text(now - self._tick_started, tick_times, stopped=True))
        episode_times = _add(dict(self.episode_times), tick_times)
        return BudgetExceeded(self._episode_text(now - self._started, episode_times, stopped=True))

    # --- messages ---------------------------------------------------------------------

    @staticmethod
    def _slowest(times: Mapping[str, float], took: float) -> str:
        """``"cost term 'x' (plugin 'p'), 0.400 s"``: the part that took the most of ``took``
        [s], navkit's own work (what no part took) included."""
        parts = dict(times)
        parts[NAVKIT_OWN] = max(0.0, took - sum(times.values()))
        name = max(parts, key=parts.__getitem__)
        return f"{name}, {_seconds(parts[name])}"

    def _tick_text(self, took: float, times: Mapping[str, float], stopped: bool) -> str:
        budget = f"{self.budget.tick_s:g} s (--tick-timeout)"
        what = (
            f"ran past its budget of {budget} and was stopped after {_seconds(took)}"
            if stopped
            else f"took {_seconds(took)}, more than its budget of {budget}"
        )
        return (
            f"{self.episode}: the tick at t={self.tick_now_s:.3f} s {what}; "
            f"the most of it: {self._slowest(times, took)}"
        )

    def _episode_text(self, took: float, times: Mapping[str, float], stopped: bool) -> str:
        budget = f"{self.budget.episode_s:g} s (--episode-timeout)"
        ticks = f"{self.ticks} whole tick{'' if self.ticks == 1 else 's'}"
        at = (
            f"in the tick at t={self.tick_now_s:.3f} s, after {ticks}"
            if self.tick_now_s is not None
            else "before its first tick"
        )
        what = (
            f"ran past its budget of {budget} and was stopped {at}"
            if stopped
            else f"took {_seconds(took)} by the end of the tick at t={self.tick_now_s:.3f} s ({ticks}), "
            f"more than its budget of {budget}"
        )
        return f"{self.episode}: the episode {what}; the most of it: {self._slowest(times, took)}"
