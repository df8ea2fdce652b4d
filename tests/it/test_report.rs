//! `relic report`: the HTML page (opened in headless Chromium), the Markdown supplement and the
//! RO-Crate with PROV (parsed by the Python `rocrate` and `prov` packages).
//!
//! Tests that need Chromium or the Python packages print that they are skipped when these are
//! missing, except with `CI=true`, where a missing component fails them (`.ci/run` installs them).

use crate::common::{TestEnv, fixture};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Whether an external component is there; without it, skips (prints how to install it) or,
/// under `CI=true`, fails.
fn available(what: &str, present: bool, install: &str) -> bool {
    if present {
        return true;
    }
    if std::env::var("CI").as_deref() == Ok("true") {
        panic!("{what} is missing and CI=true: install it ({install})");
    }
    eprintln!("skipped: {what} is missing; install it with `{install}`");
    false
}

fn chromium() -> Option<PathBuf> {
    ["/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome"]
        .iter()
        .map(PathBuf::from)
        .find(|p| p.exists())
}

/// The Python with `rocrate` and `prov`: `RELIC_REPORT_PYTHON` (set by `.ci/run`), else `python3`.
fn python() -> String {
    std::env::var("RELIC_REPORT_PYTHON").unwrap_or_else(|_| "python3".into())
}

fn python_has(module: &str) -> bool {
    Command::new(python())
        .args(["-c", &format!("import {module}")])
        .stdin(std::process::Stdio::null())
        .output()
        .is_ok_and(|o| o.status.success())
}

/// The rib oracle case with a small restoration on `main`: rig, weights, anatomical axes, a
/// rotation, a translation and a smoothing; `team-b` rotates fragment 4 further.
fn restored(env: &TestEnv) {
    let dir = fixture("blender/rib");
    let d = |f: &str| dir.join(f).display().to_string();
    env.run(&["init", &d("base.obj"), "--name", "NMB R.1234 <rib> & co"]).ok();
    env.run(&["rig", "import", "--format", "blender", &d("rig.json")]).ok();
    env.run(&["weights", "import", "--format", "blender", &d("weights.json")]).ok();
    env.run(&["axes", "--anterior", "+X", "--dorsal", "+Z"]).ok();
    env.run(&["pose", "seg4", "--rotate", "dorsal:8", "-m", "rotate fragment 4"]).ok();
    env.run(&["branch", "team-b"]).ok();
    env.run(&["pose", "seg2", "--translate", "0.5,0,0", "--space", "anatomical", "-m", "move fragment 2"])
        .ok();
    env.run(&["smooth", "--region", "60,0,0,8", "--iterations", "2", "-m", "smooth the broken end"]).ok();
    env.run(&["switch", "team-b"]).ok();
    env.run(&["pose", "seg4", "--rotate", "dorsal:2", "-m", "rotate fragment 4 further"]).ok();
    env.run(&["switch", "main"]).ok();
}

