//! W3C PROV of the history, as PROV-JSON (the W3C member submission's serialisation): one
//! activity per step, one entity per state it leads to (with the result hash and the mesh file
//! of the RO-Crate), the authors and relic as agents.
//!
//! Identifiers are URNs (`urn:relic:commit:…`, `urn:relic:state:…`), so the document names no
//! host and is the same wherever it is written.

use super::{History, mesh_file};
use serde_json::{Map, Value, json};

/// The agent id of an author.
pub(super) fn author_id(name: &str, email: Option<&str>) -> String {
    let key = email.unwrap_or(name);
    let safe: String =
        key.chars().map(|c| if c.is_ascii_alphanumeric() || "-._@".contains(c) { c } else { '_' }).collect();
    format!("author:{safe}")
}

/// Writes `prov.json`.
pub fn document(h: &History) -> Value {
    let mut entity = Map::new();
    let mut activity = Map::new();
    let mut agent = Map::new();
    let mut generated = Map::new();
    let mut used = Map::new();
    let mut associated = Map::new();
    let mut derived = Map::new();
    let mut informed = Map::new();
    agent.insert(
        "relic:relic".into(),
        json!({"prov:type": {"$": "prov:SoftwareAgent", "type": "prov:QUALIFIED_NAME"},
               "prov:label": format!("relic {}", h.relic_version), "relic:version": h.relic_version}),
    );
    match h.not_fetched {
        None if !h.steps.is_empty() => {
            entity.insert(
                "relic:source".into(),
                json!({"prov:label": h.source.0, "relic:blake3": h.source.1, "relic:bytes": h.source.2,
                       "relic:role": "the segmented surface file the delineation imported"}),
            );
        }
        Some(p) => {
            activity.insert(
                format!("commit:{p}"),
                json!({"prov:label": format!("commit {} (not fetched by this clone)", p.0.short(12))}),
            );
        }
        None => {}
    }
    for (k, s) in h.steps.iter().enumerate() {
        let act = format!("commit:{}", s.id);
        let ent = format!("state:{}", s.state);
        let who = author_id(&s.author_name, s.author_email.as_deref());
        activity.insert(
            act.clone(),
            json!({"prov:label": s.message, "prov:endTime": s.time, "relic:kind": s.kind,
                   "relic:summary": s.summary, "relic:step": s.index}),
        );
        entity.insert(
            ent.clone(),
            json!({"prov:label": format!("state after step {}: {}", s.index, s.summary),
                   "relic:result": s.result.to_hex(), "relic:mesh": mesh_file(&s.result),
                   "relic:vertices": s.vertices, "relic:triangles": s.triangles}),
        );
        let mut person = json!({"prov:type": {"$": "prov:Person", "type": "prov:QUALIFIED_NAME"},
                                "prov:label": s.author_name});
        if let Some(e) = &s.author_email {
            person["relic:email"] = json!(e);
        }
        agent.insert(who.clone(), person);
        generated.insert(
            format!("_:gen{k}"),
            json!({"prov:entity": ent, "prov:activity": act, "prov:time": s.time}),
        );
        associated.insert(format!("_:by{k}"), json!({"prov:activity": act, "prov:agent": who}));
        associated.insert(format!("_:with{k}"), json!({"prov:activity": act, "prov:agent": "relic:relic"}));
        let mut inputs: Vec<String> = if k == 0 {
            if h.not_fetched.is_some() { vec![] } else { vec!["relic:source".into()] }
        } else {
            s.parents
                .iter()
                .filter_map(|p| h.steps.iter().find(|x| x.id == *p))
                .map(|x| format!("state:{}", x.state))
                .collect()
        };
        // A merge used, and was informed by, the merged-in line too.
        for (j, (commit, state)) in s.merged.iter().enumerate() {
            let e = format!("state:{state}");
            entity.entry(e.clone()).or_insert_with(
                || json!({"prov:label": format!("state of commit {} (merged in)", commit.0.short(12))}),
            );
            let a = format!("commit:{commit}");
            activity.entry(a.clone()).or_insert_with(
                || json!({"prov:label": format!("commit {} (merged in)", commit.0.short(12))}),
            );
            informed.insert(format!("_:merged{k}_{j}"), json!({"prov:informed": act, "prov:informant": a}));
            inputs.push(e);
        }
        for (j, input) in inputs.iter().enumerate() {
            used.insert(format!("_:use{k}_{j}"), json!({"prov:activity": act, "prov:entity": input}));
            derived.insert(
                format!("_:der{k}_{j}"),
                json!({"prov:generatedEntity": ent, "prov:usedEntity": input, "prov:activity": act}),
            );
        }
        if k > 0 {
            informed.insert(
                format!("_:inf{k}"),
                json!({"prov:informed": act, "prov:informant": format!("commit:{}", h.steps[k - 1].id)}),
            );
        } else if let Some(p) = h.not_fetched {
            informed.insert(
                format!("_:inf{k}"),
                json!({"prov:informed": act, "prov:informant": format!("commit:{p}")}),
            );
        }
    }
    let mut doc = Map::new();
    doc.insert(
        "prefix".into(),
        json!({"relic": "urn:relic:", "commit": "urn:relic:commit:", "state": "urn:relic:state:",
               "author": "urn:relic:author:"}),
    );
    for (key, map) in [
        ("entity", entity),
        ("activity", activity),
        ("agent", agent),
        ("wasGeneratedBy", generated),
        ("used", used),
        ("wasAssociatedWith", associated),
        ("wasDerivedFrom", derived),
        ("wasInformedBy", informed),
    ] {
        if !map.is_empty() {
            doc.insert(key.into(), Value::Object(map));
        }
    }
    Value::Object(doc)
}
