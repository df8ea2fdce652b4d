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

/// `text` broken into lines at most `max_w` pixels wide at scale `k`: at each `\n`, and
/// between words; a word wider than `max_w` is broken between characters. No character is left
/// out (a line holds at least one, even when one is wider than `max_w`).
pub fn wrap(text: &str, max_w: u32, k: u32) -> Vec<String> {
    let per_line = ((max_w + (font::ADVANCE - font::GLYPH_W) * k) / (font::ADVANCE * k)).max(1) as usize;
    let mut lines = Vec::new();
    for para in text.split('\n') {
        let mut cur = String::new();
        let mut cur_n = 0usize;
        for word in para.split_whitespace() {
            let mut chars: Vec<char> = word.chars().collect();
            if cur_n > 0 && cur_n + 1 + chars.len() <= per_line {
                cur.push(' ');
                cur.extend(chars.iter());
                cur_n += 1 + chars.len();
                continue;
            }
            if cur_n > 0 {
                lines.push(std::mem::take(&mut cur));
            }
            while chars.len() > per_line {
                let rest = chars.split_off(per_line);
                lines.push(chars.into_iter().collect());
                chars = rest;
            }
            cur_n = chars.len();
            cur = chars.into_iter().collect();
        }
        lines.push(cur);
    }
    lines
}

/// The height of `n` lines of text, from the top of the first glyph to the bottom of the last.
fn block_height(n: usize, k: u32) -> i64 {
    if n == 0 { 0 } else { n as i64 * i64::from(line_height(k)) - 2 * i64::from(k) }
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
        legend(img, r, k, l);
    }
}

/// Draws legend `l` in the column `r`, every text wrapped to the column's width.
fn legend(img: &mut Image, r: Rect, k: u32, l: &Legend) {
    let pad = 4 * k;
    let line = i64::from(line_height(k));
    let inner = r.w.saturating_sub(2 * pad);
    let (x, mut y) = (i64::from(r.x + pad), i64::from(r.y + pad));
    let bottom = i64::from(r.y + r.h) - i64::from(pad);
    for t in wrap(&l.title, inner, k) {
        text(img, r, x, y, k, &t, INK);
        y += line;
    }
    match &l.body {
        LegendBody::Swatches(items) => {
            let s = i64::from(swatch(k));
            let label_x = x + s + 2 * i64::from(k);
            let label_w = inner.saturating_sub(swatch(k) + 2 * k);
            for (i, (c, t)) in items.iter().enumerate() {
                let lines = wrap(t, label_w, k);
                let more = if i + 1 < items.len() { line } else { 0 };
                if i > 0 && y + lines.len() as i64 * line + more > bottom {
                    for m in wrap(&format!("... {} more", items.len() - i), inner, k) {
                        text(img, r, x, y, k, &m, INK);
                        y += line;
                    }
                    break;
                }
                rect_in(img, r, x, y, s, s, *c);
                outline(img, r, x, y, s, s, INK);
                for t in lines {
                    text(img, r, label_x, y, k, &t, INK);
                    y += line;
                }
            }
        }
        LegendBody::Ramp { samples, labels } => {
            if samples.is_empty() {
                return;
            }
            let bw = i64::from(ramp_width(k));
            let label_x = x + bw + 4 * i64::from(k);
            let label_w = inner.saturating_sub(ramp_width(k) + 4 * k);
            let mut wrapped: Vec<(f64, Vec<String>)> =
                labels.iter().map(|(p, t)| (p.clamp(0.0, 1.0), wrap(t, label_w, k))).collect();
            // From the high end (top) down.
            wrapped.sort_by(|a, b| b.0.total_cmp(&a.0));
            let half = |n: usize| block_height(n, k) / 2;
            // The bar is tall enough that neighbouring labels, centred on their positions, keep
            // a gap of 2k, and starts low enough that the top label clears the title.
            let mut bh = i64::from(ramp_height(k));
            for w in wrapped.windows(2) {
                let dp = w[0].0 - w[1].0;
                let need = half(w[0].1.len()) + half(w[1].1.len()) + 2 * i64::from(k);
                if dp > 0.0 {
                    bh = bh.max((need as f64 / dp).ceil() as i64 + 1);
                }
            }
            let top_label =
                wrapped.first().map_or(0, |(p, t)| half(t.len()) - ((1.0 - p) * (bh - 1) as f64) as i64);
            let top = y + (line / 2).max(top_label);
            let n = samples.len() as i64;
            for row in 0..bh {
                // Row 0 is the high end.
                let t = if bh > 1 { (bh - 1 - row) as f64 / (bh - 1) as f64 } else { 1.0 };
                let i = ((t * (n - 1) as f64).round() as i64).clamp(0, n - 1);
                rect_in(img, r, x, top + row, bw, 1, samples[i as usize]);
            }
            outline(img, r, x, top, bw, bh, INK);
            for (pos, lines) in &wrapped {
                let cy = top + ((1.0 - pos) * (bh - 1) as f64).round() as i64;
                rect_in(img, r, x + bw, cy, 2 * i64::from(k), 1, INK);
                let mut ty = cy - half(lines.len());
                for t in lines {
                    text(img, r, label_x, ty, k, t, INK);
                    ty += line;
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
