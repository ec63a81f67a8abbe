"""Step 1 from discontinuities to occlusion planes: chains of near-side rays (thesis 5.5.2).

Section 5.5.2 extracts the occlusion planes "obtained by the range discontinuity upon
thresholding" from the 3-D scan. The near sides N of the discontinuities
(:mod:`~aerial_vantage.perception.discontinuities`) are chained into connected components
with ``scipy.ndimage.label`` (8-connected), one layer per far direction (up, down, CCW, CW)
-- and apart the near rays that are also far rays (depth staircases) --, bridging single
unknown rays (dropouts, target) so that one dropout does not split an edge, and across the
azimuth seam of a 360 deg scan. :mod:`~aerial_vantage.perception.edges` then splits each
chain into straight obstacle edges B_e.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from aerial_vantage.perception.discontinuities import Discontinuities

_OFFSETS_PAD = np.array(
    [(dr + 1, dc + 1) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc], dtype=np.intp
)
"""(row, column) steps to the 8 neighbours of a ray, plus 1 (in an image padded by one ray)."""

_LAYER_BIT = (1 << np.arange(8)).astype(np.uint8)
"""Bit of each of the 8 chain layers (far direction, and near ray also a far ray)."""

_EIGHT = np.ones((3, 3), dtype=bool)


def _merge_labels(n: int, a: NDArray[np.intp], b: NDArray[np.intp]) -> NDArray[np.intp]:
    """Map (n + 1,) from each label to the smallest label joined to it by the pairs (a, b)
    (union-find: hook roots to the smaller root, then compress paths)."""
    root = np.arange(n + 1)
    while True:
        ra, rb = root[a], root[b]
        if np.array_equal(ra, rb):
            return root
        lo = np.minimum(ra, rb)
        np.minimum.at(root, ra, lo)
        np.minimum.at(root, rb, lo)
        while True:
            nxt = root[root]
            if np.array_equal(nxt, root):
                break
            root = nxt


def _label_image(img: NDArray[np.bool_], out: NDArray[np.int32], w: int) -> int:
    """8-connected labels 1..n of the image ``img`` (flat, rows of ``w``) into ``out``
    (flat, as long); returns n."""
    if img.size == 0:
        return 0
    shape = (img.size // w, w)
    return int(ndimage.label(img.reshape(shape), structure=_EIGHT, output=out.reshape(shape)))


def label_chains(disc: Discontinuities) -> tuple[NDArray[np.intp], int]:
    """Connected chains of near-side rays, one label per chain (the module docstring).

    Parameters
    ----------
    disc : Discontinuities
        The scan's discontinuities.

    Returns
    -------
    labels : (m,) intp
        Chain index of each discontinuity, 0..n-1.
    n : int
        Number of chains.
    """
    m = len(disc)
    if m == 0:
        return np.zeros(0, dtype=np.intp), 0
    h, w = disc.shape
    # Layers: far direction, and whether the near ray is itself the far ray of another
    # discontinuity of that direction -- a depth staircase (a corner seen at a grazing angle
    # next to the far end of its face) must not chain two edges side by side.
    direction = disc.direction.astype(np.intp)
    row, col = disc.near[:, 0], disc.near[:, 1]
    # (Flat indices into the (4, h, w) far masks: cheaper than three index arrays.)
    base = direction * (h * w)
    far_mask = np.zeros(4 * h * w, dtype=bool)
    far_mask[base + disc.far[:, 0] * w + disc.far[:, 1]] = True
    layer = 2 * direction + far_mask[base + row * w + col]
    n_layers = _LAYER_BIT.size
    px_layer, px_row, px_col = layer, row, col
    unknown = disc.rays.unknown.ravel().nonzero()[0]
    if unknown.size:
        # An unknown ray next to a chain joins it, so a single dropout does not cut it. The
        # layers of the near rays as bits of one image, padded by an empty ray on every side
        # (across the seam of a 360 deg scan by the column on the other side).
        code = np.zeros((h + 2, w + 2), dtype=np.uint8)
        np.bitwise_or.at(code, (row + 1, col + 1), _LAYER_BIT.take(layer))
        if disc.rays.wraps:
            code[:, 0] = code[:, w]
            code[:, w + 1] = code[:, 1]
        ur, uc = np.divmod(unknown, w)
        bits = np.bitwise_or.reduce(code[ur + _OFFSETS_PAD[:, 0:1], uc + _OFFSETS_PAD[:, 1:2]])
        li, ui = np.unpackbits(bits[None], axis=0, bitorder="little").nonzero()
        px_layer = np.concatenate([layer, li])
        px_row = np.concatenate([row, ur.take(ui)])
        px_col = np.concatenate([col, uc.take(ui)])
    # The layers stacked in one image, each cropped to its rows, with a blank row between
    # layers, so that one 8-connected labelling never joins two layers. Most of that image
    # is empty: in each layer every run of empty rows or columns is shrunk to one, which
    # keeps 8-connectivity (and the raster order of the labels) exactly and makes the
    # labelling several times cheaper. A blank row h closes every layer.
    rows = np.zeros((n_layers, h + 1), dtype=bool)
    rows[px_layer, px_row] = True
    keep = rows.copy()
    keep[:, 1:] |= rows[:, :-1]
    rmap = keep.ravel().cumsum()
    rmap -= 1
    n_rows = int(rmap[-1]) + 1
    px_img_row = rmap.take(px_layer * (h + 1) + px_row)
    # Column 0 stays image column 0 in every layer.
    cols = np.zeros((n_layers, w), dtype=bool)
    cols[px_layer, px_col] = True
    keep_c = cols.copy()
    keep_c[:, 1:] |= cols[:, :-1]
    keep_c[:, 0] = True
    cmap = keep_c.cumsum(axis=1)
    cmap -= 1
    px_img_col = cmap.ravel().take(px_layer * w + px_col)
    # The stack in two images, labelled one after the other: layers 0-3 (far ray up or down:
    # edges along the rows, wide and short) and layers 4-7 (CCW or CW: edges along the
    # columns, tall and narrow). One image would be as wide as the first and as tall as
    # both, and the labelling's cost is its area; the second image's labels follow the
    # first's, as in one image.
    n_rows_a = int(rmap[4 * (h + 1) - 1]) + 1
    width = cmap[:, -1].reshape(2, 4).max(axis=1) + 1
    w_a, w_b = int(width[0]), int(width[1])
    size_a = n_rows_a * w_a
    in_b = px_img_row >= n_rows_a
    px_flat = px_img_row * np.where(in_b, w_b, w_a)
    px_flat += px_img_col
    px_flat += in_b * (size_a - n_rows_a * w_b)
    img = np.zeros(size_a + (n_rows - n_rows_a) * w_b, dtype=bool)
    img[px_flat] = True
    lab = np.empty(img.size, dtype=np.int32)
    n_a = _label_image(img[:size_a], lab[:size_a], w_a)
    n = n_a + _label_image(img[size_a:], lab[size_a:], w_b)
    px_lab = lab.take(px_flat)
    px_lab += in_b * n_a
    chain = px_lab[:m]
    if disc.rays.wraps and w > 2:
        # Column w-1 borders column 0: merge chains touching across the seam. The labels
        # at column 0 and at column w-1 of each image row (0 where the ray is empty).
        left = np.zeros(n_rows, dtype=px_lab.dtype)
        right = np.zeros(n_rows, dtype=px_lab.dtype)
        at = px_col == 0
        left[px_img_row[at]] = px_lab[at]
        at = px_col == w - 1
        right[px_img_row[at]] = px_lab[at]
        a = np.concatenate([right[1:], right, right[:-1]])
        b = np.concatenate([left[:-1], left, left[1:]])
        pair = (a > 0) & (b > 0) & (a != b)
        if pair.any():
            chain = _merge_labels(n, a[pair], b[pair])[chain]
            present = np.zeros(int(chain.max()) + 1, dtype=bool)
            present[chain] = True
            labels = (present.cumsum() - 1)[chain].astype(np.intp)
            return labels, int(present.sum())
    # Every chain holds a near ray (an unknown ray joins only a chain it touches): the labels
    # 1..n are all there.
    return (chain - 1).astype(np.intp), int(n)
