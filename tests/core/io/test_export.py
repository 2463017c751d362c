"""The overview picture of a folder's run (core.io.export.contact_sheet)."""

import numpy as np

from core.io.export import contact_sheet


def _text_rows(tile):
    tile = tile.astype(int)
    return np.flatnonzero((tile[..., 0] - tile[..., 2] > 60).any(1))


def test_a_failed_tile_shows_the_whole_reason_wrapped():
    """A failure's caption is written whole on its tile, over several lines: a message with
    '.' and ':' in a path is not cut at the first of them."""
    reason = ("failed: photos/broken.jpg: the file is not an image OpenCV can decode. Convert "
              "it to PNG or JPEG and try again; the other photos were reconstructed.")
    sheet = contact_sheet([(None, reason)], columns=1, width=384)
    assert sheet.shape == (192 + 28, 384, 3)
    rows = _text_rows(sheet)
    assert len(rows) and rows.max() - rows.min() > 2 * 18        # three lines
    short = contact_sheet([(None, "failed: photos/broken")], columns=1, width=384)
    assert _text_rows(short).max() - _text_rows(short).min() < 18   # one line


def test_a_preview_tile_keeps_its_picture_and_one_caption_line():
    preview = np.zeros((100, 200, 3), np.uint8)
    preview[:, 100:] = 200
    sheet = contact_sheet([(preview, "anna.png: landmark error 2.1 px")] * 2, columns=2)
    assert sheet.shape == (192 + 28, 2 * 384, 3)
    assert sheet[:192, :192].mean() < 10 and sheet[:192, 200:384].mean() > 190
    assert (sheet[192:] > 200).any()                             # the caption
