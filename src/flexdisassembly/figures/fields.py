"""The paper's Figures 1 and 4: force and reward over the plane through G and ``p``.

Both are computed by the same physics and reward functions the environments use,
evaluated on a grid (numpy batch).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flexdisassembly.figures.style import save_figure, setup_matplotlib
from flexdisassembly.physics.force import force_state, preferred_direction
from flexdisassembly.rewards import RewardSpec
from flexdisassembly.task import TaskConfig


def plane_grid(radius: float, phi_deg: float, n: int = 241):
    """Grid over the horizontal plane through G: coordinates along and across ``p``."""
    s = np.linspace(-radius, radius, n)
    along, across = np.meshgrid(s, s)
    phi = np.radians(phi_deg)
    p = preferred_direction(np.array(phi))
    q = np.array([-np.sin(phi), np.cos(phi), 0.0])
    e = along[..., None] * p + across[..., None] * q
    return along, across, e, np.broadcast_to(p, e.shape)


def field_values(k: float, phi_deg: float, config: TaskConfig, spec: RewardSpec | None = None, n: int = 241):
    """Force (N) and normalised reward on the plane grid, masked outside the workspace."""
    spec = spec or config.reward_spec()
    along, across, e, p = plane_grid(config.workspace_radius, phi_deg, n)
    state = force_state(e, p, k, config.constraint_force)
    reward = spec(state.distance, state.total, spec.coefficients(np.asarray(k)))
    outside = state.distance > config.workspace_radius
    return along, across, np.ma.masked_where(outside, state.total), np.ma.masked_where(outside, reward)


def plot_fields(out_dir: str | Path, k: float = 200.0, phi_deg: float = 0.0, config: TaskConfig | None = None) -> list[Path]:
    """Write ``force_field.png`` (Fig. 4) and ``reward_field.png`` (Fig. 1); return paths."""
    plt = setup_matplotlib()
    cfg = config or TaskConfig()
    out_dir = Path(out_dir)
    along, across, force, reward = field_values(k, phi_deg, cfg)
    paths = []

    fig, ax = plt.subplots(figsize=(5.6, 4.6))
    im = ax.pcolormesh(along, across, force, cmap="coolwarm", shading="auto")
    cs = ax.contour(along, across, force, levels=10, colors="k", linewidths=0.4)
    ax.clabel(cs, fontsize=6, fmt="%.0f N")
    fig.colorbar(im, ax=ax, label=r"sensed force $F_{ee}$ (N)")
    _decorate_plane(ax, cfg)
    ax.set_title(f"Force distribution, k = {k:g} N/m")
    paths.append(save_figure(fig, out_dir / "force_field.png"))

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.4))
    im = ax1.pcolormesh(along, across, reward, cmap="viridis", vmin=-1, vmax=1, shading="auto")
    fig.colorbar(im, ax=ax1, label=r"normalised reward $R_{norm}$")
    _decorate_plane(ax1, cfg)
    ax1.set_title(f"Adaptive reward, k = {k:g} N/m")
    d = np.linspace(0.0, cfg.workspace_radius, 400)
    spec = cfg.reward_spec()
    ks = (10.0, 50.0, 200.0, 700.0, 1000.0)
    curves = np.array([spec(d, kk * d, spec.coefficients(np.asarray(kk))) for kk in ks])
    if np.allclose(curves, curves[0], atol=1e-9):  # one line, not five colours for one curve
        ax2.plot(d, curves[0], lw=1.8, color="tab:green",
                 label=f"adaptive reward, k = {ks[0]:g} to {ks[-1]:g} N/m (all {len(ks)} identical)")
    else:
        for kk, r in zip(ks, curves):
            ax2.plot(d, r, label=f"adaptive reward, k = {kk:g} N/m", lw=1.6)
    fixed = RewardSpec(mode="fixed", r_min=spec.r_min, k_ref=cfg.k_ref, extraction_distance=cfg.extraction_distance)
    for kk, ls in ((10.0, ":"), (200.0, "--")):
        r = fixed(d, kk * d, fixed.coefficients(np.asarray(kk)))
        ax2.plot(d, r, ls=ls, color="0.3", label=f"fixed reward, k = {kk:g} N/m")
    ax2.axvline(cfg.extraction_distance, color="k", lw=0.8, ls="-.")
    ax2.text(cfg.extraction_distance, 0.0, r" $d_s$ = 1/3 m", va="bottom")
    ax2.set_xlabel("distance along the preferred direction d (m)")
    ax2.set_ylabel(r"normalised reward $R_{norm}$")
    ax2.set_ylim(-1.05, 1.05)
    ax2.set_title("Reward along p")
    ax2.legend(fontsize=7, loc="lower left", bbox_to_anchor=(0.21, 0.08), frameon=True, framealpha=1.0,
               facecolor="white", edgecolor="0.8")  # between the curves, over the d_s line
    paths.append(save_figure(fig, out_dir / "reward_field.png"))
    return paths


def _decorate_plane(ax, cfg: TaskConfig) -> None:
    ax.set_aspect("equal")
    ax.set_xlabel("position along p (m)")
    ax.set_ylabel("position across p (m)")
    ax.annotate("", xy=(cfg.extraction_distance, 0), xytext=(0, 0), arrowprops=dict(arrowstyle="->", color="k"))
    ax.plot([0], [0], "ko", ms=4)
    ax.text(0.01, 0.02, "G", fontsize=9)
    ax.add_patch(_circle(cfg.extraction_distance))


def _circle(radius: float):
    from matplotlib.patches import Circle

    return Circle((0, 0), radius, fill=False, ls=":", lw=0.8, color="k")
