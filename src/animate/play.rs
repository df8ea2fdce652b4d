//! Playing a retroanimation without a viewer: the skinned, morphed mesh at any time `t`, as a
//! glTF viewer computes it from the written values — joint TRS interpolated LINEAR between
//! keyframes (rotations by spherical linear interpolation), morph weights LINEAR (a
//! reconstruction step's weight goes 0 → 1 over its step), then linear blend skinning — and the
//! PNG frames of `relic animate --frames`.
//!
//! **Determinism:** the arithmetic is `f64` + − × ÷ √ in a fixed order on the `f32` values the
//! file holds; the arc cosine and sines of the spherical interpolation come from `libm`.

use super::{AnimateError, D4, Trs, mul};
use crate::mesh::Mesh;
use crate::render::{Image, RenderOptions, Rgb, View};
use rayon::prelude::*;

/// What a viewer needs to play the retroanimation: the values written into the glTF file.
#[derive(Debug, Clone)]
pub struct Playback {
    /// Keyframe times (seconds).
    pub(super) times: Vec<f32>,
    /// Each joint's parent in the written hierarchy (`None`: a child of the root node).
    pub(super) parents: Vec<Option<usize>>,
    /// Each joint's TRS at each keyframe.
    pub(super) trs: Vec<Vec<Trs>>,
    /// Each joint's inverse bind matrix (column-major).
    pub(super) ibm: Vec<[f32; 16]>,
    /// Each glTF vertex's joints and weights.
    pub(super) influences: Vec<Vec<(u32, f32)>>,
    /// Each glTF vertex's bind position (mm).
    pub(super) bind: Vec<[f32; 3]>,
    /// The morph targets: the keyframe at which each reaches weight 1, and its sparse entries.
    pub(super) targets: Vec<super::MorphTarget>,
    /// The triangles of both primitives, as glTF vertex indices.
    pub(super) triangles: Vec<[u32; 3]>,
    /// Each glTF vertex's colour (sRGB), when the file has colours.
    pub(super) colors: Option<Vec<Rgb>>,
    /// Whether the colours are the tension map's, which frames draw as pictures of it do
    /// ([`crate::render::colors::tension_picture_color`]).
    pub(super) tension: bool,
    /// The final state's anatomical frame, which names the views of the frames.
    pub(super) axes: Option<crate::store::Axes>,
}

/// Spherical linear interpolation of unit quaternions `a` → `b` at `u` (the shorter way).
fn slerp(a: [f32; 4], b: [f32; 4], u: f64) -> [f64; 4] {
    let a = a.map(f64::from);
    let mut b = b.map(f64::from);
    let mut cos = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
    if cos < 0.0 {
        b = b.map(|v| -v);
        cos = -cos;
    }
    let (wa, wb) = if cos > 1.0 - 1e-9 {
        (1.0 - u, u)
    } else {
        let theta = libm::acos(cos.min(1.0));
        let s = libm::sin(theta);
        (libm::sin((1.0 - u) * theta) / s, libm::sin(u * theta) / s)
    };
    let q: [f64; 4] = std::array::from_fn(|i| wa * a[i] + wb * b[i]);
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if n > 0.0 { q.map(|v| v / n) } else { [0.0, 0.0, 0.0, 1.0] }
}

impl Playback {
    /// The animation's duration (the last keyframe's time).
    pub fn duration(&self) -> f64 {
        self.times.last().map_or(0.0, |&t| f64::from(t))
    }

    /// The keyframe interval holding `t` and the position in it: `(k, u)` with the value
    /// `(1 − u) · key k + u · key k+1` (clamped at both ends).
    fn locate(&self, t: f64) -> (usize, f64) {
        let n = self.times.len();
        if n < 2 || t <= f64::from(self.times[0]) {
            return (0, 0.0);
        }
        if t >= f64::from(self.times[n - 1]) {
            return (n - 2, 1.0);
        }
        let k = self.times.windows(2).position(|w| t < f64::from(w[1])).unwrap_or(n - 2);
        let (a, b) = (f64::from(self.times[k]), f64::from(self.times[k + 1]));
        (k, (t - a) / (b - a))
    }

