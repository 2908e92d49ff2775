"""Map readers and writers: ROS map_server maps, plain images, JSON wall lists.

Every reader returns a :class:`GridMap` whose start pose has been checked
(:meth:`GridMap.validate_start`: inside the map, in free space, at least 0.2 m from a wall)
and raises a single :class:`MapError` whose message names the file and the problem for
any bad input: a missing or unreadable file, a corrupt image, a YAML or JSON document of
the wrong shape or with missing keys (they are named), bad values, a map without free
space, a bad start pose, an unknown suffix.

Formats:

* **ROS map_server** (:func:`load_ros_map`, :func:`save_ros_map`): a YAML file with
  ``image`` (relative to the YAML file, or absolute), ``resolution`` (m/pixel), ``origin``
  ``[x, y, yaw]`` (the lower-left pixel's corner; a nonzero yaw is refused), ``negate``,
  ``occupied_thresh``, ``free_thresh`` (all required, as in ROS 1 map_server) and an
  optional ``mode`` (``trinary`` default, ``scale``, ``raw``), plus an 8-bit PGM/PNG.
  A pixel of value ``v`` has occupancy probability ``p = (255 - v) / 255`` (``v / 255``
  when negated); it is occupied if ``p > occupied_thresh``, free if ``p < free_thresh`` and
  unknown otherwise (in ``raw`` mode ``p = v / 100`` and values above 100 are unknown).
  **Unknown cells are treated as occupied**: the robot must not drive into space nobody
  mapped, and coverage counts only known free space. Colour images are averaged over
  their colour channels; an alpha channel is ignored. An optional ``start_pose`` key
  ``[x, y, theta]`` is an activeslam extension (map_server ignores unknown keys);
  :func:`save_ros_map` writes it so that a saved map keeps its start.
* **Plain image** (:func:`load_image_map`): dark pixels are occupied (darkness
  ``1 - v / 255 > threshold``), with the resolution and origin given by the caller.
* **JSON walls** (:func:`load_json_walls`, :func:`save_json_walls`): either a list of
  primitives or ``{"walls": [...], "start_pose": [x, y, theta], "resolution": r,
  "margin": m}``. A primitive is ``{"type": "box", "x0", "y0", "x1", "y1", "thickness"}``
  (``"T"`` is accepted for the thickness, default 0.15 m; ``"segment"`` is a synonym of
  ``"box"``) or ``{"type": "cylinder", "cx", "cy", "r"}``; other keys (``name``, ...) are
  ignored. Rasterised by :func:`activeslam.world.geometry.rasterize`.

Image rows are flipped on the way in and out: an image's row 0 is its top, a GridMap's
row 0 is its bottom. Files without a start pose of their own start at (0, 0, 0).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import yaml
from PIL import Image

from activeslam.world.builtin import BUILTIN_NAMES, builtin_map
from activeslam.world.geometry import DEFAULT_WALL_THICKNESS, ROBOT_CLEARANCE, Box, Cylinder, WallSet, rasterize
from activeslam.world.maps import GridMap, MapError

ROS_REQUIRED_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")
ROS_MODES = ("trinary", "scale", "raw")
# What save_ros_map writes: 0 (black) = occupied, 254 = free, with map_server's usual thresholds.
PGM_OCCUPIED, PGM_FREE, PGM_UNKNOWN = 0, 254, 205  # map_server's trinary grey levels
_SAVE_OCCUPIED_THRESH, _SAVE_FREE_THRESH = 0.65, 0.196
DEFAULT_RESOLUTION = 0.05  # metres per cell
DEFAULT_MARGIN = 0.5  # metres of free space around a JSON world's walls
_JSON_TOP_KEYS = ("walls", "start_pose", "resolution", "margin", "name", "description")

PathLike = str | os.PathLike


# ----------------------------------------------------------------------------- helpers


def _read_text(path: Path) -> str:
    src = str(path)
    if not path.exists():
        raise MapError(src, "file not found")
    if path.is_dir():
        raise MapError(src, "is a directory, not a map file")
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise MapError(src, "is not a UTF-8 text file") from None
    except OSError as e:
        raise MapError(src, f"cannot be read ({e.strerror or e})") from None


def _number(value: Any, what: str, src: str) -> float:
    """A finite float from a YAML/JSON scalar; bools and strings are refused."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
        raise MapError(src, f"{what} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise MapError(src, f"{what} must be finite, got {value!r}")
    return v


def _positive(value: Any, what: str, src: str) -> float:
    v = _number(value, what, src)
    if v <= 0:
        raise MapError(src, f"{what} must be > 0, got {value!r}")
    return v


def _unit_interval(value: Any, what: str, src: str) -> float:
    v = _number(value, what, src)
    if not 0.0 <= v <= 1.0:
        raise MapError(src, f"{what} must lie in [0, 1], got {value!r}")
    return v


def _pose(value: Any, what: str, src: str) -> tuple[float, float, float]:
    """(x, y, theta) from a sequence of 2 or 3 numbers (theta defaults to 0)."""
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)) or len(value) not in (2, 3):
        raise MapError(src, f"{what} must be [x, y] or [x, y, theta], got {value!r}")
    vals = [_number(v, what, src) for v in value]
    return (vals[0], vals[1], vals[2] if len(vals) == 3 else 0.0)


