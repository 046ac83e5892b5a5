"""Time steps chosen by an error estimate (issue 28): the local error of a variable-step
BDF2 step, a PI step-size controller, and the rule for steps across a contact event.

The estimate is Milne's device.  BDF2 with ω = Δt/Δtⁿ⁻¹ has the local error
``C(ω) Δt³ y'''`` (:func:`bdf2_error_constant`).  The predictor is explicit and of second
order too: the quadratic through yⁿ⁻¹ and yⁿ with the slope ẏⁿ, the BDF2 derivative of the
step before (:func:`predict`); its error, with that slope's own error, is
``P(ω, ωⁿ⁻¹) Δt³ y'''``.  So the corrector less the predictor is (C − P) Δt³ y''' and the
local error is estimated as ``C/(C − P) (yⁿ⁺¹ − y^P)`` (:func:`milne_factor`).  Per field it
is scaled by the field's solution scale (the velocity scale U and the leaflet's size, the
quantities Newton's residual scales are built from) and measured as a root mean square over
the field's entries; the step's estimate is the largest over the fields, divided by the
tolerance: ``err ≤ 1`` accepts the step.

The controller (:class:`Controller`) is Gustafsson's PI rule,
Δt_new = Δt · safety · err^(−k_I/3) · (err_prev/err)^(k_P/3), its growth limited to
``growth`` (BDF2 with variable steps is zero-stable for ω < 1 + √2) and Δt kept within
[``dt_min``, ``dt_max``]; a rejected step is retried with Δt · max(``shrink``,
safety · err^(−1/3)).

Contact events (a node entering or leaving the active set, Eq. 15) make the solution's
velocity jump: across such a step the predictor, which knows nothing of the switch, is off
by the jump times Δt, an error of first order, not third.  So a step that switches a node is
judged by time, not by the estimate (:func:`event_step`): it is accepted when it is at most
``dt_event`` long, otherwise retried cut to the event (the time the switching nodes' gap, or
force, reaches zero on the line between the step's start and the predictor), and the BDF2
history restarts after it (one backward Euler step of ``dt_event``, then BDF2 with the
predictor's slope from that step), so that no step or prediction spans the kink.  The
estimate of smooth fields only was the other choice: no field is smooth across an impact
(the leaflet's tip stops and the fluid with it), and it would leave the event's time to
whatever step the smooth motion allows (1–2 ms in 5.1's approach), where contact times are
wanted to a fraction of a millisecond.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, NamedTuple

import numpy as np

#: the local error's order in Δt (BDF2 and its predictor: 3)
ORDER = 3


def bdf2_error_constant(w: float) -> float:
    """C(ω) of variable-step BDF2's local error C Δt³ y''' (ω = Δt/Δtⁿ⁻¹; 2/9 at ω = 1)."""
    return (1.0 + w) ** 2 / (6.0 * w * (1.0 + 2.0 * w))


def predictor_error_constant(w: float, w_old: float | None) -> float:
    """P of :func:`predict`'s error P Δt³ y''' (ω = Δt/Δtⁿ⁻¹, ωⁿ⁻¹ = Δtⁿ⁻¹/Δtⁿ⁻², −1 at ω =
    ωⁿ⁻¹ = 1): the quadratic's own error −(1 + ω)/(6ω) and its slope's, the BDF2 derivative
    of the step before, whose error −(1 + ωⁿ⁻¹)/(6ωⁿ⁻¹) Δtⁿ⁻¹² y''' the predictor carries
    times Δt (1 + ω).  ``w_old`` None: a slope without error."""
    own = -(1.0 + w) / (6.0 * w)
    if w_old is None:
        return own
    return own * (1.0 + (1.0 + w_old) / (w * w_old))


def milne_factor(w: float, w_old: float | None) -> float:
    """K with local error ≈ K (yⁿ⁺¹ − y^P): C/(C − P) (2/11 at ω = ωⁿ⁻¹ = 1)."""
    c = bdf2_error_constant(w)
    return c / (c - predictor_error_constant(w, w_old))


def predict(y: np.ndarray, y_old: np.ndarray, ydot: np.ndarray, dt: float, dt_old: float) -> np.ndarray:
    """y^P at tⁿ + Δt: the quadratic through (tⁿ⁻¹, yⁿ⁻¹), (tⁿ, yⁿ) with the slope ẏⁿ at tⁿ."""
    c = (y_old - y + dt_old * ydot) / (dt_old * dt_old)
    return y + dt * ydot + (dt * dt) * c


def rms(delta: np.ndarray, scale: float) -> float:
    """Root mean square of ``delta``'s entries over ``scale``."""
    d = np.asarray(delta, dtype=float).ravel()
    return float(np.sqrt(np.mean(d * d)) / scale) if d.size else 0.0


def estimate(corrector: Mapping[str, np.ndarray], predictor: Mapping[str, np.ndarray],
             scales: Mapping[str, float], factor: float) -> dict[str, float]:
    """Each field's estimated local error ``factor`` · rms(yⁿ⁺¹ − y^P)/scale."""
    return {f: abs(factor) * rms(corrector[f] - predictor[f], scales[f]) for f in corrector}


class Verdict(NamedTuple):
    """A step judged: ``accept`` it or not, and the next Δt to try (after it, or instead)."""

    accept: bool
    dt: float


@dataclass(frozen=True)
class Controller:
    """The PI step-size controller (module docstring).  ``tol`` the tolerance on each
    field's scaled local error; ``dt_event`` the longest step accepted across a contact
    event (default ``dt_min``)."""

    tol: float
    dt_min: float
    dt_max: float
    dt_event: float | None = None
    growth: float = 2.0
    shrink: float = 0.2
    safety: float = 0.9
    k_i: float = 0.7  # Hairer & Wanner (IV.8): α = 0.7/k, β = 0.4/k
    k_p: float = 0.4

    @property
    def event(self) -> float:
        """The longest step across a contact event."""
        return self.dt_event or self.dt_min

    def clip(self, dt: float) -> float:
        """Δt within [``dt_min``, ``dt_max``]."""
        return min(max(dt, self.dt_min), self.dt_max)

    def judge(self, err: float, dt: float, err_prev: float | None) -> Verdict:
        """Accept a step of ``dt`` whose estimate over the tolerance is ``err`` (≤ 1), or
        reject it (a step already at ``dt_min`` is accepted: nothing shorter is allowed);
        ``err_prev`` that of the last accepted step (None: none since the history's start)."""
        e = max(err, 1e-10)
        if err > 1.0 and dt > self.dt_min * (1.0 + 1e-12):
            return Verdict(False, self.clip(dt * max(self.shrink, self.safety * e ** (-1.0 / ORDER))))
        ratio = self.safety * e ** (-self.k_i / ORDER)
        if err_prev is not None:
            ratio *= (max(err_prev, 1e-10) / e) ** (self.k_p / ORDER)
        return Verdict(True, self.clip(dt * min(self.growth, max(self.shrink, ratio))))


def event_time(start: np.ndarray, end: np.ndarray) -> float:
    """The fraction θ ∈ (0, 1] of a step at which the first of the quantities going from
    ``start`` (> 0) to ``end`` (≤ 0) reaches zero, linearly (1 when none does)."""
    s, e = np.asarray(start, float), np.asarray(end, float)
    hit = (s > 0) & (e <= 0)
    if not hit.any():
        return 1.0
    return float(np.min(s[hit] / (s[hit] - e[hit])))


def event_step(ctrl: Controller, dt: float, theta: float) -> Verdict:
    """A step of ``dt`` that switched contact nodes, the event at the fraction ``theta`` of
    it: accepted when at most ``ctrl.event`` long, else retried cut to the event (at most
    half the step, so that the retry ends before the switch, but not below ``ctrl.event``,
    which is accepted)."""
    if dt <= ctrl.event * (1.0 + 1e-9):
        return Verdict(True, ctrl.event)
    return Verdict(False, max(min(theta * dt, 0.5 * dt), ctrl.event))


def land(dt: float, t: float, marks) -> float:
    """Δt from ``t`` shortened to land on the first of the times ``marks`` it would pass (and
    split in two equal steps when it would leave less than half a step before the mark)."""
    for m in marks:
        gap = m - t
        if gap <= 1e-12 * max(1.0, abs(m)):
            continue
        if dt >= gap * (1.0 - 1e-9):
            return gap
        if dt > 0.5 * gap:
            return 0.5 * gap
        break
    return dt


def controlled(t: float, dt: float, marks, attempt, judge, say):
    """One accepted step from ``t`` of an error-controlled run, the loop both runners share:
    a step of ``dt`` landed on the ``marks`` (:func:`land`) made by ``attempt(dt)`` → (its
    result, the Δt it took: shorter if Newton's retries halved it) and judged by
    ``judge(result, Δt)`` → (:class:`Verdict`, the estimate over the tolerance or None: a
    step not judged by it, an event); a rejected step is said (``say``) and retried with the
    verdict's Δt.  Returns the result, its Δt, the verdict, the estimate and the number of
    steps rejected."""
    rejected = 0
    dt = land(dt, t, marks)
    while True:
        out, dt = attempt(dt)
        verdict, err = judge(out, dt)
        if verdict.accept:
            return out, dt, verdict, err, rejected
        rejected += 1
        say(f"Δt = {dt:.3g} rejected (" + ("an event" if err is None else f"estimate {err:.3g} × tolerance")
            + f"), retrying with Δt = {verdict.dt:.3g}")
        dt = land(verdict.dt, t, marks)
