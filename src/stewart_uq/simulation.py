"""Closed-loop simulation of a batch of (uncertain) robots under the nominal controller.

:func:`simulate` is the main entry point: the plant is a
:class:`~stewart_uq.params.RobotParameters`, possibly a batch of ``n``
samples, all integrated in one compiled call (in parallel over samples); the
controller is the PID computed torque of the paper's eqs. (4)-(7) built on
``controller_model``, the robot the controller believes it drives.  There is no
silent default for it: a :class:`~stewart_uq.uncertainty.Samples` design brings
its base robot, a single plant is its own (perfect) model, and a batch of plants
needs ``controller_model`` explicitly.

References
----------
.. [1] The paper's section 2.3, eqs. (4)-(7) and (14) (``docs/paper.md``).
.. [2] ``docs/conventions.md``: controller, trajectories, initial state, metric.
"""

from __future__ import annotations

import dataclasses
import math
import os
import threading
import time as _time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, get_args

import numpy as np
from numpy.typing import NDArray

from . import _closedloop as CL
from . import _kernels as K
from ._checks import check_range, did_you_mean, readonly_contiguous
from ._packing import pack
from .joint_space import check_workspace, joint_reference
from .kinematics import solve_forward_kinematics
from .params import Gains, RobotParameters
from .resolution import check_resolution, trajectory_motion_rate
from .rotations import matrix_to_quat, relative_angle
from .status import Status
from .trajectory import Trajectory
from .uncertainty import Samples

if TYPE_CHECKING:
    import xarray as xr
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure, SubFigure

__all__ = ["DEFAULT_DT", "SimulationOptions", "SimulationResult", "Status", "simulate"]

#: Default RK4 step [s], from the convergence study in docs/validation.md.
DEFAULT_DT = 1e-3


#: Status code of a sample whose time step does not resolve the motion (not a kernel code).
UNRESOLVED = int(Status.UNRESOLVED)


