//! The z-buffer rasterizer: projected triangles, binned into square tiles, each tile filled in
//! triangle order with barycentric colours and flat Lambert shading.
//!
//! **Determinism:** every tile is computed from the triangles that touch it, in their order in
//! the mesh, with the same arithmetic whichever thread runs it; the depth test keeps the first
//! triangle at equal depth. So the pixels do not depend on the number of threads.

use super::{Image, Rect, Rgb};
use rayon::prelude::*;

/// Tile side in pixels.
const TILE: u32 = 64;
/// Triangles per binning job.
const CHUNK: usize = 1 << 15;
/// The share of light every lit surface gets whatever its orientation.
pub const AMBIENT: f64 = 0.3;
/// The share of the Lambert term.
pub const DIFFUSE: f64 = 0.7;
/// The direction towards the light in view space (x right, y up, z towards the viewer): from
/// the upper left, in front; `(-1, 1, 2) / √6`.
pub const LIGHT: [f64; 3] = [-0.408_248_290_463_863, 0.408_248_290_463_863, 0.816_496_580_927_726];

/// The brightness factor of a triangle with view-space edge vectors `e1`, `e2` (two-sided:
/// a face turned away is lit as if it faced the viewer).
pub fn shade(e1: [f64; 3], e2: [f64; 3]) -> f64 {
    let mut n = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]];
    if n[2] < 0.0 {
        n = [-n[0], -n[1], -n[2]];
    }
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    if len == 0.0 {
        return AMBIENT;
    }
    let c = (n[0] * LIGHT[0] + n[1] * LIGHT[1] + n[2] * LIGHT[2]) / len;
    AMBIENT + DIFFUSE * c.max(0.0)
}

struct Tri {
    x: [f64; 3],
    y: [f64; 3],
    z: [f64; 3],
    area: f64,
    light: f32,
}

fn setup(p: &[[f32; 3]], t: [u32; 3]) -> Option<Tri> {
    let [a, b, c] = t.map(|i| p[i as usize]);
    let x = [a[0], b[0], c[0]].map(f64::from);
    let y = [a[1], b[1], c[1]].map(f64::from);
    let z = [a[2], b[2], c[2]].map(f64::from);
    let area = (x[1] - x[0]) * (y[2] - y[0]) - (y[1] - y[0]) * (x[2] - x[0]);
    if area == 0.0 || !area.is_finite() {
        return None;
    }
    // View space has y up: flip the rows.
    let e1 = [x[1] - x[0], y[0] - y[1], z[1] - z[0]];
    let e2 = [x[2] - x[0], y[0] - y[2], z[2] - z[0]];
    Some(Tri { x, y, z, area, light: shade(e1, e2) as f32 })
}

/// The pixel columns `lo..hi` whose centres lie within `[min, max]`, clipped to `[clip_lo, clip_hi)`.
fn span(min: f32, max: f32, clip_lo: u32, clip_hi: u32) -> Option<(u32, u32)> {
    let lo = (min - 0.5).ceil().max(clip_lo as f32);
    let hi = ((max - 0.5).floor() + 1.0).min(clip_hi as f32);
    if lo < hi { Some((lo as u32, hi as u32)) } else { None }
}

/// Draws the triangles into `img` within `clip`, over its current pixels, with the colour of
/// each vertex (or `solid`). `proj` holds the vertices in pixels: `x` right, `y` down (pixel
/// centres at `i + 0.5`), `z` towards the viewer at the same scale (larger is nearer).
pub fn rasterize(
    img: &mut Image,
    clip: Rect,
    proj: &[[f32; 3]],
    triangles: &[[u32; 3]],
    colors: Option<&[Rgb]>,
    solid: Rgb,
) {
    if clip.w == 0 || clip.h == 0 {
        return;
    }
    let tiles_x = clip.w.div_ceil(TILE);
    let tiles_y = clip.h.div_ceil(TILE);
    let ntiles = (tiles_x * tiles_y) as usize;
    let (cx1, cy1) = (clip.x + clip.w, clip.y + clip.h);
    // Bin: per chunk of triangles, per tile, the triangles whose pixel box meets the tile.
    let bins: Vec<Vec<Vec<u32>>> = triangles
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(ci, chunk)| {
            let mut b: Vec<Vec<u32>> = vec![Vec::new(); ntiles];
            for (j, t) in chunk.iter().enumerate() {
                let [a, bb, c] = t.map(|i| proj[i as usize]);
                let (xa, xb, xc) = (a[0], bb[0], c[0]);
                let (ya, yb, yc) = (a[1], bb[1], c[1]);
                let Some((x0, x1)) = span(xa.min(xb).min(xc), xa.max(xb).max(xc), clip.x, cx1) else {
                    continue;
                };
                let Some((y0, y1)) = span(ya.min(yb).min(yc), ya.max(yb).max(yc), clip.y, cy1) else {
                    continue;
                };
                let (tx0, tx1) = ((x0 - clip.x) / TILE, (x1 - 1 - clip.x) / TILE);
                let (ty0, ty1) = ((y0 - clip.y) / TILE, (y1 - 1 - clip.y) / TILE);
                for ty in ty0..=ty1 {
                    for tx in tx0..=tx1 {
                        b[(ty * tiles_x + tx) as usize].push((ci * CHUNK + j) as u32);
                    }
                }
            }
            b
        })
        .collect();
    let background = &*img;
    let tiles: Vec<(Rect, Vec<Rgb>)> = (0..ntiles)
        .into_par_iter()
        .map(|t| {
            let (tx, ty) = (t as u32 % tiles_x, t as u32 / tiles_x);
            let r = Rect {
                x: clip.x + tx * TILE,
                y: clip.y + ty * TILE,
                w: TILE.min(cx1 - (clip.x + tx * TILE)),
                h: TILE.min(cy1 - (clip.y + ty * TILE)),
            };
            let mut depth = vec![f64::NEG_INFINITY; (r.w * r.h) as usize];
            let mut pix: Vec<Rgb> =
                (r.y..r.y + r.h).flat_map(|y| (r.x..r.x + r.w).map(move |x| background.get(x, y))).collect();
            for chunk in &bins {
                for &ti in &chunk[t] {
                    let tri_v = triangles[ti as usize];
                    let Some(tri) = setup(proj, tri_v) else { continue };
                    draw(&tri, tri_v, r, colors, solid, &mut depth, &mut pix);
                }
            }
            (r, pix)
        })
        .collect();
    for (r, pix) in tiles {
        for row in 0..r.h {
            for col in 0..r.w {
                img.set(r.x + col, r.y + row, pix[(row * r.w + col) as usize]);
            }
        }
    }
}