    /// The mesh (millimetres, Z up: the root node's conversion left out) at time `t`, with the
    /// triangles of both primitives (those not yet open are collapsed to zero area).
    pub fn mesh_at(&self, t: f64) -> Result<Mesh, AnimateError> {
        let (k, u) = self.locate(t);
        let k1 = (k + 1).min(self.times.len().saturating_sub(1));
        let lerp = |a: f32, b: f32| f64::from(a) + (f64::from(b) - f64::from(a)) * u;
        // Joint matrices: global (relative to the root node) · inverse bind.
        let mut global: Vec<D4> = Vec::with_capacity(self.trs.len());
        for (i, keys) in self.trs.iter().enumerate() {
            let (a, b) = (keys[k], keys[k1]);
            let local = super::trs_matrix(
                std::array::from_fn(|c| lerp(a.t[c], b.t[c])),
                slerp(a.q, b.q, u),
                std::array::from_fn(|c| lerp(a.s[c], b.s[c])),
            );
            let g = match self.parents[i] {
                Some(p) => mul(&global[p], &local),
                None => local,
            };
            global.push(g);
        }
        let joints: Vec<D4> = global
            .iter()
            .zip(&self.ibm)
            .map(|(g, m)| {
                let ibm: D4 = std::array::from_fn(|c| std::array::from_fn(|r| f64::from(m[c * 4 + r])));
                mul(g, &ibm)
            })
            .collect();
        // Morph weights: 0 up to the keyframe before a target's, 1 from its own on.
        let weight = |key: usize| -> f64 {
            let at = |j: usize| if j >= key { 1.0 } else { 0.0 };
            at(k) + (at(k1) - at(k)) * u
        };
        let mut moved: Vec<[f64; 3]> = self.bind.iter().map(|p| p.map(f64::from)).collect();
        for (key, entries) in &self.targets {
            let w = weight(*key);
            if w == 0.0 {
                continue;
            }
            for (g, d) in entries {
                let p = &mut moved[*g as usize];
                for c in 0..3 {
                    p[c] += w * f64::from(d[c]);
                }
            }
        }
        let positions: Vec<[f32; 3]> = moved
            .par_iter()
            .zip(&self.influences)
            .map(|(x, inf)| {
                if joints.is_empty() {
                    return x.map(|v| v as f32);
                }
                let mut out = [0.0f64; 3];
                for &(j, w) in inf {
                    let m = &joints[j as usize];
                    let w = f64::from(w);
                    for r in 0..3 {
                        out[r] += w * (m[0][r] * x[0] + m[1][r] * x[1] + m[2][r] * x[2] + m[3][r]);
                    }
                }
                out.map(|v| v as f32)
            })
            .collect();
        Mesh::new(positions, self.triangles.clone())
            .map_err(|e| AnimateError::Invalid(format!("the animation at {t} s: {e}")))
    }

    /// The number of frames at `fps` frames per second: one at t = 0 and one every `1/fps`
    /// seconds up to the duration (`duration · fps + 1` when that is whole).
    pub fn frame_count(&self, fps: f64) -> usize {
        (self.duration() * fps + 1e-9).floor() as usize + 1
    }

    /// The frames at `fps` per second (frame `i` at t = i / fps), drawn with `opts` (its view,
    /// size and colours; the final state's `relic axes` name the view) in one framing that
    /// holds every keyframe, so the specimen does not jump. Colours are the file's (the final
    /// result's map), or the plain bone without one.
    pub fn frames(&self, fps: f64, opts: &RenderOptions) -> Result<Vec<Image>, AnimateError> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(AnimateError::Invalid(format!(
                "--fps {fps}: give a positive number of frames per second"
            )));
        }
        let opts = RenderOptions { axes: self.axes, ..opts.clone() };
        let keys: Vec<Mesh> =
            self.times.iter().map(|&t| self.mesh_at(f64::from(t))).collect::<Result<_, _>>()?;
        let refs: Vec<&Mesh> = keys.iter().collect();
        let framing = crate::render::fit_all(&refs, &opts, &[]);
        drop(keys);
        let o = RenderOptions { framing: Some(framing), ..opts };
        let lifted: Option<Vec<Rgb>> = match &self.colors {
            Some(cs) if self.tension => {
                Some(cs.iter().map(|&c| crate::render::colors::tension_picture_color(c)).collect())
            }
            _ => None,
        };
        let colors = lifted.as_deref().or(self.colors.as_deref());
        (0..self.frame_count(fps))
            .map(|i| {
                let m = self.mesh_at(i as f64 / fps)?;
                Ok(crate::render::render(&m, colors, &o))
            })
            .collect()
    }
}

/// The frames' default picture options: the iso view, 960×720, a scale bar, no caption.
pub fn frame_options() -> RenderOptions {
    RenderOptions { width: 960, height: 720, view: View::Iso, ..Default::default() }
}

/// The file name of frame `i`: `frame-00000.png`.
pub fn frame_name(i: usize) -> String {
    format!("frame-{i:05}.png")
}
