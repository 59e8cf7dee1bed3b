"""The model-form options (docs/conventions.md, "Model options"): leg members and the controller's model.

References
----------
* docs/conventions.md, "Model options": hollow tubes ``m = rho pi (r^2 - ri^2) L``,
  ``I = m (3 (r^2 + ri^2) + L^2) / 12``, ``ri = r - leg_wall``; massless members; the controller's model
  without friction (``compensate_friction = false``) or without legs (``model_legs = "massless"``).
* tests/_reference_dynamics.py: the independent Kane rebuild, whose tube is the outer minus the inner solid
  cylinder (not the closed form of the package) and whose massless member has zero mass and inertia.
* Platform Newton-Euler for massless legs: the legs are two-force members, so
  ``sum_i s_i f_i = mp (a - g)`` and ``sum_i (P_i x s_i) f_i = I_B dw + w x I_B w`` without friction.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from _reference_dynamics import (
    RefRobot,
    SinesMotion,
    body_configuration,
    body_inertias,
    body_masses,
    build_pinocchio_model,
    energy,
    fd8,
    kane_inverse_dynamics,
    partial_velocities,
    pinocchio_generalized_force,
    quadratic_path,
    random_states,
    rel_err,
)
from stewart_uq import RobotParameters, dynamics, kinematics
from stewart_uq.geometry import inertial_properties
from stewart_uq.params import ParameterError
from stewart_uq.study import ControllerSpec, SpecError, Study

PAPER = RobotParameters.paper()
HOLLOW = PAPER.replace(legs="hollow", leg_wall=0.003)
MASSLESS = PAPER.replace(legs="massless")
#: far from Table 1 (unequal members and radii, given mp, strong friction), hollow with a thick wall
HOLLOW_PERTURBED = PAPER.replace(rp=0.25, phi_p=math.radians(100), rb=0.31, phi_b=math.radians(40), s=0.3,
                                 r_leg_u=0.02, r_leg_d=0.035, mp=7.5, cu=0.5, cp=2.0, cs=0.8, z0=0.55,
                                 legs="hollow", leg_wall=0.008)
MASSLESS_FRICTION = MASSLESS.replace(cu=0.5, cp=2.0, cs=0.8)
Z3 = np.zeros(3)
ROBOTS = [HOLLOW, MASSLESS, HOLLOW_PERTURBED, MASSLESS_FRICTION]
IDS = ["hollow", "massless", "hollow-perturbed", "massless-strong-friction"]


# ================================================================================== members
def test_member_masses_and_inertias():
    # Hand formulas of docs/conventions.md with Table 1 (r = 0.03 m, rho_l = 7874 kg/m^3, s = 0.5) and the
    # home leg length l0 of geometry.home_leg_length: a 3 mm wall, ri = 0.027 m.
    l0 = float(np.sqrt(0.5**2 + 0.24**2 + 0.29**2 - 2 * 0.24 * 0.29 * np.cos(np.radians(110 - 32) / 2)))
    L = 0.5 * l0
    m = 7874 * math.pi * (0.03**2 - 0.027**2) * L
    ip = inertial_properties(HOLLOW)
    assert ip.m_lower == pytest.approx(m, rel=1e-14) and ip.m_upper == pytest.approx(m, rel=1e-14)
    assert ip.i_lower == pytest.approx(m * (3 * (0.03**2 + 0.027**2) + L**2) / 12, rel=1e-14)
    # 19 % of the solid member's mass (1 - 0.9^2), the solid one being 5.927 kg (report.py's note)
    assert ip.m_lower / inertial_properties(PAPER).m_lower == pytest.approx(0.19, rel=1e-12)
    # a wall as thick as the radius is the solid cylinder, to the bit
    full = inertial_properties(PAPER.replace(legs="hollow", leg_wall=0.03))
    assert (full.m_lower, full.i_lower) == (inertial_properties(PAPER).m_lower, inertial_properties(PAPER).i_lower)
    zero = inertial_properties(MASSLESS)
    assert (zero.m_lower, zero.m_upper, zero.i_lower, zero.i_upper) == (0.0, 0.0, 0.0, 0.0)
    # the platform and the member lengths do not depend on the leg model
    assert zero.mp == inertial_properties(PAPER).mp and zero.len_lower == inertial_properties(PAPER).len_lower


def test_leg_options_are_validated():
    with pytest.raises(ParameterError, match=r"legs = 'tubes' is not one of 'solid', 'hollow', 'massless'"):
        PAPER.replace(legs="tubes")
    with pytest.raises(ParameterError, match="cannot be batched"):
        PAPER.replace(legs=np.array(["solid", "massless"]))
    with pytest.raises(ParameterError, match=r"legs = 'hollow' needs the wall thickness leg_wall"):
        PAPER.replace(legs="hollow")
    with pytest.raises(ParameterError, match=r"leg_wall = 0.004 is only used with legs = 'hollow'"):
        PAPER.replace(leg_wall=0.004)
    with pytest.raises(ParameterError, match=r"leg_wall = 0.031 is thicker than the member radius .* 0.03"):
        PAPER.replace(legs="hollow", leg_wall=0.031)
    with pytest.raises(ParameterError, match=r"leg_wall = .*0.0.* is outside the allowed range \(0, inf\) m"):
        PAPER.replace(legs="hollow", leg_wall=0.0)
    with pytest.raises(ParameterError, match="legs differs between the robots"):
        RobotParameters.stack([PAPER, MASSLESS])


def test_leg_options_batch_and_stack():
    # a batch shares its leg model; indexing, broadcasting and stacking keep it (and the wall thickness)
    batch = HOLLOW.replace(leg_wall=np.array([0.002, 0.003, 0.004]))
    assert batch.legs == "hollow" and batch[1].leg_wall == 0.003 and batch.broadcast(3).legs == "hollow"
    # a batched option field is recorded as it is (the test against the default None must not compare arrays)
    np.testing.assert_array_equal(batch.recorded_dict()["leg_wall"], [0.002, 0.003, 0.004])
    assert "m_lower" not in batch.recorded_dict() and "leg_spin" not in batch.recorded_dict()
    st = RobotParameters.stack([MASSLESS, MASSLESS.replace(rp=0.25)])
    assert st.legs == "massless" and st.batch_size == 2
    assert np.array_equal(inertial_properties(batch).m_lower,
                          [inertial_properties(HOLLOW.replace(leg_wall=w)).m_lower for w in (0.002, 0.003, 0.004)])
    assert PAPER == RobotParameters() and PAPER != MASSLESS


# ================================================================================== dynamics
@pytest.mark.parametrize("prm", ROBOTS, ids=IDS)
def test_inverse_dynamics_against_kane_reference(prm):
    # The Kane / virtual-power rebuild of tests/_reference_dynamics.py with the members of the leg model
    # (tube = outer minus inner cylinder; massless: zero mass and inertia).  As for the solid members
    # (tests/test_dynamics.py): 1e-14 relative measured.
    rob = RefRobot.from_params(prm)
    p, R, v, w, a, dw = random_states(np.random.default_rng(40), 10, z0=float(prm.z0))
    f = dynamics.inverse_dynamics(prm, p, R, v, w, a, dw)
    f_ref = np.array([kane_inverse_dynamics(rob, p[k], R[k], v[k], w[k], a[k], dw[k]) for k in range(10)])
    assert rel_err(f, f_ref) < 1e-11
    # forward dynamics inverts it
    a2, dw2 = dynamics.forward_dynamics(prm, p, R, v, w, f)
    assert rel_err(np.hstack([a2, dw2]), np.hstack([a, dw])) < 1e-11


@pytest.mark.parametrize("prm", [HOLLOW_PERTURBED, MASSLESS], ids=["hollow-perturbed", "massless"])
def test_mass_matrix_against_kane_generalized_inertia(prm):
    # M = sum_b m_b V_b^T V_b + Omega_b^T I_b Omega_b from the reference's partial velocities (complex step)
    rob = RefRobot.from_params(prm)
    p, R, *_ = random_states(np.random.default_rng(41), 4, z0=float(prm.z0))
    M = dynamics.mass_matrix(prm, p, R)
    for k in range(4):
        V, Om, _ = partial_velocities(rob, p[k], R[k])
        _, _, s, _ = body_configuration(rob, p[k], R[k])
        Ib = body_inertias(rob, R[k], s)
        M_ref = np.einsum("b,kbi,lbi->kl", body_masses(rob), V, V) + np.einsum("kbi,bij,lbj->kl", Om, Ib, Om)
        assert rel_err(M[k], M_ref) < 1e-13


def test_massless_legs_reduce_to_the_platform_newton_euler():
    # Massless legs without joint friction are two-force members: J f = [mp (a - g); I_B dw + w x I_B w]
    # with I_B = R diag(Ip) R^T (platform cylinder, docs/conventions.md), gvec = (0, 0, -g).  With prismatic
    # friction only, each leg force adds cp ldot_i.  The legs' mass matrix contribution vanishes: M is the
    # platform's block-diagonal inertia.
    prm = MASSLESS.replace(cu=0.0, cp=0.0, cs=0.0)
    p, R, v, w, a, dw = random_states(np.random.default_rng(42), 20)
    ip = inertial_properties(prm)
    IB = np.einsum("kij,j,klj->kil", R, ip.platform_inertia, R)
    wrench = np.hstack([ip.mp * (a - np.array([0.0, 0.0, -9.81])),
                        np.einsum("kij,kj->ki", IB, dw) + np.cross(w, np.einsum("kij,kj->ki", IB, w))])
    J = kinematics.jacobian(prm, p, R)
    f_ne = np.linalg.solve(J, wrench[..., None])[..., 0]
    assert rel_err(dynamics.inverse_dynamics(prm, p, R, v, w, a, dw), f_ne) < 1e-12
    M = dynamics.mass_matrix(prm, p, R)
    M_ne = np.zeros((20, 6, 6))
    M_ne[:, :3, :3] = ip.mp * np.eye(3)
    M_ne[:, 3:, 3:] = IB
    assert rel_err(M, M_ne) < 1e-13
    # prismatic friction: f_i = f_ne_i + cp ldot_i, ldot = J^T [v; w]
    ldot = np.einsum("kji,kj->ki", J, np.hstack([v, w]))
    f_cp = dynamics.inverse_dynamics(prm.replace(cp=2.0), p, R, v, w, a, dw)
    assert rel_err(f_cp, f_ne + 2.0 * ldot) < 1e-12


@pytest.mark.parametrize("prm", [HOLLOW, MASSLESS_FRICTION], ids=["hollow", "massless-strong-friction"])
def test_power_balance(prm):
    # sum_i f_i ldot_i = d(T + V)/dt + D along smooth motions (tests/test_dynamics.py: same construction;
    # T, V, D of the reference bodies with the leg model's members); measured < 1e-12 of the peak power.
    rob = RefRobot.from_params(prm)
    mo = SinesMotion(np.random.default_rng(43), [0.0, 0.0, float(prm.z0)], amp_p=0.04, amp_r=0.15)
    t = np.linspace(0.0, 1.0, 51)
    p, R, v, w, a, dw = mo(t)
    f = dynamics.inverse_dynamics(prm, p, R, v, w, a, dw)
    _T, _V, D, ldot = energy(rob, p, R, v, w)
    power = np.sum(f * ldot, axis=-1)

    def total_energy(tt):
        e = energy(rob, *mo(tt)[:4])
        return e[0] + e[1]

    residual = power - fd8(total_energy, t, 1e-3) - D
    assert np.max(np.abs(residual)) < 1e-9 * np.max(np.abs(power))


def test_hollow_against_pinocchio():
    # Pinocchio's RNEA on the open tree of tests/_reference_dynamics.py with the tube members (friction off,
    # no axial inertia: the modelling difference of tests/test_dynamics.py removed); measured ~1e-14.
    pytest.importorskip("pinocchio")
    prm = HOLLOW.replace(cu=0.0, cp=0.0, cs=0.0)
    rob = RefRobot.from_params(prm)
    model = build_pinocchio_model(rob, axial_inertia=False)
    p, R, v, w, a, dw = random_states(np.random.default_rng(44), 6)
    f = dynamics.inverse_dynamics(prm, p, R, v, w, a, dw)
    J = kinematics.jacobian(prm, p, R)
    f_pin = np.array([np.linalg.solve(J[k], pinocchio_generalized_force(model, rob, p[k], R[k], v[k], w[k],
                                                                          a[k], dw[k])) for k in range(6)])
    assert rel_err(f, f_pin) < 1e-11


# ================================================================================== the controller's model
def test_controller_model_options():
    spec = ControllerSpec(compensate_friction=False, model_legs="massless")
    model = spec.model_for(HOLLOW)
    assert (model.cu, model.cp, model.cs, model.legs, model.leg_wall) == (0.0, 0.0, 0.0, "massless", None)
    # the defaults change nothing and are not recorded (older checkpoints keep their hash)
    assert ControllerSpec().model_for(PAPER) is PAPER
    assert "compensate_friction" not in ControllerSpec().to_dict()
    assert ControllerSpec(compensate_friction=False).to_dict()["compensate_friction"] is False
    with pytest.raises(SpecError, match=r"\[controller\] model_legs = 'solid' contradicts \[controller.model\] "
                                        r"legs = 'massless'"):
        ControllerSpec.from_dict({"model_legs": "solid", "model": {"legs": "massless"}})
    with pytest.raises(SpecError, match=r"\[controller\] compensate_friction: false .* also gives cs"):
        ControllerSpec.from_dict({"compensate_friction": False, "model": {"cs": 0.1}})
    with pytest.raises(SpecError, match=r"\[controller\] model_legs = 'none' is not one of 'solid', 'hollow', "
                                        r"'massless'"):
        ControllerSpec.from_dict({"model_legs": "none"})


def test_study_file_round_trip_and_errors():
    text = ('[robot]\nlegs = "hollow"\nleg_wall = 0.003\n[controller]\ncompensate_friction = false\n'
            'model_legs = "massless"\n[plant]\nlegs = "solid"\nleg_wall = 0.003\n')
    with pytest.raises(SpecError, match=r"\[plant\] leg_wall: .* only used with legs = 'hollow'"):
        Study.from_dict(tomllib.loads(text))
    study = Study.from_dict(tomllib.loads(text.split("[plant]")[0]))
    assert study.robot == HOLLOW and study.controller_model == MASSLESS.replace(cu=0.0, cp=0.0, cs=0.0)
    back = Study.from_dict(tomllib.loads(study.to_toml()))
    assert back.robot == study.robot and back.controller.to_dict() == study.controller.to_dict()
    assert 'legs = "hollow"' in study.to_toml() and "compensate_friction = false" in study.to_toml()
    # the uncertainty's recorded base names the leg model, only when it is not the default
    assert study.uncertain.to_dict()["base"]["legs"] == "hollow"
    assert "legs" not in Study().uncertain.to_dict()["base"]
    with pytest.raises(SpecError, match=r"\[robot\] legs = 'hollo' is not one of .*did you mean 'hollow'"):
        Study.from_dict({"robot": {"legs": "hollo"}})
    with pytest.raises(SpecError, match=r"\[robot\] leg_wall: legs = 'hollow' needs the wall thickness"):
        Study.from_dict({"robot": {"legs": "hollow"}})
    with pytest.raises(SpecError, match=r"\[controller.model\] legs = 1.0 is not one of"):
        Study.from_dict({"controller": {"model": {"legs": 1.0}}})


def test_closed_loop_with_the_model_options():
    # The computed-torque loop cancels the plant's dynamics when the model is the plant (joint errors at the
    # 1e-9 m level, the integrator's), whatever the leg model; a platform-only model of the solid-legged
    # plant, or a model without its friction, leaves errors orders of magnitude larger.
    from stewart_uq.simulation import simulate
    from stewart_uq.trajectory import Circle

    traj = Circle(radius=0.1, vmax=0.5, center=(0.0, 0.0, 0.5))

    def rmse(plant, model):
        res = simulate(traj, plant, controller_model=model, output_dt=1e-2)
        assert res.ok
        return float(res.rmse())

    exact = {name: rmse(prm, prm) for name, prm in (("solid", PAPER), ("massless", MASSLESS))}
    platform_only = rmse(PAPER, MASSLESS)
    no_friction = rmse(PAPER, PAPER.replace(cu=0.0, cp=0.0, cs=0.0))
    assert max(exact.values()) < 1e-7
    assert platform_only > 100 * exact["solid"] and no_friction > 100 * exact["solid"]
    assert platform_only > no_friction  # 71 kg of members outweigh the friction torques


def test_default_options_are_not_recorded():
    # The checkpoints of a study are keyed by the hash of its recorded configuration (tests/test_runner.py pins
    # the canonical form): with the default model options nothing new is recorded, so older checkpoints stay valid.
    import json

    from stewart_uq.montecarlo import MonteCarloConfig
    from stewart_uq.studycore import robot_record

    text = json.dumps(MonteCarloConfig.from_study(Study()).to_dict()) + json.dumps(
        {k: str(v) for k, v in robot_record(PAPER).items()}) + Study().to_toml()
    for key in ("legs", "leg_wall", "compensate_friction", "model_legs", "members", "len_lower", "len_upper",
                "leg_spin", "m_lower", "ia_upper"):
        assert key not in text
    mf = Study.from_dict({"robot": {"legs": "massless"}, "controller": {"compensate_friction": False}})
    text = json.dumps(MonteCarloConfig.from_study(mf).to_dict())
    assert '"legs": "massless"' in text and '"compensate_friction": false' in text
    spin = Study.from_dict({"robot": {"leg_spin": "universal"}})
    assert '"leg_spin": "universal"' in json.dumps(MonteCarloConfig.from_study(spin).to_dict())


# ================================================================================== member lengths
def test_nominal_members_keep_the_nominal_lengths():
    # members = "own" (default): a sample with another geometry has members s l0 and (1 - s) l0 of its own home
    # leg length; members = "nominal": every sample of the uncertainty model keeps the nominal robot's members
    # (0.266234 m each for Table 1, docs/validation.md "Geometry"), so an uncertain s changes nothing.
    from stewart_uq.uncertainty import UncertaintyModel

    base = PAPER.replace(members="nominal")
    um = UncertaintyModel.paper(base)
    plants = um.to_parameters(np.array([um.means * (1 + d) for d in (0.0, 0.01, -0.02)]))
    ip = inertial_properties(plants)
    np.testing.assert_array_equal(ip.len_lower, np.full(3, inertial_properties(PAPER).len_lower))
    assert ip.len_lower[0] == pytest.approx(0.266234, abs=1e-6)
    own = inertial_properties(UncertaintyModel.paper(PAPER).to_parameters(np.array([um.means * 1.01])))
    assert abs(float(own.len_lower[0]) - float(ip.len_lower[1])) > 1e-4  # the default follows the geometry
    # the nominal robot itself is unchanged (its own members are the nominal ones), to the bit
    assert np.array_equal(dynamics.mass_matrix(base, [0.0, 0.0, 0.5], np.eye(3)),
                          dynamics.mass_matrix(PAPER, [0.0, 0.0, 0.5], np.eye(3)))
    with pytest.raises(ParameterError, match=r"len_lower = 0.2 is only used with members = 'nominal'"):
        PAPER.replace(len_lower=0.2, len_upper=0.3)
    with pytest.raises(ParameterError, match="give both member lengths"):
        base.replace(len_lower=0.2)
    with pytest.raises(ParameterError, match=r"members = 'exact' is not one of 'own', 'nominal'"):
        PAPER.replace(members="exact")
    assert Study.from_dict({"robot": {"members": "nominal"}}).robot.members == "nominal"


def test_given_member_lengths_against_kane_reference():
    # A perturbed geometry with the members of another design (0.30 m lower, 0.22 m upper): the Kane rebuild
    # takes the same lengths; as above, 1e-14 relative measured.
    prm = HOLLOW_PERTURBED.replace(members="nominal", len_lower=0.30, len_upper=0.22)
    rob = RefRobot.from_params(prm)
    assert (rob.c1, rob.c2) == (0.15, 0.11)
    p, R, v, w, a, dw = random_states(np.random.default_rng(45), 6, z0=float(prm.z0))
    f = dynamics.inverse_dynamics(prm, p, R, v, w, a, dw)
    f_ref = np.array([kane_inverse_dynamics(rob, p[k], R[k], v[k], w[k], a[k], dw[k]) for k in range(6)])
    assert rel_err(f, f_ref) < 1e-11


def test_monte_carlo_with_the_model_options():
    # The options reach the studies' plants (through the packed robots of the workers): the same design with
    # nominal members, or massless legs and a controller without friction, gives other RMSEs, all finite.
    from stewart_uq.montecarlo import MonteCarloConfig, monte_carlo

    def rmse(data):
        st = Study.from_dict(data)
        cfg = MonteCarloConfig.from_study(st, speeds=(1.0,), n_samples=4, n_paths=0, chunk_size=4)
        return monte_carlo(cfg, executor="serial").dataset["rmse"].values[0]

    own = rmse({})
    nominal = rmse({"robot": {"members": "nominal"}})
    light = rmse({"robot": {"legs": "massless"}, "controller": {"compensate_friction": False}})
    assert np.all(np.isfinite(own)) and np.all(np.isfinite(nominal)) and np.all(np.isfinite(light))
    assert not np.array_equal(own, nominal) and not np.array_equal(own, light)


# ================================================================================== legs = "given"
#: Table 1's solid members as given values, taken from the package's own cylinder formulas (the test of
#: test_member_masses_and_inertias checks those against the hand formulas): given them, "given" is "solid".
_SOLID = inertial_properties(PAPER)
GIVEN_SOLID = PAPER.replace(legs="given", m_lower=_SOLID.m_lower, m_upper=_SOLID.m_upper, c_lower=_SOLID.c_lower,
                            c_upper=_SOLID.c_upper, i_lower=_SOLID.i_lower, i_upper=_SOLID.i_upper,
                            ia_lower=_SOLID.ia_lower, ia_upper=_SOLID.ia_upper)
#: given members far from any cylinder: unequal, centres of mass off the middle, a large axial inertia
GIVEN = HOLLOW_PERTURBED.replace(legs="given", leg_wall=None, m_lower=3.2, m_upper=1.7, c_lower=0.11,
                                 c_upper=0.05, i_lower=0.021, i_upper=0.008, ia_lower=0.03, ia_upper=0.002)


def test_given_solid_values_are_the_solid_model_to_the_bit():
    # The given fields feed the same packed slots as the solid cylinders: with the solid values the packed robot
    # and every output are bit-identical (assert_array_equal), with and without the spin of the legs.
    from stewart_uq._packing import pack

    np.testing.assert_array_equal(pack(GIVEN_SOLID), pack(PAPER))
    p, R, v, w, a, dw = random_states(np.random.default_rng(60), 9)
    for spin in ("none", "universal"):
        solid, given = PAPER.replace(leg_spin=spin), GIVEN_SOLID.replace(leg_spin=spin)
        np.testing.assert_array_equal(dynamics.inverse_dynamics(given, p, R, v, w, a, dw),
                                      dynamics.inverse_dynamics(solid, p, R, v, w, a, dw))
        for x, y in zip(dynamics.model_terms(given, p, R, v, w), dynamics.model_terms(solid, p, R, v, w),
                        strict=True):
            np.testing.assert_array_equal(x, y)
    # the axial inertias of the cylinders: m r^2 / 2 (solid), m (r^2 + ri^2) / 2 (tube, ri = r - wall)
    assert _SOLID.ia_lower == pytest.approx(_SOLID.m_lower * 0.03**2 / 2, rel=1e-14)
    tube = inertial_properties(HOLLOW)
    assert tube.ia_upper == pytest.approx(tube.m_upper * (0.03**2 + 0.027**2) / 2, rel=1e-14)


@pytest.mark.parametrize(("changes", "needle"), [
    ({"legs": "given"}, r"m_lower: legs = 'given' needs m_lower, m_upper, c_lower, c_upper, i_lower, i_upper;"),
    ({"leg_spin": "universal", "ia_lower": None},
     r"ia_lower: legs = 'given' needs ia_lower \(leg_spin = 'universal' needs the axial inertias\)"),
    ({"m_lower": 0.0}, r"m_lower = 0.0 is outside the allowed range \(0, inf\) kg"),
    ({"i_upper": -1e-3}, r"i_upper = -0.001 is outside the allowed range \[0, inf\) kg m\^2"),
    # s l0 = 0.3 sqrt(0.55^2 + 0.25^2 + 0.31^2 - 2 0.25 0.31 cos(30 deg)) = 0.171517 m (the perturbed robot)
    ({"c_lower": 0.3}, r"c_lower = 0.3 is longer than the lower member, 0.171516.* m; allowed \[0, 0.171516"),
    ({"members": "nominal", "len_lower": 0.1, "len_upper": 0.4}, r"c_lower = 0.11 is longer than the lower member, "
                                                                  r"0.1 m"),
    ({"ia_lower": 0.05}, r"ia_lower = 0.05 is more than twice the transverse inertia i_lower \(2 i_lower = 0.042"),
    ({"c_upper": np.array([0.05, 0.5])}, r"c_upper = 0.5 \(sample 1\) is longer than the upper member"),
    ({"legs": "solid"}, r"m_lower = 3.2 is only used with legs = 'given' \(legs = 'solid'\); leave it out"),
    ({"leg_spin": "spinning"}, r"leg_spin = 'spinning' is not one of 'none', 'universal'"),
])
def test_given_members_are_validated(changes, needle):
    if "legs" in changes and changes["legs"] == "given":
        base = GIVEN.replace(**dict.fromkeys(("m_lower", "m_upper", "c_lower", "c_upper", "i_lower", "i_upper",
                                              "ia_lower", "ia_upper")), legs="solid")
    else:
        base = GIVEN
    with pytest.raises(ParameterError, match=needle):
        base.replace(**changes)


def test_given_members_static_check_by_hand():
    # docs/conventions.md "Static check": at home f = g / (6 s_z) [mp + 6 m2 + 6 (m1 c1 - m2 c2)(1 - s_z^2) / l0],
    # s_z = z0 / l0, here with the given members of docs/your-robot.md's example on Table 1's geometry
    # (m1 = 1.9 kg, c1 = 0.08 m, m2 = 0.6 kg, c2 = 0.06 m): 15.0348 N per leg.
    prm = PAPER.replace(legs="given", m_lower=1.9, m_upper=0.6, c_lower=0.08, c_upper=0.06, i_lower=4.1e-3,
                        i_upper=9.0e-4)
    l0 = float(np.sqrt(0.5**2 + 0.24**2 + 0.29**2 - 2 * 0.24 * 0.29 * np.cos(np.radians(110 - 32) / 2)))
    sz = 0.5 / l0
    mp = 2697 * math.pi * 0.24**2 * 0.01
    f_hand = 9.81 / (6 * sz) * (mp + 6 * 0.6 + 6 * (1.9 * 0.08 - 0.6 * 0.06) * (1 - sz**2) / l0)
    f = dynamics.inverse_dynamics(prm, [0.0, 0.0, 0.5], np.eye(3), Z3, Z3, Z3, Z3)
    np.testing.assert_allclose(f, f_hand, rtol=1e-13)
    assert round(f_hand, 4) == 15.0348


def test_given_members_against_kane_reference_and_power_balance():
    # The Kane rebuild takes the given masses, centres of mass and inertias as they are (tests/_reference_dynamics);
    # measured 1e-14 relative, the same as for the cylinders.  Power balance along a smooth motion with the spin of
    # the legs (so that the given axial inertias act) and strong friction: < 1e-12 of the peak power measured.
    for prm in (GIVEN, GIVEN.replace(leg_spin="universal")):
        rob = RefRobot.from_params(prm)
        assert (rob.m1, rob.c2, rob.I1n, rob.I1a) == (3.2, 0.05, 0.021, 0.03)
        p, R, v, w, a, dw = random_states(np.random.default_rng(61), 6, z0=float(prm.z0))
        f = dynamics.inverse_dynamics(prm, p, R, v, w, a, dw)
        f_ref = np.array([kane_inverse_dynamics(rob, p[k], R[k], v[k], w[k], a[k], dw[k]) for k in range(6)])
        assert rel_err(f, f_ref) < 1e-11
    assert _power_residual(GIVEN.replace(leg_spin="universal"), seed=62) < 1e-9


def test_given_members_in_a_study_file_and_uncertain():
    # [robot] takes the given fields; they round-trip through the resolved study.toml, are recorded, and an
    # uncertain m_lower reaches the packed plants (sample i carries its own member mass).
    from stewart_uq._packing import PK_M1, pack
    from stewart_uq.uncertainty import UncertaintyModel

    text = ('[robot]\nlegs = "given"\nleg_spin = "universal"\nm_lower = 3.2\nm_upper = 1.7\nc_lower = 0.11\n'
            'c_upper = 0.05\ni_lower = 0.021\ni_upper = 0.008\nia_lower = 0.03\nia_upper = 0.002\n'
            '[uncertainty.parameters]\nm_lower = { std = 0.1 }\n')
    study = Study.from_dict(tomllib.loads(text))
    assert study.robot == PAPER.replace(**{k: getattr(GIVEN, k) for k in ("legs", "m_lower", "m_upper", "c_lower",
                                           "c_upper", "i_lower", "i_upper", "ia_lower", "ia_upper")},
                                        leg_spin="universal")
    back = Study.from_dict(tomllib.loads(study.to_toml()))
    assert back.robot == study.robot and 'leg_spin = "universal"' in study.to_toml()
    assert study.uncertain.to_dict()["base"]["m_upper"] == 1.7
    plants = study.uncertain.to_parameters(np.array([[3.0], [3.4]]))
    np.testing.assert_array_equal(pack(plants)[:, PK_M1], [3.0, 3.4])
    # errors name the table and the field
    with pytest.raises(SpecError, match=r"\[robot\] m_upper: legs = 'given' needs m_upper"):
        Study.from_dict({"robot": {"legs": "given", "m_lower": 1.0}})
    # the lower member of Table 1 is s l0 = 0.266234 m long (docs/validation.md "Geometry")
    with pytest.raises(SpecError, match=r"\[robot\] c_lower: c_lower = 2.0 is longer than the lower member, 0.26623"):
        Study.from_dict(tomllib.loads(text.replace("c_lower = 0.11", "c_lower = 2.0")))
    with pytest.raises(ParameterError, match=r"UncertainParameter\(m_lower\): the base robot does not set m_lower"):
        _ = UncertaintyModel.from_dict({"parameters": {"m_lower": {"std": 0.1}}}).means
    # a controller's model with other legs drops the given fields
    model = ControllerSpec(model_legs="massless").model_for(study.robot)
    assert model.legs == "massless" and model.m_lower is None and model.leg_spin == "universal"


# ================================================================================== leg_spin = "universal"
SPIN = PAPER.replace(leg_spin="universal")
SPIN_PERTURBED = HOLLOW_PERTURBED.replace(leg_spin="universal")


def _power_residual(prm, seed, n=51):
    """max |sum f ldot - d(T + V)/dt - D| / max |sum f ldot| along a smooth motion (as in test_power_balance)."""
    rob = RefRobot.from_params(prm)
    mo = SinesMotion(np.random.default_rng(seed), [0.0, 0.0, float(prm.z0)], amp_p=0.04, amp_r=0.15)
    t = np.linspace(0.0, 1.0, n)
    p, R, v, w, a, dw = mo(t)
    f = dynamics.inverse_dynamics(prm, p, R, v, w, a, dw)
    _T, _V, D, ldot = energy(rob, p, R, v, w)
    power = np.sum(f * ldot, axis=-1)

    def total_energy(tt):
        e = energy(rob, *mo(tt)[:4])
        return e[0] + e[1]

    return float(np.max(np.abs(power - fd8(total_energy, t, 1e-3) - D)) / np.max(np.abs(power)))


@pytest.mark.parametrize("prm", [SPIN, SPIN.replace(cu=0.0, cp=0.0, cs=0.0), SPIN_PERTURBED],
                         ids=["paper", "no-friction", "hollow-perturbed"])
def test_leg_spin_against_kane_reference(prm):
    # The Kane rebuild with the members' orientation of the universal joint, C Rx(t1) Ry(t2) from the joint angles
    # of the leg direction, its angular velocity by complex step (no formula of the package's spin); measured
    # 7e-15 .. 1.3e-14 relative for the forces and 3e-16 .. 5e-16 for Kane's generalised mass matrix.  The spin
    # changes the forces by 1.3e-4 (friction off) to 1.7e-2 (strong friction: the spherical joint's axial torque is
    # carried by the universal joint's reaction) relative (docs/validation.md).
    rob = RefRobot.from_params(prm)
    p, R, v, w, a, dw = random_states(np.random.default_rng(63), 6, z0=float(prm.z0))
    f = dynamics.inverse_dynamics(prm, p, R, v, w, a, dw)
    f_ref = np.array([kane_inverse_dynamics(rob, p[k], R[k], v[k], w[k], a[k], dw[k]) for k in range(6)])
    assert rel_err(f, f_ref) < 1e-11
    assert rel_err(dynamics.inverse_dynamics(prm.replace(leg_spin="none"), p, R, v, w, a, dw), f_ref) > 1e-6
    a2, dw2 = dynamics.forward_dynamics(prm, p, R, v, w, f)
    assert rel_err(np.hstack([a2, dw2]), np.hstack([a, dw])) < 1e-11
    M = dynamics.mass_matrix(prm, p, R)
    for k in range(3):
        V, Om, _ = partial_velocities(rob, p[k], R[k])
        _, _, s, _ = body_configuration(rob, p[k], R[k])
        Ib = body_inertias(rob, R[k], s)
        M_ref = np.einsum("b,kbi,lbi->kl", body_masses(rob), V, V) + np.einsum("kbi,bij,lbj->kl", Om, Ib, Om)
        assert rel_err(M[k], M_ref) < 1e-13


@pytest.mark.parametrize("prm", [SPIN, SPIN_PERTURBED.replace(cu=2.0, cs=3.0)], ids=["paper", "strong-friction"])
def test_leg_spin_power_balance(prm):
    # sum f ldot = d(T + V)/dt + D with T including 1/2 (I1a + I2a) sigma^2 and D the friction of the spinning
    # legs, sigma from the joint angle t1 of the reference (tests/_reference_dynamics.energy); measured < 1e-12.
    assert _power_residual(prm, seed=64) < 1e-9


def test_leg_spin_rate_against_finite_differences_and_joint_angles():
    # LegMotion.spin is Omega . s of the reference's universal joint (dt1/dt (u . s), t1 = atan(-s_y / s_z), the
    # derivative by complex step of the explicit joint angle) and LegMotion.spin_rate its time derivative (8th-order
    # central difference of spin along a smooth motion, h = 1e-3 s); measured 1e-15 and 2e-11 relative.
    from _reference_dynamics import CS_STEP, leg_joint_angles, legs

    mo = SinesMotion(np.random.default_rng(65), [0.0, 0.0, 0.5], amp_p=0.04, amp_r=0.15)
    t = np.linspace(0.0, 1.0, 41)
    p, R, v, w, a, dw = mo(t)
    lm = kinematics.leg_motion(SPIN, p, R, v, w, a, dw)
    assert lm.spin is not None and lm.spin_rate is not None
    assert kinematics.leg_motion(PAPER, p, R, v, w).spin is None
    rob = RefRobot.from_params(SPIN)
    _, _, _, s = legs(rob, p, R)
    dt1 = np.array([leg_joint_angles(legs(rob, *quadratic_path(*x)(1j * CS_STEP))[3])[0].imag / CS_STEP
                    for x in zip(p, R, v, w, a, dw, strict=True)])
    assert rel_err(lm.spin, dt1 * s[..., 0]) < 1e-12
    fd = fd8(lambda tt: kinematics.leg_motion(SPIN, *mo(tt)[:4]).spin, t, 1e-3)
    assert rel_err(lm.spin_rate, fd) < 1e-9


def test_leg_spin_singular_joint_is_flagged():
    # A universal joint is singular when its leg lies along its first axis (the base x axis): moving B_1 so that
    # leg 1 points along +x at home, the dynamics give NaN (status SINGULAR) instead of numbers that grow as
    # 1 / |a x s|^2; 2 mrad off the axis the joint is regular again (SPIN_SINGULAR_TOL = 1e-6 on |a x s|^2, i.e.
    # 1 mrad).
    from stewart_uq import geometry
    from stewart_uq._kernels import SPIN_SINGULAR_TOL

    p0 = np.array([0.0, 0.0, 0.5])
    P1 = p0 + geometry.platform_points(PAPER)[0]
    b1 = geometry.base_points(PAPER)[0]
    for angle, singular in ((0.0, True), (2e-3, False)):
        target = P1 - 0.45 * np.array([np.cos(angle), 0.0, np.sin(angle)])
        off = np.zeros((6, 3))
        off[0] = target - b1
        prm = SPIN.replace(base_offsets=off)
        s1 = (P1 - target) / np.linalg.norm(P1 - target)
        assert (np.sum(np.cross([1.0, 0.0, 0.0], s1) ** 2) <= SPIN_SINGULAR_TOL) == singular
        f = dynamics.inverse_dynamics(prm, p0, np.eye(3), [0.1, 0.0, 0.2], [0.3, -0.2, 0.1], Z3, Z3)
        a, _ = dynamics.forward_dynamics(prm, p0, np.eye(3), [0.1, 0.0, 0.2], [0.3, -0.2, 0.1], np.full(6, 70.0))
        lm = kinematics.leg_motion(prm, p0, np.eye(3), [0.1, 0.0, 0.2], [0.3, -0.2, 0.1])
        assert np.all(np.isnan(f)) == singular and np.all(np.isnan(a)) == singular
        assert np.isnan(lm.spin[0]) == singular and np.all(np.isfinite(lm.spin[1:]))
        # the joint-space dynamics at the pose of these leg lengths: flagged, not NaN with status 0
        q = kinematics.leg_lengths(prm, p0, np.eye(3))
        jsd = dynamics.joint_space_dynamics(prm, q, np.zeros(6), guess=(p0, np.eye(3)))
        assert (int(jsd.status) == 2) == singular  # Status.SINGULAR
        assert np.all(np.isnan(jsd.A)) == singular and np.all(np.isfinite(jsd.A)) != singular
        # without spin the same robot has no such singularity
        assert np.all(np.isfinite(dynamics.inverse_dynamics(prm.replace(leg_spin="none"), p0, np.eye(3),
                                                            [0.1, 0.0, 0.2], [0.3, -0.2, 0.1], Z3, Z3)))
    # the closed loop flags it, in the plant (and the model) or in the controller's model alone: the robot starts
    # at home, where leg 1 lies on the axis
    from stewart_uq.simulation import simulate
    from stewart_uq.status import Status
    from stewart_uq.trajectory import Circle

    off[0] = P1 - 0.45 * np.array([1.0, 0.0, 0.0]) - b1
    prm = SPIN.replace(base_offsets=off)
    for plant in (prm, prm.replace(leg_spin="none")):
        res = simulate(Circle(duration=1.0), plant, controller_model=prm, output_dt=1e-2)
        assert int(res.status) == Status.SINGULAR and float(res.fail_time) == 0.0


def test_closed_loop_with_leg_spin():
    # The loop cancels the plant's dynamics when its model spins the legs too (joint errors at the integrator's
    # 1e-9 m level); a model without spin of a spinning plant leaves a larger error, the spin's 1e-4 of the forces.
    from stewart_uq.simulation import simulate
    from stewart_uq.trajectory import Circle

    traj = Circle(radius=0.1, vmax=0.5, center=(0.0, 0.0, 0.5))
    exact = simulate(traj, SPIN, controller_model=SPIN, output_dt=1e-2)
    other = simulate(traj, SPIN, controller_model=PAPER, output_dt=1e-2)
    assert exact.ok and other.ok
    assert float(exact.rmse()) < 1e-7 and float(other.rmse()) > 10 * float(exact.rmse())
