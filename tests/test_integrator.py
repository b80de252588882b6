"""The CVODE driver on small ODEs with known solutions (no model involved)."""
import numpy as np
import pytest

from bcre_mol.integrators.base import IntegrationResult, joined
from bcre_mol.integrators.cvode import (BDF_ORDERS, STABLE_OSCILLATION, TRAP_FALL, TRAPPED,
                                 _Unconstrained, constraint_options, integrate, order_cap,
                                 trapped)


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


def _decay(t, y, yp):
    yp[:] = -y


def test_monitor_stops_with_every_output_reached_plus_the_current_state():
    """A monitor returning True stops the run: status 'interrupted', the outputs
    reached and the state at the stop time (y = exp(-t) exactly up to the tolerance)."""
    seen = []

    def monitor(t, steps, snapshot):
        seen.append((t, steps))
        return t > 1.3

    res = integrate(_decay, np.ones(2), np.linspace(0, 4, 9), linear_solver="band",
                    bandwidth=(0, 0), rtol=1e-10, atol=1e-12, monitor=monitor)
    assert res.status == "interrupted" and not res.success
    assert [n for _, n in seen] == list(range(1, res.steps + 1))    # after every step
    t_stop = seen[-1][0]
    assert 1.3 < t_stop < 4.0 and res.t[-1] == t_stop
    np.testing.assert_allclose(res.t[:-1], np.arange(0, t_stop, 0.5))    # outputs reached
    np.testing.assert_allclose(res.y[:, 0], np.exp(-res.t), rtol=1e-7)  # rtol 1e-10: 1e-7 safe
    assert "t_end = 4" in res.message


def test_snapshot_is_lazy_and_holds_the_result_so_far():
    snaps = []

    def monitor(t, steps, snapshot):
        if steps in (3, 10):
            snap = snapshot()
            snaps.append((t, snap.status, snap.t.copy(), np.array(snap.y)))
        return False

    res = integrate(_decay, np.ones(1), np.linspace(0, 2, 5), linear_solver="band",
                    bandwidth=(0, 0), rtol=1e-8, atol=1e-10, monitor=monitor)
    assert res.status == "ok" and res.success and len(snaps) == 2
    for t, status, ts, y in snaps:
        assert status == "interrupted" and ts[-1] == t       # the current state is last
        assert ts.size == y.shape[0] and np.all(np.diff(ts) > 0)
        np.testing.assert_allclose(y[:, 0], np.exp(-ts), rtol=1e-5)   # rtol 1e-8
    np.testing.assert_allclose(res.t, np.linspace(0, 2, 5))          # final result intact
    np.testing.assert_allclose(res.y[:, 0], np.exp(-res.t), rtol=1e-5)


def test_an_exception_in_the_rhs_fails_the_run_and_keeps_what_was_computed():
    def rhs(t, y, yp):
        if t > 1.1:
            raise ZeroDivisionError("boom")
        yp[:] = -y

    res = integrate(rhs, np.ones(1), np.linspace(0, 3, 7), linear_solver="band",
                    bandwidth=(0, 0))
    assert res.status == "failed" and not res.success
    assert "ZeroDivisionError: boom" in res.message and "\n" not in res.message
    assert res.t[-1] <= 1.1 + 1e-12 and 1.0 in res.t
    assert res.t.size == res.y.shape[0]


def test_keyboard_interrupt_in_a_callback_propagates():
    def rhs(t, y, yp):
        if t > 0.5:
            raise KeyboardInterrupt
        yp[:] = -y

    with pytest.raises(KeyboardInterrupt):
        integrate(rhs, np.ones(1), [0.0, 1.0], linear_solver="band", bandwidth=(0, 0))


