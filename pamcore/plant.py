"""The benchmark plant: a digital twin of the paper's rig.

Eq. (21) per finger plus what a real rig adds:

* pressure dynamics: each chamber is a proportional valve (first-order lag)
  feeding tube and chamber, which fill and vent at different rates and are
  limited in how fast the pressure can change (choked flow);
* hysteresis between inflation and deflation: a Bouc-Wen element (n = 1)
  adding a torque of at most ``hysteresis_torque_n_m`` that reverses over
  ``hysteresis_width_rad`` of motion;
* pump and valve pressure ripple (an Ornstein-Uhlenbeck disturbance on each
  chamber), which makes the PAM vibrate: the paper's "jitter";
* flex-sensor noise and quantisation, pressure-sensor quantisation;
* sampling-time jitter of the rig's software-timed loop;
* the patient's finger as a load: passive stiffness (different in flexion and
  extension), viscous damping, inertia, and a velocity-dependent spastic term that resists
  extension faster than a threshold (Lance's definition of spasticity);
* the patient's own voluntary torque, from :mod:`pamcore.patient` (intent, capacity and
  fatigue), held over each step like the valves' setpoints.

The state is advanced by fixed-step RK4 in compiled kernels (numba) shared by
:class:`DigitalTwin` and the closed-loop simulator. Randomness enters only
through arrays of standard normals the caller draws from a seeded
``numpy.random.Generator``, so the same seed gives the same run, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

from pamcore.model import FloatArray, LagrangianCoefficients, PamModel, derive_coefficients
from pamcore.parameters import N_FINGERS, Material, PamGeometry
from pamcore.patient import PatientParameters, SimulatedPatient
from pamcore.plant_config import FingerPlantConfig, PlantConfig

# Column layout of the packed parameter array, shape (5, N_PARAMS).
MASS_L2 = 0
K_LIN = 1
K_CUB = 2
TORQUE_A = 3
TORQUE_B = 4
DAMPING = 5
TAU_VALVE = 6
TAU_FILL = 7
TAU_VENT = 8
RATE_FILL = 9
RATE_VENT = 10
HYST_TORQUE = 11
HYST_WIDTH = 12
K_FLEX = 13
K_EXT = 14
FINGER_INERTIA = 15
SPASTIC_GAIN = 16
SPASTIC_THRESHOLD = 17
RIPPLE_STD = 18
RIPPLE_TAU = 19
SENSOR_NOISE = 20
SENSOR_RES = 21
PRESSURE_RES = 22
FINGER_DAMPING = 23
VALVE_DEADBAND = 24
FASTEST_RATE = 25
N_PARAMS = 26

# State layout, shape (5, N_STATE).
THETA = 0
OMEGA = 1
HYST_Z = 2
VALVE_A = 3
CHAMBER_A = 4
VALVE_B = 5
CHAMBER_B = 6
RIPPLE_A = 7
RIPPLE_B = 8
SETPOINT_A = 9
SETPOINT_B = 10
VOLUNTARY = 11
"""The patient's own torque on the finger, N·m (flexing positive), held over a step: set by
:class:`DigitalTwin` from its :class:`~pamcore.patient.SimulatedPatient`, zero without one."""
N_STATE = 12
RK4_RATE_STEP = 2.0
"""Largest h·rate a sub-step may take (see :func:`plant_step`)."""
N_CONTINUOUS = 7  # θ, ω, z and the four pressures are integrated; ripple and setpoints are stepped.


def _geometry_of(f: FingerPlantConfig) -> PamGeometry:
    return PamGeometry(
        length_m=f.length_m,
        radius_m=f.radius_m,
        cavity_a_radius_m=f.cavity_a_radius_m,
        cavity_b_radius_m=f.cavity_b_radius_m,
        cavity_a_eccentricity_m=f.cavity_a_eccentricity_m,
        cavity_b_eccentricity_m=f.cavity_b_eccentricity_m,
        windings=f.windings,
        winding_pitch_m=f.winding_pitch_m,
        mass_kg=f.mass_kg,
    )


def finger_coefficients(config: PlantConfig) -> list[LagrangianCoefficients]:
    """Eq. (14) and (18) coefficients of each finger's PAM."""
    return [
        derive_coefficients(_geometry_of(f), Material("plant", f.shear_modulus_pa / 2.0, "plant"))
        for f in config.fingers
    ]


