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
# # A pile on a round table
#
# Sand rained uniformly onto a table builds a pile that grows until its faces stand at
# the **angle of repose**; from then on every new grain rolls down the faces and off the
# rim. On a surface the BCRE model keeps its two phases, now masses per unit area: the
# **rolling layer** `R(x, y, t)` over the **static pile** `S(x, y, t)`. The rolling grains
# run down the steepest slope, `v = -mu grad h` (the `descent` velocity law), and the
# BCRE **exchange law** `dS/dt = R (tan_theta_r - |grad S|)` (with `gamma = rho_s = 1`)
# turns them into static grains where the pile is flatter than repose and erodes it
# where it is steeper. The rain is a source of rolling grains, `source.R = 1`. This is the
# two-layer model of Hadeler and Kuttler, whose steady pile on a table is
# `S = tan_theta_r * (distance to the rim)`: on a disc of radius 0.45, a cone.
#
# The bundled example `round-table` is this pile: the table is the disc
# `(x - 0.5)^2 + (y - 0.5)^2 < 0.45^2` cut out of the unit square (`grid.table`), grains
# that roll over its rim leave it.

# %%
# %matplotlib inline
import matplotlib.pyplot as plt
import numpy as np

import bcre_mol

# %% [markdown]
# `progress=True` shows a progress bar over the simulated time while the run goes on (a
# widget in Jupyter, a text bar in a terminal).

# %%
ds = bcre_mol.simulate("round-table", progress=True)
ds

# %% [markdown]
# The fields are on `(t, y, x)`; `table(y, x)` is 1 on the table. Masking the cells off
# the table, maps of the static height `h` and of the rolling layer `R` at a few times:
# the rain settles where it falls while the pile is flat, the faces steepen to repose from
# the rim inwards, and by `t ~ 5` the cone stands and changes no more. The rolling layer
# is thin near the summit and thickens towards the rim, which drains the rain of the whole
# face above it.

# %%
on_table = ds.table == 1
times = [1.0, 2.0, 5.0, 20.0]
maps = ds[["h", "R"]].where(on_table).sel(t=times)
for name, cmap in (("h", "terrain"), ("R", "viridis")):
    grid = maps[name].plot(col="t", cmap=cmap, size=2.6, aspect=1.0)
    for ax in grid.axs.flat:
        ax.set_aspect("equal")
    grid.fig.suptitle(f"{name} on the round table", y=1.04)

# %% [markdown]
# ## The cone
#
# At the end the pile should be the cone `S = tan_theta_r (0.45 - rho)`, `rho` the
# distance from the centre, with the rain rolling down its faces: through the circle of
# radius `rho` passes all the rain that fell inside it, `2 pi rho v R = f pi rho^2`, and
# the grains roll at `v = mu |grad S| = tan_theta_r`, so `R = f rho / (2 tan_theta_r)`
# (`f = 1` the rain, `mu = 1`). Against `rho`, every cell on the table:

# %%
tan_theta_r, rain = 0.5, 1.0
X, Y = np.meshgrid(ds.x.values, ds.y.values)
rho = np.hypot(X - 0.5, Y - 0.5)
on = on_table.values
S_end, R_end = ds.S.isel(t=-1).values, ds.R.isel(t=-1).values
cone = tan_theta_r * (0.45 - rho)

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.2), layout="constrained")
line = np.linspace(0.0, 0.45, 50)
ax1.plot(rho[on], S_end[on], ".", ms=3, label=f"S, t = {float(ds.t[-1]):g}")
ax1.plot(line, tan_theta_r * (0.45 - line), "k-", lw=1, label="tan_theta_r (0.45 - rho)")
ax2.plot(rho[on], R_end[on], ".", ms=3, label=f"R, t = {float(ds.t[-1]):g}")
ax2.plot(line, rain * line / (2 * tan_theta_r), "k-", lw=1,
         label="f rho / (2 tan_theta_r)")
for ax, name in ((ax1, "S"), (ax2, "R")):
    ax.set_xlabel("rho, distance from the centre")
    ax.set_ylabel(name)
    ax.legend(fontsize="small")
error = np.abs(S_end - cone)[on]
print(f"|S - cone| over the table: mean {error.mean():.2e}, max {error.max():.2e}")

# %% [markdown]
# The static pile lies close to its cone: the example computes `|grad S|` with
# second-order ENO differences (`numerics.slope = "eno2"`); with the default first-order
# `upwind` differences the cone is slightly anisotropic on a Cartesian grid, and the
# rolling layer, which reads its curvature, shows a cross along the axes (`bcre-mol run
# round-table --set numerics.slope=upwind --plot upwind.png` draws it). The table's rim is where its expression puts it, not the
# staircase of the cells whose centres lie on the disc: the static phase is held at 0 at
# the rim's true crossing of the lines between cell centres (the dashed circle in the
# maps), so the descent lines stay radial up to the rim and the rolling layer follows its
# line out to the rim value `f 0.45 / (2 tan_theta_r) = 0.45`. The share of cells with `R`
# more than 0.05 off its line is 3 % on these `48 x 48` cells and 0.4 % on `96 x 96`.

# %% [markdown]
# ## The mass balance
#
# The run integrates the mass rained onto the table (`source`) and the mass that rolled
# over the rim (`outflow`) together with the fields, so that
# `mass_error = mass(t) - mass(0) - inflow + outflow - source` is the scheme's own
# balance. The mass on the table overshoots at `t ~ 1`, while the rolling layer on the
# still flat pile is thick, and settles at that of the cone and its rolling layer; from
# then on all the rain runs off: `outflow` grows as fast as `source`.

# %%
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3), layout="constrained")
for name in ("mass", "source", "outflow"):
    ds[name].plot(ax=ax1, label=name)
ax1.set_title("masses on and through the table")
ax1.legend(fontsize="small")
ds.mass_error.plot(ax=ax2, color="k")
ax2.set_title("mass_error");

# %%
worst = float(np.abs(ds.mass_error).max())
print(f"largest |mass_error|: {worst:.1e} (of a mass rained of {float(ds.source[-1]):.2f})")
