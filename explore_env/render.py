"""Pictures: env frames (numpy only, fast) and trajectory figures (matplotlib).

In:  the true map, the belief, the current graph, the trajectory (M, 2) in metres.
Out: ``draw_frame`` -> (H*scale, W*scale, 3) uint8 RGB image with row 0 at the top
     (the grid flipped back, as image files are); ``plot_trajectory`` draws a top-down map
     with the path coloured blue to red by time onto a matplotlib axis;
     ``save_gif`` writes frames as an animated GIF.
"""

from __future__ import annotations

import numpy as np

from .world.maps import FREE, OCCUPIED
from .world.specs import GRID

#: RGB per node type: frontier, border, skeleton, viewpoint, robot
NODE_COLOURS = np.array(
    [[230, 60, 60], [120, 120, 120], [40, 160, 70], [40, 90, 230], [250, 170, 0]], np.uint8
)


def _line(img: np.ndarray, r0, c0, r1, c1, colour) -> None:
    n = int(max(abs(r1 - r0), abs(c1 - c0))) + 1
    rr = np.clip(np.round(np.linspace(r0, r1, n)).astype(int), 0, img.shape[0] - 1)
    cc = np.clip(np.round(np.linspace(c0, c1, n)).astype(int), 0, img.shape[1] - 1)
    img[rr, cc] = colour


def draw_frame(truth, belief, graph=None, trajectory=None, res_m: float = GRID.res_m, scale: int = 1,
               show_edges: bool = True) -> np.ndarray:
    """Ground truth (faint), belief, graph nodes by type, edges (bridges along their
    polylines) and the path so far."""
    H, W = belief.shape
    img = np.full((H, W, 3), 205, np.uint8)  # unknown: light grey
    img[truth] = (150, 150, 160)  # unseen obstacles, faint
    img[belief == FREE] = (255, 255, 255)
    img[belief == OCCUPIED] = (20, 20, 20)
    if scale > 1:
        img = np.repeat(np.repeat(img, scale, 0), scale, 1)
    k = res_m / scale
    if graph is not None and show_edges and len(graph.edges):
        via = getattr(graph, "via", {})
        for i, j in graph.edges:
            legs = via.get((int(i), int(j)))
            if legs is None:  # a straight edge
                a, b = graph.pos[i] / k, graph.pos[j] / k
                _line(img, a[1], a[0], b[1], b[0], (190, 210, 235))
            else:  # a bridge: along its polyline, in a stronger blue
                for a, b in zip(legs[:-1] / k, legs[1:] / k):
                    _line(img, a[1], a[0], b[1], b[0], (120, 160, 230))
    if trajectory is not None and len(trajectory) > 1:
        tr = np.asarray(trajectory) / k
        for q in range(len(tr) - 1):
            f = q / max(1, len(tr) - 2)
            col = (int(255 * f), 40, int(255 * (1 - f)))
            _line(img, tr[q, 1], tr[q, 0], tr[q + 1, 1], tr[q + 1, 0], col)
    if graph is not None:
        rad = max(1, scale)
        for t in (1, 0, 2, 3, 4):
            pts = graph.pos[graph.node_type == t] / k
            for x, y in pts:
                r, c = int(y), int(x)
                img[max(0, r - rad): r + rad + 1, max(0, c - rad): c + rad + 1] = NODE_COLOURS[t]
    return np.ascontiguousarray(img[::-1])


def plot_trajectory(ax, truth, trajectory, res_m: float, title: str | None = None, belief=None):
    """Top-down map with the path coloured blue (start) to red (end) by time."""
    from matplotlib.collections import LineCollection

    H, W = truth.shape
    base = np.where(truth, 0.15, 1.0)
    if belief is not None:
        base = np.where((belief == 0) & ~truth, 0.8, base)
    ax.imshow(base, cmap="gray", vmin=0, vmax=1, origin="lower", extent=(0, W * res_m, 0, H * res_m))
    tr = np.asarray(trajectory, float)
    if len(tr) > 1:
        segs = np.stack([tr[:-1], tr[1:]], 1)
        lc = LineCollection(segs, cmap="coolwarm", linewidths=1.5)
        lc.set_array(np.linspace(0, 1, len(segs)))
        ax.add_collection(lc)
        ax.plot(*tr[0], "o", color="blue", ms=5)
        ax.plot(*tr[-1], "s", color="red", ms=5)
    ax.set_xlim(0, W * res_m)
    ax.set_ylim(0, H * res_m)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=9)
    return ax


def save_gif(frames, path, fps: int = 8) -> None:
    import imageio.v2 as imageio

    imageio.mimsave(path, list(frames), duration=1.0 / fps, loop=0)
