"""The kernels' work arrays: one block, each array on its own cache-line boundary."""

import numpy as np
import pytest

from wobblingmass.dynamics.arena import ALIGN, carve
from wobblingmass.dynamics.eom import make_work
from wobblingmass.dynamics.integrator import History, Scratch, make_scratch


def _check_layout(arrays):
    spans = []
    for a in arrays:
        assert a.flags.c_contiguous and a.flags.writeable and a.flags.aligned
        assert not a.any()  # zeroed
        if a.size:  # an empty array has no data to place
            assert a.ctypes.data % ALIGN == 0
            spans.append((a.ctypes.data, a.ctypes.data + a.nbytes))
    spans.sort()
    for (_s0, e0), (s1, _e1) in zip(spans, spans[1:], strict=False):
        assert e0 <= s1  # no two arrays overlap


def test_carve_shapes_dtypes_alignment_and_no_overlap():
    specs = [(5, np.float64), ((3, 7), np.float64), (0, np.float64), (4, np.int64), ((2, 0), float)]
    arrays = carve(specs)
    assert [a.shape for a in arrays] == [(5,), (3, 7), (0,), (4,), (2, 0)]
    assert [a.dtype for a in arrays] == [np.float64, np.float64, np.float64, np.int64, np.float64]
    _check_layout(arrays)
    # writing one array leaves every other one untouched
    arrays[1][:] = 1.0
    assert not arrays[0].any() and not arrays[3].any()


@pytest.mark.parametrize("nq,ny,nk", [(15, 43, 2), (1, 3, 0), (63, 150, 4)])
def test_integrator_scratch_and_history_are_carved(nq, ny, nk):
    X = make_scratch(nq, ny, nk)
    assert isinstance(X, Scratch)
    assert X.U.shape == (4, ny) and X.LUd.shape == (nq, nq) and X.k_jac.shape == (nk,)
    assert X.piv.dtype == np.int64 and X.y.dtype == np.float64
    _check_layout(X)
    H = History.empty(11, ny)
    assert H.t.shape == (11,) and H.y.shape == H.ydot.shape == (11, ny)
    _check_layout(H)


def test_work_arrays_are_carved():
    import wobblingmass as wm
    from wobblingmass.dynamics.compiled import compile_model

    W = make_work(compile_model(wm.load_builtin()).packed)
    assert W.Msk.shape == (15, 15) and W.jidx.dtype == np.int64
    _check_layout(W)


def test_carve_takes_only_8_byte_items():
    with pytest.raises(ValueError) as exc:
        carve([(3, np.float32)])
    assert str(exc.value) == "carve: float32 has 4-byte items: expected 8-byte items"
