"""Each law against a hand-computed value, and the paper's sign conventions."""
import numpy as np
import pytest

from bcre_mol.config.schema import ModelSection, NumericsSection
from bcre_mol.discretisation import LIMITER_NAMES, SCHEMES
from bcre_mol.discretisation.stencils import SLOPES
from bcre_mol.laws.exchange import EXCHANGE_LAWS, shielding_array as shielding
from bcre_mol.laws.parameters import Parameters
from bcre_mol.laws.rolling import ROLLING_LAWS, rolling_law
from bcre_mol.models.mixture.system import ROLLING_FORMS
from bcre_mol.laws.velocity import VELOCITY_LAWS

P = Parameters(gamma=2.0, kappa=0.5, xi=0.1, rho_s=1.5, tan_theta_r=0.5, beta_e=0.5,
               alpha=-0.3, beta=0.5, delta=1.0, v_s=0.05, v=0.7)
A = np.array  # laws take arrays


def E(name, **q):
    return float(EXCHANGE_LAWS[name](P, **{k: A([v]) for k, v in q.items()})[0])


def V(name, **q):
    return float(VELOCITY_LAWS[name](P, like=A([0.0]), **{k: A([v]) for k, v in q.items()})[0])


# hand computation: rho_s tan = 0.75; at dS/dx = -1, d2S = 0.4:
# bracket_bcre = 2 (-1 + 0.75) + 0.5 * 0.4 = -0.3 ; c(0.2) = 0.2*0.1/0.3 = 1/15
def test_bcre_exchange_value():
    assert E("bcre", R=0.2, dSdx=-1.0, d2S=0.4) == pytest.approx(0.2 * -0.3, rel=1e-14)


def test_boutreux_exchange_value():
    assert E("boutreux", R=0.2, dSdx=-1.0, d2S=0.4) == pytest.approx(-0.3 / 15, rel=1e-14)


def test_alamino_prado_exchange_value():
    assert E("alamino-prado", R=0.2, absdS=1.0, d2S=0.4) == pytest.approx(-0.3 / 15, rel=1e-14)


def test_thermodynamic_exchange_value_and_erosion_sign():
    # dS/dt = -beta_e v R = -0.5 * 2 * 0.2
    assert E("thermodynamic", R=0.2, v=2.0) == pytest.approx(-0.2, rel=1e-14)
    assert E("thermodynamic", R=0.2, v=0.3) < 0          # grains rolling downhill erode


def test_velocity_values():
    assert V("constant") == pytest.approx(0.7)
    assert V("gradient", R=0.2, dRdx=0.4) == pytest.approx(-0.3 * 0.4 + 0.5 * 0.2 + 1.0)
    assert V("slope", R=0.2, dRdx=0.4, dhdx=-0.1) == pytest.approx(0.98)
    assert V("slope", R=0.2, dRdx=0.4, dhdx=0.1) == pytest.approx(0.05)
    # equivalent: -(xi/beta_e)/(R+xi) * bracket_AP = -(0.2/0.3) * (-0.3) = 0.2
    assert V("equivalent", R=0.2, absdS=1.0, d2S=0.4) == pytest.approx(0.2, rel=1e-14)


@pytest.mark.parametrize("law,slope_key", [("bcre", "dSdx"), ("boutreux", "dSdx"),
                                           ("alamino-prado", "absdS")])
def test_steeper_than_repose_erodes_gentler_accretes(law, slope_key):
    q = dict(R=0.3, d2S=0.0)
    steep = -1.0 if slope_key == "dSdx" else 1.0      # |dS/dx| = 1 > rho_s tan = 0.75
    gentle = -0.5 if slope_key == "dSdx" else 0.5
    assert E(law, **q, **{slope_key: steep}) < 0
    assert E(law, **q, **{slope_key: gentle}) > 0


def test_uphill_wall_bcre_accretes_alamino_prado_erodes():
    """The defect of eq. EE/MV2 the paper corrects with the modulus (eq. FV): on the
    uphill wall of a crater (dS/dx = +1, steeper than repose) BCRE accretes."""
    assert E("boutreux", R=0.3, dSdx=1.0, d2S=0.0) > 0
    assert E("alamino-prado", R=0.3, absdS=1.0, d2S=0.0) < 0


def test_no_rolling_no_exchange_and_negative_R_clipped():
    for law in ("bcre", "boutreux"):
        assert E(law, R=0.0, dSdx=-3.0, d2S=1.0) == 0.0
        assert E(law, R=-1e-3, dSdx=-3.0, d2S=1.0) == 0.0
    assert E("alamino-prado", R=-1e-3, absdS=3.0, d2S=1.0) == 0.0