def test_order_cap_follows_the_stability_limits():
    """Order 5 up to its limit of ``h * rate``, then 3, which has no limit; order 3 is
    trapped only when its mean step is small against the rate *and* has fallen well
    below its best (a step set by accuracy, however small, is not a trap)."""
    assert BDF_ORDERS == (5, 3, 2)
    limit5, trap3 = STABLE_OSCILLATION[5], TRAPPED[3]
    assert order_cap(0.5 * limit5, 5) == 5
    assert order_cap(1.01 * limit5, 5) == 3 and order_cap(1e6, 5) == 3
    assert order_cap(1e6, 3) == 3 and order_cap(1e6, 2) == 2
    assert trapped(0.5 * trap3, 0.5 * TRAP_FALL, 3)
    assert not trapped(0.5 * trap3, 2.0 * TRAP_FALL, 3)     # fell, but not below BDF2's
    assert not trapped(2.0 * trap3, 0.5 * TRAP_FALL, 3)     # fell, but out of the lobe
    assert not trapped(0.5 * trap3, 0.5 * TRAP_FALL, 5)     # BDF5 is capped by its limit
    assert not trapped(0.5 * trap3, 0.5 * TRAP_FALL, 2)     # A-stable: the last order


def test_automatic_order_restarts_at_each_lower_cap():
    """A fake oscillation rate, large until t = 2: the driver goes from order 5 to 3
    (its limit crossed).  From t = 3 a fast forcing holds the step far below what it was
    and below ``TRAPPED[3] / rate``: trapped, on to order 2.  A user's cap is kept."""
    def rhs(t, y, yp):
        yp[:] = -y + (np.sin(50.0 * (t - 3.0)) if t > 3.0 else 0.0)

    def rate(t, y):
        return 1e4 if t < 2.0 else 1e3
    t_out = np.linspace(0.0, 4.0, 5)
    res = integrate(rhs, np.ones(3), t_out, linear_solver="band", bandwidth=(0, 0),
                    rtol=1e-8, atol=1e-12, oscillation_rate=rate)
    assert res.success and res.order_caps == (5, 3, 2)
    # up to t = 3 the solution is exp(-t); rtol 1e-8 per step, 1e-5 leaves room for the
    # accumulation over the steps and the restarts
    np.testing.assert_allclose(res.y[:4, 0], np.exp(-t_out[:4]), rtol=1e-5)
    fixed = integrate(rhs, np.ones(3), t_out, linear_solver="band", bandwidth=(0, 0),
                      rtol=1e-8, atol=1e-12, oscillation_rate=rate, max_order=4)
    assert fixed.order_caps == (4,)
    tau, w = 1.0, 50.0                   # the exact solution at t = 4
    exact = (np.exp(-3.0 - tau)
             + (np.sin(w * tau) - w * np.cos(w * tau) + w * np.exp(-tau)) / (1 + w * w))
    # rtol 1e-8 per step; 1e-6 leaves room for thousands of steps through the forcing
    np.testing.assert_allclose(res.y[-1], exact, atol=1e-6)
    np.testing.assert_allclose(fixed.y[-1], exact, atol=1e-6)


def test_joined_results_read_as_one_run():
    """Two consecutive parts (the second starts where the first stopped): the shared
    output once, counts and seconds summed, status and message of the last part, each
    method named once in order; one part is returned as it is; none is an error."""
    first = IntegrationResult(t=np.array([0.0, 1.0]), y=np.array([[0.0], [1.0]]),
                              success=True, message="ok", steps=3, rhs_evals=20,
                              wall_time_s=0.5, linear_solver="none",
                              method="mol-arkode-erk")
    second = IntegrationResult(t=np.array([1.0, 2.0, 2.5]),
                               y=np.array([[1.0], [2.0], [2.5]]), success=False,
                               message="stopped", status="interrupted", steps=4,
                               rhs_evals=9, jac_evals=1, linear_setups=2, wall_time_s=0.25,
                               linear_solver="band", order_caps=(5,),
                               stats={"k": 1}, method="mol-cvode-bdf")
    both = joined([first, second])
    np.testing.assert_array_equal(both.t, [0.0, 1.0, 2.0, 2.5])
    np.testing.assert_array_equal(both.y[:, 0], [0.0, 1.0, 2.0, 2.5])
    assert (both.steps, both.rhs_evals, both.jac_evals, both.linear_setups) == (7, 29, 1, 2)
    assert both.wall_time_s == 0.75 and both.order_caps == (5,)
    assert (both.status, both.message, both.stats) == ("interrupted", "stopped", {"k": 1})
    assert both.method == "mol-arkode-erk+mol-cvode-bdf"
    assert both.linear_solver == "none+band"
    assert joined([first]) is first
    with pytest.raises(ValueError):
        joined([])
