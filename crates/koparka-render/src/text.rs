//! Text and the colour legend drawn into a finished picture on the CPU, with the Hack monospace font egui ships.

use std::cell::RefCell;
use std::collections::HashMap;
use std::rc::Rc;
use std::sync::OnceLock;

use ab_glyph::{Font, FontRef, PxScale, ScaleFont};
use image::RgbaImage;

use koparka_record::style::{Rgba as Colour, srgb8};

/// The font, its tables read once a process.
fn font() -> Option<&'static FontRef<'static>> {
    static FONT: OnceLock<Option<FontRef<'static>>> = OnceLock::new();
    FONT.get_or_init(|| FontRef::try_from_slice(epaint_default_fonts::HACK_REGULAR).ok()).as_ref()
}

/// Pen positions are taken to a quarter of a pixel, so that a glyph is rasterised once per
/// character, size and offset and then only blended: a caption's outlines, traced afresh for
/// every picture, were most of its 2 ms.
const SUBPIXEL: f32 = 4.0;
/// More glyphs than any set of captions needs; past it the cache starts again.
const MAX_GLYPHS: usize = 4096;
/// The largest text drawn, in pixels: far above any caption's (22 at most), and small enough
/// that a cached glyph's coverage stays a few hundred kilobytes.
const MAX_SIZE_PX: f32 = 512.0;

/// One glyph's coverage (0–255), `left`, `top` from the whole pixel its pen is in.
struct Raster {
    left: i64,
    top: i64,
    width: usize,
    coverage: Vec<u8>,
}

type GlyphKey = (char, u32, u8, u8);

thread_local! {
    static GLYPHS: RefCell<HashMap<GlyphKey, Option<Rc<Raster>>>> = RefCell::new(HashMap::new());
}

/// `v` as a whole pixel and a count of quarters (0–3).
fn split(v: f32) -> (i64, u8) {
    let q = (v * SUBPIXEL).round() as i64;
    (q.div_euclid(SUBPIXEL as i64), q.rem_euclid(SUBPIXEL as i64) as u8)
}

/// `ch` at `size` with its pen `qx`, `qy` quarters into its pixel; `None` for a glyph with no outline (a space).
fn raster(f: &FontRef<'static>, ch: char, size: f32, qx: u8, qy: u8) -> Option<Rc<Raster>> {
    let key = (ch, size.to_bits(), qx, qy);
    GLYPHS.with_borrow_mut(|cache| {
        if let Some(r) = cache.get(&key) {
            return r.clone();
        }
        if cache.len() >= MAX_GLYPHS {
            cache.clear();
        }
        let at = ab_glyph::point(qx as f32 / SUBPIXEL, qy as f32 / SUBPIXEL);
        let r = f.outline_glyph(f.glyph_id(ch).with_scale_and_position(PxScale::from(size), at)).map(|outline| {
            let b = outline.px_bounds();
            let (width, height) = (b.width() as usize, b.height() as usize);
            let mut coverage = vec![0u8; width * height];
            outline.draw(|gx, gy, c| {
                if let Some(p) = coverage.get_mut(gy as usize * width + gx as usize) {
                    *p = (c.clamp(0.0, 1.0) * 255.0).round() as u8;
                }
            });
            Rc::new(Raster { left: b.min.x as i64, top: b.min.y as i64, width, coverage })
        });
        cache.insert(key, r.clone());
        r
    })
}

/// `c` over one pixel's sRGB bytes, `alpha` opaque (in 1/255ths, integer: a caption panel is ~10⁵ pixels).
fn blend_pixel(p: &mut [u8], c: [u8; 3], alpha: u16) {
    for k in 0..3 {
        p[k] = ((p[k] as u16 * (255 - alpha) + c[k] as u16 * alpha + 127) / 255) as u8;
    }
}

/// `c` over the pixel at (`x`, `y`), `alpha` 255ths opaque; nothing outside the picture.
fn blend(img: &mut RgbaImage, x: i64, y: i64, c: [u8; 3], alpha: u16) {
    if x < 0 || y < 0 || x >= img.width() as i64 || y >= img.height() as i64 {
        return;
    }
    blend_pixel(&mut img.get_pixel_mut(x as u32, y as u32).0, c, alpha.min(255));
}

/// Width in pixels of `text` at `size`.
pub fn width(text: &str, size: f32) -> f32 {
    let Some(f) = font() else { return 0.0 };
    let f = f.as_scaled(PxScale::from(size));
    text.chars().map(|ch| f.h_advance(f.glyph_id(ch))).sum()
}

