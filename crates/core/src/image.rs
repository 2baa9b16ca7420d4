//! Zero-copy views of 8-bit images: what a camera driver hands over, borrowed, never copied.

use core::fmt;

/// Why a byte slice cannot be viewed as an image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageError {
    /// Width or height is zero.
    Empty,
    /// The stride is smaller than the row length.
    Stride {
        /// Bytes per row needed.
        row_bytes: usize,
        /// Stride given.
        stride: usize,
    },
    /// The slice is too short for the dimensions.
    TooShort {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        got: usize,
    },
}

impl fmt::Display for ImageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ImageError::Empty => write!(f, "image has zero width or height"),
            ImageError::Stride { row_bytes, stride } => {
                write!(f, "stride {stride} is smaller than a row of {row_bytes} bytes")
            }
            ImageError::TooShort { needed, got } => {
                write!(f, "image needs {needed} bytes, got {got}")
            }
        }
    }
}

impl core::error::Error for ImageError {}

/// A borrowed 8-bit greyscale image.
#[derive(Clone, Copy, Debug)]
pub struct GrayView<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
    stride: usize,
}

impl<'a> GrayView<'a> {
    /// View `data` as `width` x `height` pixels, rows `stride` bytes apart.
    pub fn new(data: &'a [u8], width: usize, height: usize, stride: usize) -> Result<Self, ImageError> {
        if width == 0 || height == 0 {
            return Err(ImageError::Empty);
        }
        if stride < width {
            return Err(ImageError::Stride { row_bytes: width, stride });
        }
        let needed = stride * (height - 1) + width;
        if data.len() < needed {
            return Err(ImageError::TooShort { needed, got: data.len() });
        }
        Ok(GrayView { data, width, height, stride })
    }

    /// A packed image (stride = width).
    pub fn packed(data: &'a [u8], width: usize, height: usize) -> Result<Self, ImageError> {
        Self::new(data, width, height, width)
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Row `y` (panics if out of range; callers clamp).
    #[inline]
    pub fn row(&self, y: usize) -> &'a [u8] {
        &self.data[y * self.stride..y * self.stride + self.width]
    }

    /// Pixel at `(x, y)`.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> u8 {
        self.data[y * self.stride + x]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_check_their_dimensions() {
        let buf = [0u8; 12];
        assert!(GrayView::packed(&buf, 4, 3).is_ok());
        assert_eq!(GrayView::packed(&buf, 4, 4).unwrap_err(), ImageError::TooShort { needed: 16, got: 12 });
        assert_eq!(GrayView::new(&buf, 4, 2, 3).unwrap_err(), ImageError::Stride { row_bytes: 4, stride: 3 });
        assert_eq!(GrayView::packed(&buf, 0, 3).unwrap_err(), ImageError::Empty);
        let v = GrayView::new(&buf, 2, 2, 6).unwrap();
        assert_eq!(v.row(1).len(), 2);
    }
}
