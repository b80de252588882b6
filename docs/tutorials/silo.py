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
# # A mixture in a silo
#
# Two kinds of grain poured together at the wall of a silo do not settle as they were
# poured: the kind with the larger **angle of repose** stops sooner, near the pouring
# point, and the other runs on down the slope. The mixture keeps the BCRE picture with one
# **rolling layer** `R_a` and one **static** phase `S_a` per species `a = 1, 2`, both
# rolling with one velocity (eq. MC for each species, `dR_a/dt + d(v R_a)/dx = -E_a`,
# the paper's reading of Makse's model), and an **exchange law** of capture: a rolling
# grain `a` comes to rest on static grains `b` where the pile is flatter than its repose
# angle `theta_ab`, and knocks grains `b` loose where it is steeper than `theta_ba`. The
# static phase's surface layer has a composition `phi` (the fraction of species 1 a
# rolling grain meets), fed by what is deposited and drained by what is eroded.
#
# The bundled example `silo-segregation` pours a half-and-half mixture at `x = 0` into a
# closed silo (a wall at `x = 1`); species 2 has the larger angles (32-34 degrees against
# 28-30).

# %%
# %matplotlib inline
import matplotlib.pyplot as plt
import numpy as np

import bcre_mol
from bcre_mol.plotting.stratigraphy import composition_scale, draw_stratigraphy

# %%
ds = bcre_mol.simulate("silo-segregation")
ds

# %% [markdown]
# Besides the totals `R`, `S`, `h` the Dataset holds each species, `R1`, `R2`, `S1`,
# `S2`, the surface layer's `phi`, and `deposit_fraction`: the fraction of species 1 in
# what was deposited in a cell since the previous output time.
#
# ## The deposit coloured by its composition
#
# Between two output times the static phase of a cell grows from `h(t_{k-1})` to
# `h(t_k)`; `bcre_mol.plotting.stratigraphy.draw_stratigraphy` fills that layer with the
# colour of its composition, from species 2 (blue) to species 1 (orange), so the pile is
# drawn as the layers it was built from. Segregation shows as a change of colour along
# the pile, stratification would show as bands along the slope.

# %%
fig, axes = plt.subplots(1, 2, figsize=(10, 3.4), layout="constrained", sharey=True)
middle = int(np.argmin(np.abs(ds.t.values - 3.0)))
draw_stratigraphy(axes[0], ds, middle)
axes[0].set_title(f"t = {float(ds.t[middle]):g}: the pile reaches the far wall")
draw_stratigraphy(axes[1], ds, colorbar_of=fig)
axes[1].set_title(f"t = {float(ds.t[-1]):g}: the filled silo")
axes[1].set_ylabel("");

# %% [markdown]
# Once the pile has reached the far wall (`t ~ 3`) the silo fills steadily: every cell
# grows at `dS/dt = Q / L` and every new layer has the same composition profile, which is
# why the colours run along `x` and not from one layer to the next. The profile of the
# last deposit:

# %%
fig, ax = plt.subplots(figsize=(6, 3), layout="constrained")
ds.deposit_fraction.isel(t=-1).plot(ax=ax, color="tab:orange", label="deposit")
ds.phi.isel(t=-1).plot(ax=ax, color="k", ls="--", label="surface layer phi")
ax.axhline(0.5, color="0.6", lw=0.8, label="as poured")
ax.set_ylim(0, 1)
ax.set_ylabel("fraction of species 1")
ax.set_title(f"composition along the pile, t = {float(ds.t[-1]):g}")
ax.legend(fontsize="small");

# %%
last = ds.deposit_fraction.isel(t=-1)
print(f"species 1 in the last deposit: {float(last.isel(x=0)):.0%} at the pouring point, "
      f"{float(last.isel(x=-1)):.0%} at the far wall")

# %% [markdown]
# ## The stratigraphy
#
# The whole history at once: the fraction of species 1 deposited at each place and time,
# with the free surface `h + r` at a few times over it. After the transient the
# composition at a given `x` no longer changes with time: the silo fills with the same
# profile over and over, a segregated but unstratified deposit.

# %%
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.4), layout="constrained")
species, _ = composition_scale()      # species 2 at 0 to species 1 at 1, as above
ds.deposit_fraction.isel(t=slice(1, None)).plot(ax=ax1, x="x", y="t", vmin=0, vmax=1,
                                                cmap=species)
ax1.set_title("deposit_fraction(x, t)")
for k in np.linspace(0, ds.sizes["t"] - 1, 6).round().astype(int):
    (ds.h + ds.rolling_height).isel(t=k).plot(ax=ax2, label=f"t = {float(ds.t[k]):g}")
ax2.set_title("the free surface h + r")
ax2.set_ylabel("h + r")
ax2.legend(fontsize="small", loc="center left", bbox_to_anchor=(1.0, 0.5));

# %% [markdown]
# Each species is conserved on its own: the run integrates the mass poured in through the
# wall (`inflow_1`, `inflow_2`) with the fields, and what the silo holds (`mass_1`,
# `mass_2`, static and rolling) is what was poured, to the solver's round-off
# (`mass_error_1`, `mass_error_2`).

# %%
for a in ("1", "2"):
    poured = float(ds[f"inflow_{a}"].isel(t=-1))
    held = float(ds[f"mass_{a}"].isel(t=-1) - ds[f"mass_{a}"].isel(t=0))
    error = float(np.abs(ds[f"mass_error_{a}"]).max())
    print(f"species {a}: poured {poured:.6f}, in the silo {held:.6f}, "
          f"largest |mass_error_{a}| {error:.1e}")
