//! The fuzz targets of `relic::fuzz` under a stable, deterministic harness: for each target,
//! structured mutations of real inputs (fixtures, files relic writes, objects of a repository)
//! — numbers swapped for edge values, lines and JSON nodes dropped, duplicated or replaced,
//! bytes flipped, counts overwritten, files cut — `RELIC_FUZZ_INPUTS` inputs each (default
//! 100,000), with a fixed seed so a failure is reproducible. 0 panics is the bar; every input is
//! at most 64 KiB larger than its seed, and the parsers check counts against the bytes present,
//! so memory stays bounded: each test runs in a child process whose peak resident memory
//! (`/proc/self/status` VmHWM) must stay below 128 MiB.

use crate::common::{TestEnv, fixture};
use serde_json::Value;

/// xorshift64*: small, fast and the same everywhere.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        if n == 0 { 0 } else { (self.next() % n as u64) as usize }
    }
    fn chance(&mut self, one_in: usize) -> bool {
        self.below(one_in) == 0
    }
}

const NUMBERS: [&str; 16] = [
    "0",
    "-0",
    "1",
    "-1",
    "2",
    "4294967295",
    "4294967296",
    "18446744073709551616",
    "3e38",
    "-3e38",
    "1e39",
    "nan",
    "inf",
    "-inf",
    "1e-45",
    "99999999999999999999999",
];
const U32S: [u32; 8] = [0, 1, 2, 0x7fff_ffff, 0x8000_0000, 0xffff_ffff, 0xffff, 0x1_0000];

/// Byte-level mutations: flips, edge values, counts, inserts, deletes, duplicates, cuts.
fn mutate_bytes(rng: &mut Rng, data: &mut Vec<u8>) {
    for _ in 0..1 + rng.below(4) {
        let n = data.len();
        match rng.below(8) {
            0 if n > 0 => {
                let i = rng.below(n);
                data[i] ^= 1 << rng.below(8);
            }
            1 if n > 0 => {
                let i = rng.below(n);
                data[i] = [0, 0xff, 0x7f, 0x80, b'-', b'.', b'\n', b' '][rng.below(8)];
            }
            2 if n >= 4 => {
                let i = rng.below(n - 3);
                let v = U32S[rng.below(U32S.len())];
                let b = if rng.chance(2) { v.to_le_bytes() } else { v.to_be_bytes() };
                data[i..i + 4].copy_from_slice(&b);
            }
            3 => {
                let i = rng.below(n + 1);
                let k = 1 + rng.below(16);
                let ins: Vec<u8> = (0..k).map(|_| rng.next() as u8).collect();
                data.splice(i..i, ins);
            }
            4 if n > 0 => {
                let i = rng.below(n);
                let k = 1 + rng.below((n - i).min(256));
                data.drain(i..i + k);
            }
            5 if n > 0 && n < 1 << 20 => {
                let i = rng.below(n);
                let k = 1 + rng.below((n - i).min(4096));
                let copy = data[i..i + k].to_vec();
                let at = rng.below(n + 1);
                data.splice(at..at, copy);
            }
            6 => data.truncate(rng.below(n + 1)),
            _ if n > 0 => {
                // Copy one region over another (a splice of the input with itself).
                let (i, j) = (rng.below(n), rng.below(n));
                let k = 1 + rng.below((n - i.max(j)).min(64));
                let copy = data[i..i + k].to_vec();
                data[j..j + k].copy_from_slice(&copy);
            }
            _ => data.push(rng.next() as u8),
        }
    }
}

