//! Pictures of results with no GPU and no display: a software z-buffer rasterizer
//! (orthographic, per-vertex colours interpolated, flat Lambert shading with a fixed light),
//! views named in the anatomical frame of `relic axes`, a scale bar in millimetres, a legend,
//! and deterministic PNG bytes.
//!
//! **Determinism:** projection uses `f64` + − × ÷ √ only; the sines and cosines of a view's
//! azimuth and elevation come from the `libm` crate, never the platform's. The rasterizer's
//! tiles are independent and each is filled in triangle order (see [`raster`]), so the same
//! mesh and options give the same pixels — and, through [`encode_png`], the same bytes — on any
//! machine and with any number of threads.

pub mod colors;
pub mod font;
mod overlay;
pub mod raster;

pub use colors::{ColorSpec, Legend, LegendBody, Rgb};

use crate::mesh::Mesh;
use crate::store::Axes;
use rayon::prelude::*;

/// The plain bone colour of a result without a colour map.
pub const BONE: Rgb = [227, 218, 201];
/// The background.
pub const BACKGROUND: Rgb = [255, 255, 255];
/// Text, scale bar and outlines.
pub const INK: Rgb = [40, 40, 40];
/// The largest width or height accepted by [`RenderOptions::check`].
pub const MAX_SIDE: u32 = 8192;

/// The frame named views use when a state has no `relic axes`: the armature's axes as Blender
/// shows them — anterior −Y (Blender's front view looks at it), dorsal +Z (up), lateral
/// anterior × dorsal = −X.
pub const ARMATURE_AXES: Axes =
    Axes { anterior: [0.0, -1.0, 0.0], dorsal: [0.0, 0.0, 1.0], lateral: [-1.0, 0.0, 0.0] };

/// An RGB image, 8 bits per channel, rows top to bottom.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width × height` pixels, row-major from the top-left corner.
    pub pixels: Vec<Rgb>,
}

impl Image {
    /// An image filled with `color`.
    pub fn new(width: u32, height: u32, color: Rgb) -> Image {
        Image { width, height, pixels: vec![color; width as usize * height as usize] }
    }

    /// The pixel at column `x`, row `y` (both in range).
    pub fn get(&self, x: u32, y: u32) -> Rgb {
        self.pixels[y as usize * self.width as usize + x as usize]
    }

    /// Sets the pixel at column `x`, row `y` (both in range).
    pub fn set(&mut self, x: u32, y: u32, c: Rgb) {
        let w = self.width as usize;
        self.pixels[y as usize * w + x as usize] = c;
    }

    /// Fills the part of `r` inside the image.
    pub fn fill(&mut self, r: Rect, c: Rgb) {
        for y in r.y..(r.y + r.h).min(self.height) {
            for x in r.x..(r.x + r.w).min(self.width) {
                self.set(x, y, c);
            }
        }
    }
}

/// A rectangle of pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rect {
    /// Left column.
    pub x: u32,
    /// Top row.
    pub y: u32,
    /// Width.
    pub w: u32,
    /// Height.
    pub h: u32,
}

impl Rect {
    fn contains(&self, x: i64, y: i64) -> bool {
        x >= i64::from(self.x)
            && y >= i64::from(self.y)
            && x < i64::from(self.x) + i64::from(self.w)
            && y < i64::from(self.y) + i64::from(self.h)
    }
}

/// Where the camera looks from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum View {
    /// From anterior, dorsal up.
    Anterior,
    /// From posterior, dorsal up.
    Posterior,
    /// From dorsal (looking down), anterior up.
    Dorsal,
    /// From ventral (looking up), anterior up.
    Ventral,
    /// From lateral, dorsal up.
    Lateral,
    /// From medial, dorsal up.
    Medial,
    /// Azimuth 45°, elevation 30°: between anterior and lateral, from above.
    Iso,
    /// Azimuth from anterior towards lateral about the dorsal axis, elevation towards dorsal,
    /// in degrees; dorsal stays up on the picture.
    Angles {
        /// Degrees from anterior towards lateral.
        azimuth_deg: f64,
        /// Degrees above the anterior-lateral plane, −90 to 90.
        elevation_deg: f64,
    },
}