def _drop(a: NDArray[Any] | None, single: bool) -> Any:
    if a is None or not single:
        return a
    return a[0]


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Time series of a closed-loop simulation.

    Arrays carry a leading sample axis of length ``n`` for a batch of plants
    and none for a single plant.  Outputs of a failed sample are NaN from its
    failure on; its ``status`` says why.  A sample flagged ``unresolved`` (the
    time step does not resolve the motion or the loop) keeps its series for
    inspection, but its metrics are NaN like those of any failure.

    Attributes
    ----------
    time : ndarray (n_t,)
        Output times [s], every ``output_dt`` from 0 (included).
    q_desired : ndarray (n_t, 6)
        Desired leg lengths from the nominal inverse kinematics [m].
    error : ndarray ([n,] n_t, 6)
        Joint errors ``q_d - q`` [m] in the *true* leg lengths ``q``: with encoder
        zero offsets ``dq`` the controller sees ``q_d - (q + dq)`` instead, and
        drives that to zero, so a constant ``dq_i`` leaves ``e_i -> +dq_i``
        (every RMSE and peak output measures this true error).
    forces : ndarray ([n,] n_t, 6)
        Commanded actuator forces [N].
    position : ndarray ([n,] n_t, 3) or None
        Actual platform position [m].
    quaternion : ndarray ([n,] n_t, 4) or None
        Actual platform orientation, unit quaternion (w, x, y, z).
    status : ndarray ([n],) of int
        Per-sample status (:class:`Status`).
    fail_time : ndarray ([n],)
        Time of the failure [s] (NaN for samples that finished).
    stats : dict
        Integrator statistics: method, dt, steps, wall time, samples.
    """

    time: NDArray[np.float64]
    q_desired: NDArray[np.float64]
    error: NDArray[np.float64]
    forces: NDArray[np.float64]
    position: NDArray[np.float64] | None
    quaternion: NDArray[np.float64] | None
    status: NDArray[np.int64]
    fail_time: NDArray[np.float64]
    trajectory: Trajectory
    stats: dict[str, Any] = field(default_factory=dict)

    # ------------------------------------------------------------------ shape helpers
    @property
    def is_batch(self) -> bool:
        """Whether the result has a sample axis."""
        return self.status.ndim == 1

    @property
    def ok(self) -> NDArray[np.bool_] | bool:
        """Mask of the samples that finished without failure."""
        out = self.status == K.OK
        return out if self.is_batch else bool(out)

    @property
    def status_names(self) -> list[str] | str:
        """Status as text."""
        if self.is_batch:
            return [Status.text(s) for s in self.status]
        return Status.text(self.status)

    @property
    def q(self) -> NDArray[np.float64]:
        """Actual leg lengths ``q_d - error`` [m]."""
        return self.q_desired - self.error

    # ------------------------------------------------------------------ metrics
    def rmse(self, form: Literal["rms", "literal"] = "rms") -> NDArray[np.float64] | float:
        """Tracking RMSE of eq. (14), one value per sample [m].

        Parameters
        ----------
        form : {"rms", "literal"}
            ``"rms"`` (default; ``docs/conventions.md``): ``(1/6) sum_i sqrt(mean_t e_i(t)^2)``
            over the whole output grid.  ``"literal"``: the paper's printed
            ``(1/6) sum_i sqrt(e_i^T e_i)`` with no time normalisation, which
            depends on the sampling rate.

        Returns
        -------
        float or ndarray (n,)
            NaN for failed samples.
        """
        e = self.error
        if form == "rms":
            per_leg = np.sqrt(np.mean(e * e, axis=-2))
        elif form == "literal":
            per_leg = np.sqrt(np.sum(e * e, axis=-2))
        else:
            raise ValueError(f"rmse: form = {form!r} is not one of 'rms', 'literal'")
        out = per_leg.mean(axis=-1)
        out = np.where(self.status == K.OK, out, np.nan)
        return out if self.is_batch else float(out)

    def peak_error(self) -> NDArray[np.float64] | float:
        """Largest absolute joint error over legs and time [m] (NaN for failed samples)."""
        out = np.max(np.abs(self.error), axis=(-2, -1))
        out = np.where(self.status == K.OK, out, np.nan)
        return out if self.is_batch else float(out)

    def peak_force(self) -> NDArray[np.float64] | float:
        """Largest absolute commanded force over legs and time [N] (NaN for failed samples)."""
        out = np.max(np.abs(self.forces), axis=(-2, -1))
        out = np.where(self.status == K.OK, out, np.nan)
        return out if self.is_batch else float(out)

    def workspace_error(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Position error norm [m] and orientation error angle [rad] against the desired pose.

        Returns
        -------
        position_error, orientation_error : ndarray ([n,] n_t)
        """
        if self.position is None or self.quaternion is None:
            raise ValueError("workspace_error needs the pose: simulate with record_pose=True")
        d = self.trajectory.evaluate(self.time)
        pos_err = np.linalg.norm(self.position - d.p, axis=-1)
        return pos_err, relative_angle(matrix_to_quat(d.R), self.quaternion)

    def peak_workspace_error(self) -> tuple[NDArray[np.float64] | float, NDArray[np.float64] | float]:
        """Peak position [m] and orientation [rad] errors over time."""
        pe, oe = self.workspace_error()
        return np.max(pe, axis=-1), np.max(oe, axis=-1)

    def sample(self, i: int) -> SimulationResult:
        """The i-th sample of a batch as a single result."""
        if not self.is_batch:
            raise TypeError("a single SimulationResult has no samples to select")
        def sel(a: NDArray[Any] | None) -> Any:
            return None if a is None else a[i]
        return SimulationResult(self.time, self.q_desired, self.error[i], self.forces[i], sel(self.position),
                                sel(self.quaternion), self.status[i], self.fail_time[i], self.trajectory,
                                dict(self.stats))

    def to_xarray(self) -> xr.Dataset:
        """The result as an :class:`xarray.Dataset` (dims sample, time, leg)."""
        import xarray as xr

        b = self.is_batch
        lead = ("sample",) if b else ()
        data: dict[str, Any] = {
            "q_desired": (("time", "leg"), self.q_desired, {"units": "m"}),
            "error": ((*lead, "time", "leg"), self.error, {"units": "m", "long_name": "q_d - q"}),
            "forces": ((*lead, "time", "leg"), self.forces, {"units": "N"}),
            "status": (lead, self.status),
            "fail_time": (lead, self.fail_time, {"units": "s"}),
            "rmse": (lead, self.rmse(), {"units": "m", "long_name": "eq. (14), true RMS"}),
        }
        if self.position is not None and self.quaternion is not None:
            data["position"] = ((*lead, "time", "xyz"), self.position, {"units": "m"})
            data["quaternion"] = ((*lead, "time", "wxyz"), self.quaternion)
        coords = {"time": self.time, "leg": np.arange(1, 7)}
        attrs = {k: (int(v) if isinstance(v, bool) else v if isinstance(v, (int, float, str)) else str(v))
                 for k, v in self.stats.items()}
        attrs["trajectory"] = repr(self.trajectory)
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def plot(self, sample: int | None = None,
             ax: list[Axes] | tuple[Axes, ...] | NDArray[np.object_] | None = None) -> Figure | SubFigure:
        """Platform position, joint errors and commanded forces of one robot (a batch needs ``sample=i``)."""
        from .plots import plot_simulation

        return plot_simulation(self, sample=sample, ax=ax)