/// Text-level mutations of line-oriented formats: numbers replaced by edge values, lines
/// dropped, duplicated or swapped.
fn mutate_text(rng: &mut Rng, data: &mut Vec<u8>) {
    let text = String::from_utf8_lossy(data).into_owned();
    let mut lines: Vec<String> = text.split('\n').map(str::to_string).collect();
    for _ in 0..1 + rng.below(3) {
        let n = lines.len();
        match rng.below(4) {
            0 => {
                let l = rng.below(n);
                let mut words: Vec<String> = lines[l].split(' ').map(str::to_string).collect();
                let w = rng.below(words.len());
                words[w] = NUMBERS[rng.below(NUMBERS.len())].to_string();
                lines[l] = words.join(" ");
            }
            1 if n > 1 => {
                lines.remove(rng.below(n));
            }
            2 => {
                let l = lines[rng.below(n)].clone();
                let at = rng.below(n + 1);
                for _ in 0..1 + rng.below(3) {
                    lines.insert(at, l.clone());
                }
            }
            _ => {
                let (a, b) = (rng.below(n), rng.below(n));
                lines.swap(a, b);
            }
        }
    }
    *data = lines.join("\n").into_bytes();
}

/// A random JSON value of the kinds that break readers: edge numbers, wrong types, deep nests.
fn odd_value(rng: &mut Rng) -> Value {
    match rng.below(9) {
        0 => Value::Null,
        1 => Value::Bool(rng.chance(2)),
        2 => serde_json::from_str(NUMBERS[rng.below(8)]).unwrap_or(Value::Null),
        3 => serde_json::json!(3.0e38_f64 * if rng.chance(2) { 1.0 } else { -10.0 }),
        4 => Value::String(["", "seg1", "../x", "QUATERNION", "a/b", "\u{0}"][rng.below(6)].into()),
        5 => Value::Array(vec![]),
        6 => Value::Array((0..rng.below(6)).map(|_| serde_json::json!(rng.below(5) as f64 - 1.0)).collect()),
        7 => Value::Object(Default::default()),
        _ => {
            let mut v = Value::Null;
            for _ in 0..rng.below(200) {
                v = Value::Array(vec![v]);
            }
            v
        }
    }
}

/// Visits a random node of `v` (depth-first index `target`) and changes it.
fn mutate_node(rng: &mut Rng, v: &mut Value, target: &mut usize) {
    if *target == 0 {
        match rng.below(5) {
            0 | 1 => *v = odd_value(rng),
            2 => match v {
                Value::Array(a) if !a.is_empty() => {
                    let i = rng.below(a.len());
                    if rng.chance(2) {
                        a.remove(i);
                    } else {
                        let e = a[i].clone();
                        a.insert(i, e);
                    }
                }
                Value::Object(o) if !o.is_empty() => {
                    let k = o.keys().nth(rng.below(o.len())).cloned().unwrap_or_default();
                    if rng.chance(2) {
                        o.remove(&k);
                    } else if let Some(e) = o.get(&k).cloned() {
                        o.insert(format!("{k}x"), e);
                    }
                }
                _ => *v = odd_value(rng),
            },
            3 => {
                if let Value::Number(n) = v {
                    let f = n.as_f64().unwrap_or(0.0);
                    *v = serde_json::json!([-f, f * 1e30, f + 1.0, 0.0][rng.below(4)]);
                } else {
                    *v = odd_value(rng);
                }
            }
            _ => {
                if let Value::String(s) = v {
                    s.push_str(["", "1", "/..", ".lock"][rng.below(4)]);
                } else {
                    *v = odd_value(rng);
                }
            }
        }
        *target = usize::MAX;
        return;
    }
    *target -= 1;
    match v {
        Value::Array(a) => {
            for e in a {
                if *target == usize::MAX {
                    return;
                }
                mutate_node(rng, e, target);
            }
        }
        Value::Object(o) => {
            for (_, e) in o.iter_mut() {
                if *target == usize::MAX {
                    return;
                }
                mutate_node(rng, e, target);
            }
        }
        _ => {}
    }
}

fn count_nodes(v: &Value) -> usize {
    1 + match v {
        Value::Array(a) => a.iter().map(count_nodes).sum(),
        Value::Object(o) => o.values().map(count_nodes).sum(),
        _ => 0,
    }
}

