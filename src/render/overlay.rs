//! What is drawn over the mesh: the caption, the scale bar and the legend.

use super::font::{self, GLYPH_H};
use super::{INK, Image, Layout, Legend, LegendBody, Rect, RenderOptions, Rgb};

/// Height of a line of text at scale `k`, with its spacing.
pub fn line_height(k: u32) -> u32 {
    (GLYPH_H + 2) * k
}

/// Side of a legend swatch.
fn swatch(k: u32) -> u32 {
    GLYPH_H * k
}

/// Width of the legend's colour bar.
fn ramp_width(k: u32) -> u32 {
    6 * k
}

/// Height of the legend's colour bar.
pub fn ramp_height(k: u32) -> u32 {
    40 * k
}

/// The width of the legend's content (without padding).
pub fn legend_width(l: &Legend, k: u32) -> u32 {
    let title = font::text_width(&l.title, k);
    let body = match &l.body {
        LegendBody::Swatches(items) => {
            items.iter().map(|(_, t)| swatch(k) + 2 * k + font::text_width(t, k)).max().unwrap_or(0)
        }
        LegendBody::Ramp { labels, .. } => {
            ramp_width(k) + 4 * k + labels.iter().map(|(_, t)| font::text_width(t, k)).max().unwrap_or(0)
        }
    };
    title.max(body)
}

fn text(img: &mut Image, clip: Rect, x: i64, y: i64, k: u32, s: &str, c: Rgb) {
    font::for_each_pixel(s, x, y, k, |px, py| {
        if clip.contains(px, py) && px < i64::from(img.width) && py < i64::from(img.height) {
            img.set(px as u32, py as u32, c);
        }
    });
}

fn rect_in(img: &mut Image, clip: Rect, x: i64, y: i64, w: i64, h: i64, c: Rgb) {
    for py in y.max(0)..y + h {
        for px in x.max(0)..x + w {
            if clip.contains(px, py) && px < i64::from(img.width) && py < i64::from(img.height) {
                img.set(px as u32, py as u32, c);
            }
        }
    }
}

fn outline(img: &mut Image, clip: Rect, x: i64, y: i64, w: i64, h: i64, c: Rgb) {
    rect_in(img, clip, x - 1, y - 1, w + 2, 1, c);
    rect_in(img, clip, x - 1, y + h, w + 2, 1, c);
    rect_in(img, clip, x - 1, y, 1, h, c);
    rect_in(img, clip, x + w, y, 1, h, c);
}

/// A round length for a scale bar at most `max_mm` long: 1, 2 or 5 times a power of ten, with
/// its label ("10 mm", "0.5 mm").
pub fn round_length(max_mm: f64) -> Option<(f64, String)> {
    if !(max_mm.is_finite() && max_mm > 0.0) {
        return None;
    }
    // p = 10^e with p ≤ max_mm < 10 p, found by exact steps from 1.
    let (mut p, mut e) = (1.0f64, 0i32);
    while p * 10.0 <= max_mm && e < 30 {
        p *= 10.0;
        e += 1;
    }
    while p > max_mm && e > -30 {
        p /= 10.0;
        e -= 1;
    }
    let m = [5u32, 2, 1].into_iter().find(|&m| f64::from(m) * p <= max_mm)?;
    let label = if e >= 0 {
        format!("{m}{} mm", "0".repeat(e as usize))
    } else {
        format!("0.{}{m} mm", "0".repeat((-e - 1) as usize))
    };
    Some((f64::from(m) * p, label))
}

/// Draws the caption, scale bar and legend of `opts` with `scale` pixels per millimetre.
pub fn draw(img: &mut Image, opts: &RenderOptions, lay: &Layout, scale: f64) {
    let k = lay.k;
    let pad = 4 * k;
    let line = line_height(k);
    if let (Some(r), Some(c)) = (lay.caption, &opts.caption) {
        text(img, r, i64::from(pad), i64::from(pad), k, c, INK);
    }
    if let Some(r) = lay.bar {
        if let Some((mm, label)) = round_length(f64::from(lay.draw.w) * 0.25 / scale) {
            let len = (mm * scale).round() as i64;
            let (x, y) = (i64::from(lay.draw.x), i64::from(r.y + pad));
            text(img, r, x, y, k, &label, INK);
            let by = y + i64::from(line + 2 * k);
            let t = i64::from(k.max(1)) * 2;
            rect_in(img, r, x, by, len, t, INK);
            rect_in(img, r, x, by - t, t.div_euclid(2).max(1), 3 * t, INK);
            rect_in(img, r, x + len - t.div_euclid(2).max(1), by - t, t.div_euclid(2).max(1), 3 * t, INK);
        }
    }
    if let (Some(r), Some(l)) = (lay.legend, &opts.legend) {
        let (x, mut y) = (i64::from(r.x + pad), i64::from(r.y + pad));
        text(img, r, x, y, k, &l.title, INK);
        y += i64::from(line);
        match &l.body {
            LegendBody::Swatches(items) => {
                let rows = (r.h.saturating_sub(2 * pad) / line).saturating_sub(1) as usize;
                let shown = if items.len() > rows { rows.saturating_sub(1) } else { items.len() };
                let s = i64::from(swatch(k));
                for (c, t) in &items[..shown] {
                    rect_in(img, r, x, y, s, s, *c);
                    outline(img, r, x, y, s, s, INK);
                    text(img, r, x + s + 2 * i64::from(k), y, k, t, INK);
                    y += i64::from(line);
                }
                if shown < items.len() {
                    text(img, r, x, y, k, &format!("... {} more", items.len() - shown), INK);
                }
            }
            LegendBody::Ramp { samples, labels } => {
                if samples.is_empty() {
                    return;
                }
                let (bw, bh) = (i64::from(ramp_width(k)), i64::from(ramp_height(k)));
                // Leave half a line above the bar so the top label fits.
                let top = y + i64::from(line) / 2;
                let n = samples.len() as i64;
                for row in 0..bh {
                    // Row 0 is the high end.
                    let t = if bh > 1 { (bh - 1 - row) as f64 / (bh - 1) as f64 } else { 1.0 };
                    let i = ((t * (n - 1) as f64).round() as i64).clamp(0, n - 1);
                    rect_in(img, r, x, top + row, bw, 1, samples[i as usize]);
                }
                outline(img, r, x, top, bw, bh, INK);
                for (pos, t) in labels {
                    let cy = top + ((1.0 - pos.clamp(0.0, 1.0)) * (bh - 1) as f64).round() as i64;
                    let ty = cy - i64::from(GLYPH_H * k) / 2;
                    rect_in(img, r, x + bw, cy, 2 * i64::from(k), 1, INK);
                    text(img, r, x + bw + 4 * i64::from(k), ty, k, t, INK);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scale_bars_are_round_lengths() {
        assert_eq!(round_length(37.0), Some((20.0, "20 mm".to_string())));
        assert_eq!(round_length(9.99), Some((5.0, "5 mm".to_string())));
        assert_eq!(round_length(10.0), Some((10.0, "10 mm".to_string())));
        assert_eq!(round_length(1.5), Some((1.0, "1 mm".to_string())));
        assert_eq!(round_length(0.7).map(|x| x.1), Some("0.5 mm".to_string()));
        assert_eq!(round_length(0.03).map(|x| x.1), Some("0.02 mm".to_string()));
        assert_eq!(round_length(260.0).map(|x| x.1), Some("200 mm".to_string()));
        assert_eq!(round_length(0.0), None);
        assert_eq!(round_length(f64::INFINITY), None);
    }
}
