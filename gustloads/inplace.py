"""A batch's ``/correlated`` rows written in place in the results file, by the writer.

A fresh results file's ``/correlated/max`` and ``min`` are each one contiguous extent placed
when the file is created (:func:`gustloads.results._create_correlated`) and never filled:
row k of either is ``ny * ny`` float64 values at ``offset + k * ny * ny * 8``. The results
writer (the parent process: workers return arrays) writes its batches' rows there with
``os.pwrite``, straight from the arrays a worker sent (a map of its spool file): one kernel
copy, and never through HDF5, which would first write the fill over the whole extent.
:func:`correlated_block` says which rows and values a batch writes, and :func:`block_crc`
is the CRC the journal records of each block, which a worker may compute of the stacks it
sends (the usual block is those stacks).
"""

from __future__ import annotations

import os
import zlib
from dataclasses import dataclass

import numpy as np

from gustloads.jobs import ResultColumns


def block_crc(a: np.ndarray) -> int:
    """CRC-32 of an array's float64 bytes in C order (a ``/correlated`` block)."""
    return zlib.crc32(np.ascontiguousarray(a, np.float64).data)


def correlated_block(cols: ResultColumns, at: np.ndarray) -> tuple:
    """Return a batch's ``/correlated`` rows and what they hold.

    Parameters
    ----------
    cols : ResultColumns
        The batch, in increasing case order.
    at : ndarray of int64, shape (len(cols),)
        The ``/correlated`` row of each of its cases (-1: none, a continuous case).

    Returns
    -------
    sel : ndarray of int64
        The batch rows that have a ``/correlated`` row.
    ks : ndarray of int64
        Their ``/correlated`` rows, increasing.
    take : ndarray of bool
        Which of them hold values: ``ok`` cases with correlated values (NaN otherwise).
    mx, mn : ndarray of float64, shape (len(sel), ny, ny)
        The rows' values: the batch's own stacks ``cols.cmx``, ``cols.cmn`` (the same
        objects) when every row holds values, in order.
    """
    ny = cols.ny
    sel = np.flatnonzero(at >= 0)
    ks = at[sel]
    ok = np.array([cols.status[i] == "ok" for i in sel.tolist()], bool)
    # the batch rows holding values, and where they are in the correlated stacks
    pos = np.full(len(cols), -1, np.int64)
    pos[cols.corr_rows] = np.arange(cols.corr_rows.size)
    src = pos[sel]
    take = ok & (src >= 0)
    if take.all() and np.array_equal(src, np.arange(cols.corr_rows.size)):
        mx, mn = cols.cmx, cols.cmn  # the usual batch: every discrete case ok, in order
    else:
        mx = np.full((sel.size, ny, ny), np.nan)
        mn = np.full((sel.size, ny, ny), np.nan)
        mx[take] = cols.cmx[src[take]]
        mn[take] = cols.cmn[src[take]]
    return sel, ks, take, mx, mn


def _runs(ks: np.ndarray) -> list[tuple[int, int]]:
    """Return (a, b) of each run of consecutive values in the increasing ``ks``."""
    starts = np.concatenate(([0], np.flatnonzero(np.diff(ks) != 1) + 1, [len(ks)]))
    return list(zip(starts[:-1].tolist(), starts[1:].tolist(), strict=True))


@dataclass(frozen=True)
class Rows:
    """The two ``/correlated`` extents of the open results file, by descriptor.

    Attributes
    ----------
    fd : int
        A descriptor of the file open for writing.
    offsets : tuple of int
        Byte offsets of ``/correlated/max`` and ``/correlated/min``.
    ny : int
        Outputs (a row is ``ny * ny`` float64).
    n_rows : int
        Rows of each dataset.
    """

    fd: int
    offsets: tuple[int, int]
    ny: int
    n_rows: int

    @property
    def row_bytes(self) -> int:
        """Return the bytes of one row."""
        return 8 * self.ny * self.ny

    def write(self, ks: np.ndarray, mx: np.ndarray, mn: np.ndarray) -> None:
        """Write blocks ``mx``, ``mn`` (len(ks), ny, ny) to rows ``ks`` (increasing).

        Raises
        ------
        OSError
            The disk refuses (full, read-only, I/O error), or ``ks`` is out of range.
        """
        if len(ks) and (int(ks[0]) < 0 or int(ks[-1]) >= self.n_rows):
            raise OSError(f"/correlated rows {int(ks[0])}..{int(ks[-1])} outside "
                          f"0..{self.n_rows - 1}")
        for off, block in zip(self.offsets, (mx, mn), strict=True):
            block = np.ascontiguousarray(block, np.float64)
            for a, b in _runs(ks):
                data = memoryview(block[a:b]).cast("B")
                at = off + int(ks[a]) * self.row_bytes
                while data:
                    n = os.pwrite(self.fd, data, at)
                    data, at = data[n:], at + n
