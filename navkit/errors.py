"""Errors navkit raises on bad input or misbehaving plugins.

Every error here carries a message meant for the person at the keyboard: which file,
which key, what was expected, what was found, and for unknown names the valid ones.
The command line prints the message alone, without a traceback.
"""

from __future__ import annotations

import difflib
import signal
import threading
from collections.abc import Callable, Iterable
from typing import Any


class NavkitError(Exception):
    """Base class of every error navkit raises on purpose."""


class NavkitWarning(UserWarning):
    """Something navkit accepts but that is probably not what was meant (a composition
    whose every cost weight is 0, say). The command line prints it on standard error."""


class ConfigError(NavkitError):
    """A composition or scenario file (or a dict standing for one) is malformed.

    Parameters
    ----------
    source:
        Where the configuration came from: a file path, a preset name, or ``"<dict>"``.
    key_path:
        Dotted path of the offending key, with list indices: ``cost_terms[2].gain``.
        Empty for a problem with the file as a whole.
    problem:
        What is wrong, already phrased as "expected ..., found ...".
    """

    def __init__(self, source: str, key_path: str, problem: str) -> None:
        self.source = source
        self.key_path = key_path
        self.problem = problem
        where = f"{source}: {key_path}" if key_path else source
        super().__init__(f"{where}: {problem}")


class MissingExtraError(ConfigError):
    """A component needs a module of an optional extra that is not installed.

    who: the component (``"motion model 'orca'"``); module: what failed to import
    (``"pyrvo"``); extra: the extra's name (``"crowd"``); distribution: whose extra it is
    (``"navkit"``, or a plugin's own distribution). ``navkit check-plugin`` reports the
    checks that reach it as not checked, naming :attr:`requirement`, not as failures.
    """

    def __init__(self, who: str, module: str, extra: str, distribution: str = "navkit") -> None:
        self.who, self.module, self.extra, self.distribution = who, module, extra, distribution
        # navkit is installed from its checkout (it is not on the package index); a
        # plugin's own distribution is named as its author publishes it.
        if distribution == "navkit":
            install = f'".[{extra}]" (from the checkout)'
        else:
            install = f'"{self.requirement}"'
        super().__init__(who, "", f"needs {module}, the optional extra {self.requirement}: pip install {install}")

    @property
    def requirement(self) -> str:
        """``distribution[extra]``: what to install."""
        return f"{self.distribution}[{self.extra}]"

    def __reduce__(self) -> tuple[Any, ...]:  # to cross a process boundary with its fields
        return type(self), (self.who, self.module, self.extra, self.distribution)


def missing_extra(exc: BaseException) -> MissingExtraError | None:
    """The :class:`MissingExtraError` behind ``exc``: itself, or one in its chain of causes
    (a component's error wrapped by a PluginError), or None."""
    seen: set[int] = set()
    current: BaseException | None = exc
    while current is not None and id(current) not in seen:
        if isinstance(current, MissingExtraError):
            return current
        seen.add(id(current))
        current = current.__cause__ or current.__context__
    return None


class UnknownComponentError(NavkitError, LookupError):
    """A component name that no plugin registered."""

    def __init__(self, kind: str, name: str, valid: Iterable[str]) -> None:
        self.kind = kind
        self.name = name
        self.valid = sorted(valid)
        super().__init__(
            f"unknown {kind.replace('_', ' ')} {name!r}"
            f"{did_you_mean(name, self.valid)}; valid names: {', '.join(self.valid) or '(none registered)'}"
        )


class RunStop(BaseException):
    """Raised by navkit itself, from a signal handler, to stop a run wherever it is, inside a
    plugin's code too: SIGINT or SIGTERM, or a wall-clock budget that ran out
    (:mod:`navkit.sim.budget`). Never a plugin's fault: every guard around plugin code lets it
    pass unchanged. A BaseException, so that a plugin's ``except Exception`` cannot swallow it."""


class PluginError(NavkitError):
    """A plugin failed: it could not be imported, it registered something invalid,
    two plugins claimed one name, or a component raised or returned a bad value."""


class SignalStop(RunStop, KeyboardInterrupt):
    """A SIGINT or SIGTERM that reached navkit's handler (:func:`stop_on_signal`): the
    user's stop, never a plugin's. ``name`` is the signal's, ``status`` the exit status
    (128 + its number: 130 for SIGINT, 143 for SIGTERM). A KeyboardInterrupt too, so that
    code that stops on Ctrl-C stops on it."""

    def __init__(self, name: str, status: int) -> None:
        super().__init__(name)
        self.name, self.status = name, status


def stop_on_signal(signum: int, frame: object) -> None:
    """navkit's signal handler: raise :class:`SignalStop`. While it holds SIGINT, a bare
    KeyboardInterrupt can only have been raised by code (see :func:`is_stop`)."""
    raise SignalStop(signal.Signals(signum).name, 128 + signum)


