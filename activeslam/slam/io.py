"""Writing what the filter produced: TUM trajectories, ROS maps, a figure.

* TUM trajectory format (Sturm et al. 2012): one line per pose,
  ``timestamp tx ty tz qx qy qz qw``, planar poses with ``tz = 0`` and the yaw as a
  quaternion about z.
* ROS map_server map: ``map.pgm`` (8-bit P5, top row = the map's top; 0 occupied, 254
  free, 205 unknown: ``map_saver``'s trinary values) and ``map.yaml``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from activeslam.slam.grid import occupied_cells

PGM_OCCUPIED, PGM_FREE, PGM_UNKNOWN = 0, 254, 205


def write_tum(path: str | Path, timestamps: np.ndarray, poses: np.ndarray) -> Path:
    """Write planar poses f[T, 3] with timestamps f[T] (s) as a TUM trajectory file."""
    path = Path(path)
    poses = np.asarray(poses, np.float64)
    timestamps = np.asarray(timestamps, np.float64)
    if poses.ndim != 2 or poses.shape[1] != 3 or len(timestamps) != len(poses):
        raise ValueError(f"need poses [T, 3] and timestamps [T], got {poses.shape} and {timestamps.shape}")
    half = 0.5 * poses[:, 2]
    lines = ["# timestamp tx ty tz qx qy qz qw"]
    for t, (x, y, _), qz, qw in zip(timestamps, poses, np.sin(half), np.cos(half)):
        lines.append(f"{t:.6f} {x:.6f} {y:.6f} 0.000000 0.000000 0.000000 {qz:.9f} {qw:.9f}")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="ascii")
    return path


def read_tum(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(timestamps f64[T], poses f64[T, 3]) of a planar TUM trajectory file."""
    rows = [line.split() for line in Path(path).read_text().splitlines() if line.strip() and not line.startswith("#")]
    a = np.asarray(rows, np.float64)
    yaw = 2.0 * np.arctan2(a[:, 6], a[:, 7])
    return a[:, 0], np.stack([a[:, 1], a[:, 2], (yaw + np.pi) % (2 * np.pi) - np.pi], -1)


def map_image(counts: np.ndarray, occ_threshold: float = 0.1) -> np.ndarray:
    """uint8[H, W] trinary map_server image of one grid (row 0 = the map's top)."""
    counts = np.asarray(counts)
    occ = np.asarray(occupied_cells(counts, occ_threshold))
    seen = counts[..., 1] > 0
    img = np.where(occ, PGM_OCCUPIED, np.where(seen, PGM_FREE, PGM_UNKNOWN)).astype(np.uint8)
    return np.ascontiguousarray(np.flipud(img))


def save_slam_map(yaml_path: str | Path, counts: np.ndarray, origin, resolution: float, occ_threshold: float = 0.1) -> Path:
    """Write one particle's grid f32[H, W, 4] as ``<stem>.pgm`` + YAML (ROS map_server)."""
    path = Path(yaml_path)
    pgm = path.with_suffix(".pgm")
    img = map_image(counts, occ_threshold)
    h, w = img.shape
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(pgm, "wb") as f:
        f.write(b"P5\n%d %d\n255\n" % (w, h))
        f.write(img.tobytes())
    doc = {
        "image": pgm.name,
        "mode": "trinary",
        "resolution": float(resolution),
        "origin": [float(origin[0]), float(origin[1]), 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    path.write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None), encoding="utf-8")
    return path


def plot_map_and_trajectory(
    png_path: str | Path,
    counts: np.ndarray,
    origin,
    resolution: float,
    estimate: np.ndarray,
    reference: np.ndarray | None = None,
    dead_reckoning: np.ndarray | None = None,
    resampled: np.ndarray | None = None,
    title: str = "",
    occ_threshold: float = 0.1,
) -> Path:
    """A PNG of the map with the estimated (and reference / dead-reckoned) trajectory.

    Resampling steps are marked with stars (the loop closures of the paper's Fig. 7).
    Trajectories are f[T, 3]; ``reference`` is drawn after aligning it to the estimate.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from activeslam.slam.metrics import align_se2, apply_se2

    img = map_image(counts, occ_threshold)
    h, w = img.shape
    extent = (origin[0], origin[0] + w * resolution, origin[1], origin[1] + h * resolution)
    fig, ax = plt.subplots(figsize=(8, 8 * h / max(w, 1) + 0.5))
    ax.imshow(img, cmap="gray", vmin=0, vmax=255, extent=extent, interpolation="nearest")
    est = np.asarray(estimate)
    if reference is not None:
        phi, t = align_se2(np.asarray(reference), est)
        ref = apply_se2(phi, t, np.asarray(reference))
        ax.plot(ref[:, 0], ref[:, 1], "-", color="tab:green", lw=1.0, label="logged (aligned)")
    if dead_reckoning is not None:
        dr = np.asarray(dead_reckoning)
        ax.plot(dr[:, 0], dr[:, 1], "-", color="tab:orange", lw=0.8, alpha=0.7, label="dead reckoning", scalex=False, scaley=False)
    ax.plot(est[:, 0], est[:, 1], "-", color="tab:blue", lw=1.0, label="filter mean")
    ax.plot(est[0, 0], est[0, 1], "o", color="tab:blue", ms=6)
    if resampled is not None and np.any(resampled):
        r = np.asarray(resampled, bool)
        ax.plot(est[r, 0], est[r, 1], "*", color="tab:red", ms=6, label="resampling")
    # Frame the walls and the trajectory, not the empty margin of the grid.
    occ = np.flipud(img == PGM_OCCUPIED)
    ii, jj = np.nonzero(occ)
    xs = np.concatenate([origin[0] + (jj + 0.5) * resolution, est[:, 0]])
    ys = np.concatenate([origin[1] + (ii + 0.5) * resolution, est[:, 1]])
    pad = 20 * resolution
    ax.set_xlim(xs.min() - pad, xs.max() + pad)
    ax.set_ylim(ys.min() - pad, ys.max() + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="best", fontsize=8)
    if title:
        ax.set_title(title)
    path = Path(png_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path
