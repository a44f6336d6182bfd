"""Config validation (MODEL.md §9): bad values raise ValueError naming the field."""

import math

import pytest

import bipedjax as bj


def test_default_is_the_paper_setup():
    c = bj.Config()
    assert (c.d1, c.d2, c.d3, c.d4, c.d0, c.w) == (5.6, 6.0, 6.0, 4.0, 9.0, 6.3)
    assert (c.link_mass, c.trunk_mass, c.g) == (70.0, 200.0, 981.0)
    assert (c.step, c.x_leave, c.y_leave, c.x_land, c.y_land) == (9.9, -1.2, 0.9, 1.6, 1.0)
    assert (c.t_cycle, c.t_dsp, c.t_ssp, c.n_samples) == (0.9, 0.5, 0.18, 202)
    assert (c.h_ref, c.lam, c.hidden, c.accel) == (1.0, 0.9, 8, "fd")
    assert c.lo == (6.0, 0.0, 2.0, 0.0) and c.hi == (12.0, 2.5, 4.0, 5.0)
    assert c.dim == 76


@pytest.mark.parametrize(
    "field, value, fragment",
    [
        ("d2", -1.0, "> 0"),
        ("d0", 0.0, "> 0"),
        ("link_mass", -70.0, "> 0"),
        ("g", 0.0, "> 0"),
        ("t_cycle", -0.9, "> 0"),
        ("d1", math.nan, "finite"),
        ("w", math.inf, "finite"),
        ("t_dsp", 0.8, "t_dsp + t_ssp < t_cycle"),
        ("t_dsp", 1.0, "t_cycle"),
        ("t_ssp", 1e-9, "one sample interval"),
        ("step", 0.0, "> 0"),
        ("step", -9.9, "> 0"),
        ("h_ref", -0.5, ">= 0"),
        ("d3", "6", "real number"),
        ("lam", True, "real number"),
        ("n_samples", 4, ">= 8"),
        ("n_samples", 20.5, "integer"),
        ("hidden", 0, ">= 1"),
        ("accel", "euler", "'fd' or 'ad'"),
        ("lam", 1.5, "[0, 1]"),
        ("lo", (6.0, 0.0, 2.0), "4 entries"),
        ("lo", (6.0, 3.0, 2.0, 0.0), "lo < hi"),
        ("hi", (12.0, 2.5, 4.0, math.nan), "finite"),
        ("double_support", -0.1, "[0, 0.9]"),
        ("double_support", 0.95, "[0, 0.9]"),
        ("double_support", math.nan, "finite"),
        ("double_support", "0.2", "real number"),
    ],
)
def test_invalid_values_name_the_field(field, value, fragment):
    with pytest.raises(ValueError) as err:
        bj.Config(**{field: value})
    msg = str(err.value)
    # t_dsp + t_ssp >= t_cycle is reported on t_ssp, the field that closes the interval;
    # t_dsp >= t_cycle on t_dsp itself.
    named = "t_ssp" if (field, value) == ("t_dsp", 0.8) else field
    assert f"Config.{named}=" in msg
    assert fragment in msg


def test_unreachable_bounds_are_refused():
    # n up to 8 cm of hip sway with 10 cm of leg height left: l > d2 + d3 = 12.
    with pytest.raises(ValueError, match="beyond the reach"):
        bj.Config(hi=(12.0, 2.5, 4.0, 8.0))
    # A short shank cannot carry the default stance either.
    with pytest.raises(ValueError, match="reach"):
        bj.Config(d2=3.0, d3=3.0)
    # Foot lift so high the swing hip comes down to the ankle.
    with pytest.raises(ValueError, match="ankle height"):
        bj.Config(hi=(12.0, 9.0, 4.0, 5.0))


def test_reachable_variations_are_accepted():
    bj.Config(hi=(14.0, 2.5, 4.0, 5.0))  # longer steps: (S/4)^2 < n^2 still
    bj.Config(d2=6.5, d3=5.5)  # unequal links
    bj.Config(n_samples=8, hidden=1)


def test_roundtrip_dict():
    c = bj.Config(accel="ad", hidden=4, lo=[6, 0, 2, 0])
    assert bj.Config.from_dict(c.to_dict()) == c
    with pytest.raises(ValueError, match="unknown field 'nope'"):
        bj.Config.from_dict({"nope": 1})


@pytest.mark.parametrize(
    "make",
    [
        lambda: bj.Config(lamm=0.5),
        lambda: bj.Config().replace(lamm=0.5),
        lambda: bj.Config.from_dict({"lamm": 0.5}),
    ],
    ids=["init", "replace", "from_dict"],
)
def test_a_misspelt_field_names_the_nearest(make):
    """Config(lamm=...) is a TypeError as Python's own, and a ValueError as a bad setting,
    naming the nearest field."""
    with pytest.raises(bj.errors.UnknownNameError, match="did you mean 'lam'") as err:
        make()
    assert isinstance(err.value, TypeError) and isinstance(err.value, ValueError)
    assert err.value.name == "lamm" and err.value.suggestion == "lam"
    with pytest.raises(TypeError, match="unknown field 'zzz'; allowed fields: accel"):
        bj.Config(zzz=1)  # nothing near: no guess


def test_config_is_a_pytree_with_static_shape_fields():
    """n_samples, hidden, accel are static (in the tree structure); every float a leaf."""
    import jax
    import numpy as np

    c = bj.Config()
    leaves, tree = jax.tree.flatten(c)
    assert len(leaves) == 28 + 8 and all(isinstance(v, np.float32) for v in leaves)
    assert float(leaves[0]) == c.d0
    back = jax.tree.unflatten(tree, leaves)
    assert back.accel == "fd" and back.n_samples == 202 and float(back.lo[2]) == 2.0
    assert jax.tree.structure(c.replace(lam=0.2)) == tree
    for changed in (c.replace(accel="ad"), c.replace(n_samples=100), c.replace(hidden=4)):
        assert jax.tree.structure(changed) != tree
    doubled = jax.tree.map(lambda v: 2 * v, c)  # pytree ops skip validation
    assert float(doubled.d1) == np.float32(2 * np.float32(c.d1))


def test_numbers_are_normalised_to_floats():
    c = bj.Config(d1=5, lo=[6, 0, 2, 0])
    assert isinstance(c.d1, float) and c.lo == (6.0, 0.0, 2.0, 0.0)
    assert hash(c) == hash(bj.Config(d1=5.0))


def test_double_support_needs_a_single_support_and_its_reach():
    """The single support (1 - f) Tc must span 4 sample intervals; a long double support
    moves the hip far from the resting swing foot, so the reach check sees it."""
    assert bj.Config().double_support == 0.0
    bj.Config(n_samples=8, double_support=0.4)  # (1 - 0.4) * 7 = 4.2 intervals
    with pytest.raises(ValueError, match=r"Config.double_support=0.5: allowed \[0, 0.428571\]"):
        bj.Config(n_samples=8, double_support=0.5)
    bj.Config(double_support=0.6)
    with pytest.raises(ValueError, match="swing leg .* beyond the reach.*lower double_support"):
        bj.Config(double_support=0.9)