def _read_gray(path: Path, named_by: str | None = None) -> np.ndarray:
    """f64[H, W] grey levels in [0, 255] of an 8-bit image, image row 0 at the top.

    Colour is averaged over the colour channels (as map_server does), alpha is dropped.
    """
    src = str(path)
    where = f" (the image named by {named_by})" if named_by else ""
    if not path.exists():
        raise MapError(src, f"image file not found{where}")
    if path.is_dir():
        raise MapError(src, f"is a directory, not an image{where}")
    try:
        with Image.open(path) as im:
            im.load()  # decode now, so that a truncated file fails here
            if im.mode in ("I", "I;16", "I;16B", "I;16L", "I;16N", "F"):
                raise MapError(src, f"{im.mode} images (16/32-bit) are not supported{where}; save it as 8-bit grey")
            if im.mode in ("P", "PA"):
                im = im.convert("RGBA")  # a palette may carry transparency
            elif im.mode == "1":
                im = im.convert("L")
            elif im.mode not in ("L", "LA", "RGB", "RGBA"):
                im = im.convert("RGB")
            arr = np.asarray(im)
    except MapError:
        raise
    except (OSError, ValueError, SyntaxError, EOFError, Image.DecompressionBombError) as e:
        raise MapError(src, f"cannot read the image{where}: {e}") from None
    arr = arr.astype(np.float64)
    if arr.ndim == 3:
        n_colour = 1 if arr.shape[2] <= 2 else 3  # L(A) or RGB(A)
        arr = arr[..., :n_colour].mean(axis=2)
    if arr.ndim != 2 or arr.size == 0:
        raise MapError(src, f"image has an unusable shape {arr.shape}{where}")
    return arr


def _finish(grid: GridMap) -> GridMap:
    grid.validate_start(ROBOT_CLEARANCE)
    return grid


# ----------------------------------------------------------------------------- ROS maps


