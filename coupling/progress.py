"""Progress report for a run over simulated time.

On a terminal a tqdm bar over simulated time shows the time reached, steps/s, particle-steps/s
and the ETA. Without a terminal (CI, batch jobs, ``> file``) one log line is written every
``log_interval_s`` seconds of wall time instead, because a redrawn bar would fill a log file
with carriage returns.

:meth:`Progress.update` is meant to be called every time step; it reads the clock once and
returns at once unless a refresh is due (every 0.2 s on a terminal, every ``log_interval_s``
otherwise), so its cost is well below a microsecond-scale SPH step.
"""

from __future__ import annotations

import logging
import sys
import time as _time
from types import TracebackType

__all__ = ["Progress"]

_BAR_REFRESH_S = 0.2
"""Wall time between progress-bar redraws [s]."""


def _format_rate(value: float) -> str:
    return f"{value:.3g}"


class Progress:
    """Report how far a run has come in simulated time.

    Parameters
    ----------
    t_end
        Simulated end time [s].
    t_start
        Simulated start time [s] (the checkpoint time when resuming). Percentages and the ETA
        refer to the span ``t_start`` to ``t_end``.
    particles
        Number of particles, for particle-steps/s (see :meth:`update` when it changes).
    log
        Logger for the periodic lines (no terminal) and the closing summary; ``None`` to log
        nothing.
    log_interval_s
        Wall time between log lines when there is no terminal [s].
    tty
        Force the terminal (``True``) or log (``False``) behaviour; ``None`` asks
        ``sys.stderr.isatty()``.
    """

    def __init__(
        self,
        t_end: float,
        t_start: float = 0.0,
        *,
        particles: int,
        log: logging.Logger | None,
        log_interval_s: float = 10.0,
        tty: bool | None = None,
    ) -> None:
        self.t_end = float(t_end)
        self.t_start = float(t_start)
        self.particles = int(particles)
        self.log = log
        self.log_interval_s = float(log_interval_s)
        self.tty = _stderr_is_tty() if tty is None else bool(tty)
        now = _time.monotonic()
        self._wall_start = now
        self._last_refresh = now
        self._time = self.t_start
        self._step: int | None = None
        self._first_step: int | None = None
        # Rates are measured over the interval since the previous refresh (the time step and
        # the particle count may change during a run); these hold that interval's start.
        self._mark_wall = now
        self._mark_time = self.t_start
        self._mark_step: int | None = None
        self._particle_steps = 0.0
        self._mark_particle_steps = 0.0
        self._closed = False
        self._bar = None
        if self.tty:
            from tqdm import tqdm

            self._bar = tqdm(
                total=self._span,
                unit="s",
                file=sys.stderr,
                dynamic_ncols=True,
                mininterval=_BAR_REFRESH_S,
                bar_format="{l_bar}{bar}| [{elapsed}<{remaining}{postfix}]",
            )

    @property
    def _span(self) -> float:
        return max(self.t_end - self.t_start, 0.0)

    def update(self, time: float, step: int, particles: int | None = None) -> None:
        """Record that simulated time ``time`` [s] was reached at step ``step``.

        Parameters
        ----------
        time
            Simulated time reached [s].
        step
            Step number reached (the run's global count; resumed runs may start above 0).
        particles
            New particle count, if it changed (inflow/outflow buffers).
        """
        if self._step is not None:
            self._particle_steps += (step - self._step) * self.particles
        else:
            self._first_step = step
            self._mark_step = step
        if particles is not None:
            self.particles = int(particles)
        self._time = float(time)
        self._step = int(step)
        now = _time.monotonic()
        if self._bar is not None:
            if now - self._last_refresh >= _BAR_REFRESH_S:
                self._refresh_bar(now)
        elif now - self._last_refresh >= self.log_interval_s:
            self._log_line(now)

    def _rates(self, now: float) -> tuple[float, float, float]:
        """Steps/s, particle-steps/s and simulated s per wall s since the last refresh."""
        elapsed = now - self._mark_wall
        if elapsed <= 0.0 or self._step is None or self._mark_step is None:
            return 0.0, 0.0, 0.0
        steps = (self._step - self._mark_step) / elapsed
        particle_steps = (self._particle_steps - self._mark_particle_steps) / elapsed
        simulated = (self._time - self._mark_time) / elapsed
        return steps, particle_steps, simulated

    def _advance_mark(self, now: float) -> None:
        self._last_refresh = now
        self._mark_wall = now
        self._mark_time = self._time
        self._mark_step = self._step
        self._mark_particle_steps = self._particle_steps

    def _refresh_bar(self, now: float) -> None:
        assert self._bar is not None
        steps, particle_steps, _ = self._rates(now)
        self._bar.set_postfix_str(
            f"t={self._time:.5g} s, {_format_rate(steps)} steps/s, "
            f"{_format_rate(particle_steps)} particle-steps/s",
            refresh=False,
        )
        self._bar.update(min(self._time - self.t_start, self._span) - self._bar.n)
        self._advance_mark(now)

    def _fraction(self) -> float:
        if self._span <= 0.0:
            return 1.0
        return min(max((self._time - self.t_start) / self._span, 0.0), 1.0)

    def _log_line(self, now: float) -> None:
        steps, particle_steps, simulated = self._rates(now)
        remaining = self.t_end - self._time
        if remaining <= 0.0:
            eta = "0"
        elif simulated > 0.0:
            eta = f"{remaining / simulated:.0f}"
        else:
            eta = "?"
        if self.log is not None:
            self.log.info(
                "t=%.5g s (%.1f%%), step %d, %s steps/s, %s particle-steps/s, ETA %s s",
                self._time,
                100.0 * self._fraction(),
                self._step if self._step is not None else 0,
                _format_rate(steps),
                _format_rate(particle_steps),
                eta,
            )
        self._advance_mark(now)

    def close(self) -> None:
        """Close the bar and log a one-line summary of the whole run (idempotent)."""
        if self._closed:
            return
        self._closed = True
        now = _time.monotonic()
        if self._bar is not None:
            self._refresh_bar(now)
            self._bar.close()
            self._bar = None
        if self.log is not None and self._step is not None and self._first_step is not None:
            wall = now - self._wall_start
            steps = self._step - self._first_step
            rate = steps / wall if wall > 0.0 else 0.0
            particle_rate = self._particle_steps / wall if wall > 0.0 else 0.0
            self.log.info(
                "reached t=%.5g s after %d steps in %.1f s wall: %s steps/s, %s particle-steps/s",
                self._time,
                steps,
                wall,
                _format_rate(rate),
                _format_rate(particle_rate),
            )

    def __enter__(self) -> Progress:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()


def _stderr_is_tty() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False