/// How a target's inputs are mutated.
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Binary,
    Text,
    Json,
}

/// Runs `target` on `inputs` mutations of `seeds`; returns the number run.
fn run(name: &str, target: fn(&[u8]), seeds: &[Vec<u8>], kind: Kind, inputs: usize) -> usize {
    assert!(!seeds.is_empty(), "{name}: no seeds");
    let parsed: Vec<Option<(Value, usize)>> = seeds
        .iter()
        .map(|s| {
            serde_json::from_slice::<Value>(s).ok().filter(|_| kind == Kind::Json).map(|v| {
                let n = count_nodes(&v);
                (v, n)
            })
        })
        .collect();
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15 ^ name.len() as u64 ^ (name.as_bytes()[0] as u64) << 32);
    for s in seeds {
        target(s);
    }
    for i in 0..inputs {
        let k = rng.below(seeds.len());
        let mut data = match (&parsed[k], rng.below(4)) {
            (Some((v, n)), 0..=2) => {
                let mut v = v.clone();
                for _ in 0..1 + rng.below(3) {
                    let mut t = rng.below(*n);
                    mutate_node(&mut rng, &mut v, &mut t);
                }
                serde_json::to_vec(&v).expect("json")
            }
            _ => seeds[k].clone(),
        };
        match kind {
            Kind::Text | Kind::Json if rng.chance(2) => mutate_text(&mut rng, &mut data),
            Kind::Json => {}
            _ => mutate_bytes(&mut rng, &mut data),
        }
        if rng.chance(8) {
            mutate_bytes(&mut rng, &mut data);
        }
        let outcome = std::panic::catch_unwind(|| target(&data));
        if outcome.is_err() {
            let path = std::env::temp_dir().join(format!("relic-fuzz-{name}-{i}"));
            let _ = std::fs::write(&path, &data);
            panic!("fuzz target {name} panicked on input {i}, saved to {}", path.display());
        }
    }
    inputs
}

fn inputs() -> usize {
    std::env::var("RELIC_FUZZ_INPUTS").ok().and_then(|v| v.parse().ok()).unwrap_or(100_000)
}

fn read(rel: &str) -> Vec<u8> {
    std::fs::read(fixture(rel)).expect("fixture")
}

fn target(name: &str) -> fn(&[u8]) {
    relic::fuzz::TARGETS.iter().find(|(n, _)| *n == name).map(|(_, f)| *f).expect("target")
}

/// The most memory one fuzz test may take: the peak resident set of its own process (the
/// seeds, the harness and every input the targets read). Inputs are at most 64 KiB larger than
/// their seeds and the parsers allocate from the bytes present, so a run stays far below it
/// (8 to 11 MiB measured); an allocation from a count an input claims does not.
const PEAK_LIMIT: u64 = 128 << 20;

/// This process's peak resident set (`VmHWM` of `/proc/self/status`), if the system tells.
fn peak_rss() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let kb = status.lines().find_map(|l| l.strip_prefix("VmHWM:"))?.trim().strip_suffix("kB")?.trim();
    kb.parse::<u64>().ok().map(|k| k * 1024)
}