def load_ros_map(yaml_path: PathLike, start_pose: Sequence[float] | None = None) -> GridMap:
    """Read a ROS map_server map (YAML + PGM/PNG) into a GridMap.

    Args:
      yaml_path: the map's YAML file; its ``image`` is resolved relative to it.
      start_pose: (x, y, theta); defaults to the YAML's ``start_pose`` extension key if
        present, else (0, 0, 0).
    Returns:
      GridMap with ``occupancy: bool[H, W]`` (row 0 = the image's bottom row, unknown
      pixels occupied), the YAML's resolution and origin, ``name`` the file stem.
    Raises:
      MapError naming the file and the problem.
    """
    path = Path(yaml_path)
    src = str(path)
    text = _read_text(path)
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise MapError(src, f"is not valid YAML ({' '.join(str(e).split())[:300]})") from None
    if not isinstance(doc, dict):
        raise MapError(
            src, f"a ROS map YAML must be a mapping with keys {', '.join(ROS_REQUIRED_KEYS)}; got {type(doc).__name__}"
        )
    missing = [k for k in ROS_REQUIRED_KEYS if k not in doc]
    if missing:
        raise MapError(src, f"missing required key(s): {', '.join(missing)}")
    resolution = _positive(doc["resolution"], "resolution", src)
    origin = doc["origin"]
    if isinstance(origin, (str, bytes)) or not isinstance(origin, (list, tuple)) or len(origin) not in (2, 3):
        raise MapError(src, f"origin must be [x, y, yaw], got {origin!r}")
    ox, oy = _number(origin[0], "origin x", src), _number(origin[1], "origin y", src)
    yaw = _number(origin[2], "origin yaw", src) if len(origin) == 3 else 0.0
    if abs(yaw) > 1e-9:
        raise MapError(src, f"origin yaw {yaw!r} is not supported (only axis-aligned maps): rotate the image instead")
    negate = doc["negate"]
    if isinstance(negate, bool):
        negate = int(negate)
    if negate not in (0, 1) or isinstance(negate, float):
        raise MapError(src, f"negate must be 0 or 1, got {doc['negate']!r}")
    occ_th = _unit_interval(doc["occupied_thresh"], "occupied_thresh", src)
    free_th = _unit_interval(doc["free_thresh"], "free_thresh", src)
    if free_th > occ_th:
        raise MapError(src, f"free_thresh {free_th} exceeds occupied_thresh {occ_th}")
    mode = doc.get("mode", "trinary")
    if mode not in ROS_MODES:
        raise MapError(src, f"mode must be one of {', '.join(ROS_MODES)}, got {mode!r}")
    image = doc["image"]
    if not isinstance(image, str) or not image.strip():
        raise MapError(src, f"image must be a file name, got {image!r}")
    img_path = Path(image).expanduser()
    if not img_path.is_absolute():
        img_path = path.parent / img_path
    if not img_path.exists():
        raise MapError(src, f"its image file {img_path} (key 'image') was not found")
    v = _read_gray(img_path, named_by=src)
    if negate:
        v = 255.0 - v
    if mode == "raw":
        # Raw values are occupancy percentages; above 100 (e.g. 255) means unknown.
        p = np.where(v <= 100.0, v / 100.0, np.nan)
    else:
        p = (255.0 - v) / 255.0
    occupied = p > occ_th
    free = p < free_th  # NaN (unknown) compares False both ways
    occupancy = np.flipud(occupied | ~free)  # unknown -> occupied; image top row -> our top row
    if start_pose is None:
        start_pose = _pose(doc["start_pose"], "start_pose", src) if "start_pose" in doc else (0.0, 0.0, 0.0)
    else:
        start_pose = _pose(start_pose, "start_pose", src)
    grid = GridMap(
        occupancy=occupancy, resolution=resolution, origin=(ox, oy), start_pose=start_pose, name=path.stem, source=src
    )
    return _finish(grid)


def ros_image(occupied: np.ndarray, known: np.ndarray | None = None) -> np.ndarray:
    """uint8[H, W] trinary map_server image (row 0 = the map's top) of a grid whose row 0 is
    its bottom: 0 occupied, 254 free, 205 unknown (cells where ``known`` is False)."""
    occupied = np.asarray(occupied, bool)
    free = PGM_FREE if known is None else np.where(np.asarray(known, bool), PGM_FREE, PGM_UNKNOWN)
    return np.ascontiguousarray(np.flipud(np.where(occupied, PGM_OCCUPIED, free).astype(np.uint8)))


def write_ros_map(yaml_path: PathLike, image: np.ndarray, origin, resolution: float,
                  start_pose=None, comment: str | None = None) -> Path:
    """Write ``image`` (:func:`ros_image`) as ``<stem>.pgm`` beside a map_server YAML.

    The image is an 8-bit binary PGM (P5); the YAML has the standard keys (``image``
    relative, ``mode: trinary``, ``negate: 0``, thresholds 0.65 / 0.196, ``origin [x, y,
    0.0]``) plus, when given, the ``start_pose`` extension. Floats are written with full
    precision, so reading the map back gives the same grid, origin and resolution.

    Returns:
      the YAML path.
    """
    path = Path(yaml_path)
    pgm = path.with_suffix(".pgm")
    h, w = image.shape
    doc = {
        "image": pgm.name,
        "mode": "trinary",
        "resolution": float(resolution),
        "origin": [float(origin[0]), float(origin[1]), 0.0],
        "negate": 0,
        "occupied_thresh": _SAVE_OCCUPIED_THRESH,
        "free_thresh": _SAVE_FREE_THRESH,
    }
    if start_pose is not None:
        doc["start_pose"] = [float(v) for v in start_pose]
    header = f"# {comment}\n" if comment else ""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(pgm, "wb") as f:
            f.write(b"P5\n%d %d\n255\n" % (w, h))
            f.write(np.ascontiguousarray(image, np.uint8).tobytes())
        # safe_dump writes floats with repr precision and in a form YAML reads back as floats.
        path.write_text(header + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None), encoding="utf-8")
    except OSError as e:
        raise MapError(str(path), f"cannot be written ({e.strerror or e})") from None
    return path


def save_ros_map(grid: GridMap, yaml_path: PathLike) -> Path:
    """Write a GridMap as a ROS map_server map (:func:`write_ros_map`), 0 = occupied and
    254 = free, with its ``start_pose``. Reading it back gives the same grid, origin,
    resolution and start pose.

    Returns:
      the YAML path.
    """
    return write_ros_map(yaml_path, ros_image(grid.occupancy), grid.origin, grid.resolution, grid.start_pose,
                         comment=f"{grid.name}: written by activeslam (start_pose is an activeslam extension)")


