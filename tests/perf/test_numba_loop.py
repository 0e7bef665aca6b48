"""The compiled Numba baseline of the benchmark (``hovercraft_jax.perf.numba_loop``): the
NumPy oracle's closed loop, the Monte Carlo's streaming metrics, and a uniform noise hash (the
module docstring's definition, written again here in NumPy: the loop that draws its noise equals
the loop given these numbers bit for bit).  A test that compiles the closed loop (10-20 s) is slow."""

import dataclasses
import math

import numpy as np
import pytest

pytest.importorskip("numba")

from hovercraft_jax.oracle import np_wrap, oracle_rollout
from hovercraft_jax.perf.bench import bench_cell
from hovercraft_jax.perf.numba_loop import draw_starts, loop_reference, run_loop

#: per-vehicle noise amplitudes of the oracle comparison: none to four times the bench's
AMPS = np.array([0.0, 0.02, 0.05, 0.05, 0.1, 0.2])


@pytest.fixture(scope="module")
def case():
    """Six vehicles over the bench horizon (20 s, 500 samples): hash-drawn starts and
    disturbances, NumPy-drawn noise of the amplitudes AMPS, and the oracle's run of them."""
    cell = bench_cell(20.0)
    ns = cell.run.n_samples()
    X0, dist = draw_starts(cell, seed=7, vehicles=AMPS.size)
    nu = np.random.default_rng(3).uniform(-1.0, 1.0, (ns, AMPS.size, 6)) * AMPS[None, :, None]
    ref = oracle_rollout(
        X0, nu, reference=cell.reference, n_samples=ns, vehicle=cell.vehicle, gains=cell.gains, run=cell.run,
        disturbance=dist,
    )  # fmt: skip
    return cell, X0, dist, nu, ref


_G = np.uint64(0x9E3779B97F4A7C15)