impl View {
    /// Parses `anterior`, `posterior`, `dorsal`, `ventral`, `lateral`, `medial`, `iso` or `AZ,EL`.
    pub fn parse(s: &str) -> Result<View, String> {
        Ok(match s {
            "anterior" => View::Anterior,
            "posterior" => View::Posterior,
            "dorsal" => View::Dorsal,
            "ventral" => View::Ventral,
            "lateral" => View::Lateral,
            "medial" => View::Medial,
            "iso" => View::Iso,
            _ => {
                let bad = || {
                    format!(
                        "{s:?} is not a view; use anterior, posterior, dorsal, ventral, lateral, medial, iso or AZ,EL in degrees (elevation -90 to 90)"
                    )
                };
                let (a, e) = s.split_once(',').ok_or_else(bad)?;
                let az: f64 = a.trim().parse().map_err(|_| bad())?;
                let el: f64 = e.trim().parse().map_err(|_| bad())?;
                if !az.is_finite() || !el.is_finite() || !(-90.0..=90.0).contains(&el) {
                    return Err(bad());
                }
                View::Angles { azimuth_deg: az, elevation_deg: el }
            }
        })
    }

    /// The view's name as `parse` reads it.
    pub fn name(&self) -> String {
        match self {
            View::Anterior => "anterior".into(),
            View::Posterior => "posterior".into(),
            View::Dorsal => "dorsal".into(),
            View::Ventral => "ventral".into(),
            View::Lateral => "lateral".into(),
            View::Medial => "medial".into(),
            View::Iso => "iso".into(),
            View::Angles { azimuth_deg, elevation_deg } => format!("{azimuth_deg},{elevation_deg}"),
        }
    }
}

/// An orthonormal camera frame in the mesh's coordinates: `right × up = toward`, and `toward`
/// points from the specimen to the viewer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Picture right.
    pub right: [f64; 3],
    /// Picture up.
    pub up: [f64; 3],
    /// Towards the viewer.
    pub toward: [f64; 3],
}

type V3 = [f64; 3];

fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn mul(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// Sine and cosine of an angle in degrees, through `libm` (the same bits on every machine);
/// multiples of 90° are exact.
pub fn sin_cos_deg(deg: f64) -> (f64, f64) {
    let r = deg % 360.0;
    let r = if r < 0.0 { r + 360.0 } else { r };
    match r {
        0.0 => (0.0, 1.0),
        90.0 => (1.0, 0.0),
        180.0 => (0.0, -1.0),
        270.0 => (-1.0, 0.0),
        _ => {
            let rad = r * (std::f64::consts::PI / 180.0);
            (libm::sin(rad), libm::cos(rad))
        }
    }
}

impl Camera {
    /// The camera of `view` in the frame `axes`.
    pub fn of_view(view: View, axes: &Axes) -> Camera {
        let a = axes.anterior.map(f64::from);
        let d = axes.dorsal.map(f64::from);
        let l = axes.lateral.map(f64::from);
        let neg = |v: V3| mul(v, -1.0);
        let (toward, up) = match view {
            View::Anterior => (a, d),
            View::Posterior => (neg(a), d),
            View::Lateral => (l, d),
            View::Medial => (neg(l), d),
            View::Dorsal => (d, a),
            View::Ventral => (neg(d), a),
            View::Iso => return Camera::of_angles(30.0, 45.0, a, d, l),
            View::Angles { azimuth_deg, elevation_deg } => {
                return Camera::of_angles(elevation_deg, azimuth_deg, a, d, l);
            }
        };
        Camera { right: cross(up, toward), up, toward }
    }

    fn of_angles(el: f64, az: f64, a: V3, d: V3, l: V3) -> Camera {
        let (sa, ca) = sin_cos_deg(az);
        let (se, ce) = sin_cos_deg(el);
        let horizontal = add(mul(a, ca), mul(l, sa));
        let toward = add(mul(horizontal, ce), mul(d, se));
        let up = add(mul(horizontal, -se), mul(d, ce));
        Camera { right: cross(up, toward), up, toward }
    }

    /// The camera turned by `deg` about `axis` (a unit vector), as a turntable turns the
    /// specimen the other way.
    pub fn turned(&self, axis: [f32; 3], deg: f64) -> Camera {
        if deg == 0.0 {
            return *self;
        }
        let k = axis.map(f64::from);
        let (s, c) = sin_cos_deg(deg);
        // Rodrigues: v cos + (k × v) sin + k (k·v)(1 − cos).
        let rot = |v: V3| add(add(mul(v, c), mul(cross(k, v), s)), mul(k, dot(k, v) * (1.0 - c)));
        Camera { right: rot(self.right), up: rot(self.up), toward: rot(self.toward) }
    }
}

/// How the mesh sits in the picture: the point of the specimen at the centre of the drawing
/// area, and pixels per millimetre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Framing {
    /// The point (mesh coordinates) drawn at the centre of the drawing area.
    pub center: [f64; 3],
    /// Pixels per millimetre (per mesh unit).
    pub scale: f64,
}