def pam_model(config: PlantConfig) -> PamModel:
    """The nominal Eq. (21) model of the plant's five PAMs (no rig effects, no finger)."""
    col = config.column
    return PamModel.from_parameters(
        length_m=col("length_m"),
        mass_kg=col("mass_kg"),
        coefficients=finger_coefficients(config),
        pressure_gain=col("pressure_gain"),
        stiffness_scale=col("stiffness_scale"),
        extension_gain=col("extension_gain"),
        damping_n_m_s_rad=col("damping_n_m_s_rad"),
    )


def pack_parameters(config: PlantConfig) -> FloatArray:
    """The plant's parameters as the ``(5, N_PARAMS)`` array the kernels read."""
    m = pam_model(config)
    col = config.column
    p = np.zeros((N_FINGERS, N_PARAMS))
    p[:, MASS_L2] = m.mass_length2_kg_m2
    p[:, K_LIN] = m.linear_stiffness_n_m_rad
    p[:, K_CUB] = m.cubic_stiffness_n_m_rad2
    p[:, TORQUE_A] = m.torque_a_n_m_per_kpa
    p[:, TORQUE_B] = m.torque_b_n_m_per_kpa
    p[:, DAMPING] = m.damping_n_m_s_rad
    p[:, TAU_VALVE] = col("valve_time_constant_s")
    p[:, TAU_FILL] = col("fill_time_constant_s")
    p[:, TAU_VENT] = col("vent_time_constant_s")
    p[:, RATE_FILL] = col("max_fill_rate_kpa_s")
    p[:, RATE_VENT] = col("max_vent_rate_kpa_s")
    p[:, HYST_TORQUE] = col("hysteresis_torque_n_m")
    p[:, HYST_WIDTH] = col("hysteresis_width_rad")
    p[:, K_FLEX] = col("finger_flexion_stiffness_n_m_rad")
    p[:, K_EXT] = col("finger_extension_stiffness_n_m_rad")
    p[:, FINGER_INERTIA] = col("finger_inertia_kg_m2")
    p[:, SPASTIC_GAIN] = col("spastic_gain_n_m_s_rad")
    p[:, SPASTIC_THRESHOLD] = col("spastic_threshold_rad_s")
    p[:, RIPPLE_STD] = col("pressure_ripple_kpa")
    p[:, RIPPLE_TAU] = col("pressure_ripple_time_constant_s")
    p[:, SENSOR_NOISE] = col("sensor_noise_rad")
    p[:, SENSOR_RES] = col("sensor_resolution_rad")
    p[:, PRESSURE_RES] = col("pressure_resolution_kpa")
    p[:, FINGER_DAMPING] = col("finger_damping_n_m_s_rad")
    p[:, VALVE_DEADBAND] = col("valve_deadband_kpa")
    p[:, FASTEST_RATE] = fastest_rate(p)
    return p


def fastest_rate(params: FloatArray) -> FloatArray:
    """The fastest decay rate of each finger's continuous state, 1/s, ``(f,)``.

    The damping over the smallest inertia Eq. (21) reaches within ±π, and the pressure
    path's time constants, from a packed ``(f, N_PARAMS)`` array (its ``FASTEST_RATE``
    column is what :func:`plant_step` sizes its sub-steps by).
    """
    p = np.atleast_2d(params)
    least_inertia = (1.0 / 20.0 - math.pi**2 / 504.0) * p[:, MASS_L2] + p[:, FINGER_INERTIA]
    return np.asarray(
        np.maximum.reduce(
            [
                (p[:, DAMPING] + p[:, FINGER_DAMPING]) / least_inertia,
                1.0 / p[:, TAU_VALVE],
                1.0 / p[:, TAU_FILL],
                1.0 / p[:, TAU_VENT],
            ]
        ),
        dtype=np.float64,
    )


