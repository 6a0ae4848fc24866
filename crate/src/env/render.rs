//! Anti-aliased, deterministic software rasterisation into an RGBA buffer.
//!
//! Shapes are drawn with exact box-filter coverage (axis-aligned rectangles) or a one-pixel
//! signed-distance ramp (discs, rotated boxes), so edges are smooth and identical natively and in
//! wasm: only `+ − × ÷ sqrt` and `libm::expf` are used per pixel.

/// An RGB colour.
pub type Rgb = [u8; 3];

/// The larger of two finite values. `f32::max` ignores NaN, which wasm's `f32.max` does not, so
/// wasm compiles it to a call to libm's `fmaxf` (its share of a grid encode: docs/performance.md,
/// *rendering*); a comparison is one select. Only ±0 may come out
/// differently, which no pixel can tell.
#[inline]
fn max(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

/// The smaller of two finite values (see [`max`]).
#[inline]
fn min(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

/// A square canvas showing the world rectangle `[x0, x0 + extent] × [y0, y0 + extent]`, with x to
/// the right and y downwards, composited in f32 and quantised once at the end.
pub struct Canvas {
    size: usize,
    /// Pixels per world unit.
    scale: f32,
    x0: f32,
    y0: f32,
    rgb: Vec<f32>,
}

/// One oriented box: centre, half extents, and the rotation's cosine and sine.
#[derive(Clone, Copy, Debug)]
pub struct OrientedBox {
    /// Centre x in world units.
    pub cx: f32,
    /// Centre y in world units.
    pub cy: f32,
    /// Half width along the box's own x axis.
    pub hx: f32,
    /// Half height along the box's own y axis.
    pub hy: f32,
    /// cos of the box's rotation.
    pub cos: f32,
    /// sin of the box's rotation.
    pub sin: f32,
}

impl OrientedBox {
    /// Signed distance from a world point to the box (negative inside).
    pub fn signed_distance(&self, x: f32, y: f32) -> f32 {
        let (dx, dy) = (x - self.cx, y - self.cy);
        let lx = (self.cos * dx + self.sin * dy).abs() - self.hx;
        let ly = (-self.sin * dx + self.cos * dy).abs() - self.hy;
        let (ox, oy) = (max(lx, 0.0), max(ly, 0.0));
        (ox * ox + oy * oy).sqrt() + min(max(lx, ly), 0.0)
    }

    /// Bounding radius around the centre.
    fn radius(&self) -> f32 {
        (self.hx * self.hx + self.hy * self.hy).sqrt()
    }
}

impl Canvas {
    /// A canvas of `size × size` pixels over a square world region, filled with `background`.
    pub fn new(size: usize, x0: f32, y0: f32, extent: f32, background: Rgb) -> Self {
        let mut rgb = vec![0.0; size * size * 3];
        for px in rgb.chunks_exact_mut(3) {
            px.copy_from_slice(&background.map(f32::from));
        }
        Canvas { size, scale: size as f32 / extent, x0, y0, rgb }
    }

    /// Side length in pixels.
    pub fn size(&self) -> usize {
        self.size
    }

    #[inline]
    fn blend(&mut self, i: usize, j: usize, color: Rgb, alpha: f32) {
        if alpha <= 0.0 {
            return;
        }
        let a = min(alpha, 1.0);
        let p = &mut self.rgb[(j * self.size + i) * 3..][..3];
        for k in 0..3 {
            p[k] += (f32::from(color[k]) - p[k]) * a;
        }
    }

    /// Pixel range `[lo, hi)` covering world interval `[a, b]` along one axis.
    fn span(&self, a: f32, b: f32, origin: f32) -> (usize, usize) {
        let lo = ((a - origin) * self.scale).floor().max(0.0) as usize;
        let hi = (((b - origin) * self.scale).ceil().max(0.0) as usize).min(self.size);
        (lo.min(self.size), hi)
    }

    /// An axis-aligned rectangle, with exact area coverage at its edges.
    pub fn rect(&mut self, x0: f32, y0: f32, x1: f32, y1: f32, color: Rgb) {
        self.disjoint_rects(&[[x0, y0, x1, y1]], color);
    }

    /// The union of disjoint axis-aligned rectangles `(x0, y0, x1, y1)`: coverages add up
    /// before one blend, so shared edges (a maze's wall cells) leave no seams.
    pub fn disjoint_rects(&mut self, rects: &[[f32; 4]], color: Rgb) {
        let mut cover = vec![0.0f32; self.size * self.size];
        for &[x0, y0, x1, y1] in rects {
            let (px0, px1) = ((x0 - self.x0) * self.scale, (x1 - self.x0) * self.scale);
            let (py0, py1) = ((y0 - self.y0) * self.scale, (y1 - self.y0) * self.scale);
            let (i0, i1) = self.span(x0, x1, self.x0);
            let (j0, j1) = self.span(y0, y1, self.y0);
            for j in j0..j1 {
                let cy = (min(py1, j as f32 + 1.0) - max(py0, j as f32)).clamp(0.0, 1.0);
                for i in i0..i1 {
                    let cx = (min(px1, i as f32 + 1.0) - max(px0, i as f32)).clamp(0.0, 1.0);
                    cover[j * self.size + i] += cx * cy;
                }
            }
        }
        for j in 0..self.size {
            for i in 0..self.size {
                self.blend(i, j, color, cover[j * self.size + i]);
            }
        }
    }

    /// A filled disc of radius `r` (world units).
    pub fn disc(&mut self, cx: f32, cy: f32, r: f32, color: Rgb) {
        let (i0, i1) = self.span(cx - r - 1.0 / self.scale, cx + r + 1.0 / self.scale, self.x0);
        let (j0, j1) = self.span(cy - r - 1.0 / self.scale, cy + r + 1.0 / self.scale, self.y0);
        let rp = r * self.scale;
        let (pcx, pcy) = ((cx - self.x0) * self.scale, (cy - self.y0) * self.scale);
        for j in j0..j1 {
            for i in i0..i1 {
                let (dx, dy) = (i as f32 + 0.5 - pcx, j as f32 + 0.5 - pcy);
                let d = (dx * dx + dy * dy).sqrt();
                self.blend(i, j, color, (rp - d + 0.5).clamp(0.0, 1.0));
            }
        }
    }

    /// A disc outline of radius `r` and stroke `w` (world units).
    pub fn ring(&mut self, cx: f32, cy: f32, r: f32, w: f32, color: Rgb) {
        let ext = r + w + 1.0 / self.scale;
        let (i0, i1) = self.span(cx - ext, cx + ext, self.x0);
        let (j0, j1) = self.span(cy - ext, cy + ext, self.y0);
        let (rp, wp) = (r * self.scale, 0.5 * w * self.scale);
        let (pcx, pcy) = ((cx - self.x0) * self.scale, (cy - self.y0) * self.scale);
        for j in j0..j1 {
            for i in i0..i1 {
                let (dx, dy) = (i as f32 + 0.5 - pcx, j as f32 + 0.5 - pcy);
                let d = ((dx * dx + dy * dy).sqrt() - rp).abs();
                self.blend(i, j, color, (wp - d + 0.5).clamp(0.0, 1.0));
            }
        }
    }

    /// A Gaussian dot: colour weight `exp(−d² / 2σ²)`, cut off at 4σ.
    pub fn gaussian(&mut self, cx: f32, cy: f32, sigma: f32, color: Rgb) {
        let ext = 4.0 * sigma;
        let (i0, i1) = self.span(cx - ext, cx + ext, self.x0);
        let (j0, j1) = self.span(cy - ext, cy + ext, self.y0);
        let sp = sigma * self.scale;
        let inv = 1.0 / (2.0 * sp * sp);
        let (pcx, pcy) = ((cx - self.x0) * self.scale, (cy - self.y0) * self.scale);
        for j in j0..j1 {
            for i in i0..i1 {
                let (dx, dy) = (i as f32 + 0.5 - pcx, j as f32 + 0.5 - pcy);
                self.blend(i, j, color, libm::expf(-(dx * dx + dy * dy) * inv));
            }
        }
    }

    /// The union of oriented boxes in one colour (coverage is the max over the boxes, so the
    /// seams of a compound shape do not show).
    pub fn boxes(&mut self, boxes: &[OrientedBox], color: Rgb) {
        for (n, b) in boxes.iter().enumerate() {
            let ext = b.radius() + 1.0 / self.scale;
            let (i0, i1) = self.span(b.cx - ext, b.cx + ext, self.x0);
            let (j0, j1) = self.span(b.cy - ext, b.cy + ext, self.y0);
            for j in j0..j1 {
                for i in i0..i1 {
                    let x = self.x0 + (i as f32 + 0.5) / self.scale;
                    let y = self.y0 + (j as f32 + 0.5) / self.scale;
                    let cover = |o: &OrientedBox| (0.5 - o.signed_distance(x, y) * self.scale).clamp(0.0, 1.0);
                    // Each pixel is painted once, by the first box that reaches it.
                    if boxes[..n].iter().any(|o| cover(o) > 0.0) {
                        continue;
                    }
                    let a = boxes.iter().map(cover).fold(0.0, max);
                    self.blend(i, j, color, a);
                }
            }
        }
    }

    /// The finished frame as RGBA bytes, row-major, opaque.
    pub fn into_rgba(self) -> Vec<u8> {
        let mut out = vec![255u8; self.size * self.size * 4];
        for (o, p) in out.chunks_exact_mut(4).zip(self.rgb.chunks_exact(3)) {
            // `as` saturates (NaN → 0): the same bytes as clamping to [0, 255] first.
            for k in 0..3 {
                o[k] = (p[k] + 0.5) as u8;
            }
        }
        out
    }
}

/// Drops the alpha channel of an RGBA frame (model inputs and datasets are RGB).
pub fn rgba_to_rgb(rgba: &[u8]) -> Vec<u8> {
    rgba.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test;

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn rect_edges_are_antialiased_by_area() {
        let mut c = Canvas::new(4, 0.0, 0.0, 4.0, [255, 255, 255]);
        c.rect(0.0, 0.0, 1.5, 4.0, [0, 0, 0]);
        let px = c.into_rgba();
        assert_eq!(px[0], 0); // fully covered
        assert_eq!(px[4], 128); // half covered: 255 * 0.5 rounds to 128
        assert_eq!(px[8], 255); // uncovered
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn disc_is_drawn_where_it_is() {
        let mut c = Canvas::new(16, 0.0, 0.0, 16.0, [255, 255, 255]);
        c.disc(8.0, 8.0, 3.0, [0, 200, 0]);
        let px = c.into_rgba();
        let at = |i: usize, j: usize| &px[(j * 16 + i) * 4..][..3];
        assert_eq!(at(8, 8), &[0, 200, 0]);
        assert_eq!(at(0, 0), &[255, 255, 255]);
    }
}
