"""The CVODE driver on small ODEs with known solutions (no model involved)."""
import numpy as np
import pytest

from bcre_mol.integrator import _Unconstrained, constraint_options, integrate


def test_constraint_options_list_every_index():
    opts = constraint_options(5, [0, 2])
    assert list(opts["constraints_idx"]) == [0, 1, 2, 3, 4]
    types = opts["constraints_type"]
    assert all(t in (-2, -1, 1, 2) for t in types)          # passes scikit-sundae's check
    assert [float(t) for t in types] == [1.0, 0.0, 1.0, 0.0, 0.0]   # what CVODE receives
    assert isinstance(types[1], _Unconstrained)


@pytest.mark.parametrize("linear_solver", ["band", "sparse", "gmres"])
def test_unconstrained_components_may_go_negative(linear_solver):
    """y0' = -y0 (kept >= 0), y1' = -1 from 0.5 to t = 2 ends at -1.5: a stray
    constraint on y1 (uninitialised memory in scikit-sundae's vector) would fail."""
    def rhs(t, y, yp):
        yp[0] = -y[0]
        yp[1] = -1.0
    import scipy.sparse as sp
    res = integrate(rhs, np.array([1.0, 0.5]), np.linspace(0, 2, 5), linear_solver=linear_solver,
                    bandwidth=(1, 1), pattern=sp.identity(2, format="csc"),
                    nonnegative=[0], rtol=1e-10, atol=1e-12)
    assert res.success
    assert res.y[-1, 1] == pytest.approx(-1.5, abs=1e-9)
    assert res.y[-1, 0] == pytest.approx(np.exp(-2), rel=1e-7)   # tolerance 1e-10: 1e-7 is safe
    np.testing.assert_allclose(res.t, np.linspace(0, 2, 5))
    assert res.steps > 0 and res.rhs_evals >= res.steps


def test_max_steps_stops_with_partial_output():
    def rhs(t, y, yp):
        yp[:] = np.cos(10 * t)
    res = integrate(rhs, np.zeros(1), np.linspace(0, 10, 11), linear_solver="band",
                    bandwidth=(0, 0), max_steps=20)
    assert not res.success and "max_steps" in res.message
    assert res.steps == 20
    assert res.t[-1] < 10 and res.t.size == res.y.shape[0]
    np.testing.assert_allclose(res.y[:, 0], np.sin(10 * res.t) / 10, atol=1e-4)


def test_progress_is_called_every_step():
    calls = []
    res = integrate(lambda t, y, yp: yp.__setitem__(slice(None), -y), np.ones(3),
                    [0.0, 1.0], linear_solver="band", bandwidth=(0, 0),
                    progress=lambda t, n: calls.append((t, n)))
    assert len(calls) == res.steps and calls[-1][0] == pytest.approx(1.0)
    assert [n for _, n in calls] == list(range(1, res.steps + 1))
