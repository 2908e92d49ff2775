"""CARMEN log files: read FLASER/ODOM lines (plain or gzipped), write them back.

Line formats (CARMEN 0.7, as in Radish's "corrected" logs)::

    ODOM x y theta tv rv accel timestamp host logger_timestamp
    FLASER num_readings r_1 ... r_n x y theta odom_x odom_y odom_theta timestamp host logger_timestamp

In a FLASER line, ``x y theta`` is the (corrected) robot pose at the scan and
``odom_*`` the odometry pose; the ranges are in metres, beams evenly over the front
field of view from right to left. Other messages (PARAM, NEFF, RLASER, ...) and
comments are skipped. A malformed FLASER or ODOM line (too few fields, fewer than 2
readings, a beam count other than the first scan's, a pose, odometry or timestamp that
is NaN or infinite) and a truncated or corrupt gzip stream are errors naming the file
and the line. Range readings are kept as logged: NaN, infinite or non-positive ones are
the filter's to treat (:func:`activeslam.slam.offline.run_carmen_log` reads them as
no-returns).
"""

from __future__ import annotations

import dataclasses
import gzip
import math
import zlib
from pathlib import Path
from typing import Iterable

import numpy as np

from activeslam.world.sensors import beam_angles as lidar_beam_angles


class CarmenError(ValueError):
    """A CARMEN log that cannot be read; the message names the file and line."""


@dataclasses.dataclass(frozen=True)
class CarmenLog:
    """The laser scans of a CARMEN log, in file order.

    Attributes:
      ranges: f32[T, n_beams] FLASER readings (m).
      poses: f64[T, 3] the logged (corrected) pose of each scan (x, y, theta).
      odometry: f64[T, 3] the odometry pose of each scan.
      timestamps: f64[T] each scan's own timestamp (s).
      odom_messages: f64[M, 4] the ODOM lines (x, y, theta, timestamp).
      params: the PARAM lines (name -> value string).
      source: the file it came from.
    """

    ranges: np.ndarray
    poses: np.ndarray
    odometry: np.ndarray
    timestamps: np.ndarray
    odom_messages: np.ndarray
    params: dict = dataclasses.field(default_factory=dict)
    source: str = "<memory>"

    @property
    def n_scans(self) -> int:
        return int(self.ranges.shape[0])

    @property
    def n_beams(self) -> int:
        return int(self.ranges.shape[1])

    def beam_angles(self, fov: float | None = None) -> np.ndarray:
        """f32[n_beams] beam angles (rad), right to left, centred ahead.

        The log's ``laser_front_laser_resolution`` PARAM (degrees between beams) fixes
        the spacing when present (and no ``fov`` is given); otherwise the spacing is
        ``fov / (n - 1)`` for an odd beam count (181, 361: both ends included) and
        ``fov / n`` for an even one (180, 360: 1 or 0.5 degree beams centred in the
        field of view), with ``fov`` from ``laser_front_laser_fov`` or 180 degrees.

        Raises:
          CarmenError: one of those PARAMs is not an angle in (0, 360] degrees.
        """
        if fov is None and "laser_front_laser_resolution" in self.params:
            step = self._param_radians("laser_front_laser_resolution")
            return ((np.arange(self.n_beams) - (self.n_beams - 1) / 2) * step).astype(np.float32)
        if fov is None:
            fov = self._param_radians("laser_front_laser_fov", "180")
        if self.n_beams % 2:  # both ends included: the simulated lidar's layout
            return lidar_beam_angles(self.n_beams, fov, xp=np).astype(np.float32)
        # CARMEN's even counts: n beams of fov / n each, centred in the field of view.
        step = fov / self.n_beams
        return ((np.arange(self.n_beams) - (self.n_beams - 1) / 2) * step).astype(np.float32)

    def _param_radians(self, name: str, default: str | None = None) -> float:
        """The PARAM ``name`` (degrees) in radians, refused unless in (0, 360]."""
        text = self.params.get(name, default)
        try:
            degrees = float(text)
        except (TypeError, ValueError):
            degrees = math.nan
        if not 0 < degrees <= 360:
            raise CarmenError(f"{self.source}: PARAM {name} {text}: not an angle in (0, 360] degrees")
        return math.radians(degrees)


def _open(path: Path):
    with open(path, "rb") as f:
        magic = f.read(2)
    if magic == b"\x1f\x8b":
        return gzip.open(path, "rt", encoding="ascii", errors="replace")
    return open(path, "rt", encoding="ascii", errors="replace")


MIN_BEAMS = 2
"""Fewest readings a FLASER line may have: the beam spacing needs two."""


