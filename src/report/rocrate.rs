//! The RO-Crate: `ro-crate-metadata.json` (RO-Crate 1.1, Process Run Crate profile 0.5), the
//! distinct result meshes (binary PLY) and the pictures as data entities, `prov.json` (W3C PROV),
//! and MorphoSource's processing vocabulary.
//!
//! Each step is a `CreateAction`: `instrument` relic (a `SoftwareApplication` with its version),
//! `object` the input state (its state entity and its result mesh), `result` the output state
//! and mesh (with the result hash as `identifier`), `agent` the author. Each step that changes
//! the mesh also gets one MorphoSource `ProcessingEvent` per activity type (terms of the
//! `ms:` namespace, declared in the crate's `@context`); every restored mesh names the
//! delineated mesh as its `mediaParentID`.

use super::{Animation, History, OutputFile, Picture, ReportError, ReportResult, mesh_file, prov, sha256};
use crate::repo::Repo;
use serde_json::{Value, json};
use std::collections::BTreeSet;

/// RO-Crate 1.1's context and the MorphoSource terms relic uses.
fn context() -> Value {
    json!([
        "https://w3id.org/ro/crate/1.1/context",
        {
            "ms": "http://www.morphosource.org/terms/ms/",
            "ProcessingEvent": "ms:ProcessingEvent",
            "processingActivityType": "ms:processingActivityType",
            "processingActivityDescription": "ms:processingActivityDescription",
            "processingActivitySoftware": "ms:processingActivitySoftware",
            "mediaParentID": {"@id": "ms:mediaParentID", "@type": "@id"},
            "sha256": "https://w3id.org/ro/terms/workflow-run#sha256"
        }
    ])
}

const PROCESS_RUN_CRATE: &str = "https://w3id.org/ro/wfrun/process/0.5";

fn person_id(name: &str, email: Option<&str>) -> String {
    match email {
        Some(e) => format!("mailto:{e}"),
        None => format!("#{}", prov::author_id(name, None).replace(':', "-")),
    }
}

/// A data entity of a file of the crate: its `@id`, `File` type, size and SHA-256 from the
/// bytes written, and `fields`.
fn file_entity(path: &str, bytes: &[u8], fields: Value) -> Value {
    let mut e = json!({
        "@id": path, "@type": "File", "contentSize": bytes.len().to_string(), "sha256": sha256::hex(bytes),
    });
    if let (Some(e), Value::Object(f)) = (e.as_object_mut(), fields) {
        e.extend(f);
    }
    e
}

