//! The HTML report: one self-contained `index.html` (styles, pictures as `data:` URIs, the
//! three.js viewer and the retroanimation inlined), so it opens from a file with no network.

use super::{
    Animation, Comparison, History, Picture, Step, area, measurement_lines, mm, percent, tension_line,
    verify_commands,
};
use crate::history::describe::{degrees, scale_factor};
use std::fmt::Write as _;

/// The bundled three.js viewer (`assets/viewer/build.sh` regenerates it).
const VIEWER_JS: &str = include_str!("../../assets/viewer/viewer.min.js");
/// The page's styles.
const STYLE_CSS: &str = include_str!("style.css");
/// Records errors and console errors into the page (`data-errors` on `<html>`, `#relic-errors`),
/// so that a reader — or a test — sees them.
const ERRORS_JS: &str = include_str!("errors.js");

/// Escapes text for HTML content and attribute values.
pub(super) fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

/// Escapes `text` and writes its `backquoted` spans as `<code>`.
fn code_spans(text: &str) -> String {
    text.split('`')
        .enumerate()
        .map(|(k, part)| if k % 2 == 1 { format!("<code>{}</code>", esc(part)) } else { esc(part) })
        .collect()
}

/// Makes text safe inside a `<script>` element: no `</script`, no `<!--`.
fn script_safe(s: &str) -> String {
    s.replace("</", "<\\/").replace("<!--", "<\\!--")
}

/// Standard base64 (RFC 4648, with padding).
pub(super) fn base64(bytes: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], *chunk.get(1).unwrap_or(&0), *chunk.get(2).unwrap_or(&0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ABC[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

fn figure(out: &mut String, p: &Picture) {
    let _ = write!(
        out,
        "<figure><img alt=\"{}\" src=\"data:image/png;base64,{}\"><figcaption>{}</figcaption></figure>",
        esc(&p.caption),
        base64(&p.png),
        esc(&p.caption)
    );
}

fn picture<'a>(pictures: &'a [Picture], file: &str) -> Option<&'a Picture> {
    pictures.iter().find(|p| p.file == file)
}

fn step_article(out: &mut String, s: &Step, pictures: &[Picture]) {
    let _ = write!(
        out,
        "<article class=\"step\" id=\"step-{}\"><h3>Step {} · {}</h3>",
        s.index,
        s.index,
        esc(s.message.lines().next().unwrap_or(""))
    );
    let rest: Vec<&str> = s.message.lines().skip(1).collect();
    if !rest.is_empty() {
        let _ = write!(out, "<p class=\"message\">{}</p>", esc(rest.join("\n").trim()));
    }
    let who = match &s.author_email {
        Some(e) => format!("{} &lt;{}&gt;", esc(&s.author_name), esc(e)),
        None => esc(&s.author_name),
    };
    let _ = write!(out, "<dl><dt>operation</dt><dd>{}</dd>", esc(&s.summary));
    let _ = write!(out, "<dt>by</dt><dd>{who}, {}</dd>", esc(&s.time));
    let lines = measurement_lines(s);
    if !lines.is_empty() {
        let _ = write!(out, "<dt>measurements</dt><dd><ul>");
        for l in &lines {
            let _ = write!(out, "<li>{}</li>", esc(l));
        }
        let _ = write!(out, "</ul></dd>");
    }
    if let Some(t) = &s.tension {
        let _ = write!(out, "<dt>tension</dt><dd>{}</dd>", esc(&tension_line(t)));
    }
    let _ = write!(
        out,
        "<dt>result</dt><dd>{} vertices ({} original, {} moved, {} reconstructed), {} triangles, area {} mm²; \
         reconstructed share of the surface {}{}</dd>",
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
        let _ = write!(out, "<dt>MorphoSource</dt><dd>{}</dd>", esc(&s.activities.join(", ")));
    }
    let _ = write!(out, "<dt>commit</dt><dd><code class=\"commit\">{}</code></dd>", s.id);
    if !s.parents.is_empty() {
        let p: Vec<String> = s.parents.iter().map(|p| format!("<code>{p}</code>")).collect();
        let _ = write!(out, "<dt>parents</dt><dd>{}</dd>", p.join(" "));
    }
    let _ = write!(out, "<dt>result hash</dt><dd><code class=\"result\">{}</code></dd></dl>", s.result);
    let before = picture(pictures, &super::step_picture_file(s.index, "before"));
    let after = picture(pictures, &super::step_picture_file(s.index, "after"));
    if before.is_some() || after.is_some() {
        out.push_str("<div class=\"figures\">");
        for p in [before, after].into_iter().flatten() {
            figure(out, p);
        }
        out.push_str("</div>");
    }
    out.push_str("</article>\n");
}

