"""Tangram geometry: the seven base shapes, poses -> vertices, overlap and box tests (Section A.2).

Every function is batched over leading dimensions and pure numpy.

Pieces are stored with four vertices each so that all seven stack into one array ``[..., 7, 4, 2]``:
a triangle's fourth vertex is the midpoint of its hypotenuse (a collinear point, so the polygon and
its edge normals are unchanged). ``REAL_VERTEX`` marks the true corners (3 for a triangle, 4 else).

A pose is ``(x, y, angle, flipped)``: the pivot (the mean of the true corners, REFERENCE "Tangram"),
the counter-clockwise rotation in units of pi, and a mirror flag. A pose is applied to the base shape
in the order flip about the piece's local vertical axis, rotate about the pivot, translate.
"""

from __future__ import annotations

import numpy as np

#: Scale S: the seven pieces together have area S**2 = 0.0625 (an assembled square is S x S).
SCALE = 0.25

#: Tolerance (canvas units) of the overlap and inside tests: pieces may touch, and float error on
#: a shared edge is not an overlap (REFERENCE: the reference code had none and reported touching
#: pieces as colliding). 1e-7 is 2e-5 px at 224 px.
TOLERANCE = 1e-7

PIECE_NAMES = ("large_triangle_1", "large_triangle_2", "medium_triangle", "small_triangle_1",
               "small_triangle_2", "square", "parallelogram")

#: RGB colours of the pieces (REFERENCE "Tangram").
COLORS = ((255, 0, 0), (255, 127, 66), (211, 221, 127), (127, 255, 178), (43, 221, 221),
          (43, 127, 247), (127, 0, 255))

N_PIECES = 7


def _triangle(leg: float) -> np.ndarray:
    """Right isosceles triangle (0,0), (1,0), (0,1) scaled by ``leg``, counter-clockwise, with the
    hypotenuse midpoint inserted as a fourth (collinear) vertex."""
    return leg * np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.5], [0.0, 1.0]])


def _base_shapes() -> np.ndarray:
    large, medium, small = SCALE / np.sqrt(2), SCALE / 2, SCALE / np.sqrt(8)
    a, h = SCALE / 2, SCALE / 4  # parallelogram: long side S/2, height S/4 (sides 0.125 / 0.0884)
    shapes = np.stack([
        _triangle(large), _triangle(large), _triangle(medium), _triangle(small), _triangle(small),
        small * np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]),
        np.array([[0.0, 0.0], [a, 0.0], [a + h, h], [h, h]]),
    ])
    real = REAL_VERTEX[..., None]
    pivots = (shapes * real).sum(1, keepdims=True) / real.sum(1, keepdims=True)
    return shapes - pivots


#: ``[7, 4]`` True where a padded vertex is a true corner of the piece.
REAL_VERTEX = np.array([[True, True, False, True]] * 5 + [[True] * 4] * 2)
#: ``[7, 4, 2]`` base shapes centred on their pivot (vertex mean of the true corners).
BASE_SHAPES = _base_shapes()
#: Number of true corners per piece (23 in all).
N_VERTICES = REAL_VERTEX.sum(1)