/// What to draw and how.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Where the camera looks from.
    pub view: View,
    /// The anatomical frame that names the views; `None` uses [`ARMATURE_AXES`].
    pub axes: Option<Axes>,
    /// Degrees the camera is turned about the dorsal axis after `view` (turntables).
    pub turn_deg: f64,
    /// The colour of vertices without a colour map.
    pub bone: Rgb,
    /// The background colour.
    pub background: Rgb,
    /// Draw a scale bar (a round length in millimetres, labelled).
    pub scale_bar: bool,
    /// The legend of the colours, drawn in a column on the right.
    pub legend: Option<Legend>,
    /// A line of text at the top left (specimen, revision, view).
    pub caption: Option<String>,
    /// A fixed framing (for sequences that must not jump); `None` fits the mesh.
    pub framing: Option<Framing>,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            width: 1600,
            height: 1200,
            view: View::Iso,
            axes: None,
            turn_deg: 0.0,
            bone: BONE,
            background: BACKGROUND,
            scale_bar: true,
            legend: None,
            caption: None,
            framing: None,
        }
    }
}

impl RenderOptions {
    /// Checks the size and angles; the message names the bad value.
    pub fn check(&self) -> Result<(), String> {
        if !(1..=MAX_SIDE).contains(&self.width) || !(1..=MAX_SIDE).contains(&self.height) {
            return Err(format!(
                "size {}x{}: width and height must be between 1 and {MAX_SIDE} pixels",
                self.width, self.height
            ));
        }
        if !self.turn_deg.is_finite() {
            return Err(format!("turn {} is not a finite angle", self.turn_deg));
        }
        if let Some(f) = &self.framing {
            if !(f.scale.is_finite() && f.scale > 0.0) || f.center.iter().any(|c| !c.is_finite()) {
                return Err("the framing needs a finite centre and a positive scale".into());
            }
        }
        Ok(())
    }

    /// The camera of these options.
    pub fn camera(&self) -> Camera {
        let axes = self.axes.unwrap_or(ARMATURE_AXES);
        Camera::of_view(self.view, &axes).turned(axes.dorsal, self.turn_deg)
    }
}

/// Where things go on the picture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    /// Text scale: each font pixel is `k × k` pixels.
    pub k: u32,
    /// The area the mesh is fitted into.
    pub draw: Rect,
    /// The legend column.
    pub legend: Option<Rect>,
    /// The band of the scale bar.
    pub bar: Option<Rect>,
    /// The caption's band.
    pub caption: Option<Rect>,
}

/// The width of the legend column of a picture `width` pixels wide: 3/10 of it, whatever the
/// legend says.
pub fn legend_column_width(width: u32) -> u32 {
    width / 10 * 3 + width % 10 * 3 / 10
}

