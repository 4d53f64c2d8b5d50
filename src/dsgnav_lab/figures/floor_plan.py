"""Top-down floor-plan figure of a scene, as the paper's environment figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dsgnav.labels import CLASS_IDS, ROOM_CLASSES, TARGET_ROOM_CLASSES
from sim_node.scene import Scene
from sim_node.semantics import CLASS_COLORS


def plot_scene(scene: Scene, out: str | Path, show_places: bool = True) -> Path:
    """Rooms coloured by type (target rooms hatched), walls, objects and the place graph."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h, w = scene.occupancy.shape
    fig_w = 14.0
    fig, ax = plt.subplots(figsize=(fig_w, fig_w * h / w * 0.8 + 1.2))
    draw_scene(ax, scene, show_places=show_places)
    ax.set_title(
        f"{scene.name}: {scene.floor_area_m2:.0f} m$^2$, {len(scene.rooms)} rooms, "
        f"{len(scene.objects)} objects, {len(scene.place_xy)} places"
    )
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out


def draw_scene(
    ax,
    scene: Scene,
    show_places: bool = True,
    legend: bool = True,
    room_labels: bool = True,
    room_colors: dict[bool, str] | None = None,
) -> None:
    """Draw the floor plan into a matplotlib axes (shared by the scene and trajectory
    figures): rooms by type, target rooms hatched, walls, objects, the place graph;
    `room_colors` (is target room -> colour) fills rooms by that instead, unhatched."""
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Patch, Rectangle

    h, w = scene.occupancy.shape
    res, (ox, oy) = scene.resolution, scene.origin
    extent = (ox, ox + w * res, oy, oy + h * res)
    for r in scene.rooms:
        col = CLASS_COLORS[r.label] / 255.0 if room_colors is None else room_colors[r.is_target]
        ax.add_patch(
            Rectangle(
                (r.x0, r.y0),
                r.x1 - r.x0,
                r.y1 - r.y0,
                facecolor=col,
                edgecolor="none",
                hatch="//" if r.is_target and room_colors is None else None,
                zorder=0,
            )
        )
    walls = (scene.blocks == 1).astype(float)
    ax.imshow(
        np.ma.masked_where(walls == 0, walls),
        origin="lower",
        extent=extent,
        cmap="gray_r",
        vmin=0,
        vmax=1,
        interpolation="nearest",
        zorder=1,
    )
    for o in scene.objects:
        col = CLASS_COLORS[o.label] / 255.0
        ax.add_patch(
            Rectangle(
                o.box_min[:2],
                o.box_max[0] - o.box_min[0],
                o.box_max[1] - o.box_min[1],
                facecolor=col,
                edgecolor="k",
                linewidth=0.3,
                zorder=2,
            )
        )
    if show_places and len(scene.place_xy):
        segs = scene.place_xy[scene.place_edges]
        ax.add_collection(
            LineCollection(segs, colors=(0.1, 0.3, 0.7, 0.35), linewidths=0.5, zorder=3)
        )
        ax.scatter(scene.place_xy[:, 0], scene.place_xy[:, 1], s=2.5, c="#1f3f9f", zorder=4)
    for r in scene.rooms if room_labels else ():
        if r.kind != "hallway":
            ax.text(
                *r.centroid,
                r.kind.replace("_room", "").replace("_", " "),
                fontsize=5,
                ha="center",
                va="center",
                zorder=5,
                color="#333333",
            )
    handles = [
        Patch(
            facecolor=CLASS_COLORS[CLASS_IDS[k]] / 255.0,
            hatch="//" if k in TARGET_ROOM_CLASSES else None,
            label=k.replace("_", " ") + (" (target)" if k in TARGET_ROOM_CLASSES else ""),
        )
        for k in ROOM_CLASSES
    ]
    if legend:
        ax.legend(
            handles=handles,
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            fontsize=8,
            frameon=False,
            title="rooms (places: blue dots, edges: lines)",
            title_fontsize=8,
        )
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
