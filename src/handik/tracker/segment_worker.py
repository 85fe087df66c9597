"""Segmentation on a second core: a worker process that segments the frames sent to it.

:meth:`handik.tracker.Tracker.track` with ``threads=2`` segments the next frame here while it
tracks the current one. A process, not a thread: the segmentation is Python and NumPy around
small compiled pieces, and on a thread beside the tracking it held Python's lock half the time
(2.9 ms at 320x240 grew to 4-6 ms, and at 640x480 two threads were slower than one). The
worker is started with ``spawn`` (on every platform: a forked child of a process that runs
numba's threads may deadlock), so a script that tracks with two threads needs the usual
``if __name__ == "__main__":`` guard of any multiprocessing script.

Each request is a frame's metric depth (H, W) with its colour, mask, hand hint and whether to
look for a held object (all as
:func:`handik.preprocess.segment.segment_hand` takes them); the answer is its
:class:`~handik.preprocess.segment.Segmentation` and the milliseconds it took, or the error it
raised, which :meth:`SegmentWorker.result` raises again in the caller. Answers come in the order
of the requests (one at a time). A frame's depth goes to the worker through shared memory (a float64 image of
the camera's size; any other array is pickled, and segmented, or rejected, as in one process);
it does not travel back where the segmentation kept the array it was given (a frame without
NaN): the caller's own array is put in its place. The mask travels as the window that holds it.
"""

from __future__ import annotations

import multiprocessing
import time
from multiprocessing.connection import Connection

import numpy as np

from handik.hand.keypoints import hand_hint
from handik.hand.model import HandModel
from handik.preprocess.morphology import NUMBA, SCIPY, band_window
from handik.preprocess.segment import Segmentation, SegmentConfig, segment_hand, uncrop
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.render import render_hand

_MORPHOLOGY = {"numba": NUMBA, "scipy": SCIPY}
START_TIMEOUT_S = 120.0  # (a first run compiles the segmentation's kernels in the worker too)


class SegmentWorker:
    """A worker process segmenting frames of ``camera`` with ``config``; ``morphology`` is
    ``"numba"`` (:data:`~handik.preprocess.morphology.NUMBA`) or ``"scipy"``. Use it as a context
    manager (or call :meth:`close`): it stops the process."""

    def __init__(self, camera: CameraIntrinsics, config: SegmentConfig, morphology: str = "numba"):
        if morphology not in _MORPHOLOGY:
            raise ValueError(f"morphology must be one of {sorted(_MORPHOLOGY)}, got {morphology!r}")
        context = multiprocessing.get_context("spawn")
        self._conn, child = context.Pipe()
        # the frame's depth goes through shared memory (a copy, not a pickle through the pipe:
        # 2.4 MB at 640x480); one frame at a time is with the worker, so one slot
        self._shape = (camera.height, camera.width)
        self._shared = context.RawArray("d", camera.height * camera.width)
        self._slot = np.frombuffer(self._shared, dtype=np.float64).reshape(self._shape)
        self._process = context.Process(
            target=_serve, args=(child, self._shared, camera, config, morphology), name="handik-segment", daemon=True
        )
        self._process.start()
        child.close()
        self._sent: np.ndarray | None = None  # the depth of the frame the worker has
        if not self._conn.poll(START_TIMEOUT_S) or self._receive() != "ready":
            self.close()
            raise RuntimeError(f"the segmentation worker did not start within {START_TIMEOUT_S:.0f} s")

    def submit(self, depth_m: np.ndarray, colour=None, mask=None, hand_hint_m=None, look_for_held=True) -> None:
        """Send a frame to be segmented (its answer comes back by :meth:`result`; send the next
        one only after that: the frame's depth is in the one shared slot)."""
        if self._sent is not None:
            raise RuntimeError("the segmentation worker has a frame already: take its result first")
        fits = isinstance(depth_m, np.ndarray) and depth_m.dtype == np.float64 and depth_m.shape == self._shape
        if fits:
            np.copyto(self._slot, depth_m)
        # (any other array goes as it is: the segmentation converts or rejects it, as in one process)
        self._conn.send((None if fits else depth_m, colour, mask, hand_hint_m, look_for_held))
        self._sent = depth_m

    def result(self) -> tuple[Segmentation, float]:
        """The answer to the frame sent: ``(segmentation, milliseconds)``; raises the error the
        segmentation raised."""
        depth, self._sent = self._sent, None
        kind, value, ms, same_depth = self._receive()
        if kind == "error":
            raise value
        window, corner = value.mask
        value.mask = uncrop(window, self._shape, corner)
        if same_depth:
            value.depth_m = depth
        return value, ms

    def _receive(self):
        try:
            return self._conn.recv()
        except EOFError:
            code = self._process.exitcode
            raise RuntimeError(f"the segmentation worker stopped (exit code {code})") from None

    def close(self) -> None:
        """Stop the worker (now: requests not yet answered are dropped)."""
        if self._process.is_alive():
            try:
                self._conn.send(None)
            except (BrokenPipeError, OSError):
                pass
            self._process.join(timeout=5)
            if self._process.is_alive():
                self._process.terminate()
                self._process.join(timeout=5)
        self._conn.close()

    def __enter__(self) -> SegmentWorker:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _serve(conn: Connection, shared, camera: CameraIntrinsics, config: SegmentConfig, morphology: str) -> None:
    """The worker's loop: segment each request until ``None`` (or the caller is gone)."""
    import signal

    import numba

    # Ctrl-C goes to the whole process group: the caller stops this worker (a KeyboardInterrupt
    # here would lose the frame it segments, and print a traceback)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    numba.set_num_threads(1)  # (the second core is this process; the tracker has the first)
    ops = _MORPHOLOGY[morphology]
    slot = np.frombuffer(shared, dtype=np.float64).reshape(camera.height, camera.width)
    # load (or compile) the kernels before saying ready, so that the first frames are not slow:
    # a rendered hand, segmented without a hint and with one
    model = HandModel.default()
    pose = model.zero_pose(0.45)
    hand = render_hand(model, pose, camera).depth_m
    segment_hand(hand, camera, config, morphology=ops)
    segment_hand(hand, camera, config, morphology=ops, hand_hint_m=hand_hint(model, pose))
    conn.send("ready")
    while True:
        try:
            request = conn.recv()
        except (EOFError, OSError):
            return
        if request is None:
            return
        depth, colour, mask, hint, look_for_held = request
        depth = slot if depth is None else depth
        t0 = time.perf_counter()
        try:
            seg = segment_hand(depth, camera, config, colour, mask, ops, hint, look_for_held)
        except Exception as error:  # (raised again in the caller, in the frame's turn)
            conn.send(("error", error, 0.0, False))
            continue
        ms = (time.perf_counter() - t0) * 1e3
        # the segmentation keeps the array it was given unless it held NaN (then a copy): the
        # caller has it, it does not travel back
        same = seg.depth_m is depth
        if same:
            seg.depth_m = None
        seg.mask = _cropped(seg.mask)
        conn.send(("ok", seg, ms, same))


def _cropped(mask: np.ndarray) -> tuple[np.ndarray, tuple[int, int]]:
    """``(the window of mask (H, W) bool that holds its pixels, (v, u) of its corner)``, for
    :func:`~handik.preprocess.segment.uncrop`."""
    if not mask.any():
        return mask[:0, :0], (0, 0)
    v0, v1, u0, u1 = band_window(mask)
    return mask[v0:v1, u0:u1].copy(), (v0, u0)