# ----------------------------------------------------------------------------- plain images


def load_image_map(
    path: PathLike,
    resolution: float,
    threshold: float = 0.5,
    origin: Sequence[float] = (0.0, 0.0),
    negate: bool = False,
    start_pose: Sequence[float] | None = None,
) -> GridMap:
    """Read a plain 8-bit image (PNG, PGM, ...) as an occupancy grid: dark = occupied.

    A pixel of grey level ``v`` is occupied iff its darkness ``1 - v / 255`` (``v / 255``
    if ``negate``) exceeds ``threshold``.

    Args:
      path: the image file.
      resolution: metres per pixel.
      threshold: darkness threshold in [0, 1].
      origin: (x, y) in metres of the lower-left corner of the bottom-left pixel.
      negate: treat light pixels as occupied instead.
      start_pose: (x, y, theta); default (0, 0, 0).
    """
    path = Path(path)
    src = str(path)
    resolution = _positive(resolution, "resolution", src)
    threshold = _unit_interval(threshold, "threshold", src)
    ox, oy, _ = _pose(origin, "origin", src)
    start_pose = (0.0, 0.0, 0.0) if start_pose is None else _pose(start_pose, "start_pose", src)
    v = _read_gray(path)
    darkness = v / 255.0 if negate else 1.0 - v / 255.0
    occupancy = np.flipud(darkness > threshold)
    grid = GridMap(
        occupancy=occupancy, resolution=resolution, origin=(ox, oy), start_pose=start_pose, name=path.stem, source=src
    )
    return _finish(grid)


# ----------------------------------------------------------------------------- JSON walls


def _primitive(item: Any, k: int, src: str) -> Box | Cylinder:
    where = f"walls[{k}]"
    if not isinstance(item, dict):
        raise MapError(src, f"{where} must be an object like {{'type': 'box', 'x0': ...}}, got {item!r}")
    kind = item.get("type")
    if kind is None:
        kind = "cylinder" if "r" in item else "box"
    if not isinstance(kind, str) or kind.lower() not in ("box", "segment", "cylinder"):
        raise MapError(src, f"{where} has unknown type {kind!r}; expected 'box', 'segment' or 'cylinder'")
    kind = kind.lower()
    keys = ("cx", "cy", "r") if kind == "cylinder" else ("x0", "y0", "x1", "y1")
    missing = [key for key in keys if key not in item]
    if missing:
        raise MapError(src, f"{where} ({kind}) misses key(s): {', '.join(missing)}")
    vals = [_number(item[key], f"{where}.{key}", src) for key in keys]
    name = str(item.get("name", ""))
    if kind != "cylinder":
        if "thickness" in item and "T" in item and item["thickness"] != item["T"]:
            raise MapError(src, f"{where} gives two different thicknesses (thickness and T)")
        thickness = _number(item.get("thickness", item.get("T", DEFAULT_WALL_THICKNESS)), f"{where}.thickness", src)
    try:
        return Cylinder(*vals, name=name) if kind == "cylinder" else Box(*vals, thickness=thickness, name=name)
    except ValueError as e:  # degenerate geometry: zero length, non-positive size
        raise MapError(src, f"{where}: {e}") from None