/// The layout of a picture drawn with `opts`.
pub fn layout(opts: &RenderOptions) -> Layout {
    let (w, h) = (opts.width, opts.height);
    let k = (w / 480).min(h / 360).max(1);
    let pad = 4 * k;
    let line = overlay::line_height(k);
    let caption = opts.caption.as_ref().map(|_| Rect { x: 0, y: 0, w, h: (pad + line).min(h) });
    let top = caption.map_or(0, |c| c.h);
    let bar = opts.scale_bar.then(|| {
        let bh = (2 * pad + line + 6 * k).min(h - top);
        Rect { x: 0, y: h - bh, w, h: bh }
    });
    let bottom = bar.map_or(0, |b| b.h);
    // The legend's column has a fixed share of the width, whatever its text says (the text
    // wraps to fit it), so one revision, view and size is drawn at one scale with any map.
    let legend = opts.legend.as_ref().map(|_| {
        let lw = legend_column_width(w);
        Rect { x: w - lw, y: top, w: lw, h: h - top - bottom }
    });
    let right = legend.map_or(0, |l| l.w);
    let draw = Rect {
        x: pad.min(w),
        y: (top + pad).min(h),
        w: w.saturating_sub(2 * pad + right),
        h: h.saturating_sub(top + bottom + 2 * pad),
    };
    Layout { k, draw, legend, bar, caption }
}

/// The share of the drawing area the mesh's extent fills.
const FILL: f64 = 0.95;

/// The framing that fits `mesh` tightly into the drawing area of `opts`.
pub fn fit(mesh: &Mesh, opts: &RenderOptions) -> Framing {
    let cam = opts.camera();
    let mut e = Extent::default();
    e.add(mesh, &cam);
    e.framing(&cam, opts)
}

/// The extent of meshes as one camera sees them (along its right and up axes), gathered one
/// mesh at a time: one framing for pictures of several meshes without holding them together.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extent {
    lo: [f64; 2],
    hi: [f64; 2],
}

impl Default for Extent {
    fn default() -> Extent {
        Extent { lo: [f64::INFINITY; 2], hi: [f64::NEG_INFINITY; 2] }
    }
}

impl Extent {
    /// Widens the extent to hold `mesh` as `cam` sees it.
    pub fn add(&mut self, mesh: &Mesh, cam: &Camera) {
        for p in mesh.positions() {
            let p = p.map(f64::from);
            let (u, v) = (dot(p, cam.right), dot(p, cam.up));
            self.lo = [self.lo[0].min(u), self.lo[1].min(v)];
            self.hi = [self.hi[0].max(u), self.hi[1].max(v)];
        }
    }