fn comparison(out: &mut String, c: &Comparison, pictures: &[Picture]) {
    let d = &c.diff;
    let _ = write!(
        out,
        "<article class=\"compare\"><h3>{} (<code>{}</code>) against this restoration</h3>",
        esc(&c.name),
        d.b.0.short(12)
    );
    let _ = write!(
        out,
        "<p>Symmetric Hausdorff distance <strong>{} mm</strong>, mean surface distance <strong>{} mm</strong> \
         (point-to-triangle, both ways). Armature {}, weights {}.</p>",
        mm(d.hausdorff_mm),
        mm(d.mean_distance_mm),
        if d.same_rig { "the same" } else { "different" },
        if d.same_weights { "the same" } else { "different" }
    );
    if let Some(v) = &d.vertices {
        let _ = write!(
            out,
            "<p>Per vertex (the same delineated mesh): max {} mm, mean {} mm, RMS {} mm; {} vertices over {} mm.</p>",
            mm(v.max_mm),
            mm(v.mean_mm),
            mm(v.rms_mm),
            v.over_threshold,
            v.threshold_mm
        );
    }
    let step = |s: &crate::history::diff::StepName| {
        format!("<code>{}</code> {} — {}", s.id.0.short(12), esc(&s.message), esc(&s.summary))
    };
    if !(d.ops.only_a.is_empty() && d.ops.only_b.is_empty() && d.ops.changed.is_empty()) {
        out.push_str("<ul class=\"ops\">");
        for s in &d.ops.only_a {
            let _ = write!(out, "<li>only here: {}</li>", step(s));
        }
        for s in &d.ops.only_b {
            let _ = write!(out, "<li>only in {}: {}</li>", esc(&c.name), step(s));
        }
        for ch in &d.ops.changed {
            let _ = write!(out, "<li>changed: {}<br>in {}: {}</li>", step(&ch.a), esc(&c.name), step(&ch.b));
        }
        out.push_str("</ul>");
    } else {
        out.push_str("<p>The same steps.</p>");
    }
    if !d.segments.is_empty() {
        out.push_str(
            "<div class=\"table\"><table><thead><tr><th>segment</th><th>angle (°)</th><th>distance (mm)</th><th>scale ratio</th></tr></thead><tbody>",
        );
        for s in &d.segments {
            let _ = write!(
                out,
                "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                esc(&s.segment),
                degrees(s.angle_deg),
                mm(s.distance_mm),
                scale_factor(s.scale_ratio)
            );
        }
        out.push_str("</tbody></table></div>");
    }
    for s in &d.segments_only_a {
        let _ = write!(out, "<p>Segment only here: {}</p>", esc(s));
    }
    for s in &d.segments_only_b {
        let _ = write!(out, "<p>Segment only in {}: {}</p>", esc(&c.name), esc(s));
    }
    if let Some(p) = picture(pictures, &super::heatmap_file(&c.name)) {
        figure(out, p);
    }
    out.push_str("</article>\n");
}

