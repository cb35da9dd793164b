"""Sim-gap perturbations: what a real force sensor, a real element and a real arm add
to the paper's model, as pure batched functions.

The analytic env, the native vector env, the JAX env (and, for the sensor, the MuJoCo
robot) call these functions; they run on numpy and ``jax.numpy`` arrays (the namespace
is picked from the inputs). Each episode has its own :class:`Levels`, drawn at reset
from the task settings (a fixed level, or uniform in a range ``[lo, hi]``).

Sensor, one reading per step ``t`` (``t = 0`` is the reset), from the true force ``F``:

* delay ``D`` whole steps: ``x_t = F_{t-D}``; the sensor reads 0 before the episode
  (tared at rest before the element pulls), so ``x_t = 0`` for ``t < D``;
* first-order lag ``l``: ``y_t = l y_{t-1} + (1 - l) x_t``, ``y_{-1} = 0``;
* bias ``b ~ N(0, force_bias_std^2)``, drawn once per episode;
* motion ``g s_t``: ``s_t`` is the length of the step's executed move (m, 0 at the reset)
  and ``g = force_motion_gain`` (N per m moved in a step). The simulated iiwa's sensed
  force differs from the model force mostly by its motion (tool inertia, unsettled
  contact): about -8.0 N per m/s of TCP speed (docs/robot.md), -40 N per m of step at its
  0.2 s control period;
* drift, a random walk: ``w_t = w_{t-1} + force_drift_std m_t``, ``w_{-1} = 0``;
* white noise ``force_noise_std n_t``;
* the reading ``max(y_t + b + w_t + g s_t + sigma n_t, 0)`` (a norm), rounded to the nearest
  multiple of ``force_quantum``.

Force law (the true force, which the force limit and the metrics use):

* stiffness ``k_eff = k (1 + h d / d_s)`` in every term (``h < 0`` softens);
* hysteresis ``c_h``: on a step that brings the gripper closer to G (``d`` smaller than
  before the step, unloading) the elastic term is ``(1 - c_h) k_eff d``;
* Coulomb friction ``c``: ``c`` N on top wherever ``d > 0`` (the element resists being
  drawn through its seat by a constant force, whatever the speed).

Actuator: the executed move is ``tracking_gain`` times the commanded one.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from flexdisassembly._array import namespace
from flexdisassembly.physics.force import ForceState, force_components, sensed_force

#: Task settings that are perturbations, in the order of the per-episode level uniforms.
LEVEL_FIELDS = (
    "force_noise_std",
    "force_bias_std",
    "force_drift_std",
    "force_lag",
    "force_delay",
    "force_quantum",
    "friction_force",
    "stiffness_hardening",
    "hysteresis",
    "tracking_gain",
    "force_motion_gain",
)
SENSOR_FIELDS = LEVEL_FIELDS[:6] + ("force_motion_gain",)
LAW_FIELDS = ("friction_force", "stiffness_hardening", "hysteresis")
ACTUATOR_FIELDS = ("tracking_gain",)


class Levels(NamedTuple):
    """One batch of episodes' perturbation levels (each of shape ``(...)``)."""

    noise_std: Any  # N
    bias: Any  # N, the drawn bias itself
    drift_std: Any  # N per step
    lag: Any  # in [0, 1)
    delay: Any  # int steps
    quantum: Any  # N, 0 = none
    friction: Any  # N
    hardening: Any  # h
    hysteresis: Any  # in [0, 1)
    gain: Any  # executed / commanded move
    motion: Any = 0.0  # N per m moved in the step (the sensed offset of motion)


class SensorState(NamedTuple):
    """What the sensor carries from one reading to the next."""

    history: Any  # (..., depth) true forces, newest first
    filtered: Any  # (...) lag filter output y
    drift: Any  # (...) random walk w


def draw_levels(ranges: dict[str, tuple[float, float]], u: Any, bias_normal: Any) -> Levels:
    """Levels from the settings' ranges ``(lo, hi)`` (equal for a fixed level) and
    uniforms ``u`` of shape ``(..., len(LEVEL_FIELDS))``: ``lo + u (hi - lo)``; the delay
    is an integer uniform in ``{lo, ..., hi}``; the bias is its std level times ``bias_normal``."""
    xp = namespace(u, bias_normal)
    value = {}
    for i, name in enumerate(LEVEL_FIELDS):
        lo, hi = ranges[name]
        if name == "force_delay":
            value[name] = xp.minimum(xp.floor(lo + u[..., i] * (hi - lo + 1)), hi).astype("int32")
        else:
            value[name] = lo + u[..., i] * (hi - lo)
    return Levels(
        value["force_noise_std"], value["force_bias_std"] * bias_normal, value["force_drift_std"],
        value["force_lag"], value["force_delay"], value["force_quantum"], value["friction_force"],
        value["stiffness_hardening"], value["hysteresis"], value["tracking_gain"], value["force_motion_gain"],
    )


def sensor_start(shape: tuple[int, ...], depth: int, xp: Any) -> SensorState:
    """The sensor before an episode's first reading: tared, every past reading 0."""
    return SensorState(xp.zeros(shape + (depth,)), xp.zeros(shape), xp.zeros(shape))


def quantize(x: Any, quantum: Any) -> Any:
    """``x`` rounded to the nearest multiple of ``quantum`` (unchanged where it is 0)."""
    xp = namespace(x, quantum)
    q = xp.where(quantum > 0, quantum, 1.0)
    return xp.where(quantum > 0, q * xp.round(x / q), x)


def sensor_step(state: SensorState, true_force: Any, levels: Levels, noise_normal: Any,
                drift_normal: Any, moved: Any = 0.0) -> tuple[Any, SensorState]:
    """One reading from the true force now: ``(reading, next state)``; ``moved``: the length
    of the move just executed (m; 0 at the reset); see the module."""
    xp = namespace(state.history, true_force)
    history = xp.concatenate([true_force[..., None], state.history[..., :-1]], axis=-1)
    delayed = xp.take_along_axis(history, levels.delay[..., None], axis=-1)[..., 0]
    filtered = levels.lag * state.filtered + (1.0 - levels.lag) * delayed
    drift = state.drift + levels.drift_std * drift_normal
    reading = quantize(sensed_force(filtered + levels.bias + drift + levels.motion * moved, levels.noise_std, noise_normal), levels.quantum)
    return reading, SensorState(history, filtered, drift)


def element_force(ex: Any, ey: Any, ez: Any, px: Any, py: Any, pz: Any, k: Any, a: Any,
                  levels: Levels | None, d_prev: Any, d_s: float) -> ForceState:
    """The true force state with the force-law perturbations of ``levels`` (the plain
    model, :func:`~flexdisassembly.physics.force.force_components`, where ``levels`` is None).
    ``d_prev``: the distance before this step (hysteresis); ``d_s``: the extraction distance."""
    if levels is None:
        return force_components(ex, ey, ez, px, py, pz, k, a)
    xp = namespace(ex, ey, ez, k, levels.hardening)
    d = xp.sqrt(ex * ex + ey * ey + ez * ez)
    st = force_components(ex, ey, ez, px, py, pz, k * (1.0 + levels.hardening * d / d_s), a)
    elastic = xp.where(d < d_prev, (1.0 - levels.hysteresis) * st.elastic, st.elastic)
    total = xp.where(d > 0.0, elastic + st.gripper + levels.friction, 0.0 * st.total)
    return st._replace(elastic=elastic, total=total)
