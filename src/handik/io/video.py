"""Videos of pictures made frame by frame: an animated GIF (Pillow, no further dependency) or an
MP4 (H.264 through ``imageio-ffmpeg``, the ``video`` extra, :mod:`handik.extras`).

Both are written as the frames come, one at a time (a long run never holds its pictures in
memory), and nothing is written before the first frame: a run that ends before it leaves the
file empty (the output policy then removes it).

- GIF: 256 colours, the ``colours`` given kept exactly and the rest of the palette greys
  (what :mod:`handik.run.overlays` draws: a grey depth image and a few drawing colours), every
  frame mapped to that one palette without dithering; it loops. A frame's delay is in
  centiseconds, so 30 fps plays at 1/0.03 s = 33 fps.
- MP4: H.264, yuv420p (what players and browsers play), at the given frame rate; images
  narrower than 640 pixels are scaled up by a whole factor (nearest pixel) so that the colour of
  one-pixel lines survives the halved chroma resolution, and padded to even sizes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import GifImagePlugin, Image

from handik.extras import require

VIDEO_SUFFIXES = (".gif", ".mp4")
MP4_MIN_WIDTH = 640


def video_format(path: str | Path, option: str = "--video") -> str:
    """``"gif"`` or ``"mp4"`` by the suffix of ``path``; for ``"mp4"`` the ``video`` extra is
    checked too (so a command can refuse before it creates any output).

    Raises
    ------
    ValueError
        Another suffix (one line naming ``option`` and the path).
    handik.extras.MissingExtra
        An ``.mp4`` without imageio-ffmpeg installed.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise ValueError(
            f"{path} ({option}): a video is a .gif or an .mp4 file, not {suffix or 'a file without suffix'}"
        )
    if suffix == ".mp4":
        require("video", f"{option} {Path(path).name}", "or write a .gif (no extra needed)")
    return suffix[1:]


class VideoWriter:
    """Writes RGB frames, all of one size, to ``path`` (.gif or .mp4, see the module docstring).

    Parameters
    ----------
    path : str or Path
    fps : float
        Frames per second when played.
    colours : sequence of (r, g, b)
        GIF: colours the palette holds exactly (at most 64).
    """

    def __init__(self, path: str | Path, fps: float = 30.0, colours=()) -> None:
        self.path, self.fps = Path(path), float(fps)
        self.format = video_format(self.path)
        if not self.fps > 0:
            raise ValueError(f"{self.path}: frame rate {fps} must be positive")
        colours = [tuple(int(c) for c in rgb) for rgb in colours]
        if len(colours) > 64:
            raise ValueError(f"{self.path}: at most 64 exact colours in a GIF's palette, got {len(colours)}")
        greys = np.rint(np.linspace(0, 255, 256 - len(colours))).astype(int)
        self._colours = len(colours)
        self._palette = np.array(colours + [(g, g, g) for g in greys], dtype=int).reshape(256, 3)
        self.frames = 0
        self._size = None
        self._file = None
        self._encoder = None
        self._scale = 1

    def write(self, image: Image.Image | np.ndarray) -> None:
        """One frame: an RGB image (or a uint8 array (H, W, 3)), the size of the first."""
        image = Image.fromarray(np.asarray(image, dtype=np.uint8)) if isinstance(image, np.ndarray) else image
        image = image.convert("RGB")
        if self._size is None:
            self._size = image.size
        elif image.size != self._size:
            raise ValueError(
                f"{self.path}: frame {self.frames} is {image.size}, the video {self._size} (width, height)"
            )
        if self.format == "gif":
            self._write_gif(image)
        else:
            self._write_mp4(image)
        self.frames += 1

    def _indices(self, rgb: np.ndarray) -> np.ndarray:
        """Each pixel's palette index (H, W): a grey to the nearest grey, one of the colours to
        itself, anything else to the nearest entry."""
        rgb = rgb.astype(np.int32)
        r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
        grey = (r == g) & (g == b)
        n_greys = 256 - self._colours
        index = np.empty(r.shape, dtype=np.uint8)
        index[grey] = self._colours + np.rint(r[grey] * ((n_greys - 1) / 255)).astype(np.int32)
        rest = ~grey
        if rest.any():
            key = (r << 16) | (g << 8) | b
            for j, (cr, cg, cb) in enumerate(self._palette[: self._colours]):
                exact = rest & (key == ((cr << 16) | (cg << 8) | cb))
                index[exact] = j
                rest &= ~exact
        if rest.any():
            distance = ((rgb[rest][:, None, :] - self._palette[None]) ** 2).sum(axis=-1)
            index[rest] = distance.argmin(axis=1)
        return index

    def _write_gif(self, image: Image.Image) -> None:
        frame = Image.fromarray(self._indices(np.asarray(image)), "P")
        frame.putpalette(self._palette.astype(np.uint8).ravel().tolist())
        delay_ms = 10 * max(2, round(100 / self.fps))  # centiseconds in the file; under 2 players slow down
        if self._file is None:
            self._file = open(self.path, "wb")  # (open across writes, closed by close())
            header, _ = GifImagePlugin.getheader(frame, info={"loop": 0, "duration": delay_ms})
            self._file.write(b"".join(header))
        self._file.write(b"".join(GifImagePlugin.getdata(frame, duration=delay_ms)))
        self._file.flush()

    def _write_mp4(self, image: Image.Image) -> None:
        if self._encoder is None:
            ffmpeg = require("video", f"--video {self.path.name}")
            width, height = image.size
            self._scale = max(1, -(-MP4_MIN_WIDTH // width)) if width < MP4_MIN_WIDTH else 1
            w, h = width * self._scale, height * self._scale
            self._even = (w + w % 2, h + h % 2)
            self._encoder = ffmpeg.write_frames(
                str(self.path), self._even, fps=self.fps, quality=8, macro_block_size=1, ffmpeg_log_level="error"
            )
            self._encoder.send(None)  # start it
        if self._scale > 1:
            image = image.resize((image.width * self._scale, image.height * self._scale), Image.Resampling.NEAREST)
        pixels = np.zeros((self._even[1], self._even[0], 3), dtype=np.uint8)
        pixels[: image.height, : image.width] = np.asarray(image)
        self._encoder.send(pixels)

    def close(self) -> None:
        """Finish the file (the GIF's trailer, the MP4's index); a writer without frames leaves
        the file as it was."""
        if self._file is not None:
            self._file.write(b";")
            self._file.close()
            self._file = None
        if self._encoder is not None:
            encoder, self._encoder = self._encoder, None
            encoder.close()