/// `relic log --json` of main, oldest first.
fn steps(env: &TestEnv) -> Vec<Value> {
    let mut v: Vec<Value> = serde_json::from_str(env.run(&["log", "main", "--json"]).ok()).expect("json");
    v.reverse();
    v
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn html_report_lists_every_step_with_its_hashes_and_is_deterministic() {
    let env = TestEnv::new();
    restored(&env);
    let out = env.run(&["report", "-o", "report", "--compare", "team-b"]);
    assert!(out.ok().trim_end().ends_with("index.html"), "{}", out.stdout);
    let html = read(&env.path().join("report/index.html"));
    let log = steps(&env);
    assert_eq!(log.len(), 7);
    let mut at = 0;
    for (k, s) in log.iter().enumerate() {
        let id = s["id"].as_str().expect("id");
        let result = s["result"].as_str().expect("result");
        // In order, each with its message, commit id and result hash.
        let article = html[at..].find(&format!("id=\"step-{k}\"")).map(|i| i + at).expect("step article");
        let end = html[article..].find("</article>").expect("end") + article;
        let body = &html[article..end];
        assert!(body.contains(id) && body.contains(result), "step {k} lacks its hashes");
        assert!(
            body.contains(
                &s["message"].as_str().expect("message").replace('<', "&lt;").replace('&', "&amp;")
            )
        );
        assert!(body.contains("Test Preparator") && body.contains("2023-11-14T22:13:20+00:00"));
        at = end;
    }
    // The anatomical wording and the measurements of the rotation, as `relic show` words them.
    let show: Value = serde_json::from_str(env.run(&["show", "main~2", "--json"]).ok()).expect("json");
    let words = show["measurements"][0]["anatomical"].as_str().expect("words");
    assert!(html.contains(&words.replace('<', "&lt;")), "lacks {words:?}");
    assert!(html.contains("rotated 8.000° about"));
    // Tension of the smoothing step and the reconstructed share.
    assert!(html.contains("stretched and") && html.contains("reconstructed share of the surface"));
    // The specimen's name is escaped; the comparison is there with its distances.
    assert!(html.contains("NMB R.1234 &lt;rib&gt; &amp; co") && !html.contains("<rib>"));
    let diff: Value =
        serde_json::from_str(env.run(&["diff", "main", "team-b", "--json"]).ok()).expect("diff");
    let h = diff["hausdorff_mm"].as_f64().expect("h");
    assert!(
        html.contains("id=\"compare\"")
            && html.contains(&format!("{h:.4}").trim_end_matches('0').to_string())
    );
    assert!(html.contains("relic verify --all") && html.contains("relic clone"));
    // Pictures, inlined as PNG data: before and after every step that changes the result (the
    // delineation has only its "after"), the final tension and provenance maps, the heatmap.
    let changing: Vec<usize> = {
        let mut last = "";
        let mut out = Vec::new();
        for (k, s) in log.iter().enumerate() {
            let r = s["result"].as_str().expect("result");
            if k == 0 || r != last {
                out.push(k);
            }
            last = r;
        }
        out
    };
    assert!(changing.len() >= 4 && changing.len() < log.len(), "{changing:?}");
    let images = html.matches("src=\"data:image/png;base64,iVBORw0KGgo").count();
    assert_eq!(images, 2 * changing.len() - 1 + 2 + 1, "pictures in the page");
    for k in 0..log.len() {
        let article = html.find(&format!("id=\"step-{k}\"")).expect("article");
        let end = html[article..].find("</article>").expect("end") + article;
        let body = &html[article..end];
        let pictures = body.matches("<img ").count();
        let want = if k == 0 {
            1
        } else if changing.contains(&k) {
            2
        } else {
            0
        };
        assert_eq!(pictures, want, "step {k}");
        if want == 2 {
            assert!(body.contains(&format!("Step {k} before")) && body.contains(&format!("Step {k} after")));
        }
    }
    assert!(
        html.contains("alt=\"Tension map of the restored mesh\"") && html.contains("alt=\"Provenance of")
    );
    let compare = html.find("id=\"compare\"").expect("compare");
    assert!(html[compare..].contains("alt=\"team-b coloured by its distance"));
    // The retroanimation: the .glb inline, with the bundled three.js.
    assert!(html.contains("glb: \"Z2xURg"), "no inline .glb (base64 of \"glTF\")");
    assert!(html.contains("three.js 0.187.0") && html.contains("id=\"relic-viewer\""));
    // No network at view time: the markup names nothing elsewhere (the bundled three.js has a
    // loader that could fetch; the Chromium test runs the page with the network off).
    let mut markup = String::new();
    let mut rest = html.as_str();
    while let Some(i) = rest.find("<script>") {
        markup.push_str(&rest[..i]);
        rest = &rest[i..];
        rest = &rest[rest.find("</script>").expect("script end")..];
    }
    markup.push_str(rest);
    for needle in ["src=\"http", "href=\"http", "src=\"//", "href=\"//", "url(http", "<link", "<iframe"] {
        assert!(!markup.contains(needle), "the page refers to the network: {needle}");
    }
    assert!(!markup.contains("<script src"));
    // The same history and options give the same bytes.
    env.run(&["report", "-o", "again", "--compare", "team-b"]).ok();
    assert_eq!(html, read(&env.path().join("again/index.html")));
}

/// The text after `label` on the line of `relic show` that starts with it, without `suffix`.
fn show_line(show: &str, label: &str, suffix: &str) -> String {
    let line =
        show.lines().find(|l| l.starts_with(label)).unwrap_or_else(|| panic!("no {label:?} in {show}"));
    line[label.len()..].trim_end_matches(suffix).to_string()
}

/// The report writes angles, distances, scales and areas exactly as `relic show` prints them.
#[test]
fn report_numbers_are_written_as_show_prints_them() {
    let env = TestEnv::new();
    restored(&env);
    env.run(&["pose", "seg3", "--scale", "0.98", "-m", "shrink fragment 3"]).ok();
    let rotate = env.run(&["show", "main~3"]).ok().to_string();
    let rotation = show_line(&rotate, "  rotation     ", " (armature axes)");
    assert!(rotation.starts_with("8.000° about ("), "{rotation}");
    let moved = env.run(&["show", "main~2"]).ok().to_string();
    let translation = show_line(&moved, "  translation  ", " (head, armature axes)");
    let scaled = env.run(&["show", "main"]).ok().to_string();
    let scale = show_line(&scaled, "  scale        ", "");
    let area = show_line(&scaled, "area    ", "");
    env.run(&["report", "-o", "html"]).ok();
    env.run(&["report", "-o", "md", "--format", "md"]).ok();
    let html = read(&env.path().join("html/index.html"));
    let md = read(&env.path().join("md/README.md"));
    for (what, page) in [("html", &html), ("md", &md)] {
        assert!(page.contains(&format!("rotated {rotation}")), "{what} lacks the rotation {rotation:?}");
        assert!(page.contains(&format!("head moved {translation}")), "{what} lacks {translation:?}");
        assert!(page.contains(&format!("scaled {scale}")), "{what} lacks the scale {scale:?}");
        assert!(page.contains(&format!("area {area} mm²")), "{what} lacks the area {area:?}");
    }
}

#[test]
fn markdown_report_has_the_steps_and_its_pictures_beside_it() {
    let env = TestEnv::new();
    restored(&env);
    env.run(&["report", "-o", "md", "--format", "md"]).ok();
    let md = read(&env.path().join("md/README.md"));
    for s in steps(&env) {
        assert!(md.contains(s["id"].as_str().expect("id")));
        assert!(md.contains(s["result"].as_str().expect("result")));
    }
    assert!(md.contains("## How to verify") && md.contains("relic verify --all"));
    // Every picture the page names is a PNG file beside it, and every PNG there is named.
    let mut named = Vec::new();
    for line in md.lines().filter(|l| l.starts_with("![")) {
        let file = &line[line.find("](").expect("link") + 2..line.len() - 1];
        let bytes = std::fs::read(env.path().join("md").join(file)).expect("picture file");
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{file}");
        named.push(file.to_string());
    }
    assert!(named.contains(&"img/step-00-after.png".to_string()), "{named:?}");
    assert!(
        named.contains(&"img/tension.png".to_string()) && named.contains(&"img/provenance.png".to_string())
    );
    assert!(named.iter().any(|f| f.ends_with("-before.png")));
    let mut files: Vec<String> = std::fs::read_dir(env.path().join("md/img"))
        .expect("img")
        .map(|e| format!("img/{}", e.expect("entry").file_name().to_string_lossy()))
        .collect();
    files.sort();
    named.sort();
    assert_eq!(files, named);
}

/// The pixels of a report picture inside the mesh's drawing area (below the caption, above the
/// scale bar, left of the legend column) that are not background.
fn silhouette(path: &Path) -> Vec<bool> {
    let (w, h, px) = decode_png(path);
    assert_eq!((w, h), (480, 360), "{}", path.display());
    let mut mask = Vec::new();
    for y in 24..h - 40 {
        for x in 0..w * 7 / 10 - 4 {
            mask.push(px[y * w + x] != [255, 255, 255]);
        }
    }
    assert!(mask.iter().filter(|&&m| m).count() > 500, "{}: the mesh is drawn", path.display());
    mask
}

/// Pixels of the colour that marks what a step changed (a shaded red).
fn marked(path: &Path) -> usize {
    let (w, _, px) = decode_png(path);
    px.iter()
        .enumerate()
        .filter(|(i, c)| {
            i % w < w * 7 / 10 - 4 && c[0] > 60 && u32::from(c[0]) > 2 * u32::from(c[1]).max(u32::from(c[2]))
        })
        .count()
}

#[test]
fn a_reports_pictures_share_one_scale_and_mark_what_each_step_changed() {
    let env = TestEnv::new();
    restored(&env);
    env.run(&["report", "-o", "md", "--format", "md"]).ok();
    let img = env.path().join("md/img");
    let steps = steps(&env);
    let index = |msg: &str| steps.iter().position(|s| s["message"].as_str() == Some(msg)).expect(msg);
    let last = steps.len() - 1;
    // The reported result is drawn with the same pixels in its step picture and in both maps.
    let after = silhouette(&img.join(format!("step-{last:02}-after.png")));
    assert_eq!(after, silhouette(&img.join("tension.png")), "step picture and tension map differ in scale");
    assert_eq!(after, silhouette(&img.join("provenance.png")));
    // Every step picture is in that framing: the delineation's picture covers the same area,
    // give or take the fragments' gaps.
    let first = silhouette(&img.join("step-00-after.png"));
    let overlap = first.iter().zip(&after).filter(|(a, b)| **a && **b).count();
    assert!(overlap * 10 > after.iter().filter(|&&m| m).count() * 8, "the delineation is drawn elsewhere");
    // The turned fragment is marked on both sides of its step; the delineation marks nothing.
    let turned = index("rotate fragment 4");
    let (b, a) = (
        marked(&img.join(format!("step-{turned:02}-before.png"))),
        marked(&img.join(format!("step-{turned:02}-after.png"))),
    );
    assert!(a > 200 && b > 200, "turned fragment marked: before {b} px, after {a} px");
    assert_eq!(marked(&img.join("step-00-after.png")), 0);
    let md = read(&env.path().join("md/README.md"));
    assert!(md.contains(&format!("Step {turned} after: rotate fragment 4")), "{md}");
}

#[test]
fn bad_input_writes_nothing() {
    let env = TestEnv::new();
    restored(&env);
    env.run(&["report", "nosuchrev", "-o", "r1"]).fails(2, "nosuchrev");
    assert!(!env.path().join("r1").exists());
    env.run(&["report", "-o", "r2", "--compare", "nosuchbranch"]).fails(2, "nosuchbranch");
    assert!(!env.path().join("r2").exists());
    env.run(&["report", "-o", "r3", "--compare", "team-b", "team-b"]).fails(2, "given twice");
    assert!(!env.path().join("r3").exists());
    std::fs::create_dir(env.path().join("full")).expect("dir");
    std::fs::write(env.path().join("full/notes.txt"), "mine").expect("file");
    env.run(&["report", "-o", "full"]).fails(2, "not empty");
    assert_eq!(std::fs::read_dir(env.path().join("full")).expect("dir").count(), 1);
    env.run(&["report", "-o", "x", "--format", "pdf"]).fails(2, "pdf");
    assert!(!env.path().join("x").exists());
}

/// The crate in `dir` as the Python `rocrate` and `prov` packages read it: its actions, their
/// instruments, and the PROV activities and generations; `None` (skipped) without them.
fn parsed_by_python(dir: &Path) -> Option<Value> {
    let script = r#"
import sys, json
from rocrate.rocrate import ROCrate
import prov.model
crate = ROCrate(sys.argv[1])
actions = [e for e in crate.get_entities() if e.type == "CreateAction"]
doc = prov.model.ProvDocument.deserialize(sys.argv[1] + "/prov.json", format="json")
print(json.dumps({
  "actions": len(actions),
  "instrument": sorted({a["instrument"].id for a in actions}),
  "activities": len(list(doc.get_records(prov.model.ProvActivity))),
  "generations": len(list(doc.get_records(prov.model.ProvGeneration))),
}))
"#;
    let present = python_has("rocrate") && python_has("prov");
    if !available("python3 with the rocrate and prov packages", present, "pip install rocrate prov") {
        return None;
    }
    let out = Command::new(python()).args(["-c", script]).arg(dir).output().expect("python3");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    Some(serde_json::from_slice(&out.stdout).expect("json"))
}

/// A merge used both lines: the crate's action and the PROV activity of the merge take the
/// merged-in line's state as well as the first parent's, and PROV says the merged-in commit
/// informed it.
#[test]
fn a_merge_step_uses_both_lines_in_the_crate_and_prov() {
    let env = TestEnv::new();
    restored(&env);
    env.run(&["merge", "team-b", "-m", "merge team b"]).ok();
    // The merge is measured against its first parent: team b's further 2° of fragment 4.
    let m = serde_json::from_str::<Value>(env.run(&["show", "--json"]).ok()).expect("json")["measurements"]
        .clone();
    assert_eq!(m.as_array().map(Vec::len), Some(1), "{m:#}");
    assert_eq!(m[0]["segment"], "seg4");
    assert!((m[0]["angle_deg"].as_f64().expect("angle") - 2.0).abs() < 1e-3, "{m:#}");
    let theirs = serde_json::from_str::<Value>(env.run(&["show", "team-b", "--json"]).ok()).expect("json");
    let (their_id, their_state) = (
        theirs["id"].as_str().expect("id").to_string(),
        theirs["state"].as_str().expect("state").to_string(),
    );
    env.run(&["report", "-o", "crate", "--format", "ro-crate"]).ok();
    let dir = env.path().join("crate");
    let meta: Value = serde_json::from_str(&read(&dir.join("ro-crate-metadata.json"))).expect("json");
    let graph = meta["@graph"].as_array().expect("graph");
    let merge = graph
        .iter()
        .rfind(|e| e["@type"] == "CreateAction" && e["@id"].as_str().is_some_and(|i| i.starts_with("#step-")))
        .expect("the merge's action");
    let objects: Vec<&str> =
        merge["object"].as_array().expect("object").iter().map(|o| o["@id"].as_str().expect("id")).collect();
    let theirs_id = format!("#state-{their_state}");
    assert!(objects.contains(&theirs_id.as_str()), "{objects:?}");
    assert!(objects.len() >= 3, "the first parent's state and mesh, and the merged-in state: {objects:?}");
    assert!(graph.iter().any(|e| e["@id"] == serde_json::json!(theirs_id)));
    let prov: Value = serde_json::from_str(&read(&dir.join("prov.json"))).expect("prov");
    let used: Vec<&Value> = prov["used"].as_object().expect("used").values().collect();
    assert!(
        used.iter().any(|u| u["prov:entity"] == serde_json::json!(format!("state:{their_state}"))),
        "{used:?}"
    );
    let informed: Vec<&Value> = prov["wasInformedBy"].as_object().expect("informed").values().collect();
    assert!(
        informed.iter().any(|i| i["prov:informant"] == serde_json::json!(format!("commit:{their_id}"))),
        "{informed:?}"
    );
    // The packages read it: one action per first-parent step, and the merged-in commit is an
    // activity of its own.
    if let Some(got) = parsed_by_python(&dir) {
        // The log holds team-b's one commit besides the first-parent steps; the retroanimation
        // is an action of its own.
        let first_parent = steps(&env).len() - 1;
        assert_eq!(got["actions"], first_parent + 1);
        assert_eq!(got["activities"], first_parent + 1);
    }
}

#[test]
fn ro_crate_parses_with_rocrate_and_prov() {
    let env = TestEnv::new();
    restored(&env);
    env.run(&["report", "-o", "crate", "--format", "ro-crate"]).ok();
    let dir = env.path().join("crate");
    let meta: Value = serde_json::from_str(&read(&dir.join("ro-crate-metadata.json"))).expect("json");
    let graph = meta["@graph"].as_array().expect("graph");
    let log = steps(&env);
    let actions: Vec<&Value> = graph
        .iter()
        .filter(|e| {
            e["@type"] == "CreateAction" && e["@id"].as_str().is_some_and(|i| i.starts_with("#step-"))
        })
        .collect();
    assert_eq!(actions.len(), log.len());
    for (a, s) in actions.iter().zip(&log) {
        assert_eq!(a["identifier"], s["id"]);
        assert_eq!(a["instrument"]["@id"], "#relic");
        assert_eq!(a["agent"]["@id"], "mailto:preparator@example.org");
        // The result mesh is in the crate and hashes to the step's result.
        let mesh = a["result"].as_array().expect("result")[1]["@id"].as_str().expect("mesh").to_string();
        let file = graph.iter().find(|e| e["@id"] == mesh.as_str()).expect("mesh entity");
        assert_eq!(file["identifier"], s["result"]);
        let hash = env.run(&["hash", &dir.join(&mesh).display().to_string()]);
        assert!(hash.ok().starts_with(s["result"].as_str().expect("result")));
    }
    // The pictures are data entities of the root and files of the crate.
    let root = graph.iter().find(|e| e["@id"] == "./").expect("root");
    let parts: Vec<&str> =
        root["hasPart"].as_array().expect("parts").iter().map(|p| p["@id"].as_str().expect("id")).collect();
    let pngs: Vec<&Value> = graph.iter().filter(|e| e["encodingFormat"] == "image/png").collect();
    assert!(pngs.len() >= 5, "{} pictures", pngs.len());
    for p in &pngs {
        let file = p["@id"].as_str().expect("id");
        assert!(parts.contains(&file), "{file} is not part of the crate");
        let bytes = std::fs::read(dir.join(file)).expect("picture");
        assert_eq!(p["contentSize"], bytes.len().to_string());
        assert_eq!(&bytes[..4], b"\x89PNG");
    }
    let relic = graph.iter().find(|e| e["@id"] == "#relic").expect("relic");
    assert_eq!(relic["@type"], "SoftwareApplication");
    assert_eq!(relic["version"], env!("CARGO_PKG_VERSION"));
    let kinds: Vec<&str> = graph
        .iter()
        .filter(|e| e["@type"] == "ProcessingEvent")
        .map(|e| e["processingActivityType"].as_str().expect("type"))
        .collect();
    assert_eq!(kinds, ["TransformRotation", "TransformTranslation", "SmoothingNoiseReduction"]);
    let Some(got) = parsed_by_python(&dir) else { return };
    assert_eq!(got["actions"], log.len() + 1, "the steps and the retroanimation");
    assert_eq!(got["instrument"], serde_json::json!(["#relic"]));
    assert_eq!(got["activities"], log.len());
    assert_eq!(got["generations"], log.len());
}

/// The crate's root dataset and its entities by `@id`.
fn crate_graph(dir: &Path) -> Vec<Value> {
    let meta: Value = serde_json::from_str(&read(&dir.join("ro-crate-metadata.json"))).expect("json");
    meta["@graph"].as_array().expect("graph").clone()
}

fn entity<'a>(graph: &'a [Value], id: &str) -> &'a Value {
    graph.iter().find(|e| e["@id"] == id).unwrap_or_else(|| panic!("no entity {id}"))
}