def test_shielding_limits():
    c, dc = shielding(A([1e-6, 1e3]), 0.1)
    assert c[0] == pytest.approx(1e-6, rel=1e-4)   # thin layer: c ~ R
    assert c[1] == pytest.approx(0.1, rel=1e-3)    # thick layer: c -> xi
    assert dc[0] == pytest.approx(1.0, rel=1e-4)


def test_thermodynamic_with_equivalent_velocity_is_alamino_prado():
    rng = np.random.default_rng(0)
    R, absdS, d2S = rng.random(50), 2 * rng.random(50), rng.normal(size=50)
    v = VELOCITY_LAWS["equivalent"](P, R=R, absdS=absdS, d2S=d2S)
    e_th = EXCHANGE_LAWS["thermodynamic"](P, R=R, v=v)
    e_ap = EXCHANGE_LAWS["alamino-prado"](P, R=R, absdS=absdS, d2S=d2S)
    np.testing.assert_allclose(e_th, e_ap, rtol=1e-13, atol=1e-16)


def test_rolling_laws():
    assert rolling_law("conservative", P).exchange_factor == 1.0
    b = rolling_law("bcre", Parameters(rho_s=2.0, diffusion=0.3))
    assert b.exchange_factor == 0.5 and b.diffusion == 0.3


@pytest.mark.parametrize("name", sorted(EXCHANGE_LAWS))
def test_exchange_partials(name):
    law = EXCHANGE_LAWS[name]
    q = {"R": A([0.37]), "dSdx": A([-0.8]), "absdS": A([0.8]), "d2S": A([0.3]), "v": A([1.3])}
    _, d = law(P, **q, jac=True)
    for key, val in d.items():
        h = 1e-7
        up = dict(q, **{key: q[key] + h}); dn = dict(q, **{key: q[key] - h})
        num = (law(P, **up) - law(P, **dn)) / (2 * h)
        assert float(np.asarray(val).ravel()[0]) == pytest.approx(float(num[0]), rel=1e-6, abs=1e-9)
    assert set(d) == set(law.needs)


@pytest.mark.parametrize("name", sorted(VELOCITY_LAWS))
def test_velocity_partials(name):
    law = VELOCITY_LAWS[name]
    q = {"R": A([0.37]), "dRdx": A([0.2]), "dhdx": A([-0.5]), "absdS": A([0.8]), "d2S": A([0.3])}
    _, d = law(P, like=A([0.0]), **q, jac=True)
    for key, val in d.items():
        h = 1e-7
        up = dict(q, **{key: q[key] + h}); dn = dict(q, **{key: q[key] - h})
        num = (law(P, like=A([0.0]), **up) - law(P, like=A([0.0]), **dn)) / (2 * h)
        assert float(np.asarray(val).ravel()[0]) == pytest.approx(float(num[0]), rel=1e-6, abs=1e-9)


def test_smoothed_slope_switch():
    p = P._replace(slope_switch_width=0.1)
    law = VELOCITY_LAWS["slope"]
    vg = -0.3 * 0.4 + 0.5 * 0.2 + 1.0
    at = lambda s: float(law(p, R=A([0.2]), dRdx=A([0.4]), dhdx=A([s]))[0])
    assert at(0.0) == pytest.approx(0.5 * (vg + 0.05))          # midway on the switch
    assert at(-1.0) == pytest.approx(vg, rel=1e-8)              # 10 widths downhill
    assert at(1.0) == pytest.approx(0.05, rel=1e-7)             # 10 widths uphill


def test_the_configs_law_choices_are_the_registries():
    """The config offers exactly the laws and schemes the registries hold (its choices
    are written out so that reading a config loads no compiled code; this holds them
    equal): the exchange laws and the mixture's capture law, the velocity laws, the
    rolling equations of one species and of a mixture, the advection schemes, the
    limiters, the slope stencils."""
    def choices(section, key):
        return section.__dataclass_fields__[key].metadata["field"].choices

    assert choices(ModelSection, "exchange") == (*EXCHANGE_LAWS, "capture")
    assert choices(ModelSection, "velocity") == tuple(VELOCITY_LAWS)
    assert set(choices(ModelSection, "rolling")) == set(ROLLING_LAWS) | set(ROLLING_FORMS)
    assert choices(NumericsSection, "advection") == tuple(SCHEMES)
    assert choices(NumericsSection, "limiter") == tuple(LIMITER_NAMES)
    assert choices(NumericsSection, "slope") == SLOPES
