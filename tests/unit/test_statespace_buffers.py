"""The state-space batches' reused work buffers: the FFT convolution's and the inputs'.

What they hold between calls must never show in a result: the convolution is bit for bit
the plain transform products whatever its buffers, and the inputs are zero where no batch
wrote them, however the earlier batches' sizes alternate.
"""

import threading

import numpy as np
import pytest

from gustloads import buffers
from gustloads.jobs import DiscreteGust
from gustloads.solver import fast_length


def _plain_convolution(h, U, n_out):
    """The convolution without blocks or buffers: numpy's zero-padding transforms, one product."""
    k1 = int(np.flatnonzero(np.any(U[1:] != 0, axis=(1, 2)))[-1]) + 2
    N = fast_length(n_out + min(k1, n_out))
    # (contiguous per frequency: BLAS's products, as numpy's matmul takes a strided one itself)
    Hf = np.ascontiguousarray(np.fft.rfft(h[:, :, :n_out], n=N, axis=-1).transpose(2, 0, 1))
    Uz = U.copy()
    Uz[0] = 0.0
    Uf = np.ascontiguousarray(np.fft.rfft(Uz[:k1], n=N, axis=0))
    return np.fft.irfft(np.matmul(Hf, Uf), n=N, axis=0)[:n_out].transpose(1, 2, 0)


@pytest.mark.parametrize("ny", [5, 1])
def test_convolution_is_the_plain_transform_product_with_four_buffers(ny, monkeypatch):
    """Bit for bit numpy's own zero-padded transforms and one product per frequency over the
    whole batch, for every batch size (blocks of 8 gusts, a last one of 2-9), whatever an
    earlier, larger call left in the buffers; the padded impulse responses share the
    products' buffer, so the call keeps four buffers, no more (before: six, 3.7 MB more for
    the GTA's 40-gust batches)."""
    from gustloads import statespace

    rng = np.random.default_rng(3)
    nu, n_out = 3, 400
    h = rng.normal(size=(ny, nu, n_out)) * np.exp(-np.arange(n_out) / 80.0)
    monkeypatch.setattr(buffers, "KEPT", threading.local())
    for nb in [19, *range(1, 18)]:  # (the largest first: the others reuse its buffers)
        U = np.zeros((300, nu, nb))
        U[4:297] = rng.normal(size=(293, nu, nb))
        got = statespace._convolved_outputs(h, U, n_out, out=np.full((ny, nb, 1500), np.nan))
        np.testing.assert_array_equal(got, _plain_convolution(h, U, n_out),
                                      err_msg=f"nb = {nb}")
    assert sorted(k for k in vars(buffers.KEPT) if k.startswith("conv_")
                  and not k.endswith(("_zero", "_left"))) == ["conv_hf", "conv_u", "conv_uf",
                                                               "conv_yf"]


def _batch(dt, nt, spec, x):
    t = -0.05 + dt * np.arange(nt)
    gusts = [DiscreteGust(gradient_m=H, amplitude_mps=U) for H, U in spec]
    shifts = x + np.array([[0.0, 0.013, 0.2], [0.0, 0.05, 0.6], [0.01, 0.1, 0.35]])
    return t, shifts[:len(gusts)], gusts


def test_a_shorter_batch_zeroes_only_its_own_part_of_the_inputs_buffer(monkeypatch):
    """A batch of inputs shorter than the one before zeroes what that one wrote within its
    own array alone: the rest stays recorded and is zeroed by the next longer batch, whose
    inputs are then bit for bit a fresh process's (before, each batch zeroed all of the
    last one's writes: the GTA's alternating 40- and 5-gust batches cleared 13.8 MB a
    sweep where 5.1 MB were needed)."""
    from gustloads.statespace import _gust_inputs

    V = 110.0
    long_ = _batch(1.3e-3, 900, ((9.0, 12.0), (30.0, -4.0), (40.0, 7.5)), 0.0)
    long2 = _batch(1.1e-3, 900, ((12.0, 3.0), (35.0, 5.0), (20.0, 1.0)), 0.02)
    short = _batch(2.1e-3, 300, ((8.0, 1.0),), -0.01)
    fresh = []
    for t, shifts, gusts in (long_, short, long2):
        monkeypatch.setattr(buffers, "KEPT", threading.local())
        fresh.append([a.copy() for a in _gust_inputs(t, shifts, gusts, V, 6)])
    monkeypatch.setattr(buffers, "KEPT", threading.local())
    for _ in range(2):
        U, w = _gust_inputs(*long_, V, 6)
        np.testing.assert_array_equal(U, fresh[0][0])
        kept = {name: getattr(buffers.KEPT, name).copy()
                for name in ("statespace_inputs", "statespace_gust")}
        U, w = _gust_inputs(*short, V, 6)
        np.testing.assert_array_equal(U, fresh[1][0])
        np.testing.assert_array_equal(w, fresh[1][1])
        for name, a in ((("statespace_inputs", U), ("statespace_gust", w))):
            buf = getattr(buffers.KEPT, name)
            assert np.any(buf[a.size:] != 0)  # the longer batch's writes beyond it: kept
            np.testing.assert_array_equal(buf[a.size:], kept[name][a.size:])
        U, w = _gust_inputs(*long2, V, 6)
        np.testing.assert_array_equal(U, fresh[2][0])
        np.testing.assert_array_equal(w, fresh[2][1])
        assert not np.signbit(w[w == 0]).any()  # zeros are +0.0, as np.zeros
        for name, a in ((("statespace_inputs", U), ("statespace_gust", w))):
            assert not np.any(getattr(buffers.KEPT, name)[a.size:])


def test_an_inputs_record_with_many_ranges_beyond_is_zeroed_at_once(monkeypatch):
    """Past ZERO_RANGES recorded ranges beyond a shorter batch's array, they are zeroed then,
    not carried: the next longer batch is still a fresh process's, bit for bit."""
    from gustloads import statespace
    from gustloads.statespace import _gust_inputs

    V = 110.0
    long_ = _batch(1.3e-3, 900, ((9.0, 12.0), (30.0, -4.0), (40.0, 7.5)), 0.0)
    short = _batch(2.1e-3, 300, ((8.0, 1.0),), -0.01)
    monkeypatch.setattr(buffers, "KEPT", threading.local())
    ref = [a.copy() for a in _gust_inputs(*long_, V, 6)]
    monkeypatch.setattr(statespace, "ZERO_RANGES", 1)  # the long batch's 3 gust ranges
    _gust_inputs(*short, V, 6)
    buf = buffers.KEPT.statespace_gust
    assert not np.any(buf[300:])
    U, w = _gust_inputs(*long_, V, 6)
    np.testing.assert_array_equal(U, ref[0])
    np.testing.assert_array_equal(w, ref[1])