def _mix(z):
    """splitmix64's finaliser on a uint64 array (products mod 2^64)."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def hash_uniforms(seed, vehicles, counters, dtype=np.float64):
    """The uniforms f in [0, 1) (vehicles, *counters.shape) of ``counters`` of each vehicle, by the
    module docstring's definition: vehicle i's key k = mix(mix(seed + G) + G (i + 1)), counter j's
    bits b = mix(k + G (j + 1)), f = (b >> 11) 2^-53 (float64) or (b >> 40) 2^-24 (float32)."""
    j = np.asarray(counters, np.uint64)
    with np.errstate(over="ignore"):
        key = _mix(_mix(np.uint64(seed) + _G) + _G * np.arange(1, vehicles + 1, dtype=np.uint64))
        bits = _mix(key.reshape((-1,) + (1,) * j.ndim) + _G * (j + np.uint64(1)))
    if np.dtype(dtype) == np.float32:
        return (bits >> np.uint64(40)).astype(np.int32).astype(np.float32) * np.float32(2.0**-24)
    return (bits >> np.uint64(11)).astype(np.int64).astype(np.float64) * 2.0**-53


def hash_noise(seed, vehicles, n_samples, amplitude, dtype=np.float64):
    """The noise nu (n_samples, vehicles, 6) the loop draws for ``seed``: sample s, component c is
    counter 8 (s + 1) + c of :func:`hash_uniforms`, nu = amp (2 f - 1)."""
    dt = np.dtype(dtype)
    counters = 8 * (np.arange(n_samples)[:, None] + 1) + np.arange(6)
    f = hash_uniforms(seed, vehicles, counters, dt).transpose(1, 0, 2)
    amp = np.broadcast_to(np.asarray(amplitude, dt), (6,))
    return amp * (dt.type(2.0) * f - dt.type(1.0))


def _flips(sign_u):
    """Sign changes of the held sign sig = -sign_u per sample (none at the first decision)."""
    sig = -sign_u
    prev = np.concatenate([np.zeros_like(sig[:, :1]), sig[:, :-1]], axis=1)
    return (prev != 0) & (sig != prev)


@pytest.mark.slow
def test_loop_matches_the_oracle_over_the_bench_horizon(case):
    cell, X0, dist, nu, ref = case
    flips = _flips(ref["sign_u1"]) | _flips(ref["sign_u2"])
    assert flips.sum(axis=1).max() >= 100  # some vehicles switch fans often (the test means something)
    out = run_loop(cell, X0=X0, disturbance=dist, noise=nu, record=True)
    # the position (x, y) at every sample t_k of every vehicle, and the final state
    np.testing.assert_allclose(out.trajectory[..., :2], ref["X"][..., :2], rtol=0, atol=1e-8)
    np.testing.assert_allclose(out.X_final, ref["X_final"], rtol=0, atol=1e-8)
    assert not out.diverged.any()


def _metrics_from_trajectory(ref, cell):
    """update_metrics' definitions recomputed from the oracle's full trajectory in NumPy."""
    t = ref["t"]
    X = ref["X"]
    e = np.sqrt(np.sum((X[..., :2] - ref["p_ref"]) ** 2, axis=-1))
    th = np.abs(np_wrap(X[..., 2] - ref["theta_d"]))
    X_next = np.concatenate([X[:, 1:], ref["X_final"][:, None]], axis=1)
    bad = ~np.all(np.isfinite(X_next), axis=-1) | ~np.isfinite(e) | (e > cell.cap)
    k_div = np.where(bad.any(axis=1), bad.argmax(axis=1), t.size)
    valid = np.arange(t.size)[None, :] < k_div[:, None]
    win = valid & (t >= cell.transient)[None, :]

    def last(x, grid):
        hit = valid[:, :, None] & (x[:, :, None] > np.asarray(grid)[None, None, :])
        return np.where(hit.any(axis=1), np.max(np.where(hit, t[None, :, None], -1.0), axis=1), -1.0)

    return {
        "ult": np.max(np.where(win, e, 0.0), axis=1),
        "sum_e": np.sum(np.where(win, e, 0.0), axis=1),
        "sum_e2": np.sum(np.where(win, e * e, 0.0), axis=1),
        "theta_max": np.max(np.where(win, th, 0.0), axis=1),
        "last_exceed": last(e, cell.thresholds),
        "last_exceed_theta": last(th, cell.angle_thresholds),
        "switches": np.stack([(win & _flips(ref["sign_u1"])).sum(1), (win & _flips(ref["sign_u2"])).sum(1)], -1),
        "diverged": k_div < t.size,
        "t_diverged": np.where(k_div < t.size, t[np.minimum(k_div, t.size - 1)], -1.0),
    }


@pytest.mark.slow
@pytest.mark.parametrize("cap", [50.0, 0.3])  # 0.3 m: the vehicles starting farther out diverge at once
def test_streaming_metrics_equal_those_of_the_full_trajectory(case, cap):
    cell, X0, dist, nu, ref = case
    cell = dataclasses.replace(cell, cap=cap)
    out = run_loop(cell, X0=X0, disturbance=dist, noise=nu)
    want = _metrics_from_trajectory(ref, cell)
    if cap < 1:
        assert 0 < want["diverged"].sum() < AMPS.size  # both kinds present
    for name in ("ult", "sum_e", "sum_e2", "theta_max"):
        np.testing.assert_allclose(getattr(out, name), want[name], rtol=1e-9, atol=1e-12, err_msg=name)
    for name in ("last_exceed", "last_exceed_theta", "switches", "diverged", "t_diverged"):
        np.testing.assert_array_equal(getattr(out, name), want[name], err_msg=name)


def test_noise_hash_is_uniform_on_minus_amp_amp():
    amp, n_veh, n_samp = 0.05, 256, 1000
    nu = hash_noise(2013, n_veh, n_samp, amp).reshape(-1, 6)
    n = nu.shape[0]
    assert nu.min() >= -amp and nu.max() < amp
    # closed forms of U(-a, a): mean 0 (sd a/sqrt(3n)), variance a^2/3 (sd sqrt(4/45) a^2/sqrt(n)); 5 sd
    np.testing.assert_array_less(np.abs(nu.mean(axis=0)), 5 * amp / math.sqrt(3 * n))
    np.testing.assert_array_less(np.abs(nu.var(axis=0) - amp**2 / 3), 5 * math.sqrt(4 / 45) * amp**2 / math.sqrt(n))
    # 64-bin histogram of every component: chi^2 with 63 dof (mean 63, sd 11.2) below 63 + 6 sd
    for c in range(6):
        counts, _ = np.histogram(nu[:, c], bins=64, range=(-amp, amp))
        chi2 = np.sum((counts - n / 64) ** 2 / (n / 64))
        assert chi2 < 63 + 6 * math.sqrt(2 * 63), (c, chi2)
    # no correlation between components, nor from one sample to the next (|r| < 5/sqrt(n))
    r = np.corrcoef(nu.T)
    assert np.abs(r - np.eye(6)).max() < 5 / math.sqrt(n)
    seq = hash_noise(2013, n_veh, n_samp, amp)[:, :, 0]
    assert abs(np.corrcoef(seq[1:].ravel(), seq[:-1].ravel())[0, 1]) < 5 / math.sqrt(seq.size)
    # float32: 2 f - 1 with f the top 24 of the same 53 bits, so 0 <= u64 - u32 < 2^-23 (exact at amp 1)
    d = hash_noise(2013, 4, 50, 1.0) - hash_noise(2013, 4, 50, 1.0, np.float32).astype(np.float64)
    assert d.min() >= 0 and d.max() < 2.0**-23 and np.mean(d == 0) < 0.01


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_start_heading_and_yaw_disturbance_are_the_hash_of_counters_2_and_4(dtype):
    cell = bench_cell(2.0)
    dt = np.dtype(dtype)
    X0, dist = draw_starts(cell, seed=11, vehicles=5, dtype=dt)
    f = hash_uniforms(11, 5, [2, 4], dt)
    one, two = dt.type(1.0), dt.type(2.0)
    theta_r0 = dt.type(loop_reference(cell, 1)[0][5])
    heading = theta_r0 + dt.type(cell.draws.init_heading) * (two * f[:, 0] - one)
    yaw = dt.type(cell.draws.dist_level[2]) * (two * f[:, 1] - one)
    assert X0.dtype == dist.dtype == dt
    np.testing.assert_array_equal(X0[:, 2], heading)
    np.testing.assert_array_equal(dist[:, 2], yaw)


@pytest.mark.slow
def test_drawn_loop_is_the_loop_given_its_hash_draws():
    cell = bench_cell(2.0)
    ns = cell.run.n_samples()
    drawn = run_loop(cell, seed=11, vehicles=5)
    X0, dist = draw_starts(cell, seed=11, vehicles=5)
    given = run_loop(cell, X0=X0, disturbance=dist, noise=hash_noise(11, 5, ns, cell.draws.noise))
    for f in dataclasses.fields(drawn):
        if f.name != "trajectory":
            np.testing.assert_array_equal(getattr(drawn, f.name), getattr(given, f.name), err_msg=f.name)
    # the starts: within init_offset of p_r(0), heading within init_heading of theta_r(0),
    # velocity p_r'(0), theta_r'(0); the constant disturbance of planar norm level and |yaw| <= level
    r0 = loop_reference(cell, 1)[0]
    d = cell.draws
    assert np.all(np.hypot(X0[:, 0] - r0[0], X0[:, 1] - r0[1]) <= d.init_offset)
    assert np.all(np.abs(X0[:, 2] - r0[5]) <= d.init_heading)
    np.testing.assert_array_equal(X0[:, 3:], np.broadcast_to(r0[[2, 3, 6]], (5, 3)))
    np.testing.assert_allclose(np.hypot(dist[:, 0], dist[:, 1]), d.dist_level[0], rtol=1e-14)
    assert np.all(np.abs(dist[:, 2]) <= d.dist_level[2])


@pytest.mark.parametrize(
    "change",
    [
        {"run": "velocity"},
        {"draws": "dist_model"},
        {"draws": "gains"},
    ],
)
def test_cells_beyond_the_bench_features_are_refused(change):
    cell = bench_cell(2.0)
    ((field, sub),) = change.items()
    bad = {"velocity": "fd", "dist_model": "sinusoid", "gains": (0.1, 0.0, 0.0, 0.0, 0.0)}[sub]
    cell = dataclasses.replace(cell, **{field: dataclasses.replace(getattr(cell, field), **{sub: bad})})
    with pytest.raises(ValueError, match="bench cell's features only"):
        run_loop(cell, vehicles=2)
