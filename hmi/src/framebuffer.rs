//! An RGB565 frame buffer as an embedded-graphics draw target: the LTDC layer's memory on the
//! board, a `Vec` on the host. Row-major, one `u16` per pixel, [`crate::WIDTH`] x
//! [`crate::HEIGHT`].

use embedded_graphics::pixelcolor::raw::RawU16;
use embedded_graphics::pixelcolor::Rgb565;
use embedded_graphics::prelude::*;

use crate::{HEIGHT, PIXELS, WIDTH};

/// A whole-screen RGB565 buffer.
pub struct Framebuffer<'a> {
    pixels: &'a mut [u16],
}

/// The buffer is shorter than one screen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TooSmall {
    pub len: usize,
}

impl<'a> Framebuffer<'a> {
    /// Draws into `pixels` (at least [`PIXELS`] long).
    pub fn new(pixels: &'a mut [u16]) -> Result<Self, TooSmall> {
        if pixels.len() < PIXELS {
            return Err(TooSmall { len: pixels.len() });
        }
        Ok(Self {
            pixels: &mut pixels[..PIXELS],
        })
    }

    /// The pixels, RGB565, row-major.
    pub fn pixels(&self) -> &[u16] {
        self.pixels
    }
}

impl OriginDimensions for Framebuffer<'_> {
    fn size(&self) -> Size {
        Size::new(WIDTH, HEIGHT)
    }
}

impl DrawTarget for Framebuffer<'_> {
    type Color = Rgb565;
    type Error = core::convert::Infallible;

    fn draw_iter<I>(&mut self, pixels: I) -> Result<(), Self::Error>
    where
        I: IntoIterator<Item = Pixel<Self::Color>>,
    {
        for Pixel(p, color) in pixels {
            if p.x >= 0 && p.y >= 0 && (p.x as u32) < WIDTH && (p.y as u32) < HEIGHT {
                let i = p.y as usize * WIDTH as usize + p.x as usize;
                self.pixels[i] = RawU16::from(color).into_inner();
            }
        }
        Ok(())
    }

    fn clear(&mut self, color: Self::Color) -> Result<(), Self::Error> {
        self.pixels.fill(RawU16::from(color).into_inner());
        Ok(())
    }
}

/// The 8-bit RGB of an RGB565 pixel (bit replication, so white stays 255).
pub fn rgb888(pixel: u16) -> [u8; 3] {
    let r = ((pixel >> 11) & 0x1f) as u8;
    let g = ((pixel >> 5) & 0x3f) as u8;
    let b = (pixel & 0x1f) as u8;
    [
        (r << 3) | (r >> 2),
        (g << 2) | (g >> 4),
        (b << 3) | (b >> 2),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_graphics::primitives::{PrimitiveStyle, Rectangle};

    #[test]
    fn draws_clipped_and_converts() {
        let mut buf = [0u16; PIXELS];
        assert_eq!(
            Framebuffer::new(&mut [0u16; 10]).err(),
            Some(TooSmall { len: 10 })
        );
        let mut fb = Framebuffer::new(&mut buf).unwrap();
        Rectangle::new(Point::new(470, 262), Size::new(20, 20))
            .into_styled(PrimitiveStyle::with_fill(Rgb565::WHITE))
            .draw(&mut fb)
            .unwrap();
        let px = fb.pixels();
        assert_eq!(px[PIXELS - 1], 0xffff);
        assert_eq!(px[261 * WIDTH as usize + 479], 0);
        assert_eq!(rgb888(0xffff), [255, 255, 255]);
        assert_eq!(rgb888(0xf800), [255, 0, 0]);
        assert_eq!(rgb888(0x07e0), [0, 255, 0]);
    }
}
