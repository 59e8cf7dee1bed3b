"""Tests of stewart_uq.params.RobotParameters: Table 1 values, validation, batching.

References: paper (docs/paper.md) Table 1 (robot parameters and gains) and eq. (1) (the spacing
angles: at phi = 2 pi / 3 attachment points coincide, psi_2 = psi_3); docs/conventions.md "Settings the
paper leaves out" (z0 = 0.5 m, g = 9.81, mp = rho_p pi rp^2 hp, friction units) and the field ranges of
params.FIELD_RANGES (documented in the RobotParameters docstring).
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from stewart_uq import Gains, ParameterError, RobotParameters, _packing, geometry

TWO_THIRDS_PI = 2 * math.pi / 3


# ================================================================================== Table 1
def test_paper_values_are_table1():
    # Table 1 of the paper (angles printed in degrees) and the docs/conventions.md defaults (z0, g, mp).
    prm = RobotParameters.paper()
    table1 = {"rp": 0.24, "phi_p": math.radians(110), "rb": 0.29, "phi_b": math.radians(32), "s": 0.5,
              "r_leg_u": 0.03, "r_leg_d": 0.03, "rho_p": 2697.0, "rho_l": 7874.0, "hp": 0.01,
              "cu": 0.1, "cp": 0.1, "cs": 0.2}
    for name, value in table1.items():
        assert getattr(prm, name) == pytest.approx(value, rel=1e-15), name
        assert isinstance(getattr(prm, name), float)
    assert prm.z0 == 0.5 and prm.g == 9.81 and prm.mp is None
    assert prm == RobotParameters()  # the defaults are Table 1
    assert not prm.is_batch and prm.batch_size is None
    assert round(float(prm.platform_cylinder_mass()), 3) == 4.880  # docs/conventions.md "Platform"
    # Table 1 gains kP = 19200, kD = 240, kI = 512000 (wr = 80 rad/s, xi = 1, paper sec. 2.3)
    g = Gains.paper()
    assert (g.kp, g.kd, g.ki) == (19200.0, 240.0, 512000.0)


def test_from_degrees():
    # The degree constructor at the edge converts to radians (Table 1 prints degrees).
    prm = RobotParameters.from_degrees(phi_p_deg=110, phi_b_deg=32)
    assert prm == RobotParameters.paper()
    b = RobotParameters.from_degrees(phi_p_deg=[100, 110], phi_b_deg=32)
    np.testing.assert_allclose(b.phi_p, np.radians([100, 110]), rtol=1e-15)


# ================================================================================== validation
def _msg(name: str, value: str, rng: str) -> str:
    """Regex: the message names the field, the offending value and the allowed range."""
    return rf"RobotParameters\.{name} = .*{re.escape(value)}.* is outside the allowed range {re.escape(rng)}"


POSITIVE = ["rp", "rb", "r_leg_u", "r_leg_d", "rho_p", "rho_l", "hp", "z0", "mp"]
UNITS = {"rp": "m", "rb": "m", "r_leg_u": "m", "r_leg_d": "m", "rho_p": "kg/m^3", "rho_l": "kg/m^3",
         "hp": "m", "z0": "m", "mp": "kg"}


@pytest.mark.parametrize("name", POSITIVE)
@pytest.mark.parametrize("value", [0.0, -0.1])
def test_non_positive_lengths_radii_densities_mass(name, value):
    # Lengths, radii, densities, thickness, home height and mass are in the open range (0, inf).
    with pytest.raises(ParameterError, match=_msg(name, repr(value), f"(0, inf) {UNITS[name]}")):
        RobotParameters(**{name: value})


@pytest.mark.parametrize("value", [0.0, 1.0, -0.2, 1.5])
def test_member_split_outside_open_unit_interval(value):
    # s is the lower member's fraction of the home leg length: both members need a positive length.
    with pytest.raises(ParameterError, match=_msg("s", repr(value), "(0, 1) -")):
        RobotParameters(s=value)


@pytest.mark.parametrize(("name", "unit"), [("cu", "N m s/rad"), ("cp", "N s/m"), ("cs", "N m s/rad")])
def test_negative_friction(name, unit):
    # Viscous friction coefficients are >= 0 (zero allowed: friction off); units as in docs/conventions.md.
    with pytest.raises(ParameterError, match=_msg(name, "-0.1", f"[0, inf) {unit}")):
        RobotParameters(**{name: -0.1})
    assert getattr(RobotParameters(**{name: 0.0}), name) == 0.0


@pytest.mark.parametrize("name", ["phi_p", "phi_b"])
@pytest.mark.parametrize("value", [0.0, TWO_THIRDS_PI, 2.5, -0.1])
def test_spacing_angle_range(name, value):
    # Paper eq. (1): phi = 0 makes psi_{2k-1} = psi_{2k}, phi = 2 pi / 3 makes psi_2 = psi_3 (attachment
    # points coincide); the open range is (0, 2 pi / 3) rad, printed as (0, 2.0944) rad.
    with pytest.raises(ParameterError, match=_msg(name, repr(value)[:6], "(0, 2.0944) rad")):
        RobotParameters(**{name: value})
    if value == TWO_THIRDS_PI:  # the reason: coincident points just at the limit
        ang = geometry.attachment_angles(value)
        assert ang[2] - ang[1] == pytest.approx(0.0, abs=1e-15)


def test_spacing_angle_just_inside_range_is_accepted():
    # Values just inside the open range are accepted (the limit is strict).
    prm = RobotParameters(phi_p=TWO_THIRDS_PI - 1e-9, phi_b=1e-9)
    assert prm.phi_p < TWO_THIRDS_PI and prm.phi_b > 0


def test_gravity_may_be_zero_but_not_negative():
    # g is in [0, inf) m/s^2 (zero gravity allowed for dynamics checks).
    assert RobotParameters(g=0.0).g == 0.0
    with pytest.raises(ParameterError, match=_msg("g", "-9.81", "[0, inf) m/s^2")):
        RobotParameters(g=-9.81)


@pytest.mark.parametrize("name", [*POSITIVE, "phi_p", "phi_b", "s", "cu", "cp", "cs", "g"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_nan_and_inf_rejected(name, value):
    # Every field must be finite (NaN and +-inf are outside every range); the message names the value.
    with pytest.raises(ParameterError, match=rf"RobotParameters\.{name} = .*{'nan' if value != value else 'inf'}"):
        RobotParameters(**{name: value})


def test_batched_field_with_one_bad_sample():
    # A batch names the first offending sample, its index, the batch size and how many are invalid.
    with pytest.raises(ParameterError, match=_msg("rb", "-0.29", "(0, inf) m").replace(
            r".* is outside", r".*\(sample 2 of 4; 2 invalid\) is outside")):
        RobotParameters(rb=[0.29, 0.3, -0.29, 0.0])


def test_mismatched_batch_lengths():
    # Batched fields must share one length n; the message names every batched field and its length.
    with pytest.raises(ParameterError, match=r"same length, got rp: 2, rb: 3"):
        RobotParameters(rp=[0.24, 0.25], rb=[0.29, 0.3, 0.31])
    with pytest.raises(ParameterError, match=r"s: 2, mp: 3"):
        RobotParameters(s=[0.4, 0.5], mp=[4.0, 5.0, 6.0])


def test_two_dimensional_field_rejected():
    # Fields are scalars or 1-D sample arrays; a 2-D array is rejected with its field name and shape.
    with pytest.raises(ParameterError, match=r"RobotParameters\.rp: expected a scalar or a 1-D .* shape \(2, 2\)"):
        RobotParameters(rp=np.full((2, 2), 0.24))


def test_parameter_error_is_a_value_error():
    # ParameterError subclasses ValueError (params docstring), so callers can catch either.
    assert issubclass(ParameterError, ValueError)
    with pytest.raises(ValueError, match="hp"):
        RobotParameters(hp=-1.0)


# ================================================================================== immutability
def test_frozen_and_read_only_arrays():
    # The object is frozen; array fields are private read-only copies (mutating the caller's array or
    # writing into the field cannot change a validated robot).
    src = np.array([0.28, 0.29])
    prm = RobotParameters(rb=src)
    src[0] = -1.0
    assert prm.rb[0] == 0.28
    with pytest.raises(dataclasses.FrozenInstanceError):
        prm.rb = 0.3  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        prm.rb[0] = 0.5
    with pytest.raises(TypeError):
        hash(prm)


# ================================================================================== batching
def test_batch_size_len_and_indexing():
    # Array fields make a batch of n robots; an int index gives a single robot (float fields), a slice,
    # an integer array or a boolean mask a sub-batch; scalars are shared.
    prm = RobotParameters(rb=[0.28, 0.29, 0.30, 0.31], mp=[4.0, 4.5, 5.0, 5.5])
    assert prm.is_batch and prm.batch_size == 4 and len(prm) == 4
    one = prm[2]
    assert not one.is_batch and one.rb == 0.30 and one.mp == 5.0 and one.rp == 0.24
    assert isinstance(one.rb, float)
    assert prm.sample(2) == one
    sub = prm[1:3]
    np.testing.assert_array_equal(sub.rb, [0.29, 0.30])
    assert sub.batch_size == 2
    np.testing.assert_array_equal(prm[np.array([3, 0])].mp, [5.5, 4.0])
    np.testing.assert_array_equal(prm[np.array([True, False, False, True])].rb, [0.28, 0.31])
    assert prm[-1].rb == 0.31
    single = RobotParameters.paper()
    with pytest.raises(TypeError):
        len(single)
    with pytest.raises(TypeError):
        single[0]


def test_stack_and_broadcast():
    # stack concatenates singles and batches (scalars repeated per robot); mixing mp None and a given
    # mp fills the missing ones with the platform cylinder mass; broadcast(n) repeats a single robot.
    a = RobotParameters(rb=0.28)
    b = RobotParameters(rb=[0.29, 0.30], s=[0.4, 0.6])
    st = RobotParameters.stack([a, b])
    assert st.batch_size == 3
    np.testing.assert_array_equal(st.rb, [0.28, 0.29, 0.30])
    np.testing.assert_array_equal(st.s, [0.5, 0.4, 0.6])
    assert st.mp is None
    assert st[0] == a and st[1:] == b.broadcast(2)  # stack turns every field into an array
    mixed = RobotParameters.stack([a, RobotParameters(mp=6.0)])
    np.testing.assert_allclose(mixed.mp, [float(a.platform_cylinder_mass()), 6.0], rtol=1e-15)
    with pytest.raises(ValueError, match="at least one"):
        RobotParameters.stack([])
    bc = a.broadcast(3)
    assert bc.batch_size == 3 and all(bc[i] == a for i in range(3))
    assert all(b.broadcast(2)[i] == b[i] for i in range(2))
    # note: == is representation-sensitive: a scalar field != the same value repeated as an array
    assert b.broadcast(2) != b
    with pytest.raises(ValueError, match="cannot broadcast a batch of 2 robots to 3"):
        b.broadcast(3)


def test_replace_validates_and_keeps_original():
    # replace returns a validated copy and leaves the original unchanged; batch fields survive.
    prm = RobotParameters.paper()
    new = prm.replace(rb=0.3, cu=0.0)
    assert new.rb == 0.3 and new.cu == 0.0 and prm.rb == 0.29 and prm.cu == 0.1
    with pytest.raises(ParameterError, match=_msg("s", "1.2", "(0, 1) -")):
        prm.replace(s=1.2)
    batch = RobotParameters(rb=[0.28, 0.29])
    with pytest.raises(ParameterError, match="same length"):
        batch.replace(rp=[0.24, 0.25, 0.26])
    rb2 = batch.replace(mp=[4.0, 5.0])
    np.testing.assert_array_equal(rb2.rb, batch.rb)
    assert rb2.batch_size == 2
    # replace drops the packed-kernel cache: the new robot's kernels see the new values
    assert _packing.pack(prm)[0, _packing.PK_CU] == 0.1
    assert _packing.pack(new)[0, _packing.PK_CU] == 0.0


def test_equality_and_as_dict():
    # == compares every public field by value (arrays elementwise); as_dict/field_names list them.
    a = RobotParameters(rb=[0.28, 0.29])
    assert a == RobotParameters(rb=np.array([0.28, 0.29]))
    assert a != RobotParameters(rb=[0.28, 0.30])
    assert RobotParameters() != RobotParameters(mp=float(RobotParameters().platform_cylinder_mass()))
    names = RobotParameters.field_names()
    assert names[:5] == ("rp", "phi_p", "rb", "phi_b", "s") and "_n" not in names
    assert set(a.as_dict()) == set(names)


def test_packed_rows_kept_per_parameter_object_and_dropped_with_it() -> None:
    # _packing's docstring: the rows are built once per (frozen) parameter object, read-only; an entry counts
    # only for its own object (an id is reused once the object is gone), and the entries of collected objects
    # are dropped when the map reaches _PRUNE_AT entries (the parameter object itself holds no cache).
    import gc

    prm = RobotParameters(cu=0.3)
    first = _packing.pack(prm)
    assert _packing.pack(prm) is first and not first.flags.writeable
    assert first[0, _packing.PK_CU] == 0.3
    key = id(prm)
    assert _packing._CACHE[key][0]() is prm
    del prm, first
    gc.collect()
    assert key not in _packing._CACHE or _packing._CACHE[key][0]() is None
    # an object that reuses the id gets its own rows, never the dead object's
    for cu in np.linspace(0.01, 0.2, 4 * _packing._PRUNE_AT):
        other = RobotParameters(cu=float(cu))
        assert _packing.pack(other)[0, _packing.PK_CU] == cu
        # the dead entries are pruned: the map stays bounded however many objects come and go
        assert len(_packing._CACHE) <= _packing._PRUNE_AT + 1
