# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # The paper's figures on a line
#
# A granular surface flow in the BCRE picture has two phases: a thin **rolling layer**
# `R(x, t)` of grains in motion over a **static pile** `S(x, t)`, both masses per unit
# length, `h = S / rho_s` the height of the pile and `r = R / rho_r` the thickness of the
# rolling layer. The pile slopes down towards `+x` and the grains roll that way. Rolling
# grains move with a velocity `v` given by a *velocity law* and trade mass with the pile
# through an *exchange law* `dS/dt = E`: where the pile is steeper than the **angle of
# repose** `theta_r` it erodes (`E < 0`), where it is gentler rolling grains come to rest
# (`E > 0`). With the mass-conserving rolling equation (eq. MC),
# `dR/dt + d(vR)/dx = -dS/dt`, what one phase loses the other gains.
#
# This tutorial runs the three bundled examples behind the paper's figures 3-5, which
# isolate the velocity law, looks at a result as an `xarray.Dataset`, and measures the
# order of convergence of the scheme on a ladder of grids.

# %%
# %matplotlib inline
import matplotlib.pyplot as plt
import numpy as np
from distributed import Client

import bcre_mol
from bcre_mol import studies
from bcre_mol.studies.convergence import format_table

# %% [markdown]
# ## Figure 3: diffusion from the gradient velocity law
#
# Profile (1) of the paper's section 4 is the velocity `v = alpha dR/dx + beta R + delta`.
# Put into eq. MC it gives eq. IS1: for `beta = 0` the bump of rolling grains is carried
# downhill at the speed `delta` and diffuses with the coefficient `-alpha R`, larger where
# the layer is thicker (a porous-medium diffusion: the bump keeps sharp edges). The static
# bed of these examples lies exactly at the angle of repose, so the Alamino-Prado exchange
# vanishes and `S` does not change: only the velocity law acts.
#
# `bcre_mol.simulate` runs a config (here the name of a bundled example) and returns its
# result; `overrides` replaces dotted config keys, as `--set` does on the command line.

# %%
fig3 = {
    "constant v = 1": bcre_mol.simulate("fig3-diffusion",
                                        overrides={"model.velocity": "constant"}),
    "gradient, alpha = -0.25": bcre_mol.simulate("fig3-diffusion",
                                                 overrides={"parameters.alpha": -0.25}),
    "gradient, alpha = -1": bcre_mol.simulate("fig3-diffusion"),
}
ds = fig3["gradient, alpha = -1"]

# %% [markdown]
# A result is an `xarray.Dataset`: the fields `R`, `S`, `h`, `rolling_height` (the
# paper's `r`), `v` and `exchange` on `(t, x)`, the mass balance on `t`, and as
# attributes the full config, the solver's counters and the versions.

# %%
ds

# %% [markdown]
# The three panels at the last time: the larger `|alpha|`, the lower and wider the bump,
# all three centred at the same place.

# %%
def profiles(results, title):
    """``h + r`` over the pile ``h`` at the first and the last time, one panel per run."""
    fig, axes = plt.subplots(1, len(results), figsize=(4 * len(results), 3),
                             sharey=True, layout="constrained")
    for ax, (label, ds) in zip(axes, results.items()):
        x = ds.x.values
        for k, style in ((0, ":"), (-1, "-")):
            h = ds.h.isel(t=k).values
            surface = h + ds.rolling_height.isel(t=k).values
            ax.plot(x, surface, "k" + style, lw=1,
                    label=f"h + r, t = {float(ds.t[k]):g}")
        ax.fill_between(x, ds.h.isel(t=-1).min().item() - 0.2, ds.h.isel(t=-1),
                        color="0.85", label="static pile h")
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("x")
    axes[0].set_ylabel("height")
    axes[0].legend(fontsize="small")
    fig.suptitle(title)


profiles(fig3, "fig. 3: the rolling layer over a pile at repose")

# %% [markdown]
# The pile at repose hides the detail; the rolling layer itself:

# %%
fig, ax = plt.subplots(figsize=(7, 3), layout="constrained")
for label, res in fig3.items():
    res.R.isel(t=-1).plot(ax=ax, label=label)
ds.R.isel(t=0).plot(ax=ax, color="k", ls=":", label="t = 0")
ax.set_title(f"R at t = {float(ds.t[-1]):g}")
ax.legend(fontsize="small");

# %% [markdown]
# ## Figure 4: a front from the `beta` term
#
# With `beta > 0` the velocity `v = 1 + 2R` grows with the thickness of the layer: the top
# of the bump overtakes its downhill flank, which steepens into a front, while the uphill
# flank stretches. With `beta < 0` the front forms uphill instead; `beta = 0` keeps both
# flanks alike.

