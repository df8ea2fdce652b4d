//! Peak memory: `relic init` of a ~250,000-vertex STL, binary PLY, ASCII PLY or OBJ stays within
//! 3× the mesh (12 bytes per vertex and per triangle) above what the binary needs to start
//! (measured with `/usr/bin/time -v`, Debian package `time`; skipped without it unless
//! `CI=true`). The readers stream the file, so its size does not count.

use crate::common::TestEnv;
use relic::io::{Format, write_mesh};
use relic::mesh::Mesh;
use std::path::Path;
use std::process::Command;

/// A torus of `n × n` vertices, every vertex used (`2·n²` triangles).
fn torus(n: u32) -> Mesh {
    let mut pos = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let (u, v) =
                (i as f32 / n as f32 * std::f32::consts::TAU, j as f32 / n as f32 * std::f32::consts::TAU);
            let r = 40.0 + 12.0 * v.cos();
            pos.push([r * u.cos(), r * u.sin(), 12.0 * v.sin()]);
        }
    }
    let mut tris = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let at = |a: u32, b: u32| (a % n) * n + (b % n);
            tris.push([at(i, j), at(i + 1, j), at(i, j + 1)]);
            tris.push([at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)]);
        }
    }
    Mesh::new(pos, tris).expect("torus")
}

/// Peak resident memory (bytes) of `relic ARGS` in `cwd`.
fn peak_rss(env: &TestEnv, cwd: &Path, args: &[&str]) -> u64 {
    let out = Command::new("/usr/bin/time")
        .arg("-v")
        .arg(env!("CARGO_BIN_EXE_relic"))
        .args(args)
        .current_dir(cwd)
        .env_clear()
        .env("PATH", std::env::var("PATH").unwrap_or_default())
        .env("HOME", env.path())
        .env("RELIC_AUTHOR", "Test <t@example.org>")
        .env("RELIC_TIMESTAMP", "1700000000")
        .stdin(std::process::Stdio::null())
        .output()
        .expect("run /usr/bin/time");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "relic {args:?} failed: {err}");
    let kb = err
        .lines()
        .find_map(|l| l.trim().strip_prefix("Maximum resident set size (kbytes):"))
        .and_then(|v| v.trim().parse::<u64>().ok())
        .unwrap_or_else(|| panic!("no peak memory in the output of /usr/bin/time: {err}"));
    kb * 1024
}

fn have_time() -> bool {
    if Path::new("/usr/bin/time").exists() {
        return true;
    }
    if std::env::var("CI").as_deref() == Ok("true") {
        panic!("/usr/bin/time is missing and CI=true: install it (apt-get install time)");
    }
    eprintln!("skipped: /usr/bin/time is missing; install it with `apt-get install time`");
    false
}

/// Writes the torus as `name` (by `write`) and checks `relic init` of it stays within 3× the mesh.
fn init_stays_within_three_times_the_mesh(name: &str, write: impl FnOnce(&Mesh, &Path)) {
    if !have_time() {
        return;
    }
    let env = TestEnv::new();
    let mesh = torus(500);
    let file = env.path().join(name);
    write(&mesh, &file);
    let mesh_bytes = 12 * (mesh.vertex_count() + mesh.triangle_count()) as u64;
    drop(mesh);
    // What the binary needs to start and print its version.
    let base = peak_rss(&env, env.path(), &["--version"]);
    let dir = env.path().join("specimen");
    std::fs::create_dir(&dir).expect("mkdir");
    let peak = peak_rss(&env, &dir, &["init", &format!("../{name}"), "-q"]);
    // Slack for thread stacks and per-thread buffers, which grow with the number of cores.
    let allowance = base + 8 * 1024 * 1024;
    let mib = |b: u64| b as f64 / 1048576.0;
    let file_bytes = std::fs::metadata(&file).expect("size").len();
    assert!(
        peak <= 3 * mesh_bytes + allowance,
        "init of {name} ({:.1} MiB) peaked at {:.1} MiB: above 3 × the {:.1} MiB mesh + {:.1} MiB for the binary",
        mib(file_bytes),
        mib(peak),
        mib(mesh_bytes),
        mib(allowance)
    );
}

fn write_as(format: Format) -> impl FnOnce(&Mesh, &Path) {
    move |mesh, path| {
        let mut out = std::io::BufWriter::new(std::fs::File::create(path).expect("create"));
        write_mesh(&mut out, mesh, format, None).expect("write");
    }
}

