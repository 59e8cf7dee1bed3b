"""Regression check for the performance work: outputs must not change beyond rounding.

``save`` records reference outputs of the current code; ``check`` compares the
current code against them.  Tolerance: max abs difference <= 1e-12 times the
signal scale (max abs of the reference) of each output.  The performance work
keeps every output bit-identical (difference 0) to the code before it
(commit fe2bca8); to rebuild the reference from that commit:

    git worktree add --detach /tmp/orig fe2bca8
    PYTHONPATH=/tmp/orig/src python benchmarks/regression.py save ref.npz

    PYTHONPATH=src python benchmarks/regression.py save  ref.npz
    PYTHONPATH=src python benchmarks/regression.py check ref.npz
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import stewart_uq as su
from stewart_uq.trajectory import Circle, Rotation

NOMINAL = su.RobotParameters.paper()  # the controller's model: the paper's robot


def _poses(rng: np.random.Generator, n: int):  # type: ignore[no-untyped-def]
    p = np.array([0.0, 0.0, 0.5]) + rng.uniform(-0.05, 0.05, (n, 3))
    ang = rng.uniform(-0.15, 0.15, (n, 3))
    R = np.empty((n, 3, 3))
    for i, (a, b, c) in enumerate(ang):
        ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
        Rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
        Ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
        Rz = np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
        R[i] = Rz @ Ry @ Rx
    return p, R


def compute() -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    plants = su.sample(su.UncertaintyModel.paper(), 20, seed=1).params
    for name, traj in (("circle", Circle(vmax=0.6)), ("rotation", Rotation(wmax=2.46))):
        r = su.simulate(traj, plants, controller_model=NOMINAL, record_pose=True)
        out[f"{name}_error"] = r.error
        out[f"{name}_forces"] = r.forces
        out[f"{name}_position"] = r.position
        out[f"{name}_status"] = r.status.astype(float)
        r1 = su.simulate(traj, plants.sample(3), controller_model=NOMINAL, record_pose=False)
        out[f"{name}_single_error"] = r1.error
        out[f"{name}_single_forces"] = r1.forces
    # true-pose controller and zero-order hold variants (other branches of _stage),
    # small batches (one sample at a time) and larger ones (SIMD blocks, with padding)
    for tag, sub in (("", plants[:4]), ("_blk", plants[:11])):
        r = su.simulate(Circle(vmax=0.6), sub, controller_model=NOMINAL, controller_pose="true", record_pose=False)
        out[f"truepose{tag}_error"] = r.error
        out[f"truepose{tag}_forces"] = r.forces
        r = su.simulate(Circle(vmax=0.6), sub, controller_model=NOMINAL, control_period=2e-3, record_pose=False)
        out[f"zoh{tag}_error"] = r.error
        out[f"zoh{tag}_forces"] = r.forces
    # failures in some samples of a block: divergence, forward kinematics not converging
    r = su.simulate(Circle(vmax=0.6), plants[:13], controller_model=NOMINAL, divergence_threshold=1.2e-6, record_pose=False)
    out["diverge_error"] = r.error
    out["diverge_status"] = r.status.astype(float)
    out["diverge_fail_time"] = r.fail_time
    r = su.simulate(Rotation(wmax=2.46), plants[:9], controller_model=NOMINAL, fk_tol=1.2e-16, record_pose=False)
    out["fkfail_error"] = r.error
    out["fkfail_status"] = r.status.astype(float)
    out["fkfail_fail_time"] = r.fail_time

    rng = np.random.default_rng(7)
    n = 300
    p, R = _poses(rng, n)
    v = rng.normal(0, 0.3, (n, 3))
    w = rng.normal(0, 1.0, (n, 3))
    a = rng.normal(0, 3.0, (n, 3))
    dw = rng.normal(0, 10.0, (n, 3))
    f = rng.normal(70, 30, (n, 6))
    nominal = su.RobotParameters.paper()
    batch = su.sample(su.UncertaintyModel.paper(), n, seed=3).params
    for tag, prm in (("nom", nominal), ("batch", batch)):
        acc_a, acc_dw = su.forward_dynamics(prm, p, R, v, w, f)
        out[f"fd_a_{tag}"] = acc_a
        out[f"fd_dw_{tag}"] = acc_dw
        out[f"id_{tag}"] = su.inverse_dynamics(prm, p, R, v, w, a, dw)
        q = su.leg_lengths(prm, p, R)
        out[f"ik_{tag}"] = q
        fk = su.forward_kinematics(prm, q)
        out[f"fk_p_{tag}"] = fk.p
        out[f"fk_R_{tag}"] = fk.R
        out[f"fk_it_{tag}"] = fk.iterations.astype(float)
        M, eta, u, J = su.model_terms(prm, p, R, v, w)
        out[f"M_{tag}"] = M
        out[f"eta_{tag}"] = eta
        out[f"u_{tag}"] = u
        out[f"J_{tag}"] = J
        lm = su.leg_motion(prm, p, R, v, w, a, dw)
        out[f"ldd_{tag}"] = lm.qddot
    # single evaluations and broadcasting shapes
    a1, dw1 = su.forward_dynamics(nominal, p[0], R[0], v[0], w[0], f[0])
    out["fd1_a"] = a1
    out["fd1_dw"] = dw1
    out["id1"] = su.inverse_dynamics(nominal, p[0], R[0], v[0], w[0], a[0], dw[0])
    a2, _ = su.forward_dynamics(batch[:5], p[0], R[0], v[0], w[0], f[:5])
    out["fd_bcast"] = a2
    a3, _ = su.forward_dynamics(nominal, p[:6].reshape(2, 3, 3), R[:6].reshape(2, 3, 3, 3), v[0], w[0],
                                f[:6].reshape(2, 3, 6))
    out["fd_2d"] = a3
    jd = su.joint_space_dynamics(nominal, su.leg_lengths(nominal, p[:20], R[:20]), rng.normal(0, 0.1, (20, 6)))
    out["jsd_A"] = jd.A
    out["jsd_h"] = jd.h
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=["save", "check"])
    ap.add_argument("file")
    ap.add_argument("--rtol", type=float, default=1e-12)
    args = ap.parse_args()
    out = compute()
    if args.mode == "save":
        np.savez(args.file, **out)
        print(f"saved {len(out)} arrays to {args.file}")
        return 0
    ref = np.load(args.file)
    bad = 0
    worst = 0.0
    for k in ref.files:
        r, c = ref[k], out.get(k)
        if c is None:
            print(f"FAIL {k}: missing")
            bad += 1
            continue
        if r.shape != c.shape:
            print(f"FAIL {k}: shape {c.shape} != {r.shape}")
            bad += 1
            continue
        if not np.array_equal(np.isnan(r), np.isnan(c)):
            print(f"FAIL {k}: NaN pattern differs")
            bad += 1
            continue
        m = ~np.isnan(r)
        scale = float(np.max(np.abs(r[m]))) if m.any() else 1.0
        d = float(np.max(np.abs(r[m] - c[m]))) if m.any() else 0.0
        rel = d / scale if scale > 0 else d
        worst = max(worst, rel)
        flag = "FAIL" if rel > args.rtol else "ok  "
        if rel > args.rtol:
            bad += 1
        print(f"{flag} {k:22s} shape {r.shape!s:16s} scale {scale:9.3g}  max|diff| {d:9.3g}  rel {rel:8.2e}")
    print(f"worst relative difference {worst:.3e}; {bad} failures")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