def read_carmen(path: str | Path) -> CarmenLog:
    """Read the FLASER scans (and ODOM messages) of a CARMEN log, plain or gzipped.

    Raises:
      CarmenError: the file cannot be opened, or is a truncated or corrupt gzip stream; no
        FLASER line; a malformed FLASER or ODOM line (see the module docstring), its
        line number in the message.
    """
    path = Path(path)
    ranges, poses, odometry, stamps, odoms = [], [], [], [], []
    params = {}
    first_scan = None  # (beam count, line number) of the first FLASER line
    try:
        f = _open(path)
    except OSError as e:
        raise CarmenError(f"{path}: cannot be read ({e.strerror or e})") from None
    lineno = 0
    try:
        with f:
            for lineno, line in enumerate(f, 1):
                fields = line.split()
                if not fields:
                    continue
                kind = fields[0]
                try:
                    if kind == "FLASER":
                        if len(fields) < 2:
                            raise ValueError("no reading count")
                        n = int(fields[1])
                        if n < MIN_BEAMS:
                            raise ValueError(f"reading count {n}: at least {MIN_BEAMS} beams are needed")
                        if len(fields) < 2 + n + 7:
                            raise ValueError(f"expected {n} readings and 7 pose/time fields")
                        if first_scan is None:
                            first_scan = (n, lineno)
                        elif n != first_scan[0]:
                            raise ValueError(f"{n} readings where line {first_scan[1]} has {first_scan[0]}")
                        pose_time = fields[2 + n : 2 + n + 7]
                        values = np.asarray(pose_time, np.float64)
                        if not np.isfinite(values).all():
                            raise ValueError(f"pose, odometry or timestamp not finite: {' '.join(pose_time)}")
                        ranges.append(np.asarray(fields[2 : 2 + n], np.float64))
                        poses.append(values[0:3])
                        odometry.append(values[3:6])
                        stamps.append(values[6])
                    elif kind == "PARAM" and len(fields) >= 3:
                        params[fields[1]] = fields[2]
                    elif kind == "ODOM":
                        if len(fields) < 8:
                            raise ValueError("expected x y theta tv rv accel timestamp")
                        v = np.asarray(fields[1:8], np.float64)
                        if not np.isfinite(v[[0, 1, 2, 6]]).all():
                            raise ValueError(f"pose or timestamp not finite: {' '.join(fields[1:8])}")
                        odoms.append((v[0], v[1], v[2], v[6]))
                except ValueError as e:
                    raise CarmenError(f"{path}:{lineno}: malformed {kind} line ({e})") from None
    except (EOFError, OSError, zlib.error, UnicodeError) as e:
        # gzip raises these mid-iteration on a cut or damaged file (EOFError: cut short).
        raise CarmenError(f"{path}:{lineno + 1}: truncated or corrupt ({type(e).__name__}: {e})") from None
    if not ranges:
        raise CarmenError(f"{path}: no FLASER line")
    with np.errstate(over="ignore"):  # a reading beyond f32 reads inf: not a valid return either
        ranges = np.stack(ranges).astype(np.float32)
    return CarmenLog(
        ranges=ranges,
        poses=np.stack(poses),
        odometry=np.stack(odometry),
        timestamps=np.asarray(stamps, np.float64),
        odom_messages=np.asarray(odoms, np.float64).reshape(-1, 4),
        params=params,
        source=str(path),
    )


def write_carmen(
    path: str | Path,
    ranges: np.ndarray,
    poses: np.ndarray,
    odometry: np.ndarray,
    timestamps: np.ndarray,
    host: str = "activeslam",
    extra: Iterable[str] = (),
) -> Path:
    """Write scans as a CARMEN log (one ODOM and one FLASER line per scan).

    Args:
      path: output file; gzipped when it ends in ``.gz``.
      ranges: f[T, n] readings (m); poses, odometry: f[T, 3]; timestamps: f[T] (s).
      extra: lines written after the header (e.g. PARAM lines).
    """
    path = Path(path)
    ranges = np.asarray(ranges, np.float64)
    lines = ["# CARMEN log written by activeslam", "# message formats defined: PARAM ODOM FLASER", *extra]
    for r, p, o, t in zip(ranges, np.asarray(poses), np.asarray(odometry), np.asarray(timestamps)):
        lines.append(f"ODOM {o[0]:.6f} {o[1]:.6f} {o[2]:.6f} 0 0 0 {t:.6f} {host} {t:.6f}")
        readings = " ".join(f"{v:.3f}" for v in r)
        lines.append(
            f"FLASER {len(r)} {readings} {p[0]:.6f} {p[1]:.6f} {p[2]:.6f} {o[0]:.6f} {o[1]:.6f} {o[2]:.6f} "
            f"{t:.6f} {host} {t:.6f}"
        )
    text = "\n".join(lines) + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".gz":
        with gzip.open(path, "wt", encoding="ascii") as f:
            f.write(text)
    else:
        path.write_text(text, encoding="ascii")
    return path