/// Every file of the crate (but its metadata) is a File entity whose `sha256` and `contentSize`
/// are those of the bytes on disk, as `sha256sum` computes them.
#[test]
fn every_file_of_the_crate_has_its_sha256() {
    let env = TestEnv::new();
    restored(&env);
    env.run(&["report", "-o", "crate", "--format", "ro-crate", "--compare", "team-b"]).ok();
    let dir = env.path().join("crate");
    let meta = read(&dir.join("ro-crate-metadata.json"));
    assert!(meta.contains("\"sha256\": \"https://w3id.org/ro/terms/workflow-run#sha256\""), "no sha256 term");
    let graph = crate_graph(&dir);
    let mut on_disk = Vec::new();
    let mut stack = vec![dir.clone()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("dir") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                stack.push(p);
            } else {
                on_disk.push(p.strip_prefix(&dir).expect("inside").to_string_lossy().into_owned());
            }
        }
    }
    on_disk.retain(|f| f != "ro-crate-metadata.json");
    on_disk.sort();
    let mut files: Vec<String> = graph
        .iter()
        .filter(|e| e["@type"] == "File")
        .map(|e| e["@id"].as_str().expect("id").to_string())
        .collect();
    files.sort();
    assert_eq!(files, on_disk, "the File entities are the files of the crate");
    assert!(files.iter().any(|f| f.ends_with(".ply")) && files.iter().any(|f| f.ends_with(".glb")));
    let sums = Command::new("sha256sum").args(&files).current_dir(&dir).output().expect("sha256sum");
    assert!(sums.status.success(), "{}", String::from_utf8_lossy(&sums.stderr));
    let sums = String::from_utf8(sums.stdout).expect("utf-8");
    for line in sums.lines() {
        let (sum, file) = line.split_once("  ").expect("sum  file");
        let e = entity(&graph, file);
        assert_eq!(e["sha256"], sum, "{file}");
        let bytes = std::fs::metadata(dir.join(file)).expect("file").len();
        assert_eq!(e["contentSize"], bytes.to_string(), "{file}");
    }
    assert_eq!(sums.lines().count(), files.len());
}