/// Runs the fuzz test `name` in a child process of this test binary (that test alone) and fails
/// when the child's peak memory exceeds [`PEAK_LIMIT`]; the child runs `body`. Without `/proc`
/// the peak cannot be read: the body runs here, unmeasured, saying so (under `CI=true` that fails).
fn bounded(name: &str, body: impl FnOnce()) {
    if std::env::var_os("RELIC_FUZZ_CHILD").is_some() {
        body();
        let peak = peak_rss().expect("VmHWM in /proc/self/status");
        eprintln!(
            "fuzz test {name}: peak memory {:.1} MiB (limit {} MiB)",
            peak as f64 / 1048576.0,
            PEAK_LIMIT >> 20
        );
        assert!(peak <= PEAK_LIMIT, "{name}: peak memory {peak} bytes, more than {PEAK_LIMIT}");
        return;
    }
    if peak_rss().is_none() {
        assert!(
            std::env::var("CI").as_deref() != Ok("true"),
            "{name}: /proc/self/status is needed to check the fuzz targets' memory"
        );
        eprintln!(
            "skipped: the memory bound of {name} (no /proc/self/status on this system); fuzzing unmeasured"
        );
        body();
        return;
    }
    let exe = std::env::current_exe().expect("test binary");
    let out = std::process::Command::new(exe)
        .args([&format!("test_fuzz::{name}"), "--exact", "--nocapture", "--test-threads=1"])
        .env("RELIC_FUZZ_CHILD", "1")
        .output()
        .expect("run the fuzz test in a child process");
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    eprint!("{stderr}");
    assert!(out.status.success(), "{name} in a child process failed ({}):\n{stdout}{stderr}", out.status);
    assert!(stdout.contains("1 passed"), "{name} did not run in the child:\n{stdout}");
    assert!(stderr.contains("peak memory"), "{name}: the child measured nothing:\n{stderr}");
}

/// Runs one target and reports inputs and time.
fn fuzz(name: &str, seeds: &[Vec<u8>], kind: Kind) {
    let t = std::time::Instant::now();
    let n = run(name, target(name), seeds, kind, inputs());
    eprintln!("fuzz {name}: {n} inputs, 0 panics, {:.1} s", t.elapsed().as_secs_f64());
}

#[test]
fn fuzz_stl() {
    bounded("fuzz_stl", || {
        fuzz("stl", &[read("small/cube_binary.stl"), read("small/cube_ascii.stl")], Kind::Binary);
        fuzz("stl", &[read("small/cube_ascii.stl")], Kind::Text);
    });
}

#[test]
fn fuzz_ply() {
    bounded("fuzz_ply", || {
        let seeds = ["tet_ascii", "tet_le", "tet_be_double", "tet_le_double_int8"]
            .map(|n| read(&format!("small/{n}.ply")));
        fuzz("ply", &seeds, Kind::Binary);
        fuzz("ply", &[read("small/tet_ascii.ply")], Kind::Text);
    });
}

#[test]
fn fuzz_obj() {
    bounded("fuzz_obj", || {
        fuzz("obj", &[read("small/quad_groups.obj")], Kind::Text);
    });
}

/// A small Blender rig: the rib's first bones (parents kept), as the exporter writes them.
fn blender_rig(bones: usize) -> Vec<u8> {
    let mut v: Value = serde_json::from_slice(&read("blender/rib/rig.json")).expect("json");
    if let Some(b) = v["bones"].as_array_mut() {
        b.truncate(bones);
    }
    serde_json::to_vec(&v).expect("json")
}

#[test]
fn fuzz_rig_imports() {
    bounded("fuzz_rig_imports", || {
        let rig =
            relic::rig::blender::read_rig(std::str::from_utf8(&read("blender/rib/rig.json")).expect("utf8"))
                .expect("rig");
        let relic_rig = serde_json::to_vec(&relic::rig::formats::write_rig(&rig)).expect("json");
        fuzz("rig-relic", &[relic_rig], Kind::Json);
        fuzz("rig-blender", &[blender_rig(3)], Kind::Json);
    });
}

#[test]
fn fuzz_weights_imports() {
    bounded("fuzz_weights_imports", || {
        // The rib's weights, cut to a few entries per group so each input stays small.
        let mut v: Value = serde_json::from_slice(&read("blender/rib/weights.json")).expect("json");
        for g in v["groups"].as_array_mut().expect("groups") {
            if let Some(w) = g["weights"].as_array_mut() {
                w.truncate(4);
            }
        }
        v["vertex_count"] = serde_json::json!(64);
        let blender = serde_json::to_vec(&v).expect("json");
        let (w, _) =
            relic::rig::blender::read_weights(std::str::from_utf8(&blender).expect("utf8")).expect("weights");
        let relic_w = serde_json::to_vec(&relic::rig::formats::write_weights(&w, 64)).expect("json");
        fuzz("weights-relic", &[relic_w], Kind::Json);
        fuzz("weights-blender", &[blender], Kind::Json);
    });
}

