"""``line_fit``: a noise-optimal direction estimate and the force-adaptive probe that feeds it.

**Why.** The ``local_estimate`` features fit the log-spread of ``k`` over a window of 8
readings taken 1.5 cm from G. At ``k = 10`` those readings are 0.15 to 0.3 N, below a
0.5 N sensor noise, and a log-spread is not what white noise makes optimal. Readings
along one ray from G carry no direction information at all (``F = k' d`` on any ray), so
the information comes only from readings at different angles, and grows with ``k d``.

**The estimate.** For a candidate direction ``phi`` the force model is linear in its
unknowns: ``F_i - offset_i(phi) = k' slope_i(phi) + b' + g s_i + l (F_{i-1} - offset_i(phi))``, with ``slope``
and ``offset`` the model's (``d + |e x p|`` in front, ``2 d`` and the constraint constant
``a`` behind), ``b`` a constant (a sensor bias or Coulomb friction), ``s_i`` the length of
the step's move (the robot's motion term) and ``F_{i-1}`` the previous reading (a
first-order sensor lag; 0 before the first, as the tared sensor reads). For every
candidate on the grid, ordinary least squares over **all** readings of the episode, kept
as running normal-equation sums (``O(G)`` per step, so they fit in a JAX scan carry); the
estimate is the candidate with the least residual sum of squares: the maximum-likelihood
direction under white noise, with bias, friction, motion and lag as nuisance regressors
(a small ridge keeps them at 0 where the readings do not fix them). Readings the sensor
clipped at 0 are dropped, and a reading counts ``1 / (1 + (F / force_ref)^2)``: the few
large pull readings carry no direction information and would swamp float32 sums.

**The probe** (:meth:`LineFitResidual.base_action`): out along the door normal (each step
aimed at the distance where the force, proportional to ``d``, would reach the threshold)
until the reading exceeds ``force_threshold`` (several noise sigmas) or ``d`` reaches
``probe_max``; then an arc at that radius, one increment per step toward the side where
the running estimate is not yet bracketed by ``bracket_deg`` (``+`` first; with both sides
open it keeps its direction), until
the visited azimuths bracket it on both sides (or reach ``+-arc_deg``); then the pull along the running estimate to
``d_s``, back onto the line in every step (as :func:`~flexdisassembly.observation.features.line_pull_action`).
A stiff element is thus probed millimetres from G (little force), a soft one far enough
out for its signal to clear the noise.

**Noise-adaptive** (:meth:`LineFitResidual.noise_sigma`, :meth:`LineFitResidual.probe_targets`):
the threshold is ``noise_sigmas`` (12) times the noise the fit's residual shows, between
``force_threshold_clean`` (1.8 N) and ``force_threshold`` (15 N; while the noise is unknown);
the least radius, the bracket margin and the arc's step (16.3 to 15 degrees) move with it.
The way out aims at 1.8 N; the arc starts at the first reading over it (``quiet_holds=0``), its
first step toward the estimate of the two readings so far, and the noise is read from the arc's
residuals. ``quiet_holds`` 1 or 2 instead hold there first (the fourth to sixth rounds): two
readings alike (within :data:`QUIET`) show a clean sensor; on the arm the reading after a move
is off by the motion term and the held one is not, so a miss holds once more and compares two
settled readings. The pull waits for ``min_dof`` (5) residual degrees of freedom behind the
noise variance of its confidence margin. The arc widens,
never narrows, to the radius where the fitted ``k`` gives the threshold once the fit has 3
degrees of freedom. Pulling, the line moves only to one that fits better by the arc's
confidence margin (``sticky``: the arm's fast pull moves read several N off the model).
Waiting for a confident fit, a clean sensor's arc turns one bracket margin past the estimate,
a noisy one's two (``arc_turn_clean``, ``arc_turn``), and never less than 0.6 of its step, so
that it swings over three azimuths, not two (``arc_turn_steps``).
Why: a clean sensor then pulls little, a noisy one probes as wide as its noise needs
(docs/generalisation.md, "Fourth round" to "Seventh round").

**State.** The four buffers of the other feature classes (so :class:`FeatureWrapper`,
the JAX :class:`~flexdisassembly.agents.jax_backend.feature_env.FeatureEnv` and the batch
front end take it unchanged): ``pos (..., 2, 3)`` (newest, previous), ``psi`` the
estimate, ``t`` the step, and ``force`` a packed vector: the sums ``(G, Q, Q)`` flattened,
then the scalars of :data:`SCALARS`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from flexdisassembly.observation.features import EXTRA_CLASSES, LocalFrameHistory, line_pull_action, rotate_z
from flexdisassembly.physics.force import DEFAULT_CONSTRAINT_FORCE
from flexdisassembly.rewards import EXTRACTION_DISTANCE

NUISANCE = ("bias", "motion", "lag")
#: Scalars packed after the sums: probe radius (0 while going out), the arc's next azimuth,
#: the visited azimuths' range, the arc's direction (+-1), 1 once pulling, the newest reading,
#: best RSS per used reading, RSS margin to the best candidate 10 deg away, fitted k, fitted b,
#: readings used, their summed weight, the noise sigma estimate (N; 0 while unknown), the quiet
#: test's state (0 not yet, 1 holding for it, 3 holding once more, 2 done).
SCALARS = ("r_probe", "alpha", "lo", "hi", "dir", "pull", "prev", "rss", "margin", "k", "b", "n", "wsum", "sigma", "held")
_IX = {name: i for i, name in enumerate(SCALARS)}
#: Ridge (in units of one reading's weight) per nuisance regressor, on the scaled regressors.
_RIDGE = {"bias": 0.05, "motion": 0.05, "lag": 1.0}
#: Two readings at one place that differ by at most this much (N) show a clean sensor.
QUIET = 0.25


class LineFitResidual(LocalFrameHistory):
    """``line_fit`` features and base (module docstring); a residual policy's action ``a``
    (estimate frame) is added as ``clip(base + residual_scale R(psi) a, -1, 1)``, so a zero
    action is the scripted ``fit_line`` controller.

    Args: ``phi_range_deg``, ``grid_deg`` (the candidates), ``constraint_force`` (a, N),
    ``nuisance`` (subset of :data:`NUISANCE`), ``force_threshold`` (N), ``probe_min`` and
    ``probe_max`` (m), ``arc_deg``, ``arc_step_deg``, ``bracket_deg`` (deg), ``force_ref`` (N),
    ``confidence`` (the RSS margin, in noise variances, of the best candidate over any 10 deg
    away that ends the arc), ``pull_reserve`` (steps kept for the pull), ``out_steps`` (the
    arc starts at this step at the latest), ``quiet_holds`` (0: no hold, the arc starts at the first
    reading over the clean threshold; 1 or 2 holds for the quiet test) and ``quiet_settled`` (N, the
    second hold's tolerance), ``min_dof`` (residual degrees of freedom the pull waits for), ``aim_clean``
    (the way out aims at ``force_threshold_clean`` until the quiet test), ``sticky`` (the pull's line keeps
    unless beaten by the confidence margin),
    ``arc_step_clean_deg`` (the arc's step at the clean threshold), ``arc_turn`` and ``arc_turn_clean``
    (how many bracket margins past the estimate an unconfident arc turns, noisy and clean) and
    ``arc_turn_steps`` (its least turn, in arc steps), ``out_min_grow`` (the way out's least
    step until the quiet test, a fraction of ``d``), ``sweep`` (both sides of the estimate open, the arc
    keeps its direction), ``residual_scale``, and the
    task's ``max_step`` and ``extraction_distance`` (m). The fourth round's base is
    ``force_threshold_clean=6, noise_sigmas=7.5, quiet_holds=1, aim_clean=False, sticky=False,
    arc_step_clean_deg=None, arc_turn_clean=2, arc_turn_steps=0, out_min_grow=0, sweep=False`` with the sixth
    round's below; the fifth round's, ``arc_turn_clean=2, arc_turn_steps=0, out_min_grow=0, sweep=False`` with
    the sixth round's; the sixth round's, ``force_threshold_clean=4, bracket_clean_deg=10, confidence=9,
    quiet_holds=2, arc_step_clean_deg=22.5, arc_turn_clean=1, min_dof=0``.
    """

    def __init__(self, horizon: int = 50, scale: float = EXTRACTION_DISTANCE, clock: bool = True,
                 phi_range_deg: tuple[float, float] = (-90.0, 90.0), grid_deg: float = 1.0,
                 constraint_force: float = DEFAULT_CONSTRAINT_FORCE, nuisance: Any = NUISANCE,
                 force_threshold: float = 15.0, probe_min: float = 0.01, probe_max: float = 0.2,
                 force_threshold_clean: float = 1.8, probe_min_clean: float = 0.005, noise_sigmas: float = 12.0,
                 bracket_clean_deg: float = 6.0,
                 arc_deg: float = 90.0, arc_step_deg: float = 15.0, bracket_deg: float = 20.0,
                 force_ref: float = 20.0, confidence: float = 6.6, pull_reserve: int = 11, out_steps: int = 12,
                 quiet_holds: int = 0, quiet_settled: float = QUIET,
                 aim_clean: bool = True, sticky: bool = True,
                 arc_step_clean_deg: float | None = 16.3, arc_turn: float = 2.0, arc_turn_clean: float = 0.6,
                 arc_turn_steps: float = 0.6, out_min_grow: float = 0.1, sweep: bool = True, min_dof: int = 5,
                 residual_scale: float = 0.5, residual_k_ref: float | None = None, max_step: float = 0.05,
                 extraction_distance: float = EXTRACTION_DISTANCE):
        super().__init__(2, 0.02, horizon, scale, clock, False)
        lo, hi = (float(x) for x in phi_range_deg)
        if not -90.0 <= lo < hi <= 90.0:
            raise ValueError(f"phi_range_deg: need -90 <= lo < hi <= 90 deg, got {phi_range_deg!r}")
        if not 0 < grid_deg <= (hi - lo):
            raise ValueError(f"grid_deg: must be in (0, {hi - lo:g}] deg, got {grid_deg!r}")
        bad = [n for n in nuisance if n not in NUISANCE]
        if bad:
            raise ValueError(f"nuisance: unknown {bad!r}; allowed: any of {', '.join(NUISANCE)}")
        _check("force_threshold", force_threshold, 0.0, 1e3, "N")
        _check("probe_min", probe_min, 0.0, extraction_distance, "m")
        _check("probe_max", probe_max, probe_min, extraction_distance, "m", closed_lo=True)
        _check("force_threshold_clean", force_threshold_clean, 0.0, force_threshold, "N", closed_hi=True)
        _check("probe_min_clean", probe_min_clean, 0.0, probe_max, "m", closed_hi=True)
        _check("noise_sigmas", noise_sigmas, 0.0, 1e3, "(noise sigmas)", closed_lo=True)
        _check("bracket_clean_deg", bracket_clean_deg, 0.0, bracket_deg, "deg", closed_lo=True, closed_hi=True)
        _check("arc_deg", arc_deg, 0.0, 90.0, "deg", closed_hi=True)
        _check("arc_step_deg", arc_step_deg, 0.0, 90.0, "deg", closed_hi=True)
        if arc_step_clean_deg is not None:
            _check("arc_step_clean_deg", arc_step_clean_deg, 0.0, 90.0, "deg", closed_hi=True)
        _check("arc_turn", arc_turn, 0.0, 10.0, "(bracket margins)", closed_lo=True, closed_hi=True)
        _check("arc_turn_clean", arc_turn_clean, 0.0, 10.0, "(bracket margins)", closed_lo=True, closed_hi=True)
        _check("out_min_grow", out_min_grow, 0.0, 2.0, "(fraction of d)", closed_lo=True, closed_hi=True)
        _check("arc_turn_steps", arc_turn_steps, 0.0, 10.0, "(arc steps)", closed_lo=True, closed_hi=True)
        _check("bracket_deg", bracket_deg, 0.0, 180.0, "deg", closed_hi=True)
        _check("force_ref", force_ref, 0.0, 1e4, "N")
        _check("confidence", confidence, 0.0, 1e6, "(RSS margin in noise variances)", closed_lo=True)
        if isinstance(pull_reserve, bool) or not isinstance(pull_reserve, int) or not 0 <= pull_reserve <= horizon:
            raise ValueError(f"pull_reserve: must be an integer in [0, {horizon}] steps, got {pull_reserve!r}")
        if isinstance(out_steps, bool) or not isinstance(out_steps, int) or not 1 <= out_steps <= horizon:
            raise ValueError(f"out_steps: must be an integer in [1, {horizon}] steps, got {out_steps!r}")
        if isinstance(quiet_holds, bool) or quiet_holds not in (0, 1, 2):
            raise ValueError(f"quiet_holds: must be 0, 1 or 2 steps, got {quiet_holds!r}")
        if isinstance(min_dof, bool) or not isinstance(min_dof, int) or not 0 <= min_dof <= horizon:
            raise ValueError(f"min_dof: must be an integer in [0, {horizon}] readings, got {min_dof!r}")
        _check("quiet_settled", quiet_settled, 0.0, 1e3, "N", closed_lo=True)
        if not 0 <= residual_scale <= 2:
            raise ValueError(f"residual_scale: must be in [0, 2], got {residual_scale!r}")
        if residual_k_ref is not None:
            _check("residual_k_ref", residual_k_ref, 0.0, 1e6, "N/m")
        if not max_step > 0 or not extraction_distance > 0:
            raise ValueError(f"max_step/extraction_distance: must be > 0 m, got {max_step!r}/{extraction_distance!r}")
        self.grid = np.radians(np.linspace(lo, hi, round((hi - lo) / grid_deg) + 1))
        self.constraint_force = float(constraint_force)
        self.nuisance = tuple(n for n in NUISANCE if n in nuisance)
        self.force_threshold, self.force_ref = float(force_threshold), float(force_ref)
        self.confidence, self.pull_reserve, self.out_steps = float(confidence), int(pull_reserve), int(out_steps)
        self.quiet_holds, self.quiet_settled = int(quiet_holds), float(quiet_settled)
        self.aim_clean, self.sticky = bool(aim_clean), bool(sticky)
        self.arc_turn, self.arc_turn_clean = float(arc_turn), float(arc_turn_clean)
        self.arc_turn_steps, self.out_min_grow, self.sweep = float(arc_turn_steps), float(out_min_grow), bool(sweep)
        self.min_dof = int(min_dof)
        self.arc_step_clean = np.radians(arc_step_deg if arc_step_clean_deg is None else arc_step_clean_deg)
        self.probe_min, self.probe_max = float(probe_min), float(probe_max)
        self.force_threshold_clean, self.probe_min_clean = float(force_threshold_clean), float(probe_min_clean)
        self.noise_sigmas = float(noise_sigmas)
        self.arc = np.radians(arc_deg)
        self.arc_step = np.radians(arc_step_deg)
        self.bracket = np.radians(bracket_deg)
        self.bracket_clean = np.radians(bracket_clean_deg)
        self.residual_scale = float(residual_scale)
        self.residual_k_ref = None if residual_k_ref is None else float(residual_k_ref)
        self.max_step = float(max_step)
        self.extraction_distance = float(extraction_distance)
        self.n_reg = 1 + len(self.nuisance)
        self.ridge = np.array([1e-6] + [_RIDGE[n] for n in self.nuisance])

    @property
    def q(self) -> int:
        return self.n_reg + 1

    @property
    def n_sums(self) -> int:
        return len(self.grid) * self.q * self.q

    @property
    def dim(self) -> int:
        return 3 + 1 + 3 + 1 + 4 + 2 + int(self.clock)

    # -- the estimate (pure) ------------------------------------------------------------
    def regressors(self, e: Any, moved: Any, prev: Any, reading: Any, xp: Any = np) -> Any:
        """``Z = [X, y] (..., G, Q)`` of one reading for every candidate, scaled to O(1)
        (forces by ``force_ref``, lengths by ``probe_max`` and ``max_step``)."""
        grid = xp.asarray(self.grid, dtype=e.dtype)
        d = xp.sqrt(xp.sum(e * e, axis=-1))[..., None]
        along = e[..., None, 0] * xp.cos(grid) + e[..., None, 1] * xp.sin(grid)
        across = xp.sqrt(xp.maximum(d * d - along * along, 0.0))
        front = along >= 0
        slope = xp.where(front, d + across, 2.0 * d) / self.probe_max
        offset = xp.where(front, 0.0, self.constraint_force)
        y = (reading[..., None] - offset) / self.force_ref
        ones = xp.ones_like(slope)
        # lag l: F_t - a_t = l (F_{t-1} - a_t) + (1 - l) k slope_t + (1 - l) b, exact in both zones
        cols = {"bias": ones, "motion": ones * (moved / self.max_step)[..., None],
                "lag": (prev[..., None] - offset) / self.force_ref}
        return xp.stack([slope] + [cols[n] for n in self.nuisance] + [y], axis=-1)

    def solve(self, sums: Any, xp: Any = np):
        """Per candidate: the RSS (scaled units) and the fitted ``k`` (N/m) and ``b`` (N)."""
        p = self.n_reg
        s = sums.reshape(sums.shape[:-1] + (len(self.grid), self.q, self.q))
        xtx, xty, yty = s[..., :p, :p], s[..., :p, p], s[..., p, p]
        ridge = xp.asarray(np.diag(self.ridge), dtype=sums.dtype)
        theta = xp.linalg.solve(xtx + ridge, xty[..., None])[..., 0]
        rss = yty - 2.0 * xp.sum(theta * xty, axis=-1) + xp.einsum("...i,...ij,...j->...", theta, xtx, theta)
        k = theta[..., 0] * self.force_ref / self.probe_max
        b = theta[..., 1] * self.force_ref if "bias" in self.nuisance else 0.0 * k
        rss = xp.where(k > 0, xp.maximum(rss, 0.0), yty + 1.0)  # a negative stiffness explains nothing
        return rss, k, b

    # -- buffers -------------------------------------------------------------------------
    def initial(self, obs: Any, xp: Any = np):
        _traceable(xp)
        pos = xp.repeat(obs[..., None, :3], 2, axis=-2)
        shape = obs.shape[:-1]
        packed = xp.zeros(shape + (self.n_sums + len(SCALARS),), dtype=obs.dtype)
        zero = xp.zeros(shape, dtype=obs.dtype)
        return self._update(pos, packed, zero, zero, obs[..., 3], xp)

    def pushed(self, pos: Any, force: Any, psi: Any, t: Any, obs: Any, xp: Any = np):
        _traceable(xp)
        pos = xp.concatenate([obs[..., None, :3], pos[..., :1, :]], axis=-2)
        return self._update(pos, force, psi, t + 1, obs[..., 3], xp)

    def _update(self, pos: Any, packed: Any, psi: Any, t: Any, reading: Any, xp: Any):
        """Add the newest reading to the sums, re-fit, advance the probe's phase."""
        sc = {name: packed[..., self.n_sums + i] for i, name in enumerate(SCALARS)}
        e = pos[..., 0, :]
        moved = xp.sqrt(xp.sum((pos[..., 0, :] - pos[..., 1, :]) ** 2, axis=-1))
        z = self.regressors(e, moved, sc["prev"], reading, xp)
        w = (reading > 0).astype(e.dtype) / (1.0 + (reading / self.force_ref) ** 2)
        outer = z[..., :, None] * z[..., None, :] * w[..., None, None, None]
        sums = packed[..., :self.n_sums] + outer.reshape(outer.shape[:-3] + (self.n_sums,))
        n = sc["n"] + (reading > 0).astype(e.dtype)
        wsum = sc["wsum"] + w
        rss, k, b = self.solve(sums, xp)
        grid = xp.asarray(self.grid, dtype=e.dtype)
        floor = (0.05 / self.force_ref) ** 2  # RSS differences below (0.05 N)^2 are ties: they go to the door normal
        best = xp.argmin(rss + floor * (grid / (np.pi / 2)) ** 2, axis=-1)
        take = lambda a: xp.take_along_axis(a, best[..., None], axis=-1)[..., 0]  # noqa: E731
        far = xp.abs(grid - grid[best][..., None]) >= np.radians(10.0)
        margin = xp.min(xp.where(far, rss, xp.inf), axis=-1) - take(rss)
        sigma2 = take(rss) / xp.maximum(n - self.n_reg - 1.0, 1.0) + floor
        if self.sticky:  # pulling, the line changes only for one that fits better by the arc's confidence margin
            here = xp.argmin(xp.abs(grid - psi[..., None]), axis=-1)
            gain = xp.take_along_axis(rss, here[..., None], axis=-1)[..., 0] - take(rss)
            keep = (sc["pull"] > 0) & (gain < self.confidence * sigma2)
            best = xp.where(keep, here, best)
        # the estimate from 3 readings; with no hold from 2 (the reset's and the first over the threshold), so
        # that the arc's first step goes toward it, not into the constraint's zone on the other side half the time
        psi = xp.where(n >= (2 if self.quiet_holds == 0 else 3), grid[best], 0.0 * psi)
        sigma = self.noise_sigma(take(rss), wsum, n, xp)
        k_fit = xp.where(n >= self.n_reg + 3, take(k), 0.0 * n)  # a k from a handful of readings does not widen the arc
        # confident: the margin in noise variances, with min_dof residual degrees of freedom behind the variance
        confident = (margin >= self.confidence * sigma2) & (n >= self.n_reg + 1 + self.min_dof)
        ph = self._phase(e, reading, psi, t, sc, confident, sigma, k_fit, xp)
        ph.update(prev=reading, rss=take(rss) / xp.maximum(n, 1.0), margin=margin, k=take(k), b=take(b), n=n,
                  wsum=wsum, sigma=sigma)
        scal = [ph[name] for name in SCALARS]
        packed = xp.concatenate([sums, xp.stack(scal, axis=-1).astype(sums.dtype)], axis=-1)
        return pos, packed, psi, t

    def noise_sigma(self, rss: Any, wsum: Any, n: Any, xp: Any = np) -> Any:
        """The sensor noise the readings show (N): ``force_ref sqrt(RSS / sum w * n / (n - p))``,
        the best candidate's weighted mean squared residual (each reading's residual has the
        noise's variance whatever its weight) over the ``n - p`` degrees of freedom of ``n``
        readings and ``p`` regressors; 0 (unknown) until there is at least one. A clean sensor
        reads the ``(0.05 N)^2`` floor's sigma at most, never exactly 0."""
        dof = n - self.n_reg
        ms = xp.maximum(rss, 0.0) / xp.maximum(wsum, 1e-9) * n / xp.maximum(dof, 1.0)
        return xp.where(dof >= 1.0, self.force_ref * xp.sqrt(ms + (0.05 / self.force_ref) ** 2), 0.0 * rss)

    def probe_targets(self, sigma: Any, xp: Any = np):
        """The probe's force threshold (N) and least radius (m) for a noise ``sigma`` (N):
        ``noise_sigmas`` sigmas, between the clean sensor's ``force_threshold_clean`` and
        ``force_threshold`` (this one while the noise is unknown, ``sigma = 0``); the radius moves
        between ``probe_min_clean`` and ``probe_min`` alike, and so does the arc's bracket margin (rad)."""
        lo, hi = self.force_threshold_clean, self.force_threshold
        thr = xp.where(sigma > 0, xp.clip(self.noise_sigmas * sigma, lo, hi), hi)
        u = self._noisiness(thr, xp)
        bracket = self.bracket_clean + u * (self.bracket - self.bracket_clean)
        return thr, self.probe_min_clean + u * (self.probe_min - self.probe_min_clean), bracket

    def turn_margin(self, thr: Any, bracket: Any, xp: Any = np) -> Any:
        """How far past the estimate (rad) the arc turns while it waits for a confident fit: ``arc_turn_clean``
        bracket margins at the clean threshold ``thr``, ``arc_turn`` at the noisy one, moving with it as the
        bracket does. Why: a reading near the line costs least and tells most about where the line is,
        so a clean sensor's arc keeps close to its estimate; a noisy one needs the wider lever. The arc
        turns no nearer than ``arc_turn_steps`` (0.6) of its step past the estimate (in :meth:`_phase`),
        so it swings over three azimuths at least: two alone fit any line between them once ``k`` and a
        bias are free, and an arc that swings between two never becomes confident."""
        return (self.arc_turn_clean + self._noisiness(thr, xp) * (self.arc_turn - self.arc_turn_clean)) * bracket

    def _noisiness(self, thr: Any, xp: Any = np) -> Any:
        """Where the threshold ``thr`` sits between the clean (0) and the noisy (1) one: the radius,
        the bracket and the arc's step all move with it."""
        lo, hi = self.force_threshold_clean, self.force_threshold
        return xp.clip((thr - lo) / (hi - lo), 0.0, 1.0) if hi > lo else 1.0 + 0.0 * thr

    def arc_increment(self, r: Any, xp: Any = np, thr: Any = None) -> Any:
        """The arc's step in azimuth at radius ``r``: at most ``arc_step_deg`` (``arc_step_clean_deg`` at
        the clean threshold ``thr``, moving with it as the bracket does), and a chord within one step."""
        chord = 2.0 * xp.arcsin(xp.clip(0.95 * self.max_step / (2.0 * xp.maximum(r, 1e-6)), 0.0, 1.0))
        u = 1.0 if thr is None else self._noisiness(thr, xp)
        return xp.minimum(self.arc_step_clean + u * (self.arc_step - self.arc_step_clean), chord)

    def _phase(self, e: Any, reading: Any, psi: Any, t: Any, sc: dict, confident: Any, sigma: Any, k: Any, xp: Any):
        """Out until the force clears the threshold for the noise ``sigma`` (or ``probe_max``;
        :meth:`probe_targets`); then the arc, widened while the noise shows (to the radius where
        the fitted ``k`` gives the threshold), one
        increment per step toward the side where the estimate is not yet bracketed by the visited
        azimuths ``[lo, hi]``; once it is bracketed on both sides (or an edge is reached) the pull
        if the fit is ``confident``, else the arc goes on about the estimate (turning
        :meth:`turn_margin` past it or at an edge), until ``pull_reserve`` steps before the horizon; the pull waits
        for the widened radius."""
        d = xp.sqrt(xp.sum(e * e, axis=-1))
        out = sc["r_probe"] <= 0
        thr, r_min, m = self.probe_targets(sigma, xp)
        both = xp.minimum(reading, sc["prev"])  # two readings in a row: one noise spike does not start the arc
        # the quiet test: the first reading over the clean threshold, held for one step; two alike show a clean
        # sensor. On the arm the first (after a move) is off by the motion term, the held one is not: with
        # quiet_holds 2 a miss holds once more and compares two settled readings (within quiet_settled)
        # (not on the first reading: the one at reset is not the sensor's at rest there)
        first = out & (sc["held"] == 0) & (reading >= self.force_threshold_clean) & (t >= 1)
        if self.quiet_holds == 0:  # no hold: the arc starts at the first reading over the clean threshold
            quiet = first
        else:
            near = xp.abs(reading - sc["prev"])
            quiet = out & (both >= self.force_threshold_clean) & (
                ((sc["held"] == 1) & (near <= QUIET)) | ((sc["held"] == 3) & (near <= self.quiet_settled)))
        r_min = xp.where(quiet, self.probe_min_clean, r_min)
        again = out & (sc["held"] == 1) & ~quiet & (self.quiet_holds > 1)
        held = xp.where(first, 2.0 if self.quiet_holds == 0 else 1.0,
                        xp.where(again, 3.0, xp.where(sc["held"] % 2 == 1, 2.0, sc["held"])))
        # the step cap: a residual that holds the gripper short of probe_max must not stall the probe
        start = out & ~again & (quiet | (both >= thr) | (d >= self.probe_max - 1e-6) | (t >= self.out_steps))
        r = xp.where(start, xp.clip(d, r_min, self.probe_max), sc["r_probe"])
        arcing = ~out & (sc["pull"] <= 0)
        need = xp.clip(thr / xp.maximum(k * (1.0 + xp.abs(xp.sin(psi))), 1e-3), r_min, self.probe_max)
        r = xp.where(arcing & (k > 0), xp.maximum(r, need), r)
        reached = xp.abs(d - r) <= 0.1 * r
        alpha = xp.where(start, 0.0, sc["alpha"])
        lo = xp.where(start, 0.0, xp.where(arcing, xp.minimum(sc["lo"], alpha), sc["lo"]))
        hi = xp.where(start, 0.0, xp.where(arcing, xp.maximum(sc["hi"], alpha), sc["hi"]))
        edge = self.arc - 1e-6
        need_up = (psi + m > hi + 1e-6) & (hi < edge)
        need_down = (psi - m < lo - 1e-6) & (lo > -edge)
        bracketed = ~need_up & ~need_down
        late = t >= self.horizon - self.pull_reserve
        stop = (start | arcing) & ((bracketed & confident & reached) | late)
        prev_dir = xp.where(start, 1.0, sc["dir"])
        inc = self.arc_increment(r, xp, thr)
        tm = xp.maximum(self.turn_margin(thr, m, xp), self.arc_turn_steps * inc)  # > half a step: three azimuths
        turn = ((prev_dir > 0) & ((alpha >= psi + tm) | (alpha >= edge))) | \
               ((prev_dir < 0) & ((alpha <= psi - tm) | (alpha <= -edge)))
        free = xp.where(turn, -prev_dir, prev_dir)  # bracketed, not confident: about the estimate
        seek = xp.where(need_up & (~need_down | (psi >= alpha)), 1.0, -1.0)
        if self.sweep:  # both sides open: go on the way it goes (turning toward psi each step swings in place)
            keep_on = need_up & need_down
            if self.quiet_holds == 0:  # with no hold, the first step goes toward the two-reading estimate
                keep_on = keep_on & ~start
            seek = xp.where(keep_on, prev_dir, seek)
        direction = xp.where(bracketed, free, seek)
        moving = (start | arcing) & ~stop
        alpha = xp.where(moving, xp.clip(alpha + direction * inc, -self.arc, self.arc), alpha)
        pull = xp.where(stop, 1.0, sc["pull"])
        return dict(r_probe=r, alpha=alpha, lo=lo, hi=hi, dir=xp.where(moving, direction, prev_dir), pull=pull,
                    held=held)

    # -- features and actions ------------------------------------------------------------
    def heading(self, pos: Any, force: Any, psi: Any, xp: Any = np) -> Any:
        return psi

    def scalars(self, force: Any) -> dict:
        return {name: force[..., self.n_sums + i] for i, name in enumerate(SCALARS)}

    def compute(self, pos: Any, force: Any, psi: Any, t: Any, xp: Any = np) -> Any:
        sc = self.scalars(force)
        here = rotate_z(pos[..., 0, :], -psi, xp) / self.scale
        d = xp.sqrt(xp.sum(pos[..., 0, :] ** 2, axis=-1)) / self.scale
        out = (sc["r_probe"] <= 0).astype(pos.dtype)
        pull = sc["pull"]
        cols = [d, out, 1.0 - out - pull, pull, sc["r_probe"] / self.scale,
                xp.clip(xp.log(xp.maximum(sc["k"], 1e-3)) / 5.0, -2.0, 2.0), xp.clip(sc["b"] / 5.0, -3.0, 3.0),
                xp.log(sc["rss"] + 1e-4) / 10.0, xp.log(xp.maximum(sc["margin"], 0.0) + 1e-4) / 10.0,
                xp.sin(psi), xp.cos(psi)] + ([t / self.horizon] if self.clock else [])
        return xp.concatenate([here, xp.stack(cols, axis=-1)], axis=-1).astype(xp.float32)

    def base_action(self, pos: Any, force: Any, psi: Any, t: Any, xp: Any = np) -> Any:
        """The scripted base's normalised action (world frame): out, arc, or pull (module docstring)."""
        sc = self.scalars(force)
        e = pos[..., 0, :]
        d = xp.sqrt(xp.sum(e * e, axis=-1))
        zero = xp.zeros_like(d)
        thr, r_min, _ = self.probe_targets(sc["sigma"], xp)
        if self.aim_clean:  # until the quiet test: aim at the clean threshold (a noisy sensor soon reads over it)
            thr = xp.where(sc["held"] == 0, self.force_threshold_clean, thr)
        # F ~ d: aim at the threshold; until the quiet test at least out_min_grow further, so that a residual
        # holding the gripper just short of it cannot keep the test from ever starting (a policy learned to)
        least = xp.where(sc["held"] == 0, 1.0 + self.out_min_grow, 1.0)
        grow = xp.minimum(xp.maximum(thr / xp.maximum(sc["prev"], 1e-3), least), 3.0)
        out_d = xp.minimum(xp.minimum(d + self.max_step, xp.maximum(d, r_min) * grow), self.probe_max)
        out_d = xp.where(sc["held"] % 2 == 1, d, out_d)  # hold for the quiet test (1: first hold, 3: second)
        out_t = xp.stack([out_d, zero, zero], axis=-1)
        r, alpha = sc["r_probe"], sc["alpha"]
        arc_t = xp.stack([r * xp.cos(alpha), r * xp.sin(alpha), zero], axis=-1)
        target = xp.where((r <= 0)[..., None], out_t, arc_t)
        delta = target - e
        step = delta / xp.maximum(xp.max(xp.abs(delta), axis=-1, keepdims=True), self.max_step)
        pull = line_pull_action(e, psi, t + 10**6, self.max_step, self.extraction_distance, ((1.0, 0.0, 0.0),),
                                self.probe_min + 0.011, xp)
        return xp.where((sc["pull"] > 0)[..., None], pull, step)

    def world(self, psi: Any, local_action: Any, xp: Any = np, pos: Any = None, t: Any = None,
              force: Any = None) -> Any:
        if pos is None or t is None or force is None:
            raise ValueError("line_fit: world() needs the buffers (pos, force, t)")
        base = self.base_action(pos, force, psi, t, xp)
        scale = self.residual_scale
        if self.residual_k_ref is not None:  # a millimetre on a stiff element is newtons: less authority there
            k = self.scalars(force)["k"]
            scale = scale * xp.where(k > 0, xp.minimum(self.residual_k_ref / xp.maximum(k, 1e-3), 1.0), 1.0)[..., None]
        return xp.clip(base + rotate_z(local_action, psi, xp) * scale, -1.0, 1.0).astype(xp.float32)


def _traceable(xp: Any) -> None:
    """The fit needs ``xp.linalg.solve`` (numpy, jax.numpy and the ONNX tracer have it): one line, no traceback."""
    if getattr(xp, "linalg", None) is None:
        raise ValueError(f"features: line_fit needs an array module with linalg.solve (its fit solves one small "
                         f"linear system per candidate direction per step); {type(xp).__name__} has none")


def _check(name: str, value: float, lo: float, hi: float, unit: str, closed_lo: bool = False,
           closed_hi: bool = False) -> None:
    ok = (value >= lo if closed_lo else value > lo) and (value <= hi if closed_hi else value < hi)
    if not ok:
        lb, rb = "[" if closed_lo else "(", "]" if closed_hi else ")"
        raise ValueError(f"{name}: must be in {lb}{lo:g}, {hi:g}{rb} {unit}, got {value!r}")


EXTRA_CLASSES["line_fit"] = LineFitResidual