/// Draws `text` with its top left at (`x`, `y`); nothing for a size that is not between 0 and
/// `MAX_SIZE_PX`.
pub fn draw(img: &mut RgbaImage, x: f32, y: f32, size: f32, text: &str, colour: [u8; 3]) {
    let Some(f) = font() else { return };
    if !(size > 0.0 && size <= MAX_SIZE_PX) {
        return;
    }
    let scaled = f.as_scaled(PxScale::from(size));
    let mut pen = x;
    let (py, qy) = split(y + scaled.ascent());
    for ch in text.chars() {
        let (px, qx) = split(pen);
        pen += scaled.h_advance(scaled.glyph_id(ch));
        let Some(r) = raster(f, ch, size, qx, qy) else { continue };
        for (gy, row) in r.coverage.chunks_exact(r.width.max(1)).enumerate() {
            for (gx, &c) in row.iter().enumerate() {
                if c > 0 {
                    blend(img, px + r.left + gx as i64, py + r.top + gy as i64, colour, c as u16);
                }
            }
        }
    }
}

/// A filled rectangle, `alpha` opaque.
pub fn panel(img: &mut RgbaImage, x: f32, y: f32, w: f32, h: f32, colour: [u8; 3], alpha: f32) {
    let (width, height) = (img.width() as usize, img.height() as usize);
    let (x0, x1) = ((x.max(0.0) as usize).min(width), ((x + w).max(0.0) as usize).min(width));
    let (y0, y1) = ((y.max(0.0) as usize).min(height), ((y + h).max(0.0) as usize).min(height));
    let a = (alpha.clamp(0.0, 1.0) * 255.0).round() as u16;
    for row in img.chunks_exact_mut(4 * width).take(y1).skip(y0) {
        for p in row[4 * x0..4 * x1].chunks_exact_mut(4) {
            blend_pixel(p, colour, a);
        }
    }
}

/// Lines of text on a light panel at the top left, sized to the picture.
pub fn caption(img: &mut RgbaImage, lines: &[String]) {
    let size = (img.height() as f32 / 34.0).clamp(9.0, 22.0);
    let pad = 0.5 * size;
    let w = lines.iter().map(|l| width(l, size)).fold(0.0, f32::max) + 2.0 * pad;
    let h = lines.len() as f32 * 1.25 * size + 2.0 * pad;
    panel(img, 0.0, 0.0, w, h, [255, 255, 255], 0.82);
    for (i, l) in lines.iter().enumerate() {
        draw(img, pad, pad + i as f32 * 1.25 * size, size, l, [20, 20, 24]);
    }
}

/// A horizontal colour bar at the bottom left, `colour(x)` for x from −1 to 1, labelled.
pub fn legend(img: &mut RgbaImage, title: &str, low: &str, high: &str, colour: impl Fn(f64) -> Colour) {
    let size = (img.height() as f32 / 40.0).clamp(8.0, 18.0);
    let (bar_w, bar_h) = ((img.width() as f32 * 0.22).max(60.0), 0.8 * size);
    let pad = 0.5 * size;
    let (x0, h) = (pad, 2.0 * pad + 2.4 * size + bar_h);
    let y0 = img.height() as f32 - h;
    let text_w = width(title, size).max(bar_w + width(high, size) * 0.5);
    panel(img, 0.0, y0, text_w + 3.0 * pad, h, [255, 255, 255], 0.82);
    draw(img, x0, y0 + pad, size, title, [20, 20, 24]);
    let by = y0 + pad + 1.2 * size;
    for i in 0..bar_w as i64 {
        // The bar shows the colours as the lit shader writes them: encoded to sRGB.
        let rgb = srgb8(colour(2.0 * i as f64 / bar_w as f64 - 1.0));
        for j in 0..bar_h as i64 {
            blend(img, (x0 + i as f32) as i64, (by + j as f32) as i64, rgb, 255);
        }
    }
    let ly = by + bar_h + 0.1 * size;
    draw(img, x0, ly, size, low, [20, 20, 24]);
    draw(img, x0 + bar_w - width(high, size), ly, size, high, [20, 20, 24]);
    let zero = "0";
    draw(img, x0 + 0.5 * (bar_w - width(zero, size)), ly, size, zero, [20, 20, 24]);
}