#[test]
fn fuzz_pose_imports() {
    bounded("fuzz_pose_imports", || {
        let mut v: Value = serde_json::from_slice(&read("blender/rib/steps.json")).expect("json");
        v["steps"].as_array_mut().expect("steps").truncate(3);
        fuzz("pose-blender", &[serde_json::to_vec(&v).expect("json")], Kind::Json);
        let relic_pose = serde_json::json!({
            "format": "relic-pose", "version": 1,
            "steps": [
                {"name": "a", "channels": {"seg1": {"location": [0.5, 0, 0], "quaternion": [1, 0, 0, 0]}}},
                {"name": "b", "channels": {
                    "seg2": {"rotation_mode": "XYZ", "euler_deg": [0, 8, 0], "scale": [1, 1, 1]},
                    "seg3": {"rotation_mode": "AXIS_ANGLE", "axis_angle_deg": [10, 0, 0, 1]}}}
            ]
        });
        fuzz("pose-relic", &[serde_json::to_vec(&relic_pose).expect("json")], Kind::Json);
    });
}

/// A small repository's objects: every kind relic stores, as stored (zstd) and canonical.
fn repository_objects() -> (Vec<Vec<u8>>, Vec<Vec<u8>>) {
    let env = TestEnv::new();
    let d = env.path();
    let tet = fixture("small/tet_le.ply").display().to_string();
    env.run_in(d, &["init", &tet]).ok();
    env.run_in(d, &["rig", "add", "a", "--head", "0,0,0", "--tail", "1,0,0"]).ok();
    env.run_in(d, &["rig", "add", "b", "--head", "1,0,0", "--tail", "2,0,0", "--parent", "a"]).ok();
    env.run_in(d, &["weights", "auto"]).ok();
    env.run_in(d, &["pose", "b", "--rotate", "Z:5"]).ok();
    env.run_in(d, &["remove-islands", "--min-triangles", "2"]).ok();
    let mut stored = Vec::new();
    for fan in std::fs::read_dir(d.join(".relic/objects")).expect("objects") {
        let fan = fan.expect("fan").path();
        if fan.file_name().is_some_and(|n| n.len() == 2) {
            for f in std::fs::read_dir(&fan).expect("fan") {
                stored.push(std::fs::read(f.expect("f").path()).expect("read"));
            }
        }
    }
    stored.sort();
    let canonical: Vec<Vec<u8>> =
        stored.iter().map(|s| relic::store::decompress(s).expect("decompress")).collect();
    (stored, canonical)
}

#[test]
fn fuzz_objects_and_relic_json() {
    bounded("fuzz_objects_and_relic_json", || {
        let (stored, canonical) = repository_objects();
        let kinds: std::collections::BTreeSet<&str> =
            canonical.iter().map(|b| relic::store::codec::decode(b).expect("decode").type_name()).collect();
        assert!(kinds.len() >= 7, "seeds of every kind: {kinds:?}");
        fuzz("object", &canonical, Kind::Binary);
        fuzz("stored-object", &stored, Kind::Binary);
        let jsons: Vec<Vec<u8>> = canonical
            .iter()
            .filter_map(|b| match relic::store::codec::decode(b) {
                Ok(relic::store::Object::Commit(c)) => Some(
                    relic::remote::git::relic_json(relic::store::CommitId(relic::store::codec::id_of(b)), &c)
                        .expect("json"),
                ),
                _ => None,
            })
            .collect();
        fuzz("relic-json", &jsons, Kind::Json);
    });
}