fn draw(
    tri: &Tri,
    v: [u32; 3],
    r: Rect,
    colors: Option<&[Rgb]>,
    solid: Rgb,
    depth: &mut [f64],
    pix: &mut [Rgb],
) {
    let (x, y) = (&tri.x, &tri.y);
    let min = |a: f64, b: f64, c: f64| a.min(b).min(c) as f32;
    let max = |a: f64, b: f64, c: f64| a.max(b).max(c) as f32;
    let Some((x0, x1)) = span(min(x[0], x[1], x[2]), max(x[0], x[1], x[2]), r.x, r.x + r.w) else {
        return;
    };
    let Some((y0, y1)) = span(min(y[0], y[1], y[2]), max(y[0], y[1], y[2]), r.y, r.y + r.h) else {
        return;
    };
    let cols: Option<[[f32; 3]; 3]> = colors.map(|c| v.map(|i| c[i as usize].map(f32::from)));
    let solid_shaded = solid.map(|c| to_u8(f32::from(c) * tri.light));
    let positive = tri.area > 0.0;
    for py in y0..y1 {
        let cy = f64::from(py) + 0.5;
        for px in x0..x1 {
            let cx = f64::from(px) + 0.5;
            let w0 = (x[2] - x[1]) * (cy - y[1]) - (y[2] - y[1]) * (cx - x[1]);
            let w1 = (x[0] - x[2]) * (cy - y[2]) - (y[0] - y[2]) * (cx - x[2]);
            let w2 = (x[1] - x[0]) * (cy - y[0]) - (y[1] - y[0]) * (cx - x[0]);
            let inside = if positive {
                w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0
            } else {
                w0 <= 0.0 && w1 <= 0.0 && w2 <= 0.0
            };
            if !inside {
                continue;
            }
            let (b0, b1, b2) = (w0 / tri.area, w1 / tri.area, w2 / tri.area);
            let z = b0 * tri.z[0] + b1 * tri.z[1] + b2 * tri.z[2];
            let k = ((py - r.y) * r.w + (px - r.x)) as usize;
            if z <= depth[k] {
                continue;
            }
            depth[k] = z;
            pix[k] = match &cols {
                None => solid_shaded,
                Some(c) => {
                    let (b0, b1, b2) = (b0 as f32, b1 as f32, b2 as f32);
                    let ch = |i: usize| to_u8((b0 * c[0][i] + b1 * c[1][i] + b2 * c[2][i]) * tri.light);
                    [ch(0), ch(1), ch(2)]
                }
            };
        }
    }
}

/// Rounds a channel value to 8 bits (half up), clamped to 0..=255.
fn to_u8(v: f32) -> u8 {
    (v + 0.5).clamp(0.0, 255.0) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_face_towards_the_light_is_fully_lit_and_one_edge_on_gets_the_ambient_share() {
        // Normal (-1, 1, 2): towards the light.
        let n_light = shade([2.0, 0.0, 1.0], [0.0, 2.0, -1.0]);
        assert!((n_light - 1.0).abs() < 1e-12, "{n_light}");
        // Facing the viewer: cos = 2/√6.
        let front = shade([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        assert!((front - (AMBIENT + DIFFUSE * 2.0 / 6f64.sqrt())).abs() < 1e-12);
        // The same face seen from behind is lit the same (two-sided).
        assert_eq!(shade([0.0, 1.0, 0.0], [1.0, 0.0, 0.0]), front);
        // Normal (1, -1, 0) faces away from the light: ambient only.
        assert_eq!(shade([1.0, 1.0, 0.0], [0.0, 0.0, 1.0]), AMBIENT);
    }

    #[test]
    fn spans_take_the_pixels_whose_centres_are_inside() {
        assert_eq!(span(0.5, 2.5, 0, 10), Some((0, 3)));
        assert_eq!(span(0.6, 1.4, 0, 10), None);
        assert_eq!(span(0.6, 1.5, 0, 10), Some((1, 2)));
        assert_eq!(span(-5.0, 20.0, 2, 8), Some((2, 8)));
    }
}
