"""Figures of the adhesion physics: a wall with its dense S_A field, and S_A against uniform gap.

    python tools/plot_adhesion.py [--out runs/figures] [--family realistic] [--roughness C2] [--seed 5]

Writes adhesion_field.png (heights, S_A over the wall, drop-off cells) and
adhesion_gap_sweep.png (S_A, reservoir and chamber underpressure and leak
against a uniform outer-seal gap: the regulators hold until the pump saturates).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from travmap.adhesion.physics import evaluate, evaluate_uniform_gaps, prepare_wall  # noqa: E402
from travmap.config import AdhesionParams, RobotGeometry  # noqa: E402
from travmap.sim.surfaces import WallSpec, generate_wall  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--out", type=Path, default=Path("runs/figures"))
    parser.add_argument("--family", default="realistic", choices=["normed", "realistic"])
    parser.add_argument("--roughness", default="C2", choices=["C0", "C1", "C2", "C3"])
    parser.add_argument("--seed", type=int, default=5)
    parser.add_argument("--poses-per-side", type=int, default=60)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    geometry, params = RobotGeometry(), AdhesionParams()

    wall = generate_wall(
        WallSpec(args.family, args.roughness, args.seed, (2.0, 2.0), (-1.0, -1.0), 0.001)
    )
    prepared = prepare_wall(wall, params)
    side = np.linspace(-0.59, 0.59, args.poses_per_side)
    xx, yy = np.meshgrid(side, side)
    result = evaluate(
        prepared, np.column_stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)]), geometry, params
    )
    s_a = result.s_a.reshape(xx.shape)
    drop = result.drop_off.reshape(xx.shape)
    extent = (-1.0, 1.0, -1.0, 1.0)
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.6), constrained_layout=True)
    im = axes[0].imshow(wall.heights_m * 1e3, origin="lower", extent=extent, cmap="gray")
    fig.colorbar(im, ax=axes[0], label="height (mm), + toward the robot")
    axes[0].set_title(f"{args.family} wall, class {args.roughness}, seed {args.seed}")
    axes[1].imshow(wall.heights_m * 1e3, origin="lower", extent=extent, cmap="gray", alpha=0.5)
    step = side[1] - side[0]
    field_extent = (
        side[0] - step / 2,
        side[-1] + step / 2,
        side[0] - step / 2,
        side[-1] + step / 2,
    )
    im = axes[1].imshow(
        s_a, origin="lower", extent=field_extent, cmap="RdYlGn_r", vmin=0, vmax=1, alpha=0.8
    )
    fig.colorbar(im, ax=axes[1], label="S_A (robot centre at the cell, yaw 0)")
    if drop.any():
        axes[1].scatter(xx[drop], yy[drop], s=10, marker="x", color="black", label="drop-off")
        axes[1].legend(loc="upper right")
    axes[1].set_title("dense S_A from the seal/chamber/pump model")
    for ax in axes:
        ax.set_xlabel("x along the wall (m)")
        ax.set_ylabel("y up the wall (m)")
    fig.savefig(args.out / "adhesion_field.png", dpi=110)
    plt.close(fig)

    gaps = np.geomspace(10e-6, 3e-3, 60)
    sweep = evaluate_uniform_gaps(
        np.repeat(gaps[:, None], geometry.n_outer_chambers, axis=1), geometry, params
    )
    fig, ax = plt.subplots(figsize=(8, 5), constrained_layout=True)
    ax.semilogx(gaps * 1e6, sweep.s_a, "k-", lw=2, label="S_A")
    ax.axhline(params.score_safe_max, color="green", ls=":", label="safe / risky")
    ax.axhline(params.score_dropoff_above, color="red", ls=":", label="risky / drop-off")
    ax.set_xlabel("uniform outer-seal gap (um)")
    ax.set_ylabel("S_A")
    twin = ax.twinx()
    twin.semilogx(gaps * 1e6, sweep.u_reservoir / 1e3, "b--", label="reservoir u_r (kPa)")
    twin.semilogx(gaps * 1e6, sweep.u_chamber[:, 0] / 1e3, "c--", label="outer chamber u (kPa)")
    twin.semilogx(gaps * 1e6, sweep.total_leak * 1e3 / 10, "m-.", label="leak (10 L/s)")
    twin.set_ylabel("kPa  |  10 L/s")
    lines = ax.get_legend_handles_labels()
    more = twin.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], loc="upper left", fontsize=8)
    ax.set_title("The saturation knee: regulators hold u_set until the pump and valves run out")
    fig.savefig(args.out / "adhesion_gap_sweep.png", dpi=110)
    plt.close(fig)
    print(f"wrote {args.out / 'adhesion_field.png'} and {args.out / 'adhesion_gap_sweep.png'}")


if __name__ == "__main__":
    main()