/// `--license` names the license in the crate's root (an SPDX identifier as its SPDX URL
/// entity, a URL as it is) and in the pages; without it the crate has none and the pages say
/// that none was stated; a value that is neither is refused, naming it, and nothing is written.
#[test]
fn license_is_stated_in_the_crate_and_the_pages() {
    let env = TestEnv::new();
    restored(&env);
    env.run(&["report", "-o", "c1", "--format", "ro-crate", "--license", "cc-by-4.0"]).ok();
    let graph = crate_graph(&env.path().join("c1"));
    let spdx = "http://spdx.org/licenses/CC-BY-4.0";
    assert_eq!(entity(&graph, "./")["license"], serde_json::json!({"@id": spdx}));
    let l = entity(&graph, spdx);
    assert_eq!((&l["@type"], &l["identifier"]), (&Value::from("CreativeWork"), &Value::from("CC-BY-4.0")));
    let url = "https://creativecommons.org/licenses/by-nc/4.0/";
    env.run(&["report", "-o", "c2", "--format", "ro-crate", "--license", url]).ok();
    let graph = crate_graph(&env.path().join("c2"));
    assert_eq!(entity(&graph, "./")["license"], serde_json::json!({"@id": url}));
    assert_eq!(entity(&graph, url)["@type"], "CreativeWork");
    env.run(&["report", "-o", "c3", "--format", "ro-crate"]).ok();
    let graph = crate_graph(&env.path().join("c3"));
    assert!(entity(&graph, "./").get("license").is_none());
    for (format, file) in [("md", "README.md"), ("html", "index.html")] {
        let with = format!("{format}-with");
        env.run(&["report", "-o", &with, "--format", format, "--license", "CC0-1.0"]).ok();
        let page = read(&env.path().join(&with).join(file));
        assert!(page.contains("License: CC0-1.0 (http://spdx.org/licenses/CC0-1.0)."), "{format}");
        env.run(&["report", "-o", format, "--format", format]).ok();
        let page = read(&env.path().join(format).join(file));
        assert!(page.contains("License: none was stated for this report"), "{format}");
    }
    for bad in ["CC-BY-9.9", "MIT OR Apache-2.0", "www.example.org/license"] {
        env.run(&["report", "-o", "bad", "--format", "ro-crate", "--license", bad]).fails(2, bad);
        assert!(!env.path().join("bad").exists(), "{bad}: something was written");
    }
}

