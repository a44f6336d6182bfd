"""Perturbed plants (bipedjax.model.plant): the nominal plant is the loop bit for bit, what
each perturbation can and cannot change, batching members x plants, the sampler, the robust
objective, and the NumPy oracle's own plant (tests/oracle.py)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import bipedjax as bj
from bipedjax.model import Plant, closed_loop, plant_objective_terms, robust_fitness, sample_plants
from bipedjax.model.plant import PLANT_RANGES
from conftest import stable_weights
from oracle import objective_terms_numpy

_loop = jax.jit(lambda w, c: closed_loop(w, c, keep=True))
_loop_plant = jax.jit(lambda w, c, p: closed_loop(w, c, keep=True, plant=p))


def _feedback(n, seed=3, scale=0.05):
    """Stable weights with small feedback weights (V rows 0, 1)."""
    w = stable_weights(n, seed=seed)
    w[:, :16] = np.random.default_rng(seed + 1).normal(0, scale, (n, 16))
    return w


@pytest.mark.parametrize("accel", ["fd", "ad"])
@pytest.mark.parametrize("objective", ["paper", "walk"])
def test_nominal_plant_is_the_loop_bit_for_bit(accel, objective):
    """E, E1, E2 bit for bit; the trajectories too in "fd" (in "ad" XLA may fuse the emitted
    ZMP apart from the one scored, and a sample may differ by an ulp)."""
    c = bj.Config(accel=accel, objective=objective, speed_weight=0.01, lift_weight=10.0)
    w = jnp.asarray(_feedback(8) if accel == "ad" else stable_weights(8, seed=4))
    (a, ta), (b, tb) = _loop(w, c), _loop_plant(w, c, Plant())
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    for x, y in zip(ta, tb):
        if accel == "fd":
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
        else:
            np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(
        np.asarray(bj.objective_terms(w, c)), np.asarray(plant_objective_terms(w, c, Plant()))
    )


@pytest.mark.parametrize("field,value", [("offset_x", 0.4), ("offset_y", -0.4), ("delay", 2.0)])
def test_sensor_changes_e_only_through_the_feedback_weights(field, value):
    """The sensor enters only the NARX's fed-back inputs: with their weights 0, E is the
    nominal's bit for bit; with weights, E moves."""
    c = bj.Config(accel="ad")
    plant = Plant(**{field: value})
    w0 = stable_weights(8, seed=5)
    np.testing.assert_array_equal(
        np.asarray(plant_objective_terms(w0, c, plant)), np.asarray(bj.objective_terms(w0, c))
    )
    w1 = _feedback(8)
    moved = np.asarray(plant_objective_terms(w1, c, plant))[:, 0] != np.asarray(bj.fitness(w1, c))
    assert moved.all()


@pytest.mark.parametrize("field,value", [("trunk_scale", 1.5), ("link_scale", 0.85)])
def test_masses_change_the_scored_zmp_but_not_the_feedback_free_gait(field, value):
    """The masses enter the real ZMP: with feedback weights 0 the gait (params) is the
    nominal's bit for bit, its ZMP and E are not; E1 changes, E2 does not."""
    c = bj.Config(accel="ad")
    w = jnp.asarray(stable_weights(8, seed=6))
    (a, ta), (b, tb) = _loop(w, c), _loop_plant(w, c, Plant(**{field: value}))
    np.testing.assert_array_equal(np.asarray(ta[2]), np.asarray(tb[2]))
    assert np.all(np.asarray(ta[0]) != np.asarray(tb[0]))
    assert np.all(np.asarray(a[:, 1]) != np.asarray(b[:, 1]))
    np.testing.assert_array_equal(np.asarray(a[:, 2]), np.asarray(b[:, 2]))


def test_servo_lag_is_a_first_order_filter_of_the_commanded_params():
    """Executed params q_k = a p_k + (1 - a) q_{k-1}: with feedback weights 0 the commanded
    p_k is the nominal trajectory, so q can be rebuilt from it."""
    c = bj.Config(accel="ad")
    w = jnp.asarray(stable_weights(4, seed=7))
    a = 0.6
    p = np.asarray(_loop(w, c)[1][2], np.float64)  # (N, 4, M) commanded
    q = np.asarray(_loop_plant(w, c, Plant(lag=a))[1][2], np.float64)
    want = np.empty_like(p)
    prev = p[0]  # p* = p_0 with no feedback
    for k in range(p.shape[0]):
        prev = want[k] = a * p[k] + (1 - a) * prev
    np.testing.assert_allclose(q, want, rtol=1e-5, atol=1e-5)
    assert np.abs(q - p).max() > 1e-2


