"""Videos written frame by frame: GIF (Pillow) and MP4 (the video extra)."""

import numpy as np
import pytest
from PIL import Image, ImageSequence

from handik.io.video import VideoWriter, video_format


def frames_of(path) -> np.ndarray:
    with Image.open(path) as gif:
        return np.array([np.asarray(f.convert("RGB"), dtype=int) for f in ImageSequence.Iterator(gif)])


def test_gif_keeps_the_colours_given_and_the_greys(tmp_path, rng):
    """The colours given stay exact, greys are within one level of 255, any other colour goes to
    the nearest entry of the palette; the delay is the frame rate's, in whole centiseconds."""
    colours = [(255, 230, 0), (40, 230, 60)]
    pictures = []
    writer = VideoWriter(tmp_path / "v.gif", fps=10, colours=colours)
    for _ in range(4):
        grey = rng.integers(0, 256, size=(30, 40))
        rgb = np.repeat(grey[..., None], 3, axis=-1).astype(np.uint8)
        rgb[5, 5:20] = colours[0]
        rgb[7, 5:20] = colours[1]
        rgb[9, 9] = (250, 228, 3)  # near the first colour
        pictures.append(rgb)
        writer.write(Image.fromarray(rgb))
    writer.close()
    got = frames_of(tmp_path / "v.gif")
    assert got.shape == (4, 30, 40, 3)
    expected = np.array(pictures, dtype=int)
    expected[:, 9, 9] = colours[0]
    assert np.abs(got - expected).max() <= 1
    np.testing.assert_array_equal(got[:, 5, 5:20], np.broadcast_to(colours[0], (4, 15, 3)))
    with Image.open(tmp_path / "v.gif") as gif:
        assert gif.info["duration"] == 100 and gif.info["loop"] == 0


def test_nothing_is_written_before_the_first_frame(tmp_path):
    (tmp_path / "v.gif").touch()
    VideoWriter(tmp_path / "v.gif").close()
    assert (tmp_path / "v.gif").stat().st_size == 0  # (an empty output is removed by the output policy)


def test_frames_of_another_size_are_refused(tmp_path):
    writer = VideoWriter(tmp_path / "v.gif")
    writer.write(np.zeros((10, 20, 3), dtype=np.uint8))
    with pytest.raises(ValueError, match=r"frame 1 is \(20, 11\), the video \(20, 10\) \(width, height\)"):
        writer.write(np.zeros((11, 20, 3), dtype=np.uint8))
    writer.close()


def test_video_format_by_suffix(tmp_path):
    assert video_format(tmp_path / "a.GIF") == "gif"
    with pytest.raises(ValueError, match=r"a video is a \.gif or an \.mp4 file, not \.webm"):
        video_format(tmp_path / "a.webm")


def test_mp4_of_odd_size(tmp_path):
    """An MP4 of 101 x 51 pictures: scaled up 7 times (to at least 640 wide) and padded to even
    sizes (H.264 in yuv420p needs them), the picture in its top-left corner."""
    ffmpeg = pytest.importorskip("imageio_ffmpeg", reason='the video extra is optional: pip install ".[video]"')
    writer = VideoWriter(tmp_path / "v.mp4", fps=15)
    picture = np.full((51, 101, 3), 200, dtype=np.uint8)
    for _ in range(3):
        writer.write(picture)
    writer.close()
    reader = ffmpeg.read_frames(str(tmp_path / "v.mp4"))
    meta = next(reader)
    frames = [np.frombuffer(f, dtype=np.uint8).reshape(358, 708, 3) for f in reader]
    assert meta["size"] == (708, 358) and meta["fps"] == 15 and len(frames) == 3
    assert abs(int(frames[0][100, 300, 0]) - 200) < 8 and frames[0][-1, -1].max() < 30  # padding is black
