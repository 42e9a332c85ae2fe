"""The paper's joint trajectories (eqs. 24-34): a range-limited sine of a 7th-order polynomial.

For each selected joint i, with normalised time tau = t / T in [0, 1]::

    theta_i(tau) = c_i + A_i sin(P_i(tau)),   P_i(tau) = sum_{k=0..7} a_ik tau^k
    c_i = theta_i(t0)  (the range is symmetric about the initial angle),  A_i = range

so theta_i never leaves [c_i - A_i, c_i + A_i] = [Delta_i1, Delta_i2], whatever the
coefficients. Boundary conditions built in:

* t0: theta = theta_i0, theta_dot = theta_dot_i0 (the joints move at capture), theta_ddot = 0
  [choice]. With c_i = theta_i0 these give a_i0 = 0, a_i1 = T theta_dot_i0 / A_i, a_i2 = 0.
* tf: theta_dot = theta_ddot = 0 and P_i(1) = p_if, which solve a_i3..a_i5 for given
  (a_i6, a_i7, p_if).

Two generalizations keep every one of those properties (``from_initial``'s keywords):

* a start acceleration ``theta_ddot0`` and a ``center`` other than theta_i0 (a continuation of a
  running maneuver: the range stays where it was, the start matches angle, rate and
  acceleration): a_i0 = asin((theta_i0 - c_i) / A_i), a_i1 and a_i2 from the rate and the
  acceleration;
* a start term of length t_b inside the sine, S_i(t) = b_i t_b^2 s^2 (1 - s)^4 / 2 with
  s = t / t_b (zero from t_b on): S(0) = S'(0) = 0 and S''(0) = b_i, so the start acceleration
  is carried by a transient t_b long instead of the polynomial (a 60 s polynomial cannot make a
  sub-second transient); S, S', S'' vanish at t_b, so the end conditions are untouched. A
  continuation (``planning.continuation``) also blends a start offset in P and P' over t_b:
  S_i += p_i (1 + 4s + 10s^2)(1 - s)^4 + v_i t_b s (1 + 4s)(1 - s)^4, whose value, first and
  second derivatives at s = 0 are (p_i, 0, 0) and (0, v_i, 0), all vanishing at s = 1.

Decision variables (24 numbers, layout ``x.reshape(..., 3, 8)``): row 0 holds a_i6, row 1
holds a_i7, row 2 holds p_if = P_i(1), the polynomial's end value. The final angle is
theta_if = c_i + A_i sin(p_if). The paper's variable is theta_if itself; p_if is equivalent
(any branch of asin) and keeps the optimizer away from the infinite slope of asin at the
range limits (see docs/planning.md).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

N_VARS = 24
# end conditions P(1), P'(1), P''(1) as linear functions of (a3, a4, a5) and of (a0, a1, a2, a6, a7)
_E_FREE = np.array([[1.0, 1.0, 1.0], [3.0, 4.0, 5.0], [6.0, 12.0, 20.0]])
_E_FIXED = np.array([[1.0, 1.0, 1.0, 1.0, 1.0], [0.0, 1.0, 2.0, 6.0, 7.0], [0.0, 0.0, 2.0, 30.0, 42.0]])
_E_FREE_INV = np.linalg.inv(_E_FREE)


FAMILY = "sine-polynomial/1"  # the family's name in plan files
# Share of the capture's rate x brake time at which a brake family's polynomial starts (``braking``): at 2/5 the
# braking rate (1 - s)^3 (1 + 3 s) falls to zero without reversing (the smallest share that never reverses is 1/3)
BRAKE_SHARE = 0.4


@dataclasses.dataclass(frozen=True)
class JointTrajectories:
    """The trajectory family of one case: what is fixed by the initial state and the range.

    Attributes:
        duration: T = tf - t0, s.
        center: (8,) c_i, the range's centre (theta_i(t0) in the paper's family), rad.
        amplitude: (8,) A_i = the half-range, rad.
        a1: (8,) a_i1 = T P_i'(0) (dimensionless; T theta_dot_i0 / A_i in the paper's family).
        a0: (8,) a_i0 = P_i(0) (zero in the paper's family).
        a2: (8,) a_i2 = T^2 P_i''(0) / 2 from the polynomial (zero in the paper's family).
        start_term: t_b, the start term's length, s (0: none, the paper's family).
        start_b: (8,) b_i, the start term's P''(0), 1/s^2 (zero without a start term).
        start_p: (8,) p_i, the start term's P(0), rad (a continuation's blend; zero otherwise).
        start_v: (8,) v_i, the start term's P'(0), 1/s (a continuation's blend or a brake; zero otherwise).
        fine_window: s, the first seconds the rollout resolves with finer steps (a brake's start term,
            shorter than the rollout step can follow; 0: the rollout's uniform grid).
    """

    duration: float
    center: np.ndarray
    amplitude: np.ndarray
    a1: np.ndarray
    a0: np.ndarray | None = None
    a2: np.ndarray | None = None
    start_term: float = 0.0
    start_b: np.ndarray | None = None
    start_p: np.ndarray | None = None
    start_v: np.ndarray | None = None
    fine_window: float = 0.0

    def __post_init__(self):
        zeros = np.zeros_like(np.asarray(self.center, float))
        for name in ("a0", "a2", "start_b", "start_p", "start_v"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, zeros.copy())
        if not (0.0 <= self.start_term <= self.duration):
            raise ValueError(f"start_term must be in [0, duration = {self.duration:g}] s, got {self.start_term}")
        if not (0.0 <= self.fine_window < self.duration):
            raise ValueError(f"fine_window must be in [0, duration = {self.duration:g}) s, got {self.fine_window}")

    @classmethod
    def from_initial(
        cls,
        theta0: np.ndarray,
        theta_dot0: np.ndarray,
        *,
        half_range: float,
        duration: float,
        theta_ddot0: np.ndarray | None = None,
        center: np.ndarray | None = None,
        start_term: float = 0.0,
    ):
        """Build the family from the selected joints' start angles (8,), rates (8,) and accelerations.

        Args:
            theta0: (8,) angles at the start, rad.
            theta_dot0: (8,) rates at the start, rad/s.
            half_range: A, rad.
            duration: T, s.
            theta_ddot0: (8,) accelerations at the start, rad/s^2 (None: zero when the start is the
                range's centre, the paper's choice).
            center: (8,) the range's centre (None: theta0, the paper's family).
            start_term: t_b > 0 carries the start acceleration by the start term (module docstring);
                0 puts it in the polynomial's a_i2.

        Raises:
            ValueError: if the range or duration is not positive, shapes are wrong, or the start
                lies outside (or on the edge of) the range.
        """
        theta0 = np.asarray(theta0, float)
        theta_dot0 = np.asarray(theta_dot0, float)
        if theta0.shape != theta_dot0.shape or theta0.ndim != 1:
            raise ValueError(f"theta0 and theta_dot0 must be equal 1-D arrays, got {theta0.shape}, {theta_dot0.shape}")
        if not (half_range > 0 and duration > 0):
            raise ValueError(f"half_range and duration must be positive, got {half_range}, {duration}")
        amp = np.full_like(theta0, float(half_range))
        c = theta0 if center is None else np.asarray(center, float)
        ratio = (theta0 - c) / amp
        if np.any(np.abs(ratio) >= 1.0 - 1e-9):
            raise ValueError(f"the start angles must lie inside the range c +- A (|theta0 - c| / A = {np.abs(ratio).max():.6f})")
        p0 = np.arcsin(ratio)
        p1 = theta_dot0 / (amp * np.cos(p0))  # P'(0), 1/s
        p2 = np.zeros_like(p0)  # P''(0), 1/s^2
        if theta_ddot0 is not None:
            p2 = (np.asarray(theta_ddot0, float) / amp + np.sin(p0) * p1**2) / np.cos(p0)
        if start_term > 0:
            return cls(float(duration), c, amp, duration * p1, a0=p0, a2=None, start_term=float(start_term), start_b=p2)
        return cls(float(duration), c, amp, duration * p1, a0=p0, a2=duration**2 * p2 / 2, start_term=0.0)

    @classmethod
    def braking(
        cls,
        theta0: np.ndarray,
        theta_dot0: np.ndarray,
        theta_ddot0: np.ndarray,
        *,
        half_range: float,
        duration: float,
        brake_s: float,
    ):
        """The brake family: the capture rates stopped within ``brake_s`` by the start term, then the polynomial from rest.

        The polynomial starts at rest (a_i1 = a_i2 = 0) at the braked value D_i = BRAKE_SHARE T_b P_i'(0),
        and the start term carries the capture's rate and acceleration away over t_b = ``brake_s``:
        S_i = -D_i h_p(s) + v_i t_b h_v(s) + b_i t_b^2 g(s) / 2 (module docstring). With the natural
        acceleration as b_i the capture needs no torque at t0, and with BRAKE_SHARE = 2/5 the braking rate
        is v_i (1 - s)^3 (1 + 3 s) (b = 0): it falls to zero without reversing. The decision variables keep
        their meaning; x = 0 is the pure brake (the joints come to rest at D_i and stay: the hold test).

        Args:
            theta0: (8,) the selected joints' angles at t0, rad.
            theta_dot0: (8,) their rates, rad/s.
            theta_ddot0: (8,) their accelerations (the natural ones: no torque at t0), rad/s^2.
            half_range: A, rad.
            duration: T, s.
            brake_s: t_b, s, in (0, T).

        Raises:
            ValueError: a brake time outside (0, T), or the checks of ``from_initial``.
        """
        if not (0 < brake_s < duration):
            raise ValueError(f"the brake time must lie in (0, {duration:g}) s, got {brake_s:g}")
        base = cls.from_initial(theta0, theta_dot0, half_range=half_range, duration=duration, theta_ddot0=theta_ddot0,
                                start_term=brake_s)
        v = base.a1 / duration  # P'(0), 1/s
        d = BRAKE_SHARE * brake_s * v
        return cls(float(duration), base.center, base.amplitude, np.zeros_like(v), a0=d, a2=None, start_term=float(brake_s),
                   start_b=base.start_b, start_p=-d, start_v=v, fine_window=float(brake_s))

    def spec(self) -> dict:
        """What defines this family, for plan files (a plan is only valid in the family it was made in)."""
        spec = {
            "family": FAMILY, "duration": self.duration, "start_term_s": self.start_term,
            **{k: np.asarray(getattr(self, k), float).tolist() for k in ("center", "amplitude", "a0", "a1", "a2", "start_b")},
        }
        for k in ("start_p", "start_v"):  # a continuation's blend only: the files of other families stay as they were
            if np.any(getattr(self, k)):
                spec[k] = np.asarray(getattr(self, k), float).tolist()
        if self.fine_window > 0:  # a brake's: likewise absent elsewhere
            spec["fine_window_s"] = self.fine_window
        return spec

    def _start(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The start term's (S, S', S'') at times t (n,), each (n, 8); zero without one."""
        n = np.shape(t)[0]
        if self.start_term <= 0:
            z = np.zeros((n, self.n_joints))
            return z, z, z
        tb = self.start_term
        s = np.clip(np.asarray(t, float) / tb, 0.0, 1.0)[:, None]
        u = 1.0 - s
        g = s**2 * u**4
        g1 = 2 * s * u**4 - 4 * s**2 * u**3
        g2 = 2 * u**4 - 16 * s * u**3 + 12 * s**2 * u**2
        b = self.start_b
        S, S1, S2 = b * tb**2 * g / 2, b * tb * g1 / 2, b * g2 / 2
        if np.any(self.start_p) or np.any(self.start_v):
            p, v = self.start_p, self.start_v
            hp = (1 + 4 * s + 10 * s**2) * u**4  # value 1, slope and curvature 0 at s = 0
            hp1 = (4 + 20 * s) * u**4 - 4 * (1 + 4 * s + 10 * s**2) * u**3
            hp2 = 20 * u**4 - 8 * (4 + 20 * s) * u**3 + 12 * (1 + 4 * s + 10 * s**2) * u**2
            hv = (s + 4 * s**2) * u**4  # slope 1, value and curvature 0 at s = 0
            hv1 = (1 + 8 * s) * u**4 - 4 * (s + 4 * s**2) * u**3
            hv2 = 8 * u**4 - 8 * (1 + 8 * s) * u**3 + 12 * (s + 4 * s**2) * u**2
            S = S + p * hp + v * tb * hv
            S1 = S1 + (p * hp1 + v * tb * hv1) / tb
            S2 = S2 + (p * hp2 + v * tb * hv2) / tb**2
        return S, S1, S2

    @property
    def n_joints(self) -> int:
        """Number of prescribed joints (8)."""
        return self.center.shape[0]

    def coefficients(self, x: np.ndarray) -> np.ndarray:
        """Polynomial coefficients a_i0..a_i7 for decision vectors x (..., 24).

        Returns:
            (..., 8, 8): [..., joint, k] = a_ik.
        """
        x = np.asarray(x, float)
        n = self.n_joints
        if x.shape[-1] != 3 * n:
            raise ValueError(f"decision vectors must have {3 * n} entries, got shape {x.shape}")
        v = x.reshape(x.shape[:-1] + (3, n))
        a6, a7, pf = v[..., 0, :], v[..., 1, :], v[..., 2, :]
        a0, a1, a2 = (np.broadcast_to(v, a6.shape) for v in (self.a0, self.a1, self.a2))
        zero = np.zeros_like(a6)
        fixed = np.stack([a0, a1, a2, a6, a7], -1)  # (..., 8, 5)
        rhs = np.stack([pf, zero, zero], -1) - fixed @ _E_FIXED.T
        a345 = rhs @ _E_FREE_INV.T
        return np.concatenate([a0[..., None], a1[..., None], a2[..., None], a345, a6[..., None], a7[..., None]], -1)

    def evaluate(self, x: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint angles, rates and accelerations at times t.

        Args:
            x: (..., 24) decision vectors.
            t: (n,) times in [0, T], s.

        Returns:
            (theta, theta_dot, theta_ddot), each (..., n, 8): rad, rad/s, rad/s^2.
        """
        a = self.coefficients(x)  # (..., 8, 8)
        tau = np.clip(np.asarray(t, float) / self.duration, 0.0, 1.0)
        k = np.arange(8)
        pw = tau[:, None] ** k  # (n, 8)
        d1 = np.zeros_like(pw)
        d1[:, 1:] = k[1:] * tau[:, None] ** (k[1:] - 1)
        d2 = np.zeros_like(pw)
        d2[:, 2:] = k[2:] * (k[2:] - 1) * tau[:, None] ** (k[2:] - 2)
        S, S1, S2 = self._start(np.asarray(t, float).reshape(-1))
        P = np.einsum("...jk,nk->...nj", a, pw) + S
        P1 = np.einsum("...jk,nk->...nj", a, d1) / self.duration + S1
        P2 = np.einsum("...jk,nk->...nj", a, d2) / self.duration**2 + S2
        s, c = np.sin(P), np.cos(P)
        A = self.amplitude
        return self.center + A * s, A * c * P1, A * (c * P2 - s * P1**2)

    def final_angle(self, x: np.ndarray) -> np.ndarray:
        """(..., 8) theta_if = c_i + A_i sin(p_if), rad."""
        x = np.asarray(x, float)
        return self.center + self.amplitude * np.sin(x[..., 2 * self.n_joints :])

    def rate_norm(self, x: np.ndarray, *, n: int = 121) -> np.ndarray:
        """(...) RMS joint rate over the maneuver, rad/s: the 'gentleness' measure of a plan."""
        t = np.linspace(0.0, self.duration, n)
        _, thd, _ = self.evaluate(x, t)
        return np.sqrt(np.mean(thd**2, axis=(-1, -2)))


LOCK_EPS = 1e-9  # (Seconds) a time within this of tf counts as tf: the switch to the lock


def is_locked(t: float, tf: float) -> bool:
    """The lock-at-tf rule every tracker shares: from tf on (within LOCK_EPS), hold the final angles at rest.

    Args:
        t: time, s.
        tf: end of the maneuver, s.
    """
    return t >= tf - LOCK_EPS


@dataclasses.dataclass(frozen=True)
class LockedPlan:
    """A plan's joint reference with the lock: the family's trajectory from ``t0``, from ``tf`` on its final angles at rest.

    The one reference-with-lock (issue 26): the tracker (``studies.tracking.Reference``), the closed loop's
    segments (``studies.replan.loop``, ``t0`` the switch time) and the env's reference policy (``envs.reference``).
    The lock holds the trajectory's own value at tf (``theta_f``), so the reference is continuous there.

    Attributes:
        family: the trajectory family.  x: (24,) the decision vector.
        tf: end of the maneuver, s.  t0: the time the family's local time 0 corresponds to, s.
    """

    family: JointTrajectories
    x: np.ndarray
    tf: float
    t0: float = 0.0

    @functools.cached_property
    def theta_f(self) -> np.ndarray:
        """(8,) the locked angles: the trajectory at tf, rad."""
        return self.family.evaluate(self.x, np.array([self.tf - self.t0]))[0][0]

    def joints(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Angle (rad), rate (rad/s) and acceleration (rad/s^2) of the 8 joints at t, s (the lock from tf on)."""
        if is_locked(t, self.tf):
            z = np.zeros_like(self.theta_f)
            return self.theta_f.copy(), z, z.copy()
        th, thd, thdd = self.family.evaluate(self.x, np.array([t - self.t0]))
        return th[0], thd[0], thdd[0]

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The reference at many times t (n,) s at once: (n, 8) angles, rates and accelerations (the lock from tf on)."""
        t = np.asarray(t, float)
        locked = t >= self.tf - LOCK_EPS
        ref = [np.empty((t.size, self.theta_f.size)) for _ in range(3)]
        for r, v in zip(ref, self.family.evaluate(self.x, t[~locked] - self.t0), strict=True):
            r[~locked] = v
        ref[0][locked], ref[1][locked], ref[2][locked] = self.theta_f, 0.0, 0.0
        return ref[0], ref[1], ref[2]