# ----------------------------------------------------------------------------- prepared references
# The desired joint motion on the RK4 half-step grid and the workspace check
# depend only on the trajectory, the controller model and the time grid, not
# on the plants; a study calls simulate() many times with the same ones, so
# they are kept in a small LRU cache.  Only frozen (immutable, hashable)
# dataclass trajectories are cached, keyed by value; the controller model by
# its packed parameter row (all the kernels ever see of it).

@dataclass(frozen=True, eq=False)
class _Prepared:
    ref_q: NDArray[np.float64]  # (2 n_steps + 1, 6) read-only, C-contiguous
    ref_qd: NDArray[np.float64]
    ref_qdd: NDArray[np.float64]
    ctrl_p0: NDArray[np.float64]  # desired pose at t = 0: the controller's first estimate
    ctrl_R0: NDArray[np.float64]
    checked: list[bool]  # [workspace check passed]
    motion_rate: float = 0.0  # max |qddot_d| / max |qdot_d| [1/s] (resolution rule)


_PREP_CACHE: OrderedDict[Any, _Prepared] = OrderedDict()
_PREP_CACHE_SIZE = 8
_PREP_LOCK = threading.Lock()


def _prep_key(trajectory: Trajectory, ctrl: RobotParameters, dt: float, n_steps: int) -> Any:
    """Cache key, or None when the trajectory is not a frozen (immutable) dataclass."""
    params = getattr(type(trajectory), "__dataclass_params__", None)
    if params is None or not params.frozen:
        return None
    try:
        hash(trajectory)
    except TypeError:
        return None
    return (type(trajectory), trajectory, pack(ctrl).tobytes(), float(dt), int(n_steps))


def _prepare(trajectory: Trajectory, ctrl: RobotParameters, dt: float, n_steps: int, n_out: int,
             workspace_check: bool) -> _Prepared:
    """Reference on the half-step grid and the workspace check, cached (see above)."""
    key = _prep_key(trajectory, ctrl, dt, n_steps)
    prep = None
    if key is not None:
        with _PREP_LOCK:
            prep = _PREP_CACHE.get(key)
            if prep is not None:
                _PREP_CACHE.move_to_end(key)
    if prep is None:
        # reference on the half-step grid (RK4 stages)
        t_half = 0.5 * dt * np.arange(2 * n_steps + 1)
        ref = joint_reference(trajectory, ctrl, t_half)
        d0 = trajectory.evaluate(np.array([0.0]))
        prep = _Prepared(readonly_contiguous(ref.q), readonly_contiguous(ref.qdot), readonly_contiguous(ref.qddot),
                         readonly_contiguous(d0.p[0]), readonly_contiguous(d0.R[0]), [False],
                         trajectory_motion_rate(trajectory, ctrl, dt))
    if workspace_check and not prep.checked[0]:
        check_workspace(trajectory, ctrl, np.linspace(0.0, n_steps * dt, 2 * n_out - 1))
        prep.checked[0] = True
    if key is not None:
        with _PREP_LOCK:
            _PREP_CACHE[key] = prep
            _PREP_CACHE.move_to_end(key)
            while len(_PREP_CACHE) > _PREP_CACHE_SIZE:
                _PREP_CACHE.popitem(last=False)
    return prep


