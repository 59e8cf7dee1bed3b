"""Scalar outputs of a closed-loop simulation: one registry, one value per sample.

Every Monte Carlo and Sobol run computes all of them (they are cheap next to the simulation); the ``[outputs]``
table of a study says which are reported, and ``[sensitivity] output`` which is analysed.  Failed samples
(any status but ``ok``) give NaN.

==========================  ======  ==================================================================
name                        unit    definition
==========================  ======  ==================================================================
``rmse``                    m       eq. (14) as a true RMS: ``(1/6) sum_i sqrt(mean_t e_i(t)^2)``
``rmse_literal``            m       eq. (14) as printed: ``(1/6) sum_i sqrt(sum_t e_i(t)^2)``
``peak_error``              m       ``max_{i,t} |e_i(t)|``, the largest joint error
``peak_force``              N       ``max_{i,t} |f_i(t)|``, the largest commanded leg force
``peak_position_error``     m       ``max_t |p(t) - p_d(t)|``, workspace position error
``rms_position_error``      m       ``sqrt(mean_t |p(t) - p_d(t)|^2)``
``peak_orientation_error``  rad     ``max_t angle(R_d(t)^T R(t))``
``rms_orientation_error``   rad     ``sqrt(mean_t angle(R_d(t)^T R(t))^2)``
==========================  ======  ==================================================================

``e_i = q_d,i - q_i`` is the joint (leg length) error of leg i in the *true* leg length ``q_i`` (with encoder zero
offsets ``dq`` the controller sees ``q_d,i - (q_i + dq_i)`` and drives it to zero, leaving ``e_i -> +dq_i``;
docs/conventions.md "Joint errors"), ``t`` runs over the output grid.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from .simulation import SimulationResult

__all__ = ["OUTPUTS", "Output", "evaluate"]


@dataclass(frozen=True)
class Output:
    """A scalar output of a simulation.

    Attributes
    ----------
    name : str
    unit : str
        SI unit of the value.
    description : str
    needs_pose : bool
        Whether it needs the recorded platform pose (the workspace errors).
    """

    name: str
    unit: str
    description: str
    needs_pose: bool = False


OUTPUTS: dict[str, Output] = {o.name: o for o in (
    Output("rmse", "m", "joint-space RMSE, eq. (14) as a true RMS over time"),
    Output("rmse_literal", "m", "eq. (14) as printed (no time normalisation)"),
    Output("peak_error", "m", "largest joint error over legs and time"),
    Output("peak_force", "N", "largest commanded leg force over legs and time"),
    Output("peak_position_error", "m", "largest workspace position error over time", True),
    Output("rms_position_error", "m", "RMS workspace position error over time", True),
    Output("peak_orientation_error", "rad", "largest workspace orientation error over time", True),
    Output("rms_orientation_error", "rad", "RMS workspace orientation error over time", True),
)}  # fmt: skip


def evaluate(result: SimulationResult, names: Iterable[str] | None = None) -> dict[str, NDArray[np.float64]]:
    """The outputs ``names`` (default all) of a batched :class:`~stewart_uq.simulation.SimulationResult`.

    Parameters
    ----------
    result : SimulationResult
        A batch of simulations; the workspace outputs need ``record_pose=True``.
    names : iterable of str, optional
        Output names (keys of :data:`OUTPUTS`); default all that the result allows.

    Returns
    -------
    dict of ndarray (n,)
        One value per sample [unit of the output]; NaN where the sample failed.
    """
    wanted = list(OUTPUTS) if names is None else list(names)
    has_pose = result.position is not None and result.quaternion is not None
    ok = np.asarray(result.ok)
    out: dict[str, NDArray[np.float64]] = {}
    direct: dict[str, Callable[[], Any]] = {
        "rmse": result.rmse, "rmse_literal": lambda: result.rmse("literal"),
        "peak_error": result.peak_error, "peak_force": result.peak_force,
    }
    for name in wanted:
        if name in direct:
            out[name] = direct[name]()
    if has_pose and any(OUTPUTS[n].needs_pose for n in wanted):
        pe, oe = result.workspace_error()
        series = {"position": pe, "orientation": oe}
        for name in wanted:
            if not OUTPUTS[name].needs_pose:
                continue
            kind, what = name.split("_")[0], name.split("_")[1]
            e = series[what]
            val = np.max(e, axis=-1) if kind == "peak" else np.sqrt(np.mean(e * e, axis=-1))
            out[name] = np.where(ok, val, np.nan)
    return out
