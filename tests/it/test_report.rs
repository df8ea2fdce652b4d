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
    assert!(html.contains("rotated 8°"));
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
    // No network at view time: nothing is fetched from anywhere.
    for needle in ["src=\"http", "href=\"http", "import(", "fetch("] {
        assert!(!html.contains(needle), "the page refers to the network: {needle}");
    }
    // The same history and options give the same bytes.
    env.run(&["report", "-o", "again", "--compare", "team-b"]).ok();
    assert_eq!(html, read(&env.path().join("again/index.html")));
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
    // Every picture the page names is a PNG file beside it.
    for line in md.lines().filter(|l| l.starts_with("![")) {
        let file = &line[line.find("](").expect("link") + 2..line.len() - 1];
        let bytes = std::fs::read(env.path().join("md").join(file)).expect("picture file");
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{file}");
    }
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

#[test]
fn ro_crate_parses_with_rocrate_and_prov() {
    let env = TestEnv::new();
    restored(&env);
    env.run(&["report", "-o", "crate", "--format", "ro-crate"]).ok();
    let dir = env.path().join("crate");
    let meta: Value = serde_json::from_str(&read(&dir.join("ro-crate-metadata.json"))).expect("json");
    let graph = meta["@graph"].as_array().expect("graph");
    let log = steps(&env);
    let actions: Vec<&Value> = graph.iter().filter(|e| e["@type"] == "CreateAction").collect();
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
    let relic = graph.iter().find(|e| e["@id"] == "#relic").expect("relic");
    assert_eq!(relic["@type"], "SoftwareApplication");
    assert_eq!(relic["version"], env!("CARGO_PKG_VERSION"));
    let kinds: Vec<&str> = graph
        .iter()
        .filter(|e| e["@type"] == "ProcessingEvent")
        .map(|e| e["processingActivityType"].as_str().expect("type"))
        .collect();
    assert_eq!(kinds, ["TransformRotation", "TransformTranslation", "SmoothingNoiseReduction"]);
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
        return;
    }
    let out = Command::new(python()).args(["-c", script]).arg(&dir).output().expect("python3");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let got: Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(got["actions"], log.len());
    assert_eq!(got["instrument"], serde_json::json!(["#relic"]));
    assert_eq!(got["activities"], log.len());
    assert_eq!(got["generations"], log.len());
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
            "--window-size=1200,1000",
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
    let dom = chromium_open(&browser, &page, &env.path().join("profile"), &env.path().join("shot.png"), 4000);
    assert!(dom.contains("data-errors=\"0\""), "the page recorded errors:\n{}", &dom[..dom.len().min(3000)]);
    for s in steps(&env) {
        assert!(dom.contains(s["result"].as_str().expect("result")), "the page lacks a step's result hash");
    }
}
