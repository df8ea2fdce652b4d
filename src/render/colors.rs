//! Colour maps of a result: the tension map, provenance, a segment's weights, blame and the
//! distance to another revision, each with the legend that states its mapping.
//!
//! `relic export --color`, `relic blame`, `relic diff --heatmap`, `relic render --color`,
//! `relic animate --color` and the pictures of `relic report` all colour through this module,
//! so a vertex has the same colour in a PLY, a picture and a glTF.

use crate::history::blame::Blame;
use crate::mesh::Mesh;
use crate::mesh::tension::{SATURATION, UNCHANGED, tension_color, tension_color_or_gray};
use crate::ops::recon::Provenance;
use crate::repo::{Repo, RepoError};
use crate::store::{self, Axes, CommitId, StoreError};
use thiserror::Error;

/// An RGB colour, 8 bits per channel.
pub type Rgb = [u8; 3];

/// Which colour map to use.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ColorSpec {
    /// The tension map: stretched yellow, shrunk blue, unchanged black (in pictures, through
    /// [`tension_picture_color`], unchanged is a dark gray that the shading shows the form on).
    Tension,
    /// Reconstructed gray, retrodeformed tan, original ivory.
    Provenance,
    /// A segment's normalised weight: blue (0) to red (1).
    Weights(String),
    /// Each vertex by the step that last changed it (a fixed palette, repeated).
    Blame,
    /// Each vertex by its distance to the surface of another revision: blue 0 → red at the
    /// largest distance (the one-sided Hausdorff distance).
    Diff(String),
}

impl ColorSpec {
    /// Parses `none` (no colour map: `None`) or a map as [`ColorSpec::parse`] reads it.
    pub fn parse_or_none(s: &str) -> Result<Option<ColorSpec>, String> {
        if s == "none" { Ok(None) } else { ColorSpec::parse(s).map(Some) }
    }

    /// Whether the map is of the result alone (tension, provenance, weights), not of its
    /// history (blame) or of another revision (diff).
    pub fn of_result(&self) -> bool {
        matches!(self, ColorSpec::Tension | ColorSpec::Provenance | ColorSpec::Weights(_))
    }

    /// Parses `tension`, `provenance`, `weights:SEGMENT`, `blame` or `diff:REV`.
    pub fn parse(s: &str) -> Result<ColorSpec, String> {
        match s {
            "tension" => Ok(ColorSpec::Tension),
            "provenance" => Ok(ColorSpec::Provenance),
            "blame" => Ok(ColorSpec::Blame),
            _ => {
                if let Some(seg) = s.strip_prefix("weights:").filter(|x| !x.is_empty()) {
                    Ok(ColorSpec::Weights(seg.to_string()))
                } else if let Some(rev) = s.strip_prefix("diff:").filter(|x| !x.is_empty()) {
                    Ok(ColorSpec::Diff(rev.to_string()))
                } else {
                    Err(format!(
                        "{s:?} is not a colour map; use tension, provenance, weights:SEGMENT, blame or diff:REV"
                    ))
                }
            }
        }
    }
}

/// A legend: what the colours of a picture mean.
#[derive(Debug, Clone, PartialEq)]
pub struct Legend {
    /// One line naming the map.
    pub title: String,
    /// The mapping.
    pub body: LegendBody,
}

/// The mapping a legend shows.
#[derive(Debug, Clone, PartialEq)]
pub enum LegendBody {
    /// A continuous map: colours sampled evenly from the low end to the high end, and labels
    /// at positions between 0 (low end) and 1 (high end).
    Ramp {
        /// The map's colours from low to high (at least two).
        samples: Vec<Rgb>,
        /// Labelled positions, 0 ≤ position ≤ 1.
        labels: Vec<(f64, String)>,
    },
    /// Discrete colours, one line each.
    Swatches(Vec<(Rgb, String)>),
}