#[test]
fn init_of_a_quarter_million_vertices_stays_within_three_times_the_mesh() {
    init_stays_within_three_times_the_mesh("torus.stl", write_as(Format::Stl));
}

#[test]
fn init_of_a_binary_ply_stays_within_three_times_the_mesh() {
    init_stays_within_three_times_the_mesh("torus.ply", write_as(Format::Ply));
}

#[test]
fn init_of_an_obj_stays_within_three_times_the_mesh() {
    init_stays_within_three_times_the_mesh("torus.obj", write_as(Format::Obj));
}

#[test]
fn init_of_an_ascii_ply_stays_within_three_times_the_mesh() {
    init_stays_within_three_times_the_mesh("torus_ascii.ply", |mesh, path| {
        use std::io::Write;
        let mut out = std::io::BufWriter::new(std::fs::File::create(path).expect("create"));
        write!(
            out,
            "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
            mesh.vertex_count(),
            mesh.triangle_count()
        )
        .expect("header");
        for p in mesh.positions() {
            writeln!(out, "{} {} {}", p[0], p[1], p[2]).expect("vertex");
        }
        for t in mesh.triangles() {
            writeln!(out, "3 {} {} {}", t[0], t[1], t[2]).expect("face");
        }
    });
}

/// What a command may use beyond 3× the mesh: the binary's own (`relic --version`), 8 MiB for
/// thread stacks and per-thread buffers (the 1 MiB output buffer among them), and per thread
/// the chunk it decompresses (at most 768 KiB of elements, compressed and decompressed).
fn allowance(env: &TestEnv) -> u64 {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()) as u64;
    peak_rss(env, env.path(), &["--version"]) + 8 * 1024 * 1024 + threads * 2 * 1024 * 1024
}

/// Runs `relic ARGS` in `dir` and checks its peak stays within 3× `mesh_bytes` + `allowance`.
fn within_three_times(env: &TestEnv, dir: &Path, args: &[&str], mesh_bytes: u64, allowance: u64) {
    let mib = |b: u64| b as f64 / 1048576.0;
    let peak = peak_rss(env, dir, args);
    assert!(
        peak <= 3 * mesh_bytes + allowance,
        "relic {} peaked at {:.1} MiB: above 3 × the {:.1} MiB mesh + {:.1} MiB for the binary",
        args.join(" "),
        mib(peak),
        mib(mesh_bytes),
        mib(allowance)
    );
}

/// A posed history of the torus: two segments along x, automatic weights blended across the
/// joint, and one pose step bending the second segment (every vertex moves or is weighted).
fn posed_torus(env: &TestEnv) -> (std::path::PathBuf, u64) {
    let mesh = torus(500);
    let mesh_bytes = 12 * (mesh.vertex_count() + mesh.triangle_count()) as u64;
    write_as(Format::Stl)(&mesh, &env.path().join("torus.stl"));
    drop(mesh);
    let dir = env.path().join("posed");
    std::fs::create_dir(&dir).expect("mkdir");
    for args in [
        &["init", "../torus.stl", "-q"][..],
        &["rig", "add", "a", "--head", "-52,0,0", "--tail", "0,0,0", "-q"],
        &["rig", "add", "b", "--head", "0,0,0", "--tail", "52,0,0", "--parent", "a", "--connect", "-q"],
        &["weights", "auto", "--blend", "20", "-q"],
        &["pose", "b", "--rotate", "z:15", "-q"],
    ] {
        env.run_in(&dir, args).ok();
    }
    (dir, mesh_bytes)
}

/// `relic export` (STL, PLY, OBJ) and `relic verify --all` of a posed step of a
/// ~250,000-vertex mesh stay within 3× the result mesh above what the binary needs to start:
/// objects are decoded chunk by chunk into the result, the deformation works in place and the
/// writers stream from the mesh.
#[test]
fn export_and_verify_of_a_posed_step_stay_within_three_times_the_mesh() {
    if !have_time() {
        return;
    }
    let env = TestEnv::new();
    let (dir, mesh_bytes) = posed_torus(&env);
    let allowance = allowance(&env);
    for args in [
        &["export", "HEAD", "-o", "posed.stl", "-q"][..],
        &["export", "HEAD", "-o", "posed.ply", "-q"],
        &["export", "HEAD", "-o", "posed.obj", "-q"],
        &["export", "HEAD~3", "-o", "base.stl", "-q"],
        &["verify", "--all", "-q"],
        &["checkout", "HEAD~1", "-q"],
    ] {
        within_three_times(&env, &dir, args, mesh_bytes, allowance);
    }
    // What was measured is what it claims: the posed export differs from the base export.
    let posed = std::fs::read(dir.join("posed.stl")).expect("posed");
    let unposed = std::fs::read(dir.join("base.stl")).expect("base");
    assert_eq!(posed.len(), unposed.len());
    assert_ne!(posed, unposed, "the pose step moves vertices");
}