@pytest.mark.parametrize("accel", ["fd", "ad"])
def test_members_x_plants_batch_equals_per_plant_calls_bit_for_bit(accel):
    c = bj.Config(accel=accel)
    w = _feedback(5) if accel == "ad" else stable_weights(5, seed=8)
    plants = sample_plants(3, 3)
    rows = Plant(*(jnp.tile(v, 5) for v in plants))
    batch = np.asarray(plant_objective_terms(np.repeat(w, 3, axis=0), c, rows)).reshape(5, 3, 3)
    for j in range(3):
        one = Plant(*(v[j] for v in plants))
        np.testing.assert_array_equal(
            np.asarray(plant_objective_terms(w, c, one)), batch[:, j], err_msg=f"plant {j}"
        )
        np.testing.assert_array_equal(
            np.asarray(plant_objective_terms(w[:1], c, one)),
            batch[:1, j],
            err_msg=f"plant {j}, M = 1",
        )
    robust = np.asarray(robust_fitness(w, c, plants))
    np.testing.assert_allclose(robust, batch[:, :, 0].mean(1), rtol=1e-6)


def test_robust_fitness_is_inf_where_a_plant_fails_and_nominal_k1_is_fitness():
    c = bj.Config(accel="fd")
    w = stable_weights(3, seed=9)
    one = Plant(*(jnp.ones(1) * v for v in Plant()))
    np.testing.assert_array_equal(
        np.asarray(robust_fitness(w, c, one)), np.asarray(bj.fitness(w, c))
    )
    w[1, 0] = np.nan
    e = np.asarray(robust_fitness(w, c, sample_plants(0, 2)))
    assert np.isinf(e[1]) and np.isfinite(e[[0, 2]]).all()


def test_sampler_is_seeded_and_within_its_ranges():
    a, b, other = sample_plants(11, 64), sample_plants(11, 64), sample_plants(12, 64)
    for name, x, y, z in zip(Plant._fields, a, b, other):
        x = np.asarray(x)
        np.testing.assert_array_equal(x, np.asarray(y))
        assert not np.array_equal(x, np.asarray(z))
        lo, hi = PLANT_RANGES[name]
        assert x.shape == (64,) and x.min() >= lo and x.max() <= hi, name
    assert set(np.unique(np.asarray(a.delay))) == {0.0, 1.0, 2.0}
    with pytest.raises(ValueError, match="k="):
        sample_plants(0, 0)


@pytest.mark.parametrize(
    "field,value",
    [("lag", 0.0), ("lag", 1.5), ("delay", 3.0), ("trunk_scale", -1.0), ("offset_x", float("nan"))],
)
def test_bad_plants_are_refused_naming_the_field(field, value):
    with pytest.raises(ValueError, match=f"plant.{field}"):
        plant_objective_terms(stable_weights(2), bj.Config(), Plant(**{field: value}))


@pytest.mark.parametrize("accel", ["fd", "ad"])
def test_plant_equals_numpy_oracle(accel):
    """A non-nominal plant, written again in NumPy (tests/oracle.py): "ad" with feedback
    weights, "fd" with the stable (feedback-free) ones."""
    c = bj.Config(accel=accel)
    w = _feedback(6) if accel == "ad" else stable_weights(6, seed=3)
    rows = Plant(
        *(
            jnp.asarray(v)
            for v in (
                np.linspace(0.7, 1.6, 6),
                np.full(6, 1.1),
                np.linspace(0.5, 1.0, 6),
                np.full(6, 0.4),
                np.full(6, -0.3),
                np.arange(6) % 3 * 1.0,
            )
        )
    )
    e = np.asarray(plant_objective_terms(w, c, rows))
    ne = objective_terms_numpy(w.astype(np.float64), c, plant=rows)
    for i, name in enumerate(("E", "E1", "E2")):
        np.testing.assert_allclose(e[:, i], ne[i], rtol=2e-4, err_msg=name)
    assert np.all(np.abs(e[:, 0] - np.asarray(bj.fitness(w, c))) > 1.0)