    /// The framing that fits everything added, seen by `cam`, tightly into the drawing area of
    /// `opts` (whose camera `cam` is).
    pub fn framing(&self, cam: &Camera, opts: &RenderOptions) -> Framing {
        if self.lo[0] > self.hi[0] {
            return Framing { center: [0.0; 3], scale: 1.0 };
        }
        let (lo, hi) = (self.lo, self.hi);
        let (cu, cv) = ((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0);
        let center = add(mul(cam.right, cu), mul(cam.up, cv));
        let scale = scale_for(hi[0] - lo[0], hi[1] - lo[1], layout(opts).draw);
        Framing { center, scale }
    }
}

fn scale_for(extent_u: f64, extent_v: f64, draw: Rect) -> f64 {
    let su = if extent_u > 0.0 { f64::from(draw.w) * FILL / extent_u } else { f64::INFINITY };
    let sv = if extent_v > 0.0 { f64::from(draw.h) * FILL / extent_v } else { f64::INFINITY };
    let s = su.min(sv);
    if s.is_finite() && s > 0.0 { s } else { 1.0 }
}

/// One framing for a sequence: every mesh, seen with every turn of `turns_deg` (degrees about
/// the dorsal axis after `opts.view`), fits the drawing area around one fixed centre.
pub fn fit_all(meshes: &[&Mesh], opts: &RenderOptions, turns_deg: &[f64]) -> Framing {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for m in meshes {
        for p in m.positions() {
            for k in 0..3 {
                lo[k] = lo[k].min(f64::from(p[k]));
                hi[k] = hi[k].max(f64::from(p[k]));
            }
        }
    }
    if lo[0] > hi[0] {
        return Framing { center: [0.0; 3], scale: 1.0 };
    }
    let center = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, (lo[2] + hi[2]) / 2.0];
    let draw = layout(opts).draw;
    let mut scale = f64::INFINITY;
    let turns: &[f64] = if turns_deg.is_empty() { &[0.0] } else { turns_deg };
    for &t in turns {
        let cam = RenderOptions { turn_deg: opts.turn_deg + t, ..opts.clone() }.camera();
        let (mut eu, mut ev) = (0f64, 0f64);
        for m in meshes {
            for p in m.positions() {
                let q =
                    [f64::from(p[0]) - center[0], f64::from(p[1]) - center[1], f64::from(p[2]) - center[2]];
                eu = eu.max(dot(q, cam.right).abs());
                ev = ev.max(dot(q, cam.up).abs());
            }
        }
        scale = scale.min(scale_for(2.0 * eu, 2.0 * ev, draw));
    }
    Framing { center, scale }
}

/// Projects the mesh's vertices to pixels.
fn project(mesh: &Mesh, cam: &Camera, framing: &Framing, draw: Rect) -> Vec<[f32; 3]> {
    let (ox, oy) = (f64::from(draw.x) + f64::from(draw.w) / 2.0, f64::from(draw.y) + f64::from(draw.h) / 2.0);
    let (c, s) = (framing.center, framing.scale);
    mesh.positions()
        .par_iter()
        .map(|p| {
            let q = [f64::from(p[0]) - c[0], f64::from(p[1]) - c[1], f64::from(p[2]) - c[2]];
            [
                (ox + s * dot(q, cam.right)) as f32,
                (oy - s * dot(q, cam.up)) as f32,
                (s * dot(q, cam.toward)) as f32,
            ]
        })
        .collect()
}

/// Renders `mesh` with one colour per vertex (`colors`, or `opts.bone` for all when `None` or
/// when its length is not the vertex count).
pub fn render(mesh: &Mesh, colors: Option<&[Rgb]>, opts: &RenderOptions) -> Image {
    let mut img = Image::new(opts.width, opts.height, opts.background);
    if opts.check().is_err() {
        return img;
    }
    let lay = layout(opts);
    let framing = opts.framing.unwrap_or_else(|| fit(mesh, opts));
    let cam = opts.camera();
    let pts = project(mesh, &cam, &framing, lay.draw);
    let colors = colors.filter(|c| c.len() == mesh.vertex_count());
    raster::rasterize(&mut img, lay.draw, &pts, mesh.triangles(), colors, opts.bone);
    overlay::draw(&mut img, opts, &lay, framing.scale);
    img
}

/// Renders a turntable: `n` pictures, the camera turned by `360° · i / n` about the dorsal
/// axis for picture `i`, all with one framing (the specimen keeps its size and centre).
pub fn render_turntable(mesh: &Mesh, colors: Option<&[Rgb]>, opts: &RenderOptions, n: u32) -> Vec<Image> {
    let turns: Vec<f64> = (0..n).map(|i| 360.0 * f64::from(i) / f64::from(n)).collect();
    let framing = opts.framing.unwrap_or_else(|| fit_all(&[mesh], opts, &turns));
    turns
        .iter()
        .map(|&t| {
            let o = RenderOptions { turn_deg: opts.turn_deg + t, framing: Some(framing), ..opts.clone() };
            render(mesh, colors, &o)
        })
        .collect()
}