def _plant_and_model(plant: RobotParameters | Samples | None, controller_model: RobotParameters | None
                     ) -> tuple[RobotParameters, RobotParameters, NDArray[np.bool_] | None]:
    """The plant batch, the controller's model and the valid mask of a design (see :func:`simulate`)."""
    valid = None
    if isinstance(plant, Samples):
        if plant.model is None:
            raise ValueError("simulate: these Samples carry no UncertaintyModel, so their base robot is unknown; "
                             "pass controller_model=... (the robot the controller's model is built on)")
        if controller_model is None:
            controller_model = plant.model.base
        valid = np.asarray(plant.valid)
        plant = plant.params
    if plant is None:
        if controller_model is None:
            raise TypeError("simulate: give the plant (a RobotParameters or Samples), e.g. "
                            "simulate(trajectory, RobotParameters.paper())")
        plant = controller_model
    if not isinstance(plant, RobotParameters):
        raise TypeError(f"simulate: plant must be a RobotParameters or a Samples design, got {type(plant).__name__}")
    if controller_model is None:
        if plant.is_batch:
            raise ValueError(
                f"simulate: a batch of {len(plant)} plants needs controller_model=... (the robot the controller's "
                "model is built on, e.g. the nominal robot the samples were drawn around); pass the Samples "
                "themselves (simulate(trajectory, samples)) to use their base robot")
        controller_model = plant
    if not isinstance(controller_model, RobotParameters):
        raise TypeError(f"simulate: controller_model must be a RobotParameters, got "
                        f"{type(controller_model).__name__}")
    if controller_model.is_batch:
        raise ValueError("simulate: controller_model must be a single robot (the controller's model)")
    return plant, controller_model, valid


#: Largest memory one :func:`simulate` call may need [bytes]; ``None``: the smaller of 8 GiB and half
#: the physical memory.
MAX_MEMORY: int | None = None
# floats held per point of the half-step reference grid while it is built (poses, rotations, twists,
# accelerations and the three leg arrays, with temporaries): a generous upper estimate
_REF_FLOATS = 64