/// The Markdown report and the crate carry the retroanimation the HTML page plays: the .glb
/// beside README.md, linked from it, and in the crate a `model/gltf-binary` File made by an
/// action of its own from every step's state.
#[test]
fn markdown_and_crate_carry_the_retroanimation() {
    let env = TestEnv::new();
    restored(&env);
    env.run(&["report", "-o", "md", "--format", "md"]).ok();
    let md = read(&env.path().join("md/README.md"));
    assert!(md.contains("## Retroanimation") && md.contains("[retroanimation.glb](retroanimation.glb)"));
    assert!(md.contains("`relic animate ") && md.contains(" -o retroanimation.glb`"));
    let glb = std::fs::read(env.path().join("md/retroanimation.glb")).expect("glb");
    assert_eq!(&glb[..4], b"glTF");
    env.run(&["report", "-o", "crate", "--format", "ro-crate"]).ok();
    let dir = env.path().join("crate");
    let graph = crate_graph(&dir);
    let file = entity(&graph, "retroanimation.glb");
    assert_eq!(
        (&file["@type"], &file["encodingFormat"]),
        (&Value::from("File"), &Value::from("model/gltf-binary"))
    );
    assert_eq!(std::fs::read(dir.join("retroanimation.glb")).expect("glb"), glb, "the same animation");
    let parts = &entity(&graph, "./")["hasPart"];
    assert!(parts.as_array().expect("parts").contains(&serde_json::json!({"@id": "retroanimation.glb"})));
    let action = graph
        .iter()
        .find(|e| {
            e["@type"] == "CreateAction"
                && e["result"]
                    .as_array()
                    .is_some_and(|r| r.contains(&serde_json::json!({"@id": "retroanimation.glb"})))
        })
        .expect("an action makes the retroanimation");
    assert_eq!(action["instrument"]["@id"], "#relic");
    let states: Vec<String> = steps(&env)
        .iter()
        .map(|s| {
            let shown: Value =
                serde_json::from_str(env.run(&["show", "--json", s["id"].as_str().expect("id")]).ok())
                    .expect("json");
            format!("#state-{}", shown["state"].as_str().expect("state"))
        })
        .collect();
    let object = action["object"].as_array().expect("object");
    for s in &states {
        assert!(object.contains(&serde_json::json!({"@id": s})), "{s} is not an input of the retroanimation");
    }
    let mentions = entity(&graph, "./")["mentions"].as_array().expect("mentions").clone();
    assert!(mentions.contains(&serde_json::json!({"@id": action["@id"]})));
}