/// Writes the page. `animation` is the retroanimation to play, or why there is none.
pub fn page(h: &History, pictures: &[Picture], animation: Result<&Animation, &String>) -> String {
    let mut out = String::new();
    let last = h.steps.last();
    let title = format!("Restoration of {}", h.specimen);
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\" data-errors=\"0\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <meta name=\"generator\" content=\"relic {}\"><title>{}</title>\
         <script>{}</script><style>{}</style></head>\n<body data-viewer=\"none\">\n",
        esc(&h.relic_version),
        esc(&title),
        script_safe(ERRORS_JS),
        STYLE_CSS
    );
    let _ = write!(out, "<header><h1>{}</h1>", esc(&title));
    if let Some(l) = last {
        let _ = write!(
            out,
            "<p>The audit trail of revision <code>{}</code>: commit <code class=\"commit\">{}</code>, result hash \
             <code class=\"result\">{}</code>. {} Written by relic {} from the history alone: every number below \
             can be recomputed with <code>relic verify</code>.</p>",
            esc(&h.rev),
            l.id,
            l.result,
            esc(&super::scope_sentence(h)),
            esc(&h.relic_version)
        );
    }
    let _ = write!(out, "<p class=\"license\">{}</p>", code_spans(&super::license_sentence(h)));
    out.push_str(
        "<pre id=\"relic-errors\" hidden></pre></header>\n<nav><a href=\"#specimen\">specimen</a> · ",
    );
    out.push_str("<a href=\"#retroanimation\">retroanimation</a> · ");
    out.push_str("<a href=\"#steps\">steps</a> · ");
    if !h.comparisons.is_empty() {
        out.push_str("<a href=\"#compare\">comparison</a> · ");
    }
    out.push_str("<a href=\"#verify\">how to verify</a></nav>\n");

    // The specimen.
    out.push_str("<section id=\"specimen\"><h2>Specimen</h2>");
    if !h.steps.is_empty() {
        let _ = write!(
            out,
            "<p><strong>{}</strong>. {}</p>",
            esc(&h.specimen),
            esc(&super::delineated_sentence(h))
        );
    }
    if let Some(l) = last {
        let _ = write!(
            out,
            "<p>Restored: {} vertices ({} original, {} moved by retrodeformation, {} reconstructed), {} triangles, \
             area {} mm²; reconstructed share of the surface <strong>{}</strong>.</p>",
            l.vertices,
            l.provenance.original,
            l.provenance.moved,
            l.provenance.reconstructed,
            l.triangles,
            area(l.area),
            percent(l.reconstructed_share)
        );
        if let Some(t) = &l.tension {
            let _ = write!(out, "<p>Tension of the restored mesh: {}.</p>", esc(&tension_line(t)));
        }
    }
    let maps: Vec<&Picture> =
        ["img/tension.png", "img/provenance.png"].iter().filter_map(|f| picture(pictures, f)).collect();
    if !maps.is_empty() {
        out.push_str("<div class=\"figures\">");
        for p in maps {
            figure(&mut out, p);
        }
        out.push_str("</div>");
    }
    out.push_str("</section>\n");

    out.push_str("<section id=\"retroanimation\"><h2>Retroanimation</h2>");
    match &animation {
        Ok(a) => {
            let _ = write!(
                out,
                "<p>From the delineated fossil to the restoration, one step every {} s of the animation (drag to \
                 turn, scroll to zoom; the slider moves through the steps). The same motion is in \
                 <code>relic animate</code>'s glTF file.</p>",
                a.seconds_per_step
            );
            if let Some(n) = &a.note {
                let _ = write!(out, "<p class=\"note\">{}</p>", esc(n));
            }
            out.push_str(
                "<div class=\"viewer\"><canvas id=\"relic-viewer\"></canvas></div>\
                 <p class=\"controls\"><button id=\"relic-play\" type=\"button\">pause</button> \
                 <input id=\"relic-time\" type=\"range\" min=\"0\" value=\"0\"> <span id=\"relic-step\"></span></p>",
            );
        }
        Err(why) => {
            let _ = write!(out, "<p class=\"note\">No retroanimation: {}</p>", esc(why));
        }
    }
    out.push_str("</section>\n");

    // The steps.
    out.push_str(
        "<section id=\"steps\"><h2>Steps</h2><div class=\"table\"><table class=\"steps\"><thead><tr><th>#</th><th>step</th><th>kind</th>\
         <th>author</th><th>time</th><th>commit</th><th>result</th></tr></thead><tbody>",
    );
    for s in &h.steps {
        let _ = write!(
            out,
            "<tr><td><a href=\"#step-{}\">{}</a></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td><code>{}</code></td>\
             <td><code>{}</code></td></tr>",
            s.index,
            s.index,
            esc(s.message.lines().next().unwrap_or("")),
            esc(&s.kind),
            esc(&s.author_name),
            esc(&s.time),
            s.id.0.short(12),
            &s.result.to_hex()[..16]
        );
    }
    out.push_str("</tbody></table></div>\n");
    for s in &h.steps {
        step_article(&mut out, s, pictures);
    }
    out.push_str("</section>\n");

    if !h.comparisons.is_empty() {
        out.push_str("<section id=\"compare\"><h2>Comparison</h2><p>Other lines of restoration against this one \
                      (what <code>relic diff</code> reports; heatmaps colour the other result by its distance to this \
                      one, blue 0 to red at the largest distance).</p>");
        for c in &h.comparisons {
            comparison(&mut out, c, pictures);
        }
        out.push_str("</section>\n");
    }

    out.push_str("<section id=\"verify\"><h2>How to verify</h2><p>Anyone with the published repository can rebuild \
                  every step and compare the result hashes bit for bit (relic's evaluation uses only + − × ÷ √ in a \
                  fixed order). Clone it — which checks every object and re-evaluates every step on arrival — then:</p><pre>");
    for l in verify_commands(h) {
        let _ = writeln!(out, "{}", esc(&l));
    }
    out.push_str("</pre><p>The result hash of an exported mesh: <code>relic export REV -o result.ply</code> then \
                  <code>relic hash result.ply</code> (the canonical hash is specified in relic's \
                  <code>schema/objects.md</code>).</p><div class=\"table\"><table class=\"hashes\"><thead><tr><th>#</th><th>commit</th>\
                  <th>result hash</th></tr></thead><tbody>");
    for s in &h.steps {
        let _ = write!(
            out,
            "<tr><td>{}</td><td><code>{}</code></td><td><code>{}</code></td></tr>",
            s.index, s.id, s.result
        );
    }
    out.push_str("</tbody></table></div></section>\n");
    let _ = writeln!(out, "<footer>relic {} · commit {}</footer>", esc(&h.relic_version), h.head);

    if let Ok(a) = animation {
        let names: Vec<String> =
            h.steps.iter().map(|s| s.message.lines().next().unwrap_or("").to_string()).collect();
        let names = serde_json::to_string(&names).unwrap_or_else(|_| "[]".into());
        let _ = writeln!(out, "<script>{}</script>", script_safe(VIEWER_JS));
        let _ = writeln!(
            out,
            "<script>RelicViewer.start({{canvas: document.getElementById('relic-viewer'), \
             button: document.getElementById('relic-play'), slider: document.getElementById('relic-time'), \
             label: document.getElementById('relic-step'), steps: {}, secondsPerStep: {}, glb: \"{}\"}});</script>",
            script_safe(&names),
            a.seconds_per_step,
            base64(&a.glb)
        );
    }
    out.push_str("</body></html>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc_4648() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foo"), "Zm9v");
        assert_eq!(base64(b"foob"), "Zm9vYg==");
        assert_eq!(base64(b"fooba"), "Zm9vYmE=");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
    }

    #[test]
    fn escaping() {
        assert_eq!(esc("<a href=\"x\">&'"), "&lt;a href=&quot;x&quot;&gt;&amp;&#39;");
        assert_eq!(script_safe("\"</script><!--\""), "\"<\\/script><\\!--\"");
        assert!(!VIEWER_JS.contains("</script"));
    }
}
