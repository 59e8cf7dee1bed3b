"""Ahead-of-time compilation (stewart_uq.warmup): after warm_up a batched study compiles nothing.

The slow test runs warm_up(single=True) (what ``stewart-uq compile`` runs) in a fresh process on an empty numba
cache (its own NUMBA_CACHE_DIR), then a second fresh process runs batched simulations of another trajectory and
size, one-robot and two-robot simulations and a Monte Carlo study, and counts the signatures any stewart_uq
kernel had to compile (numba's cache misses): none.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

import stewart_uq as su
from stewart_uq import _closedloop as CL
from stewart_uq import _drivers as D
from stewart_uq import warmup

_COUNT_MISSES = r"""
import json, sys
import numpy as np
import stewart_uq as su
from numba.core.dispatcher import Dispatcher
from stewart_uq import _closedloop, _drivers, _kernels, _linalg, warmup
from stewart_uq.montecarlo import MonteCarloConfig, monte_carlo
from stewart_uq.study import TrajectorySpec
cold = warmup.cache_is_cold()
plants = su.sample(su.UncertaintyModel.paper(), 13, seed=3).params
su.simulate(su.Rotation(wmax=2.0), plants, controller_model=su.RobotParameters.paper(), t_end=0.05)
su.simulate(su.Circle(vmax=0.5), plants[:7], controller_model=su.RobotParameters.paper(), t_end=0.05,
            record_pose=False)
su.simulate(su.Circle(vmax=0.6), su.RobotParameters.paper(), t_end=0.05)  # one robot: the one-sample path
su.simulate(su.Rotation(wmax=1.0), plants[:2], controller_model=su.RobotParameters.paper(), t_end=0.05)
monte_carlo(MonteCarloConfig(trajectory=TrajectorySpec(kind="circle"), speeds=(1.0,), n_samples=9, n_paths=2))
mods = (_kernels, _linalg, _drivers, _closedloop, warmup)
disp = [d for m in mods for d in vars(m).values() if isinstance(d, Dispatcher)]
disp += [d.jit for m in mods for d in vars(m).values() if isinstance(d, _drivers.Driver)]
misses = {d.py_func.__qualname__: len(d.stats.cache_misses) for d in disp if d.stats.cache_misses}
hits = sum(len(d.stats.cache_hits) for d in disp)
print(json.dumps({"cold": cold, "misses": misses, "hits": hits}))
"""


@pytest.mark.slow
def test_warm_up_on_an_empty_cache_covers_a_batched_study(tmp_path) -> None:  # type: ignore[no-untyped-def]
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    code = "from stewart_uq.warmup import warm_up; r = warm_up(single=True); print(r.cold, r.helper, r.helper_ok)"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    cold, helper, helper_ok = out.stdout.split()
    assert cold == "True"  # the empty cache was detected
    assert helper == str((os.cpu_count() or 1) > 1) and helper_ok == helper
    out = subprocess.run([sys.executable, "-c", _COUNT_MISSES], env=env, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["cold"] is False
    assert res["misses"] == {}  # nothing compiled: every signature came from the warmed cache
    assert res["hits"] >= 5  # fk, kinematics and the closed loop were loaded, not skipped


def test_fk_blocks_threshold_is_the_closed_loops() -> None:
    # a batched simulation's initial forward kinematics must use the Newton kernel of its controller
    assert D.forward_kinematics.block_min == CL.simulate.block_min


def test_simulate_starts_with_the_forward_kinematics_the_warm_up_compiles() -> None:
    # The warm-up's groups "fk" and "single_fk" compile the forward-kinematics driver for the initial poses of a
    # batch and of one plant.  simulate must call it with the argument types they use (the public
    # forward_kinematics': read-only robots and leg lengths); with others numba compiles signatures of its own
    # on a cold cache (about 3 s, found by a review).  No new signature after one plant and a batch of 9.
    warmup.compile_group("fk")
    warmup.compile_group("single_fk")
    before = set(D.forward_kinematics.jit.signatures)
    plants = su.sample(su.UncertaintyModel.paper(), 9, seed=3).params
    nominal = su.RobotParameters.paper()
    su.simulate(su.Circle(vmax=0.6), plants, controller_model=nominal, t_end=0.002)
    su.simulate(su.Circle(vmax=0.6), plants.sample(0), controller_model=nominal, t_end=0.002)
    assert set(D.forward_kinematics.jit.signatures) == before


def test_compile_group_names_and_warm_cache() -> None:
    with pytest.raises(ValueError, match="warm-up group = 'all' is not one of 'fk', 'reference', 'terms', "
                                         "'dynamics', 'loop', 'single_fk', 'single'"):
        warmup.compile_group("all")
    r = warmup.warm_up(helper=False, single=True)  # in this process: compiles whatever the suite has not yet
    assert not r.helper and not r.helper_ok
    assert warmup.cache_is_cold() is False  # the closed loop is now in the cache index


def test_warmup_command_names_a_bad_group(capsys) -> None:  # type: ignore[no-untyped-def]
    # `python -m stewart_uq.warmup` with a misspelt group: a message and exit status 2, nothing compiled
    assert warmup.main(["fk", "singel"]) == 2
    err = capsys.readouterr().err
    assert "group = 'singel' is not one of 'fk', 'reference'" in err and "--precompile DEST" in err