/// `relic report --json` prints what it wrote, as `schema/report.schema.json` says: every file
/// with its size and SHA-256, the reported commit and result, and the license.
#[test]
fn report_json_lists_the_files_written() {
    let env = TestEnv::new();
    restored(&env);
    let help = env.run(&["report", "--help"]).ok().to_string();
    assert!(help.contains("--json") && help.contains("--license <ID-OR-URL>"), "{help}");
    let out = env.run(&["--json", "report", "-o", "md", "--format", "md", "--license", "CC-BY-4.0"]);
    let v: relic::report::ReportOutput = serde_json::from_str(out.ok()).expect("a report.schema.json value");
    assert!(relic::json::schemas().iter().any(|(n, _)| *n == "report.schema.json"));
    let head = steps(&env).last().cloned().expect("head");
    assert_eq!(v.commit.to_string(), head["id"].as_str().expect("id"));
    assert_eq!(v.result.map(|r| r.to_string()).as_deref(), head["result"].as_str());
    assert_eq!((v.format.as_str(), v.main.as_str(), v.dir.as_str()), ("md", "README.md", "md"));
    assert_eq!(v.license.as_deref(), Some("http://spdx.org/licenses/CC-BY-4.0"));
    let mut listed: Vec<&str> = v.files.iter().map(|f| f.path.as_str()).collect();
    listed.sort();
    let mut written: Vec<String> = std::fs::read_dir(env.path().join("md/img"))
        .expect("img")
        .map(|e| format!("img/{}", e.expect("entry").file_name().to_string_lossy()))
        .chain(["README.md".to_string(), "retroanimation.glb".to_string()])
        .collect();
    written.sort();
    assert_eq!(listed, written);
    for f in &v.files {
        let bytes = std::fs::read(env.path().join("md").join(&f.path)).expect("file");
        assert_eq!(f.bytes, bytes.len() as u64, "{}", f.path);
        assert_eq!(f.sha256, relic::report::sha256::hex(&bytes), "{}", f.path);
    }
}

