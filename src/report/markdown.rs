//! The Markdown report: the HTML report's text and tables as `README.md`, with the pictures
//! as PNG files beside it (for a publication's supplement).

use super::{
    Animation, History, Picture, area, measurement_lines, mm, percent, tension_line, verify_commands,
};
use crate::history::describe::{degrees, scale_factor};
use std::fmt::Write as _;

/// Escapes text for a Markdown table cell or paragraph.
fn md(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '|' | '\\' | '*' | '_' | '`' | '[' | ']' | '<' | '>' | '#' => {
                out.push('\\');
                out.push(c);
            }
            '\n' | '\r' => out.push(' '),
            _ => out.push(c),
        }
    }
    out
}

fn image(out: &mut String, pictures: &[Picture], file: &str) {
    if let Some(p) = pictures.iter().find(|p| p.file == file) {
        let _ = writeln!(out, "![{}]({})\n", md(&p.caption), p.file);
    }
}

/// Writes `README.md`.
pub fn page(h: &History, pictures: &[Picture], animation: Result<&Animation, &String>) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# Restoration of {}\n", md(&h.specimen));
    if let Some(l) = h.steps.last() {
        let _ = writeln!(
            out,
            "The audit trail of revision `{}`: commit `{}`, result hash `{}`. {} Written by relic {} from the \
             history alone: every number below can be recomputed with `relic verify`.\n",
            h.rev.replace('`', "'"),
            l.id,
            l.result,
            md(&super::scope_sentence(h)),
            h.relic_version
        );
    }
    let _ = writeln!(out, "{}\n", super::license_sentence(h));
    out.push_str("## Specimen\n\n");
    if !h.steps.is_empty() {
        let _ = writeln!(out, "**{}**. {}\n", md(&h.specimen), md(&super::delineated_sentence(h)));
    }
    if let Some(l) = h.steps.last() {
        let _ = writeln!(
            out,
            "Restored: {} vertices ({} original, {} moved by retrodeformation, {} reconstructed), {} triangles, area \
             {} mm²; reconstructed share of the surface **{}**.\n",
            l.vertices,
            l.provenance.original,
            l.provenance.moved,
            l.provenance.reconstructed,
            l.triangles,
            area(l.area),
            percent(l.reconstructed_share)
        );
        if let Some(t) = &l.tension {
            let _ = writeln!(out, "Tension of the restored mesh: {}.\n", tension_line(t));
        }
    }
    image(&mut out, pictures, "img/tension.png");
    image(&mut out, pictures, "img/provenance.png");

    out.push_str("## Retroanimation\n\n");
    match animation {
        Ok(a) => {
            let _ = writeln!(
                out,
                "[{file}]({file}) plays the restoration from the delineated fossil to the restored bone, one step \
                 every {} s (glTF 2.0 binary: Blender, three.js or any glTF viewer opens it). `{}` writes it \
                 anew, at full resolution.\n",
                a.seconds_per_step,
                super::animate_command(h),
                file = super::ANIMATION_FILE
            );
            if let Some(n) = &a.note {
                let _ = writeln!(out, "{}\n", md(n));
            }
        }
        Err(why) => {
            let _ = writeln!(out, "No retroanimation: {}\n", md(why));
        }
    }

    out.push_str(
        "## Steps\n\n| # | step | kind | author | time | commit | result |\n|---|---|---|---|---|---|---|\n",
    );
    for s in &h.steps {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | `{}` | `{}` |",
            s.index,
            md(s.message.lines().next().unwrap_or("")),
            s.kind,
            md(&s.author_name),
            s.time,
            s.id.0.short(12),
            &s.result.to_hex()[..16]
        );
    }
    out.push('\n');
    for s in &h.steps {
        let _ = writeln!(out, "### Step {} · {}\n", s.index, md(s.message.lines().next().unwrap_or("")));
        let rest: Vec<&str> = s.message.lines().skip(1).filter(|l| !l.trim().is_empty()).collect();
        if !rest.is_empty() {
            let _ = writeln!(out, "{}\n", md(&rest.join(" ")));
        }
        let who = match &s.author_email {
            Some(e) => format!("{} <{}>", s.author_name, e),
            None => s.author_name.clone(),
        };
        let _ = writeln!(out, "- operation: {}", md(&s.summary));
        let _ = writeln!(out, "- by: {}, {}", md(&who), s.time);
        for l in measurement_lines(s) {
            let _ = writeln!(out, "- measurement: {}", md(&l));
        }
        if let Some(t) = &s.tension {
            let _ = writeln!(out, "- tension: {}", tension_line(t));
        }
        let _ = writeln!(
            out,
            "- result: {} vertices ({} original, {} moved, {} reconstructed), {} triangles, area {} mm²; \
             reconstructed share of the surface {}{}",
            s.vertices,
            s.provenance.original,
            s.provenance.moved,
            s.provenance.reconstructed,
            s.triangles,
            area(s.area),
            percent(s.reconstructed_share),
            if s.changes_result || s.index == 0 { "" } else { " (unchanged by this step)" }
        );
        if !s.activities.is_empty() {
            let _ = writeln!(out, "- MorphoSource: {}", s.activities.join(", "));
        }
        let _ = writeln!(out, "- commit: `{}`", s.id);
        if !s.parents.is_empty() {
            let p: Vec<String> = s.parents.iter().map(|p| format!("`{p}`")).collect();
            let _ = writeln!(out, "- parents: {}", p.join(" "));
        }
        let _ = writeln!(out, "- result hash: `{}`\n", s.result);
        image(&mut out, pictures, &super::step_picture_file(s.index, "before"));
        image(&mut out, pictures, &super::step_picture_file(s.index, "after"));
    }

    if !h.comparisons.is_empty() {
        out.push_str(
            "## Comparison\n\nOther lines of restoration against this one (what `relic diff` reports).\n\n",
        );
        for c in &h.comparisons {
            let d = &c.diff;
            let _ = writeln!(out, "### {} (`{}`) against this restoration\n", md(&c.name), d.b.0.short(12));
            let _ = writeln!(
                out,
                "Symmetric Hausdorff distance **{} mm**, mean surface distance **{} mm** (point-to-triangle, both \
                 ways). Armature {}, weights {}.\n",
                mm(d.hausdorff_mm),
                mm(d.mean_distance_mm),
                if d.same_rig { "the same" } else { "different" },
                if d.same_weights { "the same" } else { "different" }
            );
            if let Some(v) = &d.vertices {
                let _ = writeln!(
                    out,
                    "Per vertex (the same delineated mesh): max {} mm, mean {} mm, RMS {} mm; {} vertices over {} mm.\n",
                    mm(v.max_mm),
                    mm(v.mean_mm),
                    mm(v.rms_mm),
                    v.over_threshold,
                    v.threshold_mm
                );
            }
            let step = |s: &crate::history::diff::StepName| {
                format!("`{}` {} — {}", s.id.0.short(12), md(&s.message), md(&s.summary))
            };
            for s in &d.ops.only_a {
                let _ = writeln!(out, "- only here: {}", step(s));
            }
            for s in &d.ops.only_b {
                let _ = writeln!(out, "- only in {}: {}", md(&c.name), step(s));
            }
            for ch in &d.ops.changed {
                let _ = writeln!(out, "- changed: {}; in {}: {}", step(&ch.a), md(&c.name), step(&ch.b));
            }
            if d.ops.only_a.is_empty() && d.ops.only_b.is_empty() && d.ops.changed.is_empty() {
                out.push_str("The same steps.\n");
            }
            out.push('\n');
            if !d.segments.is_empty() {
                out.push_str("| segment | angle (°) | distance (mm) | scale ratio |\n|---|---|---|---|\n");
                for s in &d.segments {
                    let _ = writeln!(
                        out,
                        "| {} | {} | {} | {} |",
                        md(&s.segment),
                        degrees(s.angle_deg),
                        mm(s.distance_mm),
                        scale_factor(s.scale_ratio)
                    );
                }
                out.push('\n');
            }
            image(&mut out, pictures, &super::heatmap_file(&c.name));
        }
    }

    out.push_str(
        "## How to verify\n\nAnyone with the published repository can rebuild every step and compare the result hashes \
         bit for bit. Clone it — which checks every object and re-evaluates every step on arrival — then:\n\n```sh\n",
    );
    for l in verify_commands(h) {
        let _ = writeln!(out, "{l}");
    }
    out.push_str("```\n\n| # | commit | result hash |\n|---|---|---|\n");
    for s in &h.steps {
        let _ = writeln!(out, "| {} | `{}` | `{}` |", s.index, s.id, s.result);
    }
    out
}