/// Renders a sequence (the frames of an animation): every mesh with its colours, all with one
/// framing, so the specimen does not jump between frames.
pub fn render_frames(frames: &[(&Mesh, Option<&[Rgb]>)], opts: &RenderOptions) -> Vec<Image> {
    let meshes: Vec<&Mesh> = frames.iter().map(|(m, _)| *m).collect();
    let framing = opts.framing.unwrap_or_else(|| fit_all(&meshes, opts, &[]));
    let o = RenderOptions { framing: Some(framing), ..opts.clone() };
    frames.iter().map(|(m, c)| render(m, *c, &o)).collect()
}

/// The file name of picture `i` of a sequence written as `stem_000.png`, `stem_001.png`, …
/// (at least three digits).
pub fn numbered_name(stem: &str, i: usize) -> String {
    format!("{stem}_{i:03}.png")
}

/// Encodes `img` as an 8-bit RGB PNG: fixed settings (the png crate's fast deflate and its
/// filter for it), no time or text chunks, so the same image gives the same bytes.
pub fn encode_png(img: &Image) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, img.width, img.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Fast);
        // Writing into a Vec fails only on an inconsistent header, which `Image` rules out
        // when its pixel count matches; report such an image as an empty buffer.
        let Ok(mut w) = enc.write_header() else { return Vec::new() };
        if w.write_image_data(img.pixels.as_flattened()).is_err() {
            return Vec::new();
        }
        if w.finish().is_err() {
            return Vec::new();
        }
    }
    out
}

/// What `relic render` asks for.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderRequest {
    /// Where the camera looks from.
    pub view: View,
    /// The colour map (none: the plain bone).
    pub color: Option<ColorSpec>,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `Some(n)`: `n` pictures around the dorsal axis instead of one.
    pub turntable: Option<u32>,
}

/// The largest `--turntable` count.
pub const MAX_TURNTABLE: u32 = 3600;

impl RenderRequest {
    /// Checks the request's values; the message names the bad one.
    pub fn check(&self) -> Result<(), String> {
        RenderOptions { width: self.width, height: self.height, view: self.view, ..Default::default() }
            .check()?;
        if let Some(n) = self.turntable {
            if !(1..=MAX_TURNTABLE).contains(&n) {
                return Err(format!("--turntable {n}: give 1 to {MAX_TURNTABLE} pictures"));
            }
        }
        Ok(())
    }
}

/// Pictures of one commit.
#[derive(Debug, Clone)]
pub struct Pictures {
    /// One picture, or the turntable's in order.
    pub images: Vec<Image>,
    /// The options of the first picture (the others differ by `turn_deg`).
    pub options: RenderOptions,
    /// Pixels per millimetre.
    pub scale: f64,
    /// The result's vertex count.
    pub vertices: usize,
    /// The result's triangle count.
    pub triangles: usize,
    /// What a user should know about the colour map (e.g. vertices it does not cover).
    pub notes: Vec<String>,
}

/// Which axes name the views: "the anatomical frame of `relic axes` (anterior +X, …)" or the
/// armature fallback.
pub fn describe_frame(axes: Option<&Axes>) -> String {
    let name = |v: [f32; 3]| {
        let k = v.iter().position(|x| *x != 0.0).unwrap_or(0);
        format!("{}{}", if v[k] > 0.0 { "+" } else { "-" }, ["X", "Y", "Z"][k])
    };
    match axes {
        Some(a) => format!(
            "the anatomical frame of `relic axes` (anterior {}, dorsal {}, lateral {})",
            name(a.anterior),
            name(a.dorsal),
            name(a.lateral)
        ),
        None => format!(
            "the armature axes, as no `relic axes` is set (anterior {} as Blender's front view, dorsal {}, lateral {})",
            name(ARMATURE_AXES.anterior),
            name(ARMATURE_AXES.dorsal),
            name(ARMATURE_AXES.lateral)
        ),
    }
}