def _memory_limit() -> int:
    if MAX_MEMORY is not None:
        return int(MAX_MEMORY)
    limit = 8 * 2**30
    try:
        phys = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):  # not POSIX
        return limit
    return min(limit, phys // 2) if phys > 0 else limit


def _check_memory(n: int, n_out: int, n_steps: int, record_pose: bool, dt: float, t_end: float,
                  output_dt: float) -> None:
    """Refuse a call whose arrays would not fit in memory, with the estimate, before allocating them."""
    out_bytes = 8 * n * n_out * (6 + 6 + (7 if record_pose else 0))
    ref_bytes = 8 * _REF_FLOATS * (2 * n_steps + 1)
    total = out_bytes + ref_bytes
    limit = _memory_limit()
    if total > limit:
        def size(b: float) -> str:
            for unit in ("KiB", "MiB", "GiB"):
                b /= 1024.0
                if b < 1024.0:
                    return f"{b:.3g} {unit}"
            return f"{b / 1024.0:.3g} TiB"

        raise ValueError(
            f"simulate: this call needs about {size(total)} (outputs: {n} samples x {n_out} output times, "
            f"{size(out_bytes)}; reference: {2 * n_steps + 1} half steps, {size(ref_bytes)}; "
            f"{n * n_steps:.3g} sample-steps), above the limit of {size(limit)}: dt = {dt!r} s, "
            f"t_end = {t_end!r} s, output_dt = {output_dt!r} s; use fewer samples per call, a shorter "
            "window or a larger dt / output_dt"
        )


#: Integrators of :func:`simulate`.
Integrator = Literal["rk4", "scipy"]
METHODS: tuple[str, ...] = get_args(Integrator)
#: Poses the controller may evaluate its model at.
ControllerPose = Literal["estimated", "true"]
CONTROLLER_POSES: tuple[str, ...] = get_args(ControllerPose)


def steps_per(period: float, dt: float) -> int | None:
    """RK4 steps of ``dt`` in ``period`` when ``period`` is a whole multiple of ``dt`` (to 1e-9), else None."""
    k = round(period / dt)
    return k if k >= 1 and abs(k * dt - period) <= 1e-9 * period else None


@dataclass(frozen=True)
class SimulationOptions:
    """How :func:`simulate` integrates the closed loop and runs the controller: the one home of the defaults.

    Frozen and validated at construction: a field outside its range raises a :class:`ValueError` naming the
    field, the value and the allowed range.  A study builds one from its ``[simulation]`` and ``[controller]``
    tables (:meth:`stewart_uq.study.Study.simulation_options`).

    Parameters
    ----------
    dt : float
        RK4 step [s], > 0 (default 1 ms, from the convergence study in docs/validation.md).  A step that does not
        resolve the loop or the desired motion (:func:`stewart_uq.resolution.check_resolution`) flags every
        sample that finished with status ``unresolved`` and issues an
        :class:`~stewart_uq.resolution.UnresolvedStepWarning`.
    output_dt : float
        Output sampling interval [s] (default 1 ms, the RMSE grid), a whole multiple of ``dt``.
    divergence_threshold : float
        A sample whose joint error exceeds this [m] (> 0, default 0.05) is flagged ``diverged``.
    method : {"rk4", "scipy"}
        Fixed-step compiled RK4 (default) or SciPy's adaptive DOP853 per sample (slow; for validation).
    rtol, atol : float
        Relative and absolute tolerances of the ``"scipy"`` method (> 0; defaults 1e-10 and 1e-12).
    feedforward : bool
        Include ``qddot_d`` in ``w_c`` (default); ``False`` is the paper's literal eq. (7).
    controller_pose : {"estimated", "true"}
        The pose the controller evaluates its model at: its own forward kinematics of the measured leg lengths
        with the nominal geometry (default), or the plant's true pose and twist.
    control_period : float or None
        Zero-order hold: the controller runs every ``control_period`` [s] (a whole multiple of ``dt``; RK4
        only), its integral updated discretely.  Default ``None``: continuous time (evaluated at every
        integrator stage).
    fk_tol : float
        Tolerance of the controller's forward kinematics [m] (> 0, default 1e-12).
    workspace_check : bool
        Refuse a trajectory that leaves the nominal workspace before simulating (default).
    """

    dt: float = DEFAULT_DT
    output_dt: float = 1e-3
    divergence_threshold: float = 0.05
    method: Integrator = "rk4"
    rtol: float = 1e-10
    atol: float = 1e-12
    feedforward: bool = True
    controller_pose: ControllerPose = "estimated"
    control_period: float | None = None
    fk_tol: float = 1e-12
    workspace_check: bool = True

    def __post_init__(self) -> None:
        own = "SimulationOptions"
        checked: dict[str, Any] = {}
        for name, unit in (("dt", "s"), ("output_dt", "s"), ("divergence_threshold", "m"), ("rtol", ""),
                           ("atol", ""), ("fk_tol", "m")):
            checked[name] = check_range(f"{own}.{name}", getattr(self, name), 0.0, math.inf, unit=unit)
        dt, output_dt = checked["dt"], checked["output_dt"]
        if steps_per(output_dt, dt) is None:
            raise ValueError(f"{own}.output_dt = {output_dt!r} s must be a whole multiple of dt = {dt!r} s")
        for name, choices in (("method", METHODS), ("controller_pose", CONTROLLER_POSES)):
            if getattr(self, name) not in choices:
                raise ValueError(f"{own}.{name} = {getattr(self, name)!r} is not one of "
                                 f"{', '.join(map(repr, choices))}")
        for name in ("feedforward", "workspace_check"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"{own}.{name} = {getattr(self, name)!r} must be True or False")
            checked[name] = bool(getattr(self, name))
        if self.control_period is not None:
            cp = check_range(f"{own}.control_period", self.control_period, 0.0, math.inf, unit="s")
            if steps_per(cp, dt) is None:
                raise ValueError(f"{own}.control_period = {cp!r} s must be a whole multiple of dt = {dt!r} s")
            if self.method == "scipy":
                raise ValueError(f"{own}.control_period (zero-order hold) needs method='rk4'")
            checked["control_period"] = cp
        for name, value in checked.items():
            object.__setattr__(self, name, value)

    def replace(self, **changes: Any) -> SimulationOptions:
        """A copy with some fields changed (validated again); an unknown field is a :class:`TypeError`."""
        fields = [f.name for f in dataclasses.fields(self)]
        for key in changes:
            if key not in fields:
                raise TypeError(f"SimulationOptions has no field {key!r}{did_you_mean(key, fields)}; fields: "
                                f"{', '.join(fields)}")
        return dataclasses.replace(self, **changes)

    @property
    def record_every(self) -> int:
        """RK4 steps per output sample, ``output_dt / dt``."""
        k = steps_per(self.output_dt, self.dt)
        assert k is not None  # checked at construction
        return k

    @property
    def hold_every(self) -> int:
        """RK4 steps per control period (0: continuous control)."""
        k = None if self.control_period is None else steps_per(self.control_period, self.dt)
        return 0 if k is None else k


_DEFAULT_OPTIONS = SimulationOptions()


#: Tolerance [m] and most Newton steps of the forward kinematics of the plants' initial poses.
_START_FK_TOL = 1e-13
_START_FK_ITERS = 50


def _initial_state(pk_plant: NDArray[np.float64], q0: NDArray[np.float64], p_guess: NDArray[np.float64],
                   R_guess: NDArray[np.float64], n: int) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Initial states of ``n`` plants at rest at the leg lengths ``q0``, and their status.

    The plants' poses by the compiled forward kinematics (``_START_FK_TOL``, ``_START_FK_ITERS``) from the
    controller's initial pose: :func:`~stewart_uq.kinematics.solve_forward_kinematics`, the compiled step of
    :func:`~stewart_uq.kinematics.forward_kinematics` without the checks of arguments that are ours, with
    arguments of the same types (so the same compiled code, which the warm-up's ``fk`` and ``single_fk``
    groups compile).

    Parameters
    ----------
    pk_plant : ndarray (n, PACK_SIZE)
        The packed plants (:func:`stewart_uq._packing.pack`, read-only).
    q0 : ndarray (6,) or (n, 6)
        Their true leg lengths at the start [m].
    p_guess : ndarray (3,)
        Platform position the Newton iteration starts from (the controller's initial pose) [m].
    R_guess : ndarray (3, 3)
        Its rotation matrix [-].
    n : int
        Number of plants.

    Returns
    -------
    y0 : ndarray (n, 19)
        The closed loop's states (:mod:`stewart_uq._closedloop`): pose, zero twist, zero PID integral.  A plant
        whose forward kinematics does not converge gets a finite placeholder (the origin, unrotated).
    status : ndarray (n,) of int64
        ``Status.OK``, or ``Status.NOT_CONVERGED`` where the forward kinematics did not converge.
    """
    qf = np.empty((n, 6))
    qf[:] = q0
    qf.setflags(write=False)  # read-only, as forward_kinematics passes it: the same compiled signature
    pf = np.empty((n, 3))
    pf[:] = p_guess
    Rf = np.empty((n, 3, 3))
    Rf[:] = R_guess
    fk_status, _, _ = solve_forward_kinematics(pk_plant, qf, pf, Rf, _START_FK_TOL, _START_FK_ITERS)
    y0 = np.zeros((n, 19))
    good = fk_status == K.OK
    if good.all():
        # the usual case, without boolean indexing: a one-plant call's Python part 102-105 us with this path,
        # 121-130 us with the masks (bench_simulate.py --python-part, 2026-12-24, Zen 3)
        y0[:, 0:3] = pf
        y0[:, 3:7] = matrix_to_quat(Rf)
        return y0, fk_status
    status = np.where(good, K.OK, K.NOT_CONVERGED).astype(np.int64, copy=False)
    y0[good, 0:3] = pf[good]
    y0[good, 3:7] = matrix_to_quat(Rf[good])
    y0[~good, 3] = 1.0
    return y0, status


def simulate(
    trajectory: Trajectory,
    plant: RobotParameters | Samples | None = None,
    controller_model: RobotParameters | None = None,
    *,
    gains: Gains | None = None,
    options: SimulationOptions | None = None,
    t_end: float | None = None,
    record_pose: bool = True,
    parallel: bool | None = None,
    **changes: Any,
) -> SimulationResult:
    """Simulate the PID computed-torque loop for one plant or a batch of plants.

    Parameters
    ----------
    trajectory : Trajectory
        Desired platform motion (:class:`~stewart_uq.trajectory.Circle`,
        :class:`~stewart_uq.trajectory.Rotation`, a CSV trajectory, ...).
    plant : RobotParameters or Samples
        The simulated ("true") robot; a batch of ``n`` robots is simulated
        in one call.  A :class:`~stewart_uq.uncertainty.Samples` design is
        simulated with its base robot as the controller's model (invalid
        samples get the status ``invalid parameters``).  ``None``: the
        controller model itself (a perfect model).
    controller_model : RobotParameters, optional
        The (single) robot the controller's model is built on.  Default: the
        base robot of a ``Samples`` plant, or a single plant itself (a perfect
        model); required for a batch of ``RobotParameters``.
    gains : Gains, optional
        PID gains; default ``Gains.paper()`` (wr = 80 rad/s, xi = 1).
    options : SimulationOptions, optional
        Integrator and controller settings (step, output grid, method, feed-forward, pose, zero-order hold,
        ...); default ``SimulationOptions()``.
    t_end : float, optional
        End of the simulation [s]; default ``trajectory.t_end`` (T + settle),
        rounded up to a whole number of ``output_dt``.
    record_pose : bool
        Keep the platform pose time series.
    parallel : bool, optional
        Force the parallel (or serial) driver; default by batch size.
    **changes
        Fields of :class:`SimulationOptions` changed for this call, a shorthand:
        ``simulate(traj, plant, dt=5e-4)`` is ``simulate(traj, plant, options=SimulationOptions(dt=5e-4))``,
        and with ``options`` given they change those options.  Any other name is a :class:`TypeError`.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ValueError
        Invalid settings, or arrays that would need more memory than
        :data:`MAX_MEMORY` (the message gives the estimate).
    """
    t_wall = _time.perf_counter()
    opts = _DEFAULT_OPTIONS if options is None else options
    if not isinstance(opts, SimulationOptions):
        raise TypeError(f"simulate: options must be a SimulationOptions, got {type(opts).__name__}")
    if changes:
        opts = opts.replace(**changes)
    plant, ctrl, valid = _plant_and_model(plant, controller_model)
    gains = Gains.paper() if gains is None else gains
    dt, output_dt, method = opts.dt, opts.output_dt, opts.method
    rec_every, zoh_every = opts.record_every, opts.hold_every
    t_end = trajectory.t_end if t_end is None else check_range("simulate: t_end", t_end, 0.0, math.inf, unit="s")
    n_out = math.ceil(t_end / output_dt - 1e-9) + 1
    n_steps = (n_out - 1) * rec_every
    _check_memory(len(plant) if plant.is_batch else 1, n_out, n_steps, record_pose, dt, t_end, output_dt)
    prep = _prepare(trajectory, ctrl, dt, n_steps, n_out, opts.workspace_check)

    single = not plant.is_batch
    n = 1 if single else len(plant)
    ref_q, ref_qd, ref_qdd = prep.ref_q, prep.ref_qd, prep.ref_qdd
    ctrl_p0, ctrl_R0 = prep.ctrl_p0, prep.ctrl_R0

    # initial plant state: at rest with its measured leg lengths equal to q_d(0) (the true lengths
    # q_d(0) - dq + dq_hat: a homed robot, no start-up transient from encoder offsets)
    q0 = ref_q[0]  # (6,): _initial_state broadcasts it to the plants
    if plant.dq is not None or ctrl.dq is not None:
        q0 = q0 - (0.0 if plant.dq is None else plant.dq) + (0.0 if ctrl.dq is None else ctrl.dq)
    pk_plant = np.ascontiguousarray(pack(plant))
    pk_ctrl = np.ascontiguousarray(pack(ctrl)[0])
    y0, status = _initial_state(pk_plant, q0, ctrl_p0, ctrl_R0, n)
    if valid is not None:
        status[~valid.reshape(n)] = K.INVALID

    opt = np.zeros(CL.N_OPT)
    opt[CL.O_KP] = gains.kp
    opt[CL.O_KD] = gains.kd
    opt[CL.O_KI] = gains.ki
    opt[CL.O_FF] = 1.0 if opts.feedforward else 0.0
    opt[CL.O_TRUE_POSE] = 1.0 if opts.controller_pose == "true" else 0.0
    opt[CL.O_FK_TOL] = opts.fk_tol
    opt[CL.O_FK_ITERS] = 20
    opt[CL.O_ERR_MAX] = opts.divergence_threshold

    # the kernels write every output row up to a sample's failure; the rest is set to NaN below
    out_err = np.empty((n, n_out, 6))
    out_f = np.empty((n, n_out, 6))
    out_pose = np.empty((n, n_out if record_pose else 1, 7))
    fail_step = np.full(n, -1, dtype=np.int64)

    if method == "rk4":
        CL.simulate.run(n, pk_plant, pk_ctrl, opt, y0, ctrl_p0, ctrl_R0, dt, n_steps, rec_every, zoh_every,
                        ref_q, ref_qd, ref_qdd, out_err, out_f, out_pose, record_pose, status, fail_step,
                        parallel=parallel)
    else:
        _simulate_scipy(trajectory, ctrl, pk_plant, pk_ctrl, opt, y0, ctrl_p0, ctrl_R0, n_out, output_dt,
                        opts.rtol, opts.atol, out_err, out_f, out_pose, record_pose, status, fail_step)
        rec_every = 1
    # mark everything from the failing output sample on as invalid
    fail_time = np.full(n, np.nan)
    time = output_dt * np.arange(n_out)
    for i in np.flatnonzero(status != K.OK):
        fs = max(int(fail_step[i]), 0)
        o = fs // rec_every
        out_err[i, o:] = np.nan
        out_f[i, o:] = np.nan
        out_pose[i, o:] = np.nan
        fail_time[i] = fs * (dt if method == "rk4" else output_dt)
    # a step that does not resolve the motion or the loop: flag the samples that finished (one verdict per call)
    resolution = check_resolution(dt, gains, prep.motion_rate, warn=method == "rk4")
    resolved = method != "rk4" or resolution.resolved
    if not resolved:
        status[status == K.OK] = UNRESOLVED
    stats = {
        "method": method,
        "dt": dt if method == "rk4" else float("nan"),
        "n_steps": n_steps if method == "rk4" else -1,
        "output_dt": output_dt,
        "n_samples": n,
        "n_failed": int(np.count_nonzero(status != K.OK)),
        "resolved": bool(resolved),
        "dt_loop": resolution.z_loop,  # dt * fastest closed-loop pole [-]
        "dt_motion": resolution.z_motion,  # dt * rate of the desired leg motion [-]
        "wall_time": _time.perf_counter() - t_wall,
        "simulated_seconds": float(n * n_steps * dt),
        "feedforward": opts.feedforward,
        "controller_pose": opts.controller_pose,
        "control_period": float("nan") if opts.control_period is None else float(opts.control_period),
    }
    pos = out_pose[..., 0:3] if record_pose else None
    quat = out_pose[..., 3:7] if record_pose else None
    q_desired = ref_q[:: 2 * rec_every][:n_out] if method == "rk4" else joint_reference(trajectory, ctrl, time).q
    return SimulationResult(
        time=np.asarray(time, dtype=np.float64),
        q_desired=np.array(q_desired),
        error=_drop(out_err, single),
        forces=_drop(out_f, single),
        position=_drop(pos, single),
        quaternion=_drop(quat, single),
        status=_drop(status, single),
        fail_time=_drop(fail_time, single),
        trajectory=trajectory,
        stats=stats,
    )


def _simulate_scipy(trajectory: Trajectory, ctrl: RobotParameters, pk_plant: NDArray[np.float64],
                    pk_ctrl: NDArray[np.float64], opt: NDArray[np.float64], y0: NDArray[np.float64],
                    ctrl_p0: NDArray[np.float64], ctrl_R0: NDArray[np.float64], n_out: int, output_dt: float,
                    rtol: float, atol: float, out_err: NDArray[np.float64], out_f: NDArray[np.float64],
                    out_pose: NDArray[np.float64], record_pose: bool, status: NDArray[np.int64],
                    fail_step: NDArray[np.int64]) -> None:
    """Per-sample adaptive integration with SciPy's DOP853 (validation and baseline)."""
    from scipy.integrate import solve_ivp

    t_eval = output_dt * np.arange(n_out)
    pks = 1 if pk_plant.shape[0] > 1 else 0
    dy = np.empty(19)
    f = np.empty(6)
    err = np.empty(6)
    for i in range(y0.shape[0]):
        if status[i] != K.OK:
            continue
        wk = CL.new_work()
        CL.init_cache(pk_ctrl, wk, ctrl_p0, ctrl_R0)
        pki = pk_plant[i * pks]
        failed = [K.OK]

        def rhs(t: float, y: NDArray[np.float64]) -> NDArray[np.float64]:
            r = joint_reference(trajectory, ctrl, np.array([t]))
            y = np.ascontiguousarray(y)
            st = CL.rhs_one(pki, pk_ctrl, opt, t, y, r.q, r.qdot, r.qddot, wk, dy, f, err)  # noqa: B023
            if st != K.OK:
                failed[0] = st  # noqa: B023
                return np.full(19, np.nan)
            return dy.copy()

        sol = solve_ivp(rhs, (0.0, t_eval[-1]), y0[i], method="DOP853", t_eval=t_eval, rtol=rtol, atol=atol)
        if not sol.success or failed[0] != K.OK:
            status[i] = failed[0] if failed[0] != K.OK else K.DIVERGED
            fail_step[i] = 0 if sol.y.shape[1] == 0 else sol.y.shape[1]
        m = sol.y.shape[1]
        for o in range(m):
            y = np.ascontiguousarray(sol.y[:, o])
            r = joint_reference(trajectory, ctrl, np.array([t_eval[o]]))
            CL.rhs_one(pki, pk_ctrl, opt, t_eval[o], y, r.q, r.qdot, r.qddot, wk, dy, f, err)
            if not np.max(np.abs(err)) <= opt[CL.O_ERR_MAX]:  # same divergence rule as the RK4 driver
                status[i] = K.DIVERGED
                fail_step[i] = o
                break
            out_err[i, o] = err
            out_f[i, o] = f
            if record_pose:
                out_pose[i, o, :3] = y[:3]
                out_pose[i, o, 3:] = y[3:7] / np.linalg.norm(y[3:7])