def load_json_walls(
    path: PathLike, resolution: float | None = None, start_pose: Sequence[float] | None = None
) -> GridMap:
    """Read a JSON wall list and rasterise it.

    Args:
      path: the JSON file (see the module docstring for the format).
      resolution: cell size (m); default the file's ``resolution``, else 0.05.
      start_pose: (x, y, theta); default the file's ``start_pose``, else (0, 0, 0).
    Returns:
      GridMap covering the walls plus the file's ``margin`` (default 0.5 m).
    """
    path = Path(path)
    src = str(path)
    text = _read_text(path)
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise MapError(src, f"is not valid JSON ({e.msg} at line {e.lineno}, column {e.colno})") from None
    meta: dict = {}
    if isinstance(doc, dict):
        if "walls" not in doc:
            raise MapError(src, f"a JSON map needs a 'walls' list (keys found: {', '.join(map(str, doc)) or 'none'})")
        unknown = [k for k in doc if k not in _JSON_TOP_KEYS]
        if unknown:
            raise MapError(src, f"unknown key(s) {', '.join(map(repr, unknown))}; expected {', '.join(_JSON_TOP_KEYS)}")
        meta, items = doc, doc["walls"]
    elif isinstance(doc, list):
        items = doc
    else:
        raise MapError(
            src, f"a JSON map must be a list of walls or an object with a 'walls' list, got {type(doc).__name__}"
        )
    if not isinstance(items, list):
        raise MapError(src, f"'walls' must be a list, got {type(items).__name__}")
    if not items:
        raise MapError(src, "the wall list is empty")
    walls = tuple(_primitive(item, k, src) for k, item in enumerate(items))
    if resolution is None:
        resolution = meta.get("resolution", DEFAULT_RESOLUTION)
    resolution = _positive(resolution, "resolution", src)
    margin = _number(meta.get("margin", DEFAULT_MARGIN), "margin", src)
    if margin < 0:
        raise MapError(src, f"margin must be >= 0, got {margin!r}")
    if start_pose is None:
        start_pose = _pose(meta["start_pose"], "start_pose", src) if "start_pose" in meta else (0.0, 0.0, 0.0)
    else:
        start_pose = _pose(start_pose, "start_pose", src)
    grid = rasterize(WallSet(walls, start_pose), resolution=resolution, margin=margin, name=path.stem, source=src)
    return _finish(grid)


def save_json_walls(
    walls: WallSet, path: PathLike, resolution: float | None = None, margin: float | None = None
) -> Path:
    """Write a WallSet in the JSON wall format read by :func:`load_json_walls`."""
    path = Path(path)
    items = []
    for w in walls.walls:
        if isinstance(w, Box):
            item = {"type": "box", "x0": w.x0, "y0": w.y0, "x1": w.x1, "y1": w.y1, "thickness": w.thickness}
        else:
            item = {"type": "cylinder", "cx": w.cx, "cy": w.cy, "r": w.r}
        if w.name:
            item["name"] = w.name
        items.append(item)
    doc: dict[str, Any] = {"walls": items}
    if walls.start_pose is not None:
        doc["start_pose"] = list(walls.start_pose)
    if resolution is not None:
        doc["resolution"] = float(resolution)
    if margin is not None:
        doc["margin"] = float(margin)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    except OSError as e:
        raise MapError(str(path), f"cannot be written ({e.strerror or e})") from None
    return path


# ----------------------------------------------------------------------------- dispatch


def load_map(
    name_or_path: PathLike,
    start_pose: Sequence[float] | None = None,
    resolution: float | None = None,
    **kw: Any,
) -> GridMap:
    """Load a built-in map by name, or a map file by its suffix.

    * a name in :data:`BUILTIN_NAMES` -> :func:`builtin_map` (``resolution`` default 0.05);
    * ``.yaml`` / ``.yml`` -> :func:`load_ros_map` (the YAML sets the resolution);
    * ``.png`` / ``.pgm`` -> :func:`load_image_map` (``resolution`` required; ``kw`` may
      hold ``threshold``, ``origin``, ``negate``);
    * ``.json`` -> :func:`load_json_walls`.

    ``start_pose`` overrides the map's own start and is validated like every start.
    """
    if isinstance(name_or_path, str) and name_or_path in BUILTIN_NAMES:
        if kw:
            raise TypeError(f"a built-in map takes no options {sorted(kw)}")
        grid = builtin_map(name_or_path, DEFAULT_RESOLUTION if resolution is None else resolution)
        if start_pose is not None:
            grid = grid.with_start(_pose(start_pose, "start_pose", grid.source))
            grid.validate_start(ROBOT_CLEARANCE)
        return grid
    path = Path(name_or_path)
    src = str(path)
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml"):
        if resolution is not None:
            raise MapError(src, "a ROS map's resolution is set by its YAML file; do not pass resolution")
        return load_ros_map(path, start_pose=start_pose, **kw)
    if suffix in (".png", ".pgm"):
        if resolution is None:
            raise MapError(src, "a plain image map needs its resolution in metres per pixel (e.g. resolution=0.05)")
        return load_image_map(path, resolution, start_pose=start_pose, **kw)
    if suffix == ".json":
        return load_json_walls(path, resolution=resolution, start_pose=start_pose, **kw)
    if not suffix and not path.exists():
        raise MapError(src, f"is neither a built-in map ({', '.join(BUILTIN_NAMES)}) nor a map file")
    raise MapError(
        src,
        f"unknown map file suffix {suffix!r}: expected .yaml/.yml (ROS map_server), .png/.pgm (image), "
        f".json (walls), or a built-in name ({', '.join(BUILTIN_NAMES)})",
    )