/// Writes the crate's files: the metadata, `prov.json`, the meshes, the pictures and the
/// retroanimation (or, without one, the root's description says why and how to write it).
pub fn files(
    repo: &Repo,
    h: &History,
    pictures: &[Picture],
    animation: Result<Animation, String>,
) -> ReportResult<Vec<OutputFile>> {
    let store = repo.store();
    let mut out = Vec::new();
    let mut graph: Vec<Value> = Vec::new();
    let mut has_part: Vec<Value> = Vec::new();
    let mut actions: Vec<Value> = Vec::new();
    // The delineation's mesh, when the delineation is among the steps (not in a partial clone).
    let delineated = h.steps.first().filter(|_| h.not_fetched.is_none()).map(|s| mesh_file(&s.result));
    // The distinct result meshes, in step order.
    let mut written: BTreeSet<String> = BTreeSet::new();
    for s in &h.steps {
        let file = mesh_file(&s.result);
        if !written.insert(file.clone()) {
            continue;
        }
        let state = crate::store::read_state(store, &s.state)?;
        let mesh = crate::ops::evaluate(store, &state)?;
        let mut bytes = Vec::new();
        crate::io::write_mesh(&mut bytes, &mesh, crate::io::Format::Ply, None)
            .map_err(|e| ReportError::Encode(file.clone(), e.to_string()))?;
        let mut entity = file_entity(
            &file,
            &bytes,
            json!({
                "name": format!("result of step {}: {}", s.index, s.message.lines().next().unwrap_or("")),
                "encodingFormat": "application/ply",
                "identifier": s.result.to_hex(),
                "description": format!(
                    "The evaluated mesh ({} vertices, {} triangles, millimetres), binary little-endian PLY. Its relic \
                     result hash (identifier; `relic hash` of this file recomputes it) is {}.",
                    s.vertices, s.triangles, s.result
                ),
            }),
        );
        if let Some(d) = &delineated {
            if *d != file {
                entity["mediaParentID"] = json!(d);
            }
        }
        has_part.push(json!({"@id": file}));
        graph.push(entity);
        out.push(OutputFile { path: file, bytes });
    }
    for p in pictures {
        has_part.push(json!({"@id": p.file}));
        graph.push(file_entity(&p.file, &p.png, json!({"name": p.caption, "encodingFormat": "image/png"})));
        out.push(OutputFile { path: p.file.clone(), bytes: p.png.clone() });
    }
    let prov_bytes = serde_json::to_vec_pretty(&prov::document(h))
        .map_err(|e| ReportError::Encode("prov.json".into(), e.to_string()))?;
    has_part.push(json!({"@id": "prov.json"}));
    graph.push(file_entity(
        "prov.json",
        &prov_bytes,
        json!({
            "name": "W3C PROV of the restoration history (PROV-JSON)", "encodingFormat": "application/json",
            "conformsTo": {"@id": "https://www.w3.org/submissions/prov-json/"},
        }),
    ));
    out.push(OutputFile { path: "prov.json".into(), bytes: prov_bytes });

    graph.push(json!({
        "@id": "#relic", "@type": "SoftwareApplication", "name": "relic", "version": h.relic_version,
        "description": "relic, a version-controlled restoration history store for digital fossil restoration",
    }));
    if !h.source.0.is_empty() {
        graph.push(json!({
            "@id": "#delineation-source", "@type": "CreativeWork", "name": h.source.0,
            "identifier": h.source.1, "contentSize": h.source.2.to_string(),
            "description": "The segmented surface file that the delineation imported (identifier: its blake3); not in \
                            this crate, its mesh is.",
        }));
    }
    let mut people: BTreeSet<String> = BTreeSet::new();
    let mut events = Vec::new();
    for (k, s) in h.steps.iter().enumerate() {
        let who = person_id(&s.author_name, s.author_email.as_deref());
        if people.insert(who.clone()) {
            let mut p = json!({"@id": who, "@type": "Person", "name": s.author_name});
            if let Some(e) = &s.author_email {
                p["email"] = json!(e);
            }
            graph.push(p);
        }
        let state_id = format!("#state-{}", s.state);
        graph.push(json!({
            "@id": state_id, "@type": "CreativeWork", "name": format!("relic state after step {}", s.index),
            "identifier": s.state.to_string(), "hasPart": {"@id": mesh_file(&s.result)},
        }));
        let mut object: Vec<Value> = if k == 0 {
            match h.not_fetched {
                Some(p) => {
                    let id = format!("#commit-{p}");
                    graph.push(json!({
                        "@id": id, "@type": "CreativeWork", "identifier": p.to_string(),
                        "name": format!("relic commit {} (not fetched by this clone)", p.0.short(12)),
                        "description": "The parent of the oldest step here: a partial clone left it and the \
                                        history before it out (`relic fetch --deepen N` brings them).",
                    }));
                    vec![json!({"@id": id})]
                }
                None if h.source.0.is_empty() => vec![],
                None => vec![json!({"@id": "#delineation-source"})],
            }
        } else {
            s.parents
                .iter()
                .filter_map(|p| h.steps.iter().find(|x| x.id == *p))
                .flat_map(|x| {
                    [json!({"@id": format!("#state-{}", x.state)}), json!({"@id": mesh_file(&x.result)})]
                })
                .collect()
        };
        // A merge used the merged-in line's state too.
        for (commit, state) in &s.merged {
            let id = format!("#state-{state}");
            if !graph.iter().any(|e| e["@id"] == json!(id)) {
                graph.push(json!({
                    "@id": id, "@type": "CreativeWork", "identifier": state.to_string(),
                    "name": format!("relic state of commit {} (merged in)", commit.0.short(12)),
                }));
            }
            object.push(json!({"@id": id}));
        }
        let action_id = format!("#step-{}", s.index);
        graph.push(json!({
            "@id": action_id,
            "@type": "CreateAction",
            "name": format!("Step {}: {}", s.index, s.message.lines().next().unwrap_or("")),
            "description": s.summary,
            "identifier": s.id.to_string(),
            "endTime": s.time,
            "instrument": {"@id": "#relic"},
            "agent": {"@id": who},
            "object": object,
            "result": [{"@id": state_id}, {"@id": mesh_file(&s.result)}],
            "actionStatus": {"@id": "http://schema.org/CompletedActionStatus"},
        }));
        actions.push(json!({"@id": action_id}));
        for (j, kind) in s.activities.iter().enumerate() {
            let id = format!("#processing-{}-{}", s.index, j + 1);
            events.push(json!({"@id": id}));
            graph.push(json!({
                "@id": id,
                "@type": "ProcessingEvent",
                "name": format!("{kind} (step {})", s.index),
                "processingActivityType": kind,
                "processingActivityDescription": s.summary,
                "processingActivitySoftware": format!("relic {}", h.relic_version),
                "creator": {"@id": who},
                "dateCreated": s.time,
                "description": s.message,
                "about": {"@id": action_id},
                "result": {"@id": mesh_file(&s.result)},
            }));
        }
    }
    // The retroanimation: a file made from every step's state, by an action of its own.
    let animation_words = match animation {
        Ok(a) => {
            let file = super::ANIMATION_FILE;
            let mut description = format!(
                "The retroanimation (glTF 2.0 binary): the restoration from the delineated fossil to the restored \
                 bone, one step every {} s. `{}` writes it anew, at full resolution.",
                a.seconds_per_step,
                super::animate_command(h)
            );
            if let Some(n) = &a.note {
                description = format!("{description} {n}");
            }
            graph.push(file_entity(
                file,
                &a.glb,
                json!({"name": "Retroanimation", "encodingFormat": "model/gltf-binary", "description": description}),
            ));
            has_part.push(json!({"@id": file}));
            let mut seen = BTreeSet::new();
            let states: Vec<Value> = h
                .steps
                .iter()
                .filter(|s| seen.insert(s.state))
                .map(|s| json!({"@id": format!("#state-{}", s.state)}))
                .collect();
            graph.push(json!({
                "@id": "#retroanimation",
                "@type": "CreateAction",
                "name": "Retroanimation of the restoration",
                "description": format!("relic animate: one keyframe per step, from step {} to step {}",
                    h.steps.first().map_or(0, |s| s.index), h.steps.last().map_or(0, |s| s.index)),
                "instrument": {"@id": "#relic"},
                "object": states,
                "result": [{"@id": file}],
                "actionStatus": {"@id": "http://schema.org/CompletedActionStatus"},
            }));
            actions.push(json!({"@id": "#retroanimation"}));
            out.push(OutputFile { path: file.into(), bytes: a.glb });
            format!("The retroanimation is {file}.")
        }
        Err(why) => format!(
            "No retroanimation: {why}. `relic animate REV -o retroanimation.glb` writes one in a repository that \
             holds the history."
        ),
    };
    let license = h.license.as_ref().map(|l| {
        let mut e = json!({"@id": l.url(), "@type": "CreativeWork", "name": l.spdx().unwrap_or(&l.url())});
        if let Some(id) = l.spdx() {
            e["identifier"] = json!(id);
        }
        graph.push(e);
        json!({"@id": l.url()})
    });
    graph.push(json!({
        "@id": PROCESS_RUN_CRATE, "@type": "CreativeWork", "name": "Process Run Crate", "version": "0.5",
    }));
    let last = h.steps.last();
    let mut root = json!({
        "@id": "./",
        "@type": "Dataset",
        "name": format!("Restoration of {}", h.specimen),
        "description": format!(
            "The restoration history of {} at revision {} (commit {}), recorded with relic. {} Each step is a \
             CreateAction with its input and output states; W3C PROV in prov.json. {animation_words}",
            h.specimen, h.rev, h.head, super::scope_sentence(h)
        ),
        "datePublished": last.map(|s| s.time.clone()).unwrap_or_default(),
        "identifier": h.head.to_string(),
        "conformsTo": {"@id": PROCESS_RUN_CRATE},
        "hasPart": has_part,
        "mentions": actions.into_iter().chain(events).collect::<Vec<_>>(),
    });
    if let Some(l) = license {
        root["license"] = l;
    }
    let descriptor = json!({
        "@id": "ro-crate-metadata.json",
        "@type": "CreativeWork",
        "conformsTo": {"@id": "https://w3id.org/ro/crate/1.1"},
        "about": {"@id": "./"},
    });
    let mut all = vec![descriptor, root];
    all.extend(graph);
    let meta = json!({"@context": context(), "@graph": all});
    let bytes = serde_json::to_vec_pretty(&meta)
        .map_err(|e| ReportError::Encode("ro-crate-metadata.json".into(), e.to_string()))?;
    out.insert(0, OutputFile { path: "ro-crate-metadata.json".into(), bytes });
    Ok(out)
}