# %%
fig4 = {f"beta = {beta:g}": bcre_mol.simulate("fig4-front",
                                              overrides={"parameters.beta": beta})
        for beta in (2.0, 0.0, -1.0)}
fig, ax = plt.subplots(figsize=(7, 3), layout="constrained")
for label, res in fig4.items():
    res.R.isel(t=-1).plot(ax=ax, label=label)
ax.set_title(f"fig. 4: R at t = {float(res.t[-1]):g}")
ax.legend(fontsize="small");

# %% [markdown]
# The steepness of the two flanks, `max |dR/dx|` downhill and uphill of the peak, puts
# a number on the picture:

# %%
for label, res in fig4.items():
    R = res.R.isel(t=-1).values
    slope = np.abs(np.gradient(R, res.x.values))
    peak = int(np.argmax(R))
    print(f"{label:>9}: downhill {slope[peak:].max():.2f}, uphill {slope[:peak + 1].max():.2f}")

# %% [markdown]
# ## Figure 5: the slope-dependent velocity at a barrier
#
# Profile (2) of section 4 (eq. velo) lets the grains run downhill with the gradient law
# but climb an uphill slope of static grains (`dh/dx > 0`) at a small constant speed
# `v_s`. The bed now has a crater whose far wall is such a barrier, and the exchange
# (`gamma = 0.1`) lets the barrier erode a little. Grains running into the crater
# accumulate against its wall; with the same gradient law everywhere they climb it as
# fast as they run downhill and are soon past it.

# %%
fig5 = {
    "slope law, v_s = 0.05": bcre_mol.simulate("fig5-barrier"),
    "slope law, v_s = 0.25": bcre_mol.simulate("fig5-barrier",
                                               overrides={"parameters.v_s": 0.25}),
    "slope-independent": bcre_mol.simulate("fig5-barrier",
                                           overrides={"model.velocity": "gradient"}),
}
profiles(fig5, "fig. 5: the rolling layer at a barrier")

# %% [markdown]
# The rolling mass held in the crater and on its wall at the last time
# (`sum R dx` over `x` in `[3.5, 5]`):

# %%
for label, res in fig5.items():
    held = res.R.isel(t=-1).sel(x=slice(3.5, 5.0))
    dx = float(res.x[1] - res.x[0])
    print(f"{label:>22}: {float(held.sum()) * dx:.3f}")

# %% [markdown]
# Every run keeps its own mass balance: `mass_error` is
# `mass(t) - mass(0) - inflow + outflow - source`, with the boundary fluxes integrated by
# the solver alongside the fields, so it is the scheme's real balance. The rolling
# equation (eq. MC) conserves `R + S` in flux form; what is left, a few `1e-9`, is of the
# size of the solver's tolerances (`solver.rtol = 1e-6`, `solver.atol = 1e-9`).

# %%
fig, ax = plt.subplots(figsize=(6, 2.5), layout="constrained")
for label, res in fig5.items():
    res.mass_error.plot(ax=ax, label=label)
ax.set_title("mass_error(t)")
ax.legend(fontsize="small");

# %% [markdown]
# ## Grid convergence
#
# None of these flows has an exact solution, so the error of a grid is measured against
# the finest grid of a ladder: each coarse cell is compared with the mean of the fine
# cells inside it, and the observed order between two grids is
# `log(e_k / e_{k+1}) / log(dx_k / dx_{k+1})`. `bcre_mol.studies.converge` runs the
# ladder as a study on Dask (every grid one member); a `distributed.Client` with
# `processes=False` runs the members in this process, which is quicker to start than a
# cluster of worker processes for a handful of small runs. The bump of figure 3, carried
# and spread by the gradient law for a shorter time (`time.t_end = 1`), on four grids:

# %%
with Client(processes=False, n_workers=1, threads_per_worker=1,
            dashboard_address=":0") as client:
    conv = studies.converge(
        bcre_mol.load_config("fig3-diffusion").with_overrides({"time.t_end": 1.0}),
        cells=[50, 100, 200, 400], fields=["R"], client=client, progress=True)
print(format_table(conv))

# %% [markdown]
# The same numbers are in the Dataset `conv` (`error`, `order` on `field`, `norm` and
# `cells`), for instance the observed orders of `R` in the three norms:

# %%
order = conv.order.sel(field="R").to_pandas().T
order

# %%
p = float(conv.order.sel(field="R", norm="L1").isel(cells=-2))
print(f"observed order of R in L1 between the two finest grids below the reference: {p:.2f}")
