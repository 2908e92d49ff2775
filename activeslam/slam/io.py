"""Writing what the filter produced: TUM trajectories and ROS maps (the figure is
:func:`activeslam.viz.maps.plot_map_and_trajectory`'s).

* TUM trajectory format (Sturm et al. 2012): one line per pose,
  ``timestamp tx ty tz qx qy qz qw``, planar poses with ``tz = 0`` and the yaw as a
  quaternion about z.
* ROS map_server map: ``map.pgm`` (8-bit P5, top row = the map's top; 0 occupied, 254
  free, 205 unknown: ``map_saver``'s trinary values) and ``map.yaml``, written by the world's
  one map_server writer (:func:`activeslam.world.io.write_ros_map`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from activeslam.slam.grid import occupied_cells
from activeslam.world.io import ros_image, write_ros_map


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


def slam_map_image(counts: np.ndarray, occ_threshold: float = 0.1) -> np.ndarray:
    """uint8[H, W] trinary map_server image of one particle's grid f32[H, W, 4] (row 0 = the
    map's top): occupied where ``hits > occ_threshold * visits``, unknown where never visited."""
    counts = np.asarray(counts)
    return ros_image(np.asarray(occupied_cells(counts, occ_threshold)), counts[..., 1] > 0)


def save_slam_map(yaml_path: str | Path, counts: np.ndarray, origin, resolution: float, occ_threshold: float = 0.1) -> Path:
    """Write one particle's grid f32[H, W, 4] as ``<stem>.pgm`` + YAML (ROS map_server)."""
    return write_ros_map(yaml_path, slam_map_image(counts, occ_threshold), origin, resolution)