def is_stop(exc: BaseException) -> bool:
    """Whether ``exc``, caught around a plugin's code, is a stop to let through rather than
    the plugin's to name: navkit's own (:class:`RunStop`: a signal, a budget run out) or a
    KeyboardInterrupt that may be the user's. A bare KeyboardInterrupt is code's where no signal
    can have raised it: outside the main thread (a Dask worker's task), where SIGINT is
    ignored (a pool's worker process), or while :func:`stop_on_signal` holds SIGINT (the
    command line). Elsewhere (navkit used as a library, Python's own handler) it cannot be
    told apart from Ctrl-C, and is taken as the user's."""
    if isinstance(exc, RunStop):
        return True
    if not isinstance(exc, KeyboardInterrupt):
        return False
    if threading.current_thread() is not threading.main_thread():
        return False
    return signal.getsignal(signal.SIGINT) not in (signal.SIG_IGN, stop_on_signal)


def stop_within(exc: BaseException) -> BaseException | None:
    """The stop (:func:`is_stop`) that ``exc`` stands for, or None. A signal handler that
    raises while compiled code is handing back its result (numba's dispatcher, a C
    extension) makes CPython raise SystemError("... returned a result with an exception
    set") with the handler's exception as its cause: the stop, not the plugin's error."""
    if is_stop(exc):
        return exc
    if isinstance(exc, SystemError) and exc.__cause__ is not None and is_stop(exc.__cause__):
        return exc.__cause__
    return None


def plugin_failure(who: str, method: str, exc: BaseException, at: str = "") -> PluginError:
    """The PluginError for ``exc``, raised by a plugin's code in ``method`` (``who`` names
    the component: ``"cost term 'risk' (plugin 'navkit')"``; ``at``: ``" at t=1.200 s"``):
    a ``sys.exit``, a BaseException of the plugin's own, or an ordinary exception (kept as
    the cause). The caller lets a stop through first (:func:`is_stop`)."""
    if isinstance(exc, SystemExit):
        error = PluginError(
            f"{who} called sys.exit({exc.code!r}) in {method}{at}; a component must return or raise, never end the "
            "process"
        )
    elif not isinstance(exc, Exception):
        error = PluginError(f"{who} in {method}{at}: {raised_text(exc)}")
    else:
        error = PluginError(f"{who} raised in {method}{at}: {type(exc).__name__}: {exc}")
    error.__cause__ = exc if isinstance(exc, Exception) else None
    error.__suppress_context__ = True
    return error


def raised_text(exc: BaseException) -> str:
    """What a plugin's exception says, for a message that names the plugin: ``ValueError:
    bad`` for an ordinary exception; for one that would end the process or bypass every
    ``except Exception`` (``SystemExit``, ``GeneratorExit``, a ``BaseException`` of its
    own), what it is and that a component must return or raise an ordinary error."""
    if isinstance(exc, SystemExit):
        return f"called sys.exit({exc.code!r}); a plugin must return or raise, never end the process"
    if isinstance(exc, KeyboardInterrupt):
        return (
            "raised KeyboardInterrupt, and no signal did (no Ctrl-C reached navkit); a plugin must raise an "
            "ordinary error"
        )
    if not isinstance(exc, Exception):
        return (
            f"raised {type(exc).__name__}: {exc} (a BaseException, not an Exception: a plugin must raise an "
            "ordinary error)"
        )
    return f"{type(exc).__name__}: {exc}"


def did_you_mean(name: str, valid: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` for the closest valid name, or ``""`` if none is close."""
    close = difflib.get_close_matches(name, list(valid), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def plugin_call(
    who: str,
    method: str,
    now: float | None,
    fn: Callable[..., Any],
    *args: Any,
    passes: tuple[type[BaseException], ...] = (PluginError,),
) -> Any:
    """``fn(*args)``: a plugin's code, named ``who`` in errors (``"sensor 'noisy' (plugin
    'navkit')"``), in ``method`` at ``now`` [s] (None: before the episode's ticks). A stop
    goes on (:func:`stop_within`: also one that reached compiled code), and so do the errors of ``passes``; anything
    else it raises, ``sys.exit`` and BaseExceptions included, is a PluginError naming it
    (:func:`plugin_failure`)."""
    try:
        return fn(*args)
    except passes:
        raise
    except BaseException as exc:
        stop = stop_within(exc)
        if stop is exc:
            raise
        if stop is not None:
            raise stop from None
        error = plugin_failure(who, method, exc, "" if now is None else f" at t={now:.3f} s")
        raise error from error.__cause__  # the cause plugin_failure chose (none for a BaseException of a plugin's own)


class RunInterrupted(NavkitError):
    """The run was stopped by a signal; ``status`` is the exit status (130 for SIGINT,
    143 for SIGTERM) and the message says what was saved and how to resume."""

    def __init__(self, message: str, status: int) -> None:
        super().__init__(message)
        self.status = status