@njit(cache=True)
def _derivative(
    p: FloatArray,
    x: FloatArray,
    ripple_a: float,
    ripple_b: float,
    set_a: float,
    set_b: float,
    voluntary: float,
    dx: FloatArray,
) -> None:
    th = x[THETA]
    om = x[OMEGA]
    z = x[HYST_Z]
    # Valve: first-order lag towards its setpoint (the command through its dead band).
    dx[VALVE_A] = (set_a - x[VALVE_A]) / p[TAU_VALVE]
    dx[VALVE_B] = (set_b - x[VALVE_B]) / p[TAU_VALVE]
    # Tube and chamber: fill and vent at different rates, with choked-flow limits.
    for valve, chamber in ((VALVE_A, CHAMBER_A), (VALVE_B, CHAMBER_B)):
        diff = x[valve] - x[chamber]
        rate = diff / (p[TAU_FILL] if diff > 0.0 else p[TAU_VENT])
        dx[chamber] = min(max(rate, -p[RATE_VENT]), p[RATE_FILL])
    pa = max(x[CHAMBER_A] + ripple_a, 0.0)
    pb = max(x[CHAMBER_B] + ripple_b, 0.0)
    drive = p[TORQUE_A] * pa - p[TORQUE_B] * pb + voluntary  # Eq. (14), and the patient's own
    restoring = (p[K_LIN] - p[K_CUB] * th) * th  # Eq. (21), elastic and gravity
    finger = (p[K_FLEX] if th > 0.0 else p[K_EXT]) * th + p[FINGER_DAMPING] * om
    spastic = 0.0
    if om < -p[SPASTIC_THRESHOLD]:  # resists extension faster than the threshold
        spastic = -p[SPASTIC_GAIN] * (om + p[SPASTIC_THRESHOLD])
    hysteresis = p[HYST_TORQUE] * z / p[HYST_WIDTH]
    inertia = (1.0 / 20.0 - th * th / 504.0) * p[MASS_L2] + p[FINGER_INERTIA]
    coriolis = (p[DAMPING] - th / 252.0 * p[MASS_L2] * om) * om
    dx[THETA] = om
    dx[OMEGA] = (drive - coriolis - restoring - finger + spastic - hysteresis) / inertia
    # Bouc-Wen, n = 1, A = 1, beta = gamma = 1 / (2 w): |z| saturates at w.
    half = 0.5 / p[HYST_WIDTH]
    dx[HYST_Z] = om - half * (abs(om) * z + om * abs(z))


@njit(cache=True)
def update_ripple(
    params: FloatArray, state: FloatArray, ripple_noise: FloatArray, dt: float
) -> None:
    """Advance the Ornstein-Uhlenbeck pressure ripple of each chamber by ``dt``."""
    for i in range(state.shape[0]):
        p = params[i]
        a = math.exp(-dt / p[RIPPLE_TAU])
        kick = p[RIPPLE_STD] * math.sqrt(1.0 - a * a)
        state[i, RIPPLE_A] = a * state[i, RIPPLE_A] + kick * ripple_noise[i, 0]
        state[i, RIPPLE_B] = a * state[i, RIPPLE_B] + kick * ripple_noise[i, 1]


@njit(cache=True)
def _play(previous: float, command: float, half_width: float) -> float:
    """Play (backlash) operator: follows ``command`` only once it leaves ±``half_width``."""
    if command > previous + half_width:
        return command - half_width
    if command < previous - half_width:
        return command + half_width
    return previous


@njit(cache=True)
def update_setpoints(
    params: FloatArray, state: FloatArray, cmd_a: FloatArray, cmd_b: FloatArray
) -> None:
    """The pressure each valve regulates to: the command through the valve's dead band.

    A vented command (0 kPa) always vents: the exhaust opens fully whatever the band.
    """
    for i in range(state.shape[0]):
        half = 0.5 * params[i, VALVE_DEADBAND]
        for col, cmd in ((SETPOINT_A, cmd_a[i]), (SETPOINT_B, cmd_b[i])):
            state[i, col] = 0.0 if cmd <= 0.0 else max(_play(state[i, col], cmd, half), 0.0)


