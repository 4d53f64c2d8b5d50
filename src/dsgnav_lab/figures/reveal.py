"""The accumulation figure (as the paper's Fig. 2): the observed DSG at a few steps."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dsg_node.dsg import SceneGraph
from dsg_node.free_space import EsdfFreeSpace
from dsg_node.observation import ObservationBuilder, ObservationConfig
from dsgnav.layers import OBJECTS, PLACES, ROOMS

LAYER_STYLE = {  # layer: (colour, marker size, label)
    PLACES: ("tab:blue", 6, "places"),
    OBJECTS: ("tab:orange", 14, "objects"),
    ROOMS: ("tab:green", 60, "rooms"),
}


def plot_reveal(
    graph: SceneGraph,
    free_space: EsdfFreeSpace,
    poses: np.ndarray,
    out: str | Path,
    steps: tuple[int, ...] = (1, 100, 400),
    seed: int = 0,
    config: ObservationConfig | None = None,
    title: str = "",
) -> Path:
    """Run the reveal along `poses` and draw the accumulated DSG after each of `steps`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    builder = ObservationBuilder(config or ObservationConfig())
    builder.reset(graph, free_space, seed=seed)
    snaps = {}
    for t, (x, y, yaw) in enumerate(poses[: max(steps)], start=1):
        builder.observe(x, y, yaw)
        if t in steps:
            snaps[t] = builder.source.observed.copy()
    res, (ox, oy) = free_space.resolution, free_space.origin
    h, w = free_space.esdf.shape
    extent = (ox, ox + w * res, oy, oy + h * res)
    fig, axes = plt.subplots(1, len(steps), figsize=(6 * len(steps), 6 * h / w + 1.2))
    for ax, t in zip(np.atleast_1d(axes), steps, strict=True):
        ax.imshow(free_space.esdf > 0, origin="lower", extent=extent, cmap="gray", vmin=-1, vmax=1)
        seen = snaps.get(t, np.zeros(graph.num_nodes, bool))
        e = graph.edges[seen[graph.edges[:, 0]] & seen[graph.edges[:, 1]]]
        p = graph.position
        segs = np.stack([p[e[:, 0], :2], p[e[:, 1], :2]], axis=1)
        inter = graph.layer[e[:, 0]] != graph.layer[e[:, 1]]
        ax.add_collection(LineCollection(segs[~inter], colors="0.2", linewidths=0.6, zorder=2))
        ax.add_collection(
            LineCollection(segs[inter], colors="tab:green", linewidths=0.4, alpha=0.35, zorder=2)
        )
        for layer, (colour, size, label) in LAYER_STYLE.items():
            m = seen & (graph.layer == layer)
            ax.scatter(p[m, 0], p[m, 1], s=size, c=colour, label=label, zorder=3)
        tr = poses[:t]
        ax.plot(tr[:, 0], tr[:, 1], color="tab:red", lw=1.2, zorder=4, label="trajectory")
        x, y, yaw = tr[-1]
        ax.arrow(x, y, np.cos(yaw), np.sin(yaw), width=0.15, color="tab:red", zorder=5)
        ax.set_title(f"t = {t}: {int((seen & (graph.layer != 5)).sum())} nodes")
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
    np.atleast_1d(axes)[0].legend(loc="upper left", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
