//! PNG encoding of a rendered screen (feature `png`, std): the golden-image tests and
//! `mb-host convert`'s `/hmi/dashboard` topic.

use std::vec::Vec;

use crate::framebuffer::rgb888;
use crate::screen::Screen;
use crate::{Framebuffer, HEIGHT, PIXELS, WIDTH};

/// Renders `screen` and encodes it as an 8-bit RGB PNG.
pub fn render_png(screen: &Screen) -> Vec<u8> {
    let mut pixels = std::vec![0u16; PIXELS];
    let mut fb = Framebuffer::new(&mut pixels).expect("the buffer is one screen long");
    // The frame buffer's error type is Infallible.
    let Ok(()) = crate::render::draw(screen, &mut fb);
    encode(&pixels)
}

/// RGB565 pixels (one screen, row-major) as an 8-bit RGB PNG.
pub fn encode(pixels: &[u16]) -> Vec<u8> {
    let mut rgb = Vec::with_capacity(pixels.len() * 3);
    for p in pixels {
        rgb.extend_from_slice(&rgb888(*p));
    }
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, WIDTH, HEIGHT);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        // Fast deflate: the dashboard is mostly flat colour, which compresses well anyway,
        // and convert encodes several images per second of ride.
        encoder.set_compression(png::Compression::Fast);
        // Writing into a Vec fails only on a size mismatch, which the buffer rules out.
        let mut writer = encoder.write_header().expect("PNG header into a Vec");
        writer
            .write_image_data(&rgb[..(WIDTH * HEIGHT * 3) as usize])
            .expect("one screen of RGB into a Vec");
    }
    out
}