/// An evaluated result with its colours.
#[derive(Debug, Clone)]
pub struct Colored {
    /// The result mesh.
    pub mesh: Mesh,
    /// One colour per vertex of `mesh`, or none for the plain bone.
    pub colors: Option<Vec<Rgb>>,
    /// Triangles drawn in a colour of their own rather than their corners' (ascending
    /// triangle index): the provenance map's new triangles, which may lie between original
    /// vertices.
    pub faces: Vec<(u32, Rgb)>,
    /// The legend of the colours.
    pub legend: Option<Legend>,
    /// The state's anatomical frame (`relic axes`), if set.
    pub axes: Option<Axes>,
    /// What a user should know about the map (e.g. vertices it does not cover).
    pub notes: Vec<String>,
}

/// Why a colour map cannot be made.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ColorError {
    /// The map does not apply to this result (bad input): no armature, no such segment, …
    #[error("{0}")]
    Input(String),
    /// Resolving a revision or reading the repository failed.
    #[error(transparent)]
    Repo(#[from] RepoError),
    /// The store failed.
    #[error(transparent)]
    Store(#[from] StoreError),
}

/// Provenance colours: reconstructed gray (as the paper marks reconstructed bone), moved
/// (retrodeformed) tan, original ivory.
pub fn provenance_color(p: Provenance) -> Rgb {
    match p {
        Provenance::Original => [235, 225, 200],
        Provenance::Moved => [205, 160, 100],
        Provenance::Reconstructed => [128, 128, 128],
    }
}

/// A weight as a colour: blue at 0, red at 1, linear in between.
pub fn weight_color(w: f32) -> Rgb {
    let t = (w.clamp(0.0, 1.0) * 255.0).round() as u8;
    [t, 0, 255 - t]
}

/// A distance as a colour: blue at 0, red at `scale` and beyond.
pub fn heat_color(d: f64, scale: f64) -> Rgb {
    let t = if scale > 0.0 { (d / scale).clamp(0.0, 1.0) } else { 0.0 };
    let r = (255.0 * t).round() as u8;
    [r, 0, 255 - r]
}

/// The colour of step `k` of a blame: a fixed, well-separated palette, repeated.
pub fn step_color(k: usize) -> Rgb {
    const P: [Rgb; 12] = [
        [230, 25, 75],
        [60, 180, 75],
        [255, 225, 25],
        [0, 130, 200],
        [245, 130, 48],
        [145, 30, 180],
        [70, 240, 240],
        [240, 50, 230],
        [210, 245, 60],
        [250, 190, 212],
        [0, 128, 128],
        [170, 110, 40],
    ];
    P[k % P.len()]
}

/// The tension map's legend: the colours of edge-length ratios from −5 % to +5 %.
pub fn tension_legend() -> Legend {
    let n = 101;
    let samples = (0..n)
        .map(|i| tension_color(1.0 - SATURATION + 2.0 * SATURATION * i as f64 / (n - 1) as f64))
        .collect();
    let pct = |x: f64| format!("{}", x * 100.0);
    Legend {
        title: "tension: edge length / delineated".into(),
        body: LegendBody::Ramp {
            samples,
            labels: vec![
                (0.0, format!("-{} % shrunk", pct(SATURATION))),
                (0.5, format!("unchanged (+-{} %)", pct(UNCHANGED))),
                (1.0, format!("+{} % stretched", pct(SATURATION))),
            ],
        },
    }
}

/// The level a picture of the tension map lifts black (unchanged bone) to.
pub const TENSION_PICTURE_FLOOR: u8 = 96;

/// A tension colour as a picture draws it: each channel lifted linearly from
/// `0..=255` to `TENSION_PICTURE_FLOOR..=255`, so unchanged bone is a dark gray
/// `(96, 96, 96)` that the Lambert shading modulates like any other colour (black would stay
/// black), while stretched stays yellow `(255, 255, 96)` at +5 % and shrunk blue
/// `(96, 96, 255)` at −5 %. Exported colours (PLY, glTF, Blender) keep the tension map's own.
pub fn tension_picture_color(c: Rgb) -> Rgb {
    let f = u32::from(TENSION_PICTURE_FLOOR);
    c.map(|x| (f + (u32::from(x) * (255 - f) + 127) / 255) as u8)
}

/// Makes `c`, coloured by `spec`, ready for a picture: the tension map's colours and legend
/// go through [`tension_picture_color`]; other maps are drawn as they are.
pub fn for_picture(spec: Option<&ColorSpec>, c: &mut Colored) {
    if spec != Some(&ColorSpec::Tension) {
        return;
    }
    if let Some(colors) = &mut c.colors {
        for x in colors.iter_mut() {
            *x = tension_picture_color(*x);
        }
    }
    if let Some(Legend { body: LegendBody::Ramp { samples, .. }, .. }) = &mut c.legend {
        for x in samples.iter_mut() {
            *x = tension_picture_color(*x);
        }
    }
}

fn ramp(from: Rgb, to: Rgb) -> Vec<Rgb> {
    let n = 101;
    (0..n)
        .map(|i| {
            let t = i as f64 / (n - 1) as f64;
            let mix = |a: u8, b: u8| (f64::from(a) + (f64::from(b) - f64::from(a)) * t).round() as u8;
            [mix(from[0], to[0]), mix(from[1], to[1]), mix(from[2], to[2])]
        })
        .collect()
}

/// Formats a length in millimetres with four significant digits at most.
pub fn format_mm(x: f64) -> String {
    let digits = if x >= 100.0 {
        1
    } else if x >= 10.0 {
        2
    } else if x >= 1.0 {
        3
    } else {
        4
    };
    format!("{x:.digits$} mm")
}

/// The distance heatmap: each vertex by its distance (`distances`, mm), blue at 0 to red at the
/// largest one, and its legend titled `title`.
pub fn distance_map(distances: &[f64], title: String) -> (Vec<Rgb>, Legend) {
    let scale = distances.iter().copied().fold(0.0f64, f64::max);
    let colors = distances.iter().map(|&d| heat_color(d, scale)).collect();
    let legend = Legend {
        title,
        body: LegendBody::Ramp {
            samples: ramp(heat_color(0.0, 1.0), heat_color(1.0, 1.0)),
            labels: vec![(0.0, "0 mm".into()), (1.0, format_mm(scale))],
        },
    };
    (colors, legend)
}

/// Evaluates commit `id` and colours its result by `spec` (none: the plain result).
///
/// A map that does not apply — tension or weights on a result with new topology, weights without
/// an armature or of an unknown segment, `diff:` of an unknown revision — is a
/// [`ColorError::Input`] (or a [`RepoError::UnknownRevision`]).
pub fn colored(repo: &Repo, id: &CommitId, spec: Option<&ColorSpec>) -> Result<Colored, ColorError> {
    let commit = repo.commit(id)?;
    let state = store::read_state(repo.store(), &commit.state)?;
    let axes = state.axes;
    let Some(spec) = spec else {
        let mesh = crate::ops::evaluate(repo.store(), &state)?;
        return Ok(Colored { mesh, colors: None, faces: Vec::new(), legend: None, axes, notes: Vec::new() });
    };
    match spec {
        ColorSpec::Blame => {
            let b = crate::history::blame::blame(repo.store(), *id)?;
            let legend = blame_legend(&b);
            let colors = b.step_of_vertex.iter().map(|&k| step_color(k)).collect();
            Ok(Colored {
                mesh: b.mesh,
                colors: Some(colors),
                faces: Vec::new(),
                legend: Some(legend),
                axes,
                notes: Vec::new(),
            })
        }
        ColorSpec::Diff(rev) => {
            let other = repo.resolve(rev)?;
            let other_state = store::read_state(repo.store(), &repo.commit(&other)?.state)?;
            let a = crate::ops::evaluate(repo.store(), &other_state)?;
            let mesh = crate::ops::evaluate(repo.store(), &state)?;
            let (_, _, to_a) = crate::history::diff::surface_distances(&a, &mesh);
            let (colors, legend) =
                distance_map(&to_a, format!("distance to {} ({})", other.0.short(12), rev));
            Ok(Colored {
                mesh,
                colors: Some(colors),
                faces: Vec::new(),
                legend: Some(legend),
                axes,
                notes: Vec::new(),
            })
        }
        spec => {
            let traced = crate::ops::evaluate_traced(repo.store(), &state)?;
            let m = result_colors(repo.store(), &state, &traced, spec)?;
            Ok(Colored {
                mesh: traced.result,
                colors: Some(m.colors),
                faces: m.faces,
                legend: Some(m.legend),
                axes,
                notes: m.notes,
            })
        }
    }
}

/// A colour map of one result.
#[derive(Debug, Clone)]
pub struct ResultColors {
    /// One colour per vertex of the result.
    pub colors: Vec<Rgb>,
    /// Triangles in a colour of their own ([`Colored::faces`]).
    pub faces: Vec<(u32, Rgb)>,
    /// What the colours mean.
    pub legend: Legend,
    /// What a user should know about the map (e.g. vertices it does not cover).
    pub notes: Vec<String>,
}

/// Colours `traced`, the evaluated result of `state`, by a map of the result alone (tension,
/// provenance or a segment's weights; see [`ColorSpec::of_result`]); the maps of a history
/// (blame, diff) are a [`ColorError::Input`] here — [`colored`] makes them.
pub fn result_colors(
    store: &dyn store::ObjectStore,
    state: &store::State,
    traced: &crate::ops::Traced,
    spec: &ColorSpec,
) -> Result<ResultColors, ColorError> {
    let (mesh, prov, base) = (&traced.result, &traced.lineage.provenance, &traced.base);
    match spec {
        ColorSpec::Provenance => {
            let mut counts = [0u64; 3];
            for p in prov {
                counts[*p as usize] += 1;
            }
            let colors = prov.iter().map(|&p| provenance_color(p)).collect();
            // An infill's triangles join original vertices: they are gray as triangles.
            let gray = provenance_color(Provenance::Reconstructed);
            let faces: Vec<(u32, Rgb)> = traced.new_triangles().into_iter().map(|t| (t, gray)).collect();
            let new_triangles = if faces.is_empty() {
                String::new()
            } else {
                format!(", and {} new triangles", faces.len())
            };
            let legend = Legend {
                title: "provenance (vertices)".into(),
                body: LegendBody::Swatches(vec![
                    (
                        provenance_color(Provenance::Original),
                        format!("original ({})", counts[Provenance::Original as usize]),
                    ),
                    (
                        provenance_color(Provenance::Moved),
                        format!("retrodeformed ({})", counts[Provenance::Moved as usize]),
                    ),
                    (
                        provenance_color(Provenance::Reconstructed),
                        format!("reconstructed ({}{new_triangles})", counts[Provenance::Reconstructed as usize]),
                    ),
                ]),
            };
            Ok(ResultColors { colors, faces, legend, notes: Vec::new() })
        }
        ColorSpec::Tension => {
            let (per_vertex, st) = traced.tension();
            let colors = per_vertex.iter().map(|&r| tension_color_or_gray(r)).collect();
            let mut legend = tension_legend();
            let mut notes = Vec::new();
            if st.covered_vertices < st.vertices {
                let uncovered = st.vertices - st.covered_vertices;
                notes.push(format!(
                    "tension covers {} of {} vertices; the {uncovered} with no original edge to compare \
                     (added by reconstruction, or whose every edge a reconstruction replaced) are gray",
                    st.covered_vertices, st.vertices
                ));
                legend.title = format!("{}\ngray: no original edge ({uncovered})", legend.title);
            }
            Ok(ResultColors { colors, faces: Vec::new(), legend, notes })
        }
        ColorSpec::Weights(seg) => {
            let arm = crate::ops::retro::armature(store, state)
                .map_err(|e| match e {
                    crate::ops::retro::StepError::Store(s) => ColorError::Store(s),
                    other => ColorError::Input(other.to_string()),
                })?
                .ok_or_else(|| ColorError::Input("--color weights:SEGMENT needs an armature".into()))?;
            let s = arm.rig.index_of(seg).ok_or_else(|| {
                let names: Vec<&str> = arm.rig.segments.iter().map(|s| s.name.as_str()).collect();
                ColorError::Input(format!("no segment named {seg:?} (segments: {})", names.join(", ")))
            })?;
            let w = match state.weights {
                Some(w) => store::read_weights(store, &w)?.0,
                None => return Err(ColorError::Input("--color weights:SEGMENT needs weights".into())),
            };
            if mesh.vertex_count() != base.vertex_count() {
                return Err(ColorError::Input(
                    "--color weights: this result has a new topology; weights belong to the delineated mesh's vertices"
                        .into(),
                ));
            }
            let vw = crate::rig::weights::VertexWeights::build(&arm.rig, &w, mesh.vertex_count());
            let colors = vw.normalized_for(s as u32).iter().map(|&x| weight_color(x)).collect();
            let legend = Legend {
                title: format!("weight of {seg}"),
                body: LegendBody::Ramp {
                    samples: ramp(weight_color(0.0), weight_color(1.0)),
                    labels: vec![(0.0, "0".into()), (0.5, "0.5".into()), (1.0, "1".into())],
                },
            };
            Ok(ResultColors { colors, faces: Vec::new(), legend, notes: Vec::new() })
        }
        ColorSpec::Blame | ColorSpec::Diff(_) => Err(ColorError::Input(
            "this colour map is of the history (blame) or of another revision (diff:REV); use tension, provenance \
             or weights:SEGMENT"
                .into(),
        )),
    }
}

/// The legend of a blame: one swatch per step that last changed some vertex.
pub fn blame_legend(b: &Blame) -> Legend {
    let items = b
        .steps
        .iter()
        .enumerate()
        .filter(|(k, _)| b.counts[*k] > 0)
        .map(|(k, (id, c))| {
            (
                step_color(k),
                format!("{} {} ({})", id.0.short(8), c.message.lines().next().unwrap_or(""), b.counts[k]),
            )
        })
        .collect();
    Legend { title: "blame: the step that last moved each vertex".into(), body: LegendBody::Swatches(items) }
}

/// The colour a report's before and after pictures give what a step changes.
pub const CHANGED: Rgb = [200, 40, 60];

/// What one step changes, seen on one of its two meshes.
#[derive(Debug, Clone, PartialEq)]
pub struct StepChange {
    /// A colour per vertex of the mesh: [`CHANGED`] where the other mesh has no vertex there,
    /// `bone` elsewhere.
    pub colors: Vec<Rgb>,
    /// Triangles between unchanged vertices that the other mesh does not have (e.g. an infill
    /// across a fracture's rim), in [`CHANGED`].
    pub faces: Vec<(u32, Rgb)>,
    /// How many vertices are in [`CHANGED`].
    pub vertices: usize,
}

/// Marks what differs between `mesh` and `other`, the two sides of one step. When the two share
/// their vertices and triangles (a pose step), a vertex is changed when it moved by more than
/// [`crate::mesh::MOVED_TOLERANCE_MM`]; otherwise (a reconstruction) when `other` has no vertex at
/// its exact position, and a triangle of unchanged vertices is changed when `other` has no
/// triangle on the same three positions.
pub fn step_change(mesh: &Mesh, other: &Mesh, bone: Rgb) -> StepChange {
    use rustc_hash::FxHashSet;
    let key = |p: &[f32; 3]| p.map(f32::to_bits);
    let tol2 = crate::mesh::MOVED_TOLERANCE_MM * crate::mesh::MOVED_TOLERANCE_MM;
    let same_topology = mesh.vertex_count() == other.vertex_count() && mesh.triangles() == other.triangles();
    let changed: Vec<bool> = if same_topology {
        mesh.positions()
            .iter()
            .zip(other.positions())
            .map(|(a, b)| (0..3).map(|k| (f64::from(a[k]) - f64::from(b[k])).powi(2)).sum::<f64>() > tol2)
            .collect()
    } else {
        let there: FxHashSet<[u32; 3]> = other.positions().iter().map(key).collect();
        mesh.positions().iter().map(|p| !there.contains(&key(p))).collect()
    };
    let mut faces = Vec::new();
    if !same_topology {
        let corners = |m: &Mesh, t: &[u32; 3]| {
            let mut c = t.map(|v| key(&m.positions()[v as usize]));
            c.sort_unstable();
            c
        };
        let there: FxHashSet<[[u32; 3]; 3]> = other.triangles().iter().map(|t| corners(other, t)).collect();
        for (i, t) in mesh.triangles().iter().enumerate() {
            if t.iter().all(|&v| !changed[v as usize]) && !there.contains(&corners(mesh, t)) {
                faces.push((i as u32, CHANGED));
            }
        }
    }
    let vertices = changed.iter().filter(|&&c| c).count();
    let colors = changed.iter().map(|&c| if c { CHANGED } else { bone }).collect();
    StepChange { colors, faces, vertices }
}