@njit(cache=True)
def _substeps(p: FloatArray, dt: float, substeps: int) -> int:
    """At least ``substeps``, more for a finger whose fastest rate needs them (plant_step)."""
    return int(max(substeps, math.ceil(dt * p[FASTEST_RATE] / RK4_RATE_STEP)))


@njit(cache=True)
def _rk4_substep(
    p: FloatArray,
    x: FloatArray,
    ra: float,
    rb: float,
    dra: float,
    drb: float,
    sa: float,
    sb: float,
    tv: float,
    h: float,
    k1: FloatArray,
    k2: FloatArray,
    k3: FloatArray,
    k4: FloatArray,
    tmp: FloatArray,
) -> None:
    """One classical RK4 sub-step of length ``h`` of one finger's state ``x``, in place.

    The disturbance on the chambers (``ra``, ``rb``) rises by ``dra``, ``drb`` over the
    sub-step (0 for the ripple, held over a step; the change of a recorded pressure when
    replaying); the valves' setpoints ``sa``, ``sb`` and the patient's torque ``tv`` are held.
    """
    _derivative(p, x, ra, rb, sa, sb, tv, k1)
    for j in range(N_CONTINUOUS):
        tmp[j] = x[j] + 0.5 * h * k1[j]
    _derivative(p, tmp, ra + 0.5 * dra, rb + 0.5 * drb, sa, sb, tv, k2)
    for j in range(N_CONTINUOUS):
        tmp[j] = x[j] + 0.5 * h * k2[j]
    _derivative(p, tmp, ra + 0.5 * dra, rb + 0.5 * drb, sa, sb, tv, k3)
    for j in range(N_CONTINUOUS):
        tmp[j] = x[j] + h * k3[j]
    _derivative(p, tmp, ra + dra, rb + drb, sa, sb, tv, k4)
    for j in range(N_CONTINUOUS):
        x[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


@njit(cache=True)
def plant_step(
    params: FloatArray,
    state: FloatArray,
    cmd_a: FloatArray,
    cmd_b: FloatArray,
    ripple_noise: FloatArray,
    dt: float,
    substeps: int,
) -> None:
    """Advance every finger by ``dt`` seconds (RK4, at least ``substeps`` sub-steps).

    A finger whose damping or pressure path is faster than ``substeps`` can follow gets
    more sub-steps, so that each sub-step h keeps h·rate ≤ :data:`RK4_RATE_STEP` (RK4 is
    stable to 2.78 on the negative real axis): a stiff hand slows the twin, it does not
    make it diverge. ``ripple_noise`` is ``(5, 2)`` standard normals for this step's ripple.
    """
    update_ripple(params, state, ripple_noise, dt)
    update_setpoints(params, state, cmd_a, cmd_b)
    k1 = np.empty(N_CONTINUOUS)
    k2 = np.empty(N_CONTINUOUS)
    k3 = np.empty(N_CONTINUOUS)
    k4 = np.empty(N_CONTINUOUS)
    tmp = np.empty(N_CONTINUOUS)
    for i in range(state.shape[0]):
        p = params[i]
        x = state[i]
        ra = x[RIPPLE_A]
        rb = x[RIPPLE_B]
        sa = x[SETPOINT_A]
        sb = x[SETPOINT_B]
        n = _substeps(p, dt, substeps)
        h = dt / n
        for _ in range(n):
            _rk4_substep(p, x, ra, rb, 0.0, 0.0, sa, sb, x[VOLUNTARY], h, k1, k2, k3, k4, tmp)


@njit(cache=True)
def plant_derivative(params: FloatArray, state: FloatArray, out: FloatArray) -> None:
    """Time derivative of the continuous state, ``(5, N_CONTINUOUS)``, for general integrators.

    The ripple and the valves' setpoints are held at their current values, as
    :func:`plant_step` holds them over a step: call :func:`update_ripple` and
    :func:`update_setpoints` once per control period first.
    """
    for i in range(state.shape[0]):
        x = state[i]
        _derivative(
            params[i],
            x,
            x[RIPPLE_A],
            x[RIPPLE_B],
            x[SETPOINT_A],
            x[SETPOINT_B],
            x[VOLUNTARY],
            out[i],
        )


@njit(cache=True)
def quantise(value: float, resolution: float) -> float:
    """Round to the sensor's resolution (an ADC's least significant bit)."""
    return round(value / resolution) * resolution


@njit(cache=True)
def plant_measure(
    params: FloatArray,
    state: FloatArray,
    sensor_noise: FloatArray,
    angle_out: FloatArray,
    pressure_out: FloatArray,
) -> None:
    """What the rig's sensors read: noisy, quantised angles and chamber pressures.

    ``sensor_noise`` is ``(5,)`` standard normals.
    """
    for i in range(state.shape[0]):
        p = params[i]
        x = state[i]
        angle_out[i] = quantise(x[THETA] + p[SENSOR_NOISE] * sensor_noise[i], p[SENSOR_RES])
        pa = max(x[CHAMBER_A] + x[RIPPLE_A], 0.0)
        pb = max(x[CHAMBER_B] + x[RIPPLE_B], 0.0)
        pressure_out[i, 0] = quantise(pa, p[PRESSURE_RES])
        pressure_out[i, 1] = quantise(pb, p[PRESSURE_RES])


class DigitalTwin:
    """The rig's five PAMs on a patient's fingers, stepped by the caller.

    ``step`` advances exactly the time it is given: on a virtual clock the
    caller picks it, in real time it is the elapsed time. With a ``patient``
    (:class:`~pamcore.patient.PatientParameters`), the fingers also move by the patient's
    own torque: :meth:`set_intent` says what the patient tries to do, and each step holds
    the patient's torque over the step and advances their fatigue.
    """

    def __init__(
        self,
        config: PlantConfig,
        rng: np.random.Generator | int = 0,
        patient: PatientParameters | None = None,
    ) -> None:
        self.config = config
        self.params = pack_parameters(config)
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.patient = SimulatedPatient(patient or PatientParameters.paralysed())
        self.state = np.zeros((N_FINGERS, N_STATE))
        self._angle = np.zeros(N_FINGERS)
        self._pressure = np.zeros((N_FINGERS, 2))

    def reset(self) -> None:
        """Back to rest: straight fingers, vented chambers, a relaxed and rested patient."""
        self.state[:] = 0.0
        self.patient.rest()

    def set_intent(self, intent: npt.ArrayLike) -> None:
        """What the simulated patient tries to do from now on: per finger in [-1, 1], the
        fraction of their capacity, positive to flex (:meth:`SimulatedPatient.set_intent`)."""
        self.patient.set_intent(intent)

    def step(self, pressure_a_kpa: FloatArray, pressure_b_kpa: FloatArray, dt_s: float) -> None:
        """Apply the commanded chamber pressures (kPa, ``(5,)`` each) for ``dt_s`` seconds."""
        self.state[:, VOLUNTARY] = self.patient.advance(dt_s)
        plant_step(
            self.params,
            self.state,
            np.ascontiguousarray(pressure_a_kpa, dtype=np.float64),
            np.ascontiguousarray(pressure_b_kpa, dtype=np.float64),
            self.rng.standard_normal((N_FINGERS, 2)),
            dt_s,
            self.config.rig.substeps,
        )

    def measure(self) -> tuple[FloatArray, FloatArray]:
        """Sensor readings now: angles ``(5,)`` rad and chamber pressures ``(5, 2)`` kPa."""
        plant_measure(
            self.params,
            self.state,
            self.rng.standard_normal(N_FINGERS),
            self._angle,
            self._pressure,
        )
        return self._angle.copy(), self._pressure.copy()

    @property
    def true_angle_rad(self) -> npt.NDArray[np.float64]:
        """The fingers' true bending angles, without sensor effects, rad."""
        return np.asarray(self.state[:, THETA].copy())


# -- open-loop replay, for fitting the twin to recordings (pamcore.identification) ---------


@njit(cache=True, nogil=True)
def replay_commands(
    params: FloatArray,
    t_s: FloatArray,
    cmd_a: FloatArray,
    cmd_b: FloatArray,
    substeps: int,
    theta_out: FloatArray,
    pressure_out: FloatArray,
) -> None:
    """Replay recorded valve commands through :func:`plant_step`, from rest, noise-free.

    ``cmd_a``, ``cmd_b`` and ``theta_out`` are ``(n, f)`` for the ``f`` fingers of
    ``params`` (``(f, N_PARAMS)``); ``pressure_out`` is ``(n, f, 2)``. Sample ``k``
    is the state at ``t_s[k]`` before the command of sample ``k`` is applied, as a
    rig reads its sensors and then commands; the command of sample ``k`` is held
    until ``t_s[k + 1]``. No ripple, sensor noise or quantisation: the twin's
    deterministic part, to compare with what the sensors read.
    """
    f = params.shape[0]
    state = np.zeros((f, N_STATE))
    quiet = np.zeros((f, 2))
    a = np.empty(f)
    b = np.empty(f)
    for k in range(t_s.shape[0]):
        for i in range(f):
            theta_out[k, i] = state[i, THETA]
            pressure_out[k, i, 0] = state[i, CHAMBER_A]
            pressure_out[k, i, 1] = state[i, CHAMBER_B]
        if k + 1 < t_s.shape[0]:
            for i in range(f):
                a[i] = cmd_a[k, i]
                b[i] = cmd_b[k, i]
            plant_step(params, state, a, b, quiet, t_s[k + 1] - t_s[k], substeps)


@njit(cache=True, nogil=True)
def replay_pressures(
    params: FloatArray,
    t_s: FloatArray,
    pressure_a: FloatArray,
    pressure_b: FloatArray,
    substeps: int,
    theta_out: FloatArray,
) -> None:
    """The angle the mechanics of Eq. (21) give for recorded chamber pressures, from rest.

    The pressures (kPa, ``(n, f)``) are what the PAM feels, interpolated linearly
    between samples; they enter :func:`_derivative` where the ripple does, with
    valves and chambers held at zero, so the same mechanics run as in
    :func:`plant_step`, without the pressure path, with its rule for the sub-steps (at
    least ``substeps``, more for a stiff finger). ``theta_out`` ``(n, f)``: the angle at
    each sample time, rad.
    """
    f = params.shape[0]
    x = np.zeros(N_CONTINUOUS)
    k1 = np.empty(N_CONTINUOUS)
    k2 = np.empty(N_CONTINUOUS)
    k3 = np.empty(N_CONTINUOUS)
    k4 = np.empty(N_CONTINUOUS)
    tmp = np.empty(N_CONTINUOUS)
    n = t_s.shape[0]
    for i in range(f):
        p = params[i]
        x[:] = 0.0
        theta_out[0, i] = 0.0
        for k in range(n - 1):
            dt = t_s[k + 1] - t_s[k]
            m = _substeps(p, dt, substeps)
            h = dt / m
            pa0 = pressure_a[k, i]
            pb0 = pressure_b[k, i]
            dpa = (pressure_a[k + 1, i] - pa0) / m
            dpb = (pressure_b[k + 1, i] - pb0) / m
            for s in range(m):
                _rk4_substep(
                    p,
                    x,
                    pa0 + s * dpa,
                    pb0 + s * dpb,
                    dpa,
                    dpb,
                    0.0,
                    0.0,
                    0.0,
                    h,
                    k1,
                    k2,
                    k3,
                    k4,
                    tmp,
                )
            theta_out[k + 1, i] = x[THETA]