/// `(vertices, triangles)` of the result of `rev`, from `relic export --json`.
fn result_size(env: &TestEnv, dir: &Path, rev: &str) -> (u64, u64) {
    let out = env.run_in(dir, &["export", rev, "-o", "probe.ply", "--json", "-q"]);
    let v: serde_json::Value = serde_json::from_str(out.ok()).expect("export JSON");
    (v["vertices"].as_u64().expect("vertices"), v["triangles"].as_u64().expect("triangles"))
}

/// The demo's history at ~250,000 vertices — pose steps, then fill-holes, a sculpt recorded as
/// a remesh and a smoothing — exported (the result, the last pose step, the delineation),
/// verified and checked out within 3× the largest result mesh, its STL hashed within 3× the
/// delineated mesh, and the result compared with the delineation (`relic diff`: exact surface
/// distances both ways) within 3× the two meshes.
#[test]
fn export_verify_and_checkout_of_the_demo_history_stay_within_three_times_the_result() {
    if !have_time() {
        return;
    }
    let env = TestEnv::new();
    env.run(&["demo", "rib", "--vertices", "250000", "-q"]).ok();
    let dir = env.path().join("rib");
    let log = env.run_in(&dir, &["log", "--oneline"]).ok().to_string();
    let commits: Vec<&str> = log.lines().filter_map(|l| l.split_whitespace().next()).collect();
    let (delineation, last_pose) = (commits[commits.len() - 1], commits[3]);
    assert!(log.lines().nth(3).is_some_and(|l| l.contains("scale")), "the last pose step: {log}");
    let [result, delineated] =
        [result_size(&env, &dir, "HEAD"), result_size(&env, &dir, delineation)].map(|(v, t)| 12 * (v + t));
    let largest = result.max(delineated);
    let allowance = allowance(&env);
    within_three_times(&env, &dir, &["hash", "rib.stl"], delineated, allowance);
    within_three_times(&env, &dir, &["diff", delineation, "HEAD", "-q"], result + delineated, allowance);
    for args in [
        &["export", "HEAD", "-o", "restored.stl", "-q"][..],
        &["export", "HEAD", "-o", "restored.ply", "-q"],
        &["export", last_pose, "-o", "posed.stl", "-q"],
        &["export", delineation, "-o", "delineated.stl", "-q"],
        &["verify", "--all", "-q"],
        &["checkout", last_pose, "-q"],
        &["checkout", "main", "-q"],
    ] {
        within_three_times(&env, &dir, args, largest, allowance);
    }
}

/// `relic demo` at ~250,000 vertices — building the rib and its ground truth, writing them,
/// importing the STL, and recording every step (pose, infill, sculpt commit, smoothing), each
/// scored against the truth — stays within 3× the delineated mesh, the project's rule (it
/// peaked at 16× before the generated meshes shared their triangles and went before the
/// repository read the STL back, the sculpt commit stopped copying the file's mesh and the
/// previous result, and the edge tables of filling and smoothing stopped doubling; then at 6×
/// before automatic weights stopped holding per-vertex distance tables, the distance index
/// took the result's triangles instead of a copy, region smoothing stopped building the whole
/// mesh's tables, and glibc's mmap threshold was kept from rising).
#[test]
fn the_demo_stays_within_three_times_the_mesh() {
    if !have_time() {
        return;
    }
    let env = TestEnv::new();
    let allowance = allowance(&env);
    let peak = peak_rss(&env, env.path(), &["demo", "rib", "--vertices", "250000", "-q"]);
    let (mesh, _) = relic::io::read_mesh(&env.path().join("rib").join("rib.stl")).expect("the demo's STL");
    let mesh_bytes = 12 * (mesh.vertex_count() + mesh.triangle_count()) as u64;
    assert!(mesh.vertex_count() > 240_000, "{} vertices", mesh.vertex_count());
    let mib = |b: u64| b as f64 / 1048576.0;
    assert!(
        peak <= 3 * mesh_bytes + allowance,
        "relic demo peaked at {:.1} MiB: above 3 × the {:.1} MiB mesh + {:.1} MiB for the binary",
        mib(peak),
        mib(mesh_bytes),
        mib(allowance)
    );
}
