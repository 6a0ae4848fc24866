//! Figures as PNG bytes (no I/O): heatmap panels side by side with a colour bar and the goal
//! star.

use image::{ImageEncoder, Rgb, RgbImage};

use crate::env::Grid;
use crate::{Error, Result};

/// Viridis, sampled at 9 stops and linearly interpolated.
const VIRIDIS: [[u8; 3]; 9] = [
    [68, 1, 84],
    [71, 44, 122],
    [59, 81, 139],
    [44, 113, 142],
    [33, 144, 141],
    [39, 173, 129],
    [92, 200, 99],
    [170, 220, 50],
    [253, 231, 37],
];

/// The colour of `t` ∈ [0, 1] (clamped) on the viridis scale.
pub fn viridis(t: f32) -> [u8; 3] {
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let x = t * (VIRIDIS.len() - 1) as f32;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - i as f32;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    [0, 1, 2].map(|c| (f32::from(a[c]) * (1.0 - f) + f32::from(b[c]) * f).round() as u8)
}

const PANEL: u32 = 240;
const GAP: u32 = 12;
const BAR: u32 = 16;
const BLOCKED: Rgb<u8> = Rgb([90, 90, 90]);
const BACKGROUND: Rgb<u8> = Rgb([255, 255, 255]);

fn star_contains(px: f32, py: f32, cx: f32, cy: f32, r: f32) -> bool {
    // A five-pointed star as a polygon of 10 vertices; even-odd point-in-polygon.
    let pts: Vec<(f32, f32)> = (0..10)
        .map(|k| {
            let rad = if k % 2 == 0 { r } else { r * 0.45 };
            let a = -std::f32::consts::FRAC_PI_2 + k as f32 * std::f32::consts::PI / 5.0;
            (cx + rad * a.cos(), cy + rad * a.sin())
        })
        .collect();
    let mut inside = false;
    let mut j = pts.len() - 1;
    for i in 0..pts.len() {
        let ((xi, yi), (xj, yj)) = (pts[i], pts[j]);
        if (yi > py) != (yj > py) && px < (xj - xi) * (py - yi) / (yj - yi) + xi {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// Panels of per-cell values on `grid` (row-major, `None` drawn grey), each normalised to
/// [0, 1] by its own maximum, left to right, then a vertical colour bar (0 at the bottom, the
/// panel's maximum at the top); the goal (world units) is a white star with a black rim.
/// Cell (i, j) is drawn at column i, row j (x right, y down, as the env renders).
pub fn heatmap_panels(grid: &Grid, panels: &[Vec<Option<f32>>], goal: [f32; 2]) -> Result<Vec<u8>> {
    if panels.is_empty() || panels.iter().any(|p| p.len() != grid.width * grid.height) {
        return Err(Error::InvalidArgument(format!("each panel needs {} cells", grid.width * grid.height)));
    }
    let n = panels.len() as u32;
    let (w, h) = (n * PANEL + n * GAP + BAR + GAP, PANEL + 2 * GAP);
    let mut img = RgbImage::from_pixel(w, h, BACKGROUND);
    let scale = PANEL as f32 / grid.width.max(grid.height) as f32;
    let (gx, gy) = ((goal[0] - grid.x0) / grid.cell * scale, (goal[1] - grid.y0) / grid.cell * scale);
    for (p, vals) in panels.iter().enumerate() {
        let max = vals.iter().flatten().copied().fold(0f32, f32::max).max(1e-12);
        let ox = GAP + p as u32 * (PANEL + GAP);
        for y in 0..PANEL {
            for x in 0..PANEL {
                let (i, j) = ((x as f32 / scale) as usize, (y as f32 / scale) as usize);
                if i >= grid.width || j >= grid.height {
                    continue;
                }
                let (fx, fy) = (x as f32 + 0.5, y as f32 + 0.5);
                let c = if star_contains(fx, fy, gx, gy, 9.0) {
                    if star_contains(fx, fy, gx, gy, 6.5) {
                        Rgb([255, 255, 255])
                    } else {
                        Rgb([0, 0, 0])
                    }
                } else {
                    match vals[j * grid.width + i] {
                        Some(v) => Rgb(viridis(v / max)),
                        None => BLOCKED,
                    }
                };
                img.put_pixel(ox + x, GAP + y, c);
            }
        }
    }
    let bx = n * (PANEL + GAP) + GAP;
    for y in 0..PANEL {
        let c = Rgb(viridis(1.0 - y as f32 / (PANEL - 1) as f32));
        for x in 0..BAR {
            img.put_pixel(bx + x, GAP + y, c);
        }
    }
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(img.as_raw(), w, h, image::ExtendedColorType::Rgb8)
        .map_err(|e| Error::InvalidArgument(format!("cannot encode PNG: {e}")))?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_ends_and_clamps() {
        assert_eq!(viridis(0.0), VIRIDIS[0]);
        assert_eq!(viridis(1.0), VIRIDIS[8]);
        assert_eq!(viridis(7.0), VIRIDIS[8]);
        assert_eq!(viridis(f32::NAN), VIRIDIS[0]);
    }

    #[test]
    fn panels_decode_with_the_expected_size() {
        let grid = Grid { x0: 0.0, y0: 0.0, cell: 1.0, width: 4, height: 4 };
        let vals: Vec<Option<f32>> = (0..16).map(|k| (k != 5).then_some(k as f32)).collect();
        let png = heatmap_panels(&grid, &[vals.clone(), vals], [1.5, 1.5]).unwrap();
        let img = image::load_from_memory(&png).unwrap();
        assert_eq!((img.width(), img.height()), (2 * PANEL + 2 * GAP + BAR + GAP, PANEL + 2 * GAP));
        assert!(heatmap_panels(&grid, &[vec![None; 3]], [0.0, 0.0]).is_err());
    }
}
