"""Text and lines drawn once onto a transparent layer and pasted onto video images (the
scale bar, the labels, the strip's frequency label), and the tiling of images."""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

BAR_RGB = (240, 240, 240)


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # older Pillow: fixed-size default font
        return None


class Overlay:
    """Lines and text drawn once onto a transparent layer, pasted onto images of one size."""

    def __init__(self, width: int, height: int, font_px: Optional[int] = None):
        from PIL import Image, ImageDraw

        self.image = Image.new("RGBA", (int(width), int(height)), (0, 0, 0, 0))
        self.draw = ImageDraw.Draw(self.image)
        self.font = _font(font_px or max(9, int(height) // 22))
        self._mask = self._rgb = None

    def text(self, xy, text: str, rgb=(235, 235, 235)) -> None:
        self.draw.text(xy, text, fill=(*rgb, 255), font=self.font)

    def bar(self, x0: float, x1: float, y: float, thick: int = 2) -> None:
        self.draw.rectangle([int(round(x0)), int(round(y)), int(round(x1)),
                             int(round(y)) + thick - 1], fill=(*BAR_RGB, 255))

    def paste(self, image: np.ndarray) -> np.ndarray:
        """``image`` (h, w, 3) uint8 with the overlay on it (in place; returned)."""
        if self._mask is None:  # the overlay's pixels as flat indices (a few per cent)
            a = np.asarray(self.image)
            mask = a[:, :, 3] > 127
            self._mask = np.flatnonzero(mask)
            self._rgb = a[:, :, :3][mask]
        shape = self.image.size[::-1]
        if image.shape[:2] != shape:
            raise ValueError(f"image of {image.shape[:2]} pixels, the overlay's are {shape}")
        if image.flags.c_contiguous:
            image.reshape(-1, 3)[self._mask] = self._rgb
        else:
            image[np.unravel_index(self._mask, shape)] = self._rgb
        return image


def label(image: np.ndarray, text: str) -> np.ndarray:
    """A copy of ``image`` (H, W, 3) uint8 with ``text`` written in its top-left corner
    (:class:`Overlay`)."""
    overlay = Overlay(image.shape[1], image.shape[0])
    overlay.text((6, 4), text)
    return overlay.paste(np.array(image))


def tile(rows: Sequence[Sequence[np.ndarray]]) -> np.ndarray:
    """Images (H, W, 3) arranged in rows (all of one size): one (H * rows, W * cols, 3) image."""
    return np.concatenate([np.concatenate(list(r), axis=1) for r in rows], axis=0)