/// Opens `page` in headless Chromium with no network; returns the DOM after `ms` of virtual
/// time and writes a screenshot to `png`.
fn chromium_open(browser: &Path, page: &Path, profile: &Path, png: &Path, ms: u32) -> String {
    let url = format!("file://{}", page.display());
    let common = |cmd: &mut Command| {
        cmd.args([
            "--headless",
            "--no-sandbox",
            "--enable-unsafe-swiftshader",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-extensions",
            // No network: every host resolves nowhere.
            "--host-resolver-rules=MAP * ~NOTFOUND",
            "--window-size=1200,2400",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--virtual-time-budget={ms}"))
        .stdin(std::process::Stdio::null());
    };
    let mut dump = Command::new(browser);
    common(&mut dump);
    let out = dump.arg("--dump-dom").arg(&url).output().expect("chromium");
    assert!(out.status.success(), "chromium failed: {}", String::from_utf8_lossy(&out.stderr));
    let mut shot = Command::new(browser);
    common(&mut shot);
    let s = shot.arg(format!("--screenshot={}", png.display())).arg(&url).output().expect("chromium");
    assert!(s.status.success(), "chromium failed: {}", String::from_utf8_lossy(&s.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn html_report_loads_in_chromium_without_errors() {
    let Some(browser) = chromium() else {
        available("chromium", false, "apt-get install -y chromium");
        return;
    };
    let env = TestEnv::new();
    restored(&env);
    env.run(&["report", "-o", "report"]).ok();
    let page = env.path().join("report/index.html");
    let shot = env.path().join("shot.png");
    let dom = chromium_open(&browser, &page, &env.path().join("profile"), &shot, 6000);
    assert!(dom.contains("data-errors=\"0\""), "the page recorded errors:\n{}", &dom[..dom.len().min(3000)]);
    assert!(dom.contains("data-viewer=\"drawn\""), "the viewer did not draw: {}", viewer_state(&dom));
    for s in steps(&env) {
        assert!(dom.contains(s["id"].as_str().expect("id")), "the page lacks a step's commit");
        assert!(dom.contains(s["result"].as_str().expect("result")), "the page lacks a step's result hash");
    }
    // The WebGL canvas draws the bone: within the region of the viewer's background colour,
    // many pixels are something else.
    let (w, h, px) = decode_png(&shot);
    let bg = [0xf4, 0xf1, 0xea];
    let near =
        |p: [u8; 3], q: [u8; 3], tol: i32| (0..3).all(|i| (i32::from(p[i]) - i32::from(q[i])).abs() <= tol);
    let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
    for y in 0..h {
        for x in 0..w {
            if near(px[y * w + x], bg, 3) {
                (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
            }
        }
    }
    assert!(x1 > x0 + 200 && y1 > y0 + 200, "no viewer region in the screenshot ({x0},{y0})..({x1},{y1})");
    let region = (x1 - x0 + 1) * (y1 - y0 + 1);
    let drawn = (y0..=y1)
        .flat_map(|y| (x0..=x1).map(move |x| (x, y)))
        .filter(|&(x, y)| !near(px[y * w + x], bg, 24))
        .count();
    assert!(
        drawn * 100 > region,
        "the canvas is blank: {drawn} of {region} pixels differ from its background"
    );
}

/// At 420 px the page does not scroll sideways (tables scroll in their own box) and no id in a
/// table wraps: a copy of the page, with a probe script appended, measured in Chromium.
#[test]
fn html_report_fits_a_narrow_window() {
    let Some(browser) = chromium() else {
        available("chromium", false, "apt-get install -y chromium");
        return;
    };
    let env = TestEnv::new();
    restored(&env);
    env.run(&["report", "-o", "report", "--compare", "team-b"]).ok();
    let html = read(&env.path().join("report/index.html"));
    let probe = "<script>window.addEventListener('load', function () { var d = document.documentElement; \
                 var wrapped = Array.prototype.filter.call(document.querySelectorAll('td code'), \
                 function (c) { return c.getClientRects().length > 1; }).length; \
                 var wide = Array.prototype.filter.call(document.querySelectorAll('img'), \
                 function (i) { return i.getBoundingClientRect().right > d.clientWidth + 1; }).length; \
                 d.setAttribute('data-probe', d.scrollWidth + ' ' + d.clientWidth + ' ' + wrapped + ' ' + wide + ' ' + \
                 document.querySelectorAll('td code').length); });</script></body>";
    let page = env.path().join("narrow.html");
    std::fs::write(&page, html.replace("</body>", probe)).expect("page");
    let out = Command::new(&browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--enable-unsafe-swiftshader",
            "--no-first-run",
            "--disable-extensions",
            "--host-resolver-rules=MAP * ~NOTFOUND",
            "--window-size=420,900",
            "--virtual-time-budget=3000",
            "--dump-dom",
        ])
        .arg(format!("--user-data-dir={}", env.path().join("profile").display()))
        .arg(format!("file://{}", page.display()))
        .stdin(std::process::Stdio::null())
        .output()
        .expect("chromium");
    assert!(out.status.success(), "chromium failed: {}", String::from_utf8_lossy(&out.stderr));
    let dom = String::from_utf8_lossy(&out.stdout);
    let at = dom.find("data-probe=\"").expect("the probe did not run") + "data-probe=\"".len();
    let probe: Vec<u64> = dom[at..at + dom[at..].find('"').expect("end")]
        .split(' ')
        .map(|n| n.parse().expect("number"))
        .collect();
    let [scroll, client, wrapped, wide, codes] = probe[..] else { panic!("{probe:?}") };
    // Chromium keeps a window at least about 480 px wide; the page is laid out at that width.
    assert!(client <= 520 && codes > 20, "{probe:?}");
    assert!(scroll <= client, "the page scrolls sideways: {scroll} px wide in a {client} px window");
    assert_eq!(wrapped, 0, "{wrapped} ids in tables wrap");
    assert_eq!(wide, 0, "{wide} pictures are wider than the window");
}

fn viewer_state(dom: &str) -> &str {
    dom.find("data-viewer=\"").map_or("(no data-viewer)", |i| &dom[i..dom.len().min(i + 300)])
}

/// Decodes an RGB or RGBA PNG: width, height and RGB pixels, row-major.
fn decode_png(path: &Path) -> (usize, usize, Vec<[u8; 3]>) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut dec = png::Decoder::new(std::io::BufReader::new(file));
    dec.set_transformations(png::Transformations::EXPAND);
    let mut reader = dec.read_info().expect("png header");
    let mut buf = vec![0; reader.output_buffer_size().expect("size")];
    let info = reader.next_frame(&mut buf).expect("png data");
    let channels = info.color_type.samples();
    assert!(
        info.bit_depth == png::BitDepth::Eight && channels >= 3,
        "{:?} {:?}",
        info.color_type,
        info.bit_depth
    );
    let px = buf[..info.buffer_size()].chunks(channels).map(|c| [c[0], c[1], c[2]]).collect();
    (info.width as usize, info.height as usize, px)
}