/// A mesh to draw with per-vertex colours in which each of `faces`' triangles shows its own
/// colour: those triangles get corners of their own (the same positions), so no colour bleeds
/// across their edges. For drawing only; the result itself keeps its vertices.
pub fn with_face_colors(mesh: &Mesh, colors: &[Rgb], faces: &[(u32, Rgb)]) -> (Mesh, Vec<Rgb>) {
    let mut positions = mesh.positions().to_vec();
    let mut triangles = mesh.triangles().to_vec();
    let mut colors = colors.to_vec();
    colors.resize(positions.len(), [0, 0, 0]);
    for &(t, c) in faces {
        let Some(tri) = triangles.get_mut(t as usize) else { continue };
        for v in tri.iter_mut() {
            positions.push(positions[*v as usize]);
            colors.push(c);
            *v = (positions.len() - 1) as u32;
        }
    }
    match Mesh::new(positions, triangles) {
        Ok(m) => (m, colors),
        Err(_) => (mesh.clone(), colors[..mesh.vertex_count()].to_vec()),
    }
}

/// Renders commit `id` as `req` asks: evaluated, coloured, framed in the view named by the
/// state's `relic axes` (or [`ARMATURE_AXES`]), with a caption (specimen, commit, view), a scale
/// bar and the colour map's legend.
pub fn render_commit(
    repo: &crate::repo::Repo,
    id: &crate::store::CommitId,
    req: &RenderRequest,
) -> Result<Pictures, colors::ColorError> {
    render_commit_framed(repo, id, req, None)
}

/// [`render_commit`] in a given framing (one picture, not a turntable) instead of the one that
/// fits the result: the report draws all its pictures at one scale.
pub fn render_commit_framed(
    repo: &crate::repo::Repo,
    id: &crate::store::CommitId,
    req: &RenderRequest,
    framing: Option<Framing>,
) -> Result<Pictures, colors::ColorError> {
    req.check().map_err(colors::ColorError::Input)?;
    let mut c = colors::colored(repo, id, req.color.as_ref())?;
    colors::for_picture(req.color.as_ref(), &mut c);
    let specimen =
        crate::history::walk::first_parents(repo.store(), *id)?.into_iter().last().and_then(|(_, root)| {
            match root.op {
                crate::ops::Operation::Delineation(d) => d.specimen,
                _ => None,
            }
        });
    let caption = format!(
        "{}{} - {} view",
        specimen.map(|s| format!("{s} - ")).unwrap_or_default(),
        id.0.short(12),
        req.view.name()
    );
    let opts = RenderOptions {
        width: req.width,
        height: req.height,
        view: req.view,
        axes: c.axes,
        legend: c.legend.clone(),
        caption: Some(caption),
        ..Default::default()
    };
    let (mesh, colors) = match (&c.colors, c.faces.is_empty()) {
        (Some(v), false) => {
            let (m, v) = with_face_colors(&c.mesh, v, &c.faces);
            (std::borrow::Cow::Owned(m), Some(std::borrow::Cow::Owned(v)))
        }
        (v, _) => (std::borrow::Cow::Borrowed(&c.mesh), v.as_deref().map(std::borrow::Cow::Borrowed)),
    };
    let (mesh, colors) = (mesh.as_ref(), colors.as_deref());
    let (images, framing) = match req.turntable {
        None => {
            let f = framing.unwrap_or_else(|| fit(mesh, &opts));
            let o = RenderOptions { framing: Some(f), ..opts.clone() };
            (vec![render(mesh, colors, &o)], f)
        }
        Some(n) => {
            let turns: Vec<f64> = (0..n).map(|i| 360.0 * f64::from(i) / f64::from(n)).collect();
            let f = fit_all(&[mesh], &opts, &turns);
            let o = RenderOptions { framing: Some(f), ..opts.clone() };
            (render_turntable(mesh, colors, &o, n), f)
        }
    };
    Ok(Pictures {
        images,
        scale: framing.scale,
        options: RenderOptions { framing: Some(framing), ..opts },
        vertices: c.mesh.vertex_count(),
        triangles: c.mesh.triangle_count(),
        notes: c.notes.clone(),
    })
}