def transform(base: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Vertices ``[..., k, 2]`` of base shapes ``[..., k, 2]`` placed at poses ``[..., 4]``.

    Flip (x -> -x in the local frame), then rotate by ``angle * pi`` counter-clockwise, then
    translate to the pivot ``(x, y)``.
    """
    poses = np.asarray(poses, dtype=np.float64)
    sign = np.where(poses[..., 3:4] > 0.5, -1.0, 1.0)
    lx, ly = base[..., 0] * sign, base[..., 1]
    theta = np.pi * poses[..., 2:3]
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([c * lx - s * ly + poses[..., 0:1], s * lx + c * ly + poses[..., 1:2]], axis=-1)


def piece_vertices(poses: np.ndarray) -> np.ndarray:
    """Padded vertices ``[..., 7, 4, 2]`` of all seven pieces at poses ``[..., 7, 4]``."""
    return transform(BASE_SHAPES, poses)


def _normals(polys: np.ndarray) -> np.ndarray:
    edges = np.roll(polys, -1, axis=-2) - polys
    normals = np.stack([-edges[..., 1], edges[..., 0]], axis=-1)
    return normals / np.linalg.norm(normals, axis=-1, keepdims=True)


def overlaps(a: np.ndarray, b: np.ndarray, tol: float = TOLERANCE) -> np.ndarray:
    """Separating-axis test for convex polygons ``a [..., k, 2]`` and ``b [..., m, 2]`` (broadcast).

    True where the polygons' interiors overlap by more than ``tol`` along every edge normal of
    both; polygons that only touch (or come within float error of touching) do not overlap.
    """
    batch = np.broadcast_shapes(a.shape[:-2], b.shape[:-2])
    a = np.broadcast_to(a, batch + a.shape[-2:])
    b = np.broadcast_to(b, batch + b.shape[-2:])
    axes = np.concatenate([_normals(a), _normals(b)], axis=-2).swapaxes(-1, -2)  # [..., 2, k+m]
    pa, pb = a @ axes, b @ axes  # projections [..., k | m, k+m]
    depth = np.minimum(pa.max(-2), pb.max(-2)) - np.maximum(pa.min(-2), pb.min(-2))
    return (depth > tol).all(-1)


def inside_box(points: np.ndarray, box, tol: float = TOLERANCE) -> np.ndarray:
    """True where points ``[..., 2]`` lie in ``box = (x_min, y_min, x_max, y_max)`` (closed, +tol)."""
    x0, y0, x1, y1 = box
    x, y = points[..., 0], points[..., 1]
    return (x >= x0 - tol) & (x <= x1 + tol) & (y >= y0 - tol) & (y <= y1 + tol)


def box_polygon(box) -> np.ndarray:
    x0, y0, x1, y1 = box
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)


def centroids(polys: np.ndarray) -> np.ndarray:
    """Area centroids ``[..., 2]`` of simple polygons ``[..., k, 2]`` (shoelace formula).

    For the tangram pieces (triangles, square, parallelogram) this equals the vertex mean, but the
    criterion is kept distinct as in Table A.4."""
    x, y = polys[..., 0], polys[..., 1]
    xn, yn = np.roll(x, -1, -1), np.roll(y, -1, -1)
    cross = x * yn - xn * y
    area = cross.sum(-1) / 2
    cx = ((x + xn) * cross).sum(-1) / (6 * area)
    cy = ((y + yn) * cross).sum(-1) / (6 * area)
    return np.stack([cx, cy], -1)


CRITERIA = ("center", "centroid", "complete", "partial")


def satisfies(vertices: np.ndarray, box, criterion: str) -> np.ndarray:
    """Whether pieces with padded vertices ``[..., 7, 4, 2]`` are inside ``box`` (Table A.4).

    ``center``: the pivot (vertex mean) is in the box; ``centroid``: the area centroid is;
    ``complete``: every corner is; ``partial``: the piece overlaps the box's interior. Returns
    ``[..., 7]``.
    """
    real = REAL_VERTEX[..., None]
    if criterion == "center":
        return inside_box((vertices * real).sum(-2) / real.sum(-2), box)
    if criterion == "centroid":
        return inside_box(centroids(vertices), box)
    if criterion == "complete":
        return inside_box(vertices, box).all(-1)
    if criterion == "partial":
        return overlaps(vertices, box_polygon(box))
    raise ValueError(f"criterion must be one of {CRITERIA}, got {criterion!r}")


def pose_from_vertices(piece: int, corners, tol: float = 1e-6) -> np.ndarray:
    """The pose ``[4]`` (angle in [0, 2)) that puts ``piece`` on the given true corners ``[k, 2]``.

    The corners may be listed in any cyclic order and orientation. Raises ValueError if no pose of
    the piece fits. Used to snap hand-designed figures (:mod:`flatplay.figures`) to exact poses.
    """
    corners = np.asarray(corners, dtype=np.float64)
    base = BASE_SHAPES[piece][REAL_VERTEX[piece]]
    k = len(base)
    if corners.shape != (k, 2):
        raise ValueError(f"{PIECE_NAMES[piece]} has {k} corners, got an array of shape {corners.shape}")
    pivot = corners.mean(0)
    for flipped in (0.0, 1.0):
        local = base * np.array([-1.0 if flipped else 1.0, 1.0])
        for order in (corners, corners[::-1]):
            for shift in range(k):
                target = np.roll(order, shift, axis=0) - pivot
                angle = (np.arctan2(target[0, 1], target[0, 0]) - np.arctan2(local[0, 1], local[0, 0])) / np.pi
                pose = np.array([pivot[0], pivot[1], angle % 2.0, flipped])
                placed = transform(base, pose)
                if np.abs(placed - np.roll(order, shift, axis=0)).max() < tol:
                    return pose
    raise ValueError(f"no pose of {PIECE_NAMES[piece]} fits the corners {corners.tolist()}")


def polygon_areas(vertices: np.ndarray) -> np.ndarray:
    """Absolute shoelace areas ``[...]`` of polygons ``[..., k, 2]``."""
    x, y = vertices[..., 0], vertices[..., 1]
    return np.abs((x * np.roll(y, -1, -1) - np.roll(x, -1, -1) * y).sum(-1)) / 2
