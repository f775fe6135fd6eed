"""A session's figures (PNG): the elevation map with its sigma, the predicted S_A by class, the
mission (route planned and driven, detours, advisories, drop-offs over the class map) and the
tracked adhesion over time. Maps are drawn in the map frame M (x right, y up the wall, m)."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from travmap.adhesion.score import AdhesionClass
from travmap.io.files import atomic_write_bytes

ADVISORY_COLOURS = {
    "slow_down": "gold",
    "stop": "red",
    "evade": "magenta",
    "look": "cyan",
    "retreat": "darkorange",
}
CLASS_COLOURS = {  # unknown stays white (transparent)
    AdhesionClass.SAFE: "#3a9d48",
    AdhesionClass.RISKY: "#f0a030",
    AdhesionClass.DROP_OFF: "#c0282d",
}


def write_figures(session, grid, out_dir: Path) -> list[Path]:
    """elevation.png, s_a_map.png, mission.png and timeline.png of a session; their paths."""
    import matplotlib

    matplotlib.use("Agg")
    return [
        _save(_elevation_figure(session), out_dir / "elevation.png"),
        _save(_s_a_figure(session, grid), out_dir / "s_a_map.png"),
        _save(_mission_figure(session, grid), out_dir / "mission.png"),
        _save(_timeline_figure(session), out_dir / "timeline.png"),
    ]


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def _extent(m) -> list[float]:
    return [m.origin_m[0], m.origin_m[0] + m.size_m[0], m.origin_m[1], m.origin_m[1] + m.size_m[1]]


def _driven(session) -> np.ndarray:
    """The estimated positions (K, 2) of the robot at its adhesion measurements (m, M)."""
    timeline = session.record.timeline
    return np.array([[e["x_m"], e["y_m"]] for e in timeline if e["x_m"] is not None]).reshape(-1, 2)


def _elevation_figure(session):
    import matplotlib.pyplot as plt

    m = session.mapper.map
    elevation, _ = m.overview("elevation")
    variance, _ = m.overview("variance")
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(9, 6), sharey=True)
    im = ax.imshow(elevation * 1e3, origin="lower", extent=_extent(m), cmap="viridis")
    fig.colorbar(im, ax=ax, label="elevation (mm)")
    ax.set_title("elevation (map frame)")
    sigma = np.sqrt(np.where(np.isfinite(variance), variance, np.nan)) * 1e3
    im = bx.imshow(sigma, origin="lower", extent=_extent(m), cmap="magma")
    fig.colorbar(im, ax=bx, label="sigma (mm)")
    bx.set_title("its standard deviation")
    for a in (ax, bx):
        a.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    fig.tight_layout()
    return fig


def _class_image(ax, session, grid):
    """The grid's classes (safe / risky at S_A 0.25), drawn drop-off wherever a known cell is
    not traversable (classed drop-off, or P(drop-off) above the grid's p_dropoff_max), unknown
    white; returns the legend handles."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    cls = grid.layers["cls"].astype(float)
    cls[grid.layers["known"] & ~grid.traversable] = AdhesionClass.DROP_OFF
    cls[cls == AdhesionClass.UNKNOWN] = np.nan
    order = [AdhesionClass.SAFE, AdhesionClass.RISKY, AdhesionClass.DROP_OFF]
    cmap = ListedColormap([CLASS_COLOURS[c] for c in order])
    ax.imshow(cls, origin="lower", extent=_extent(session.mapper.map), cmap=cmap,
              vmin=min(order) - 0.5, vmax=max(order) + 0.5, interpolation="nearest")  # fmt: skip
    a = session.config.adhesion
    by_score = (
        f"S_A > {a.score_dropoff_above:g} or "
        if math.isfinite(session.dropoff_above)
        else "gravity holds: no S_A alone; "
    )
    names = {
        AdhesionClass.SAFE: f"safe (S_A <= {a.score_safe_max:g})",
        AdhesionClass.RISKY: "risky",
        AdhesionClass.DROP_OFF: f"drop-off ({by_score}P > {grid.p_dropoff_max:g})",
    }
    return [Patch(color=CLASS_COLOURS[c], label=names[c]) for c in order]


def _s_a_figure(session, grid):
    """S_A in steps of 0.05 (m), greens where safe, oranges where risky, red above the drop-off
    threshold, so the class bounds read at a glance and the value inside a class too."""
    import matplotlib.pyplot as plt
    from matplotlib import colormaps
    from matplotlib.colors import BoundaryNorm, ListedColormap

    a = session.config.adhesion
    safe = np.arange(0.0, a.score_safe_max + 1e-9, 0.05)
    risky = np.arange(safe[-1], a.score_dropoff_above, 0.05)[1:]
    bounds = np.concatenate([safe, risky, [a.score_dropoff_above, 1.0]])
    colours = [
        colormaps["Greens_r"](0.2 + 0.5 * i / max(len(safe) - 2, 1)) for i in range(len(safe) - 1)
    ]
    colours += [
        colormaps["YlOrBr"](0.25 + 0.6 * i / max(len(risky), 1)) for i in range(len(risky) + 1)
    ]
    colours += [CLASS_COLOURS[AdhesionClass.DROP_OFF]]
    fig, ax = plt.subplots(figsize=(5.5, 6))
    im = ax.imshow(grid.layers["s_a"], origin="lower", extent=_extent(session.mapper.map),
                   cmap=ListedColormap(colours), norm=BoundaryNorm(bounds, len(colours)),
                   interpolation="nearest")  # fmt: skip
    fig.colorbar(
        im,
        ax=ax,
        ticks=[0.0, a.score_safe_max, 0.5, a.score_dropoff_above],
        label=f"predicted S_A: safe <= {a.score_safe_max:g} < risky <= "
        f"{a.score_dropoff_above:g} < drop-off (white: unknown)",
    )
    ax.set_title("predicted S_A, the latest per cell over the session")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return fig


def _mission_figure(session, grid):
    """The route planned (dashed) and driven (with its detours), where each advisory fired, the
    drop-off cells of the final grid and any drop-off, over the class map."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    fig, ax = plt.subplots(figsize=(6, 7))
    handles = _class_image(ax, session, grid)
    ax.plot(session.path[:, 0], session.path[:, 1], "k--", lw=1)
    handles.append(Line2D([], [], color="k", ls="--", label="planned route"))
    if len(session.route) != len(session.path) or not np.allclose(session.route, session.path):
        ax.plot(session.route[:, 0], session.route[:, 1], ":", color="purple", lw=1.2)
        handles.append(Line2D([], [], color="purple", ls=":", label="route with detours"))
    xy = _driven(session)
    if len(xy):
        ax.plot(xy[:, 0], xy[:, 1], "b-", lw=1.5)
        handles.append(Line2D([], [], color="b", label="driven (estimated)"))
    for kind, colour in ADVISORY_COLOURS.items():
        at = [(e["x_m"], e["y_m"]) for e in session.record.advisories if e["kind"] == kind]
        if at:
            ax.plot(*np.array(at).T, "o", mfc=colour, mec="k", ms=6)
            handles.append(Line2D([], [], marker="o", ls="", mfc=colour, mec="k",
                                  label=f"{kind.replace('_', ' ')} ({len(at)})"))  # fmt: skip
    advice = session.advice
    for place, radius in zip(advice.felt_hazards, advice.felt_radii_m, strict=True):
        ax.add_patch(plt.Circle(tuple(place), radius, fill=False, ec="darkorange", lw=1.5))
    if advice.felt_hazards:
        handles.append(Line2D([], [], marker="o", ls="", mfc="none", mec="darkorange", ms=10,
                              label="felt hazard (retreat)"))  # fmt: skip
    for d in session.record.drop_offs:
        ax.plot(*d.get("pose", [np.nan, np.nan])[:2], "r*", ms=16, mec="k")
    if session.record.drop_offs:
        handles.append(
            Line2D([], [], marker="*", ls="", color="r", mec="k", ms=12, label="drop-off")
        )
    ax.legend(handles=handles, fontsize=7, loc="upper right", framealpha=0.85)
    ax.set_title("mission: route, advisories, drop-offs over the predicted classes")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return fig


def _timeline_figure(session):
    import matplotlib.pyplot as plt

    timeline, advisories = session.record.timeline, session.record.advisories
    fig, ax = plt.subplots(figsize=(8, 3.4))
    t = np.array([e["time_s"] for e in timeline])

    def column(key):
        return np.array([np.nan if e[key] is None else e[key] for e in timeline], float)

    if len(t):
        ax.plot(t, column("measured_s_a"), ".", ms=1.5, color="0.6", label="measured S_A")
        ax.plot(t, column("s_a"), "-", color="tab:blue", lw=1.2, label="tracked S_A")
        ax.plot(t, column("predicted_s_a"), "-", color="tab:orange", lw=1, label="map prediction")
        if any(e["true_s_a"] is not None for e in timeline):
            ax.plot(t, column("true_s_a"), "-", color="k", lw=0.6, alpha=0.6, label="true S_A")
    a = session.config.adhesion
    for level, name in ((a.score_safe_max, "safe"), (a.score_dropoff_above, "drop-off")):
        ax.axhline(level, color="0.3", lw=0.7, ls=":")
        ax.text(t[0] if len(t) else 0.0, level, f" {name} {level:g}", fontsize=6, va="bottom")
    for i, adv in enumerate(advisories):
        if adv["kind"] == "none":
            continue
        end = advisories[i + 1]["time_s"] if i + 1 < len(advisories) else (
            t[-1] if len(t) else adv["time_s"])  # fmt: skip
        ax.axvspan(adv["time_s"], end, color=ADVISORY_COLOURS.get(adv["kind"], "grey"),
                   alpha=0.2, lw=0)  # fmt: skip
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("S_A")
    ax.set_title("tracked adhesion (bands: slow-down yellow, stop red, evade magenta, look cyan)")
    ax.legend(fontsize=7, loc="upper left")
    felt = [e for e in timeline if e.get("sq_sub_median_m") is not None]
    if felt:  # the latent the seal has felt, on its own axis (um, log scale)
        right = ax.twinx()
        tf = np.array([e["time_s"] for e in felt])
        band = np.array([[e["sq_sub_lo_m"], e["sq_sub_hi_m"]] for e in felt]) * 1e6
        right.fill_between(tf, band[:, 0], band[:, 1], color="tab:green", alpha=0.15, lw=0)
        right.plot(tf, [e["sq_sub_median_m"] * 1e6 for e in felt], color="tab:green", lw=1,
                   label="latent Sq_sub felt (95 %)")  # fmt: skip
        right.set_yscale("log")
        right.set_ylabel("Sq_sub (um)", color="tab:green")
        right.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return fig
