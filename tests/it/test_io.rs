//! Mesh import and export: every format, bit-exact round trips, vertex order, welding, real
//! meshes, and bad input.

use crate::common::{TestEnv, fixture};
use relic::io::{Format, parse_mesh, read_mesh, write_mesh};
use relic::mesh::{Mesh, result_hash, stats};

/// A mesh with awkward floats (subnormals, huge and tiny values, negative zero) in STL order.
fn awkward_mesh() -> Mesh {
    let mut state = 0x1234_5678_9abc_def0u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let mut positions = Vec::new();
    for i in 0..3000 {
        let p = match i % 5 {
            0 => [f32::from_bits((next() as u32) & 0x007f_ffff), 1e-38, -0.0], // subnormal, tiny
            1 => [3.0e38, -f32::MIN_POSITIVE, 0.1],
            _ => {
                // Any finite f32 of moderate size.
                let mut f = || loop {
                    let v = f32::from_bits(next() as u32);
                    if v.is_finite() && v.abs() < 1e6 {
                        return v;
                    }
                };
                [f(), f(), f()]
            }
        };
        positions.push([p[0], p[1], p[2] + (i as f32) * 1e-3]);
    }
    // Triangles first use vertices in order, so STL can reproduce the vertex order.
    let n = positions.len() as u32;
    let mut triangles: Vec<[u32; 3]> = (0..n / 3).map(|k| [3 * k, 3 * k + 1, 3 * k + 2]).collect();
    triangles.push([0, n - 1, n / 2]);
    Mesh::new(positions, triangles).expect("valid mesh")
}

fn bits(m: &Mesh) -> Vec<[u32; 3]> {
    m.positions().iter().map(|p| p.map(f32::to_bits)).collect()
}

#[test]
fn every_format_round_trips_bit_exactly() {
    let mesh = awkward_mesh();
    assert!(mesh.is_stl_order());
    for format in [Format::Stl, Format::Ply, Format::Obj] {
        let mut buf = Vec::new();
        write_mesh(&mut buf, &mesh, format, None).expect("write");
        let (back, _, _) = parse_mesh(&buf, format).expect("read back");
        assert_eq!(bits(&back), bits(&mesh), "{format} positions");
        assert_eq!(back.triangles(), mesh.triangles(), "{format} triangles");
        assert_eq!(result_hash(&back), result_hash(&mesh), "{format} hash");
    }
}

#[test]
fn ply_and_obj_keep_vertex_order_and_unused_vertices() {
    // Vertices in an order no triangle walk gives, one of them unused.
    let positions = vec![[5.0, 0.0, 0.0], [0.0, 0.0, 0.0], [9.0, 9.0, 9.0], [0.0, 5.0, 0.0], [0.0, 0.0, 5.0]];
    let mesh = Mesh::new(positions, vec![[4, 1, 3], [0, 3, 1], [0, 4, 3], [0, 1, 4]]).expect("mesh");
    for format in [Format::Ply, Format::Obj] {
        let mut buf = Vec::new();
        write_mesh(&mut buf, &mesh, format, None).expect("write");
        let (back, _, _) = parse_mesh(&buf, format).expect("read");
        assert_eq!(back, mesh, "{format}");
    }
}

#[test]
fn stl_is_welded_in_first_occurrence_order() {
    for name in ["small/cube_ascii.stl", "small/cube_binary.stl"] {
        let (mesh, info) = read_mesh(&fixture(name)).expect("cube");
        assert_eq!((mesh.vertex_count(), mesh.triangle_count()), (8, 12), "{name}");
        assert_eq!(info.corners_welded, Some(36));
        // The first triangle's corners are the first three vertices.
        assert_eq!(mesh.triangles()[0], [0, 1, 2]);
        assert!(mesh.is_stl_order());
        let s = stats(&mesh);
        assert_eq!((s.boundary_edges, s.components, s.volume), (0, 1, Some(1.0)));
    }
    let (_, info) = read_mesh(&fixture("small/cube_binary.stl")).expect("cube");
    assert_eq!(info.encoding, "binary", "a binary STL whose header starts with 'solid' is binary");
    let (_, info) = read_mesh(&fixture("small/cube_ascii.stl")).expect("cube");
    assert_eq!(info.encoding, "ascii");
}

#[test]
fn ply_variants_agree() {
    let (reference, _) = read_mesh(&fixture("small/tet_le.ply")).expect("tet");
    assert_eq!((reference.vertex_count(), reference.triangle_count()), (4, 4));
    assert_eq!(reference.positions()[0], [0.1f32, 0.2, 0.3]);
    assert_eq!(reference.positions()[1][1].to_bits(), 0, "-0.0 is stored as +0.0");
    for name in ["small/tet_ascii.ply", "small/tet_be_double.ply", "small/tet_le_double_int8.ply"] {
        let (m, info) = read_mesh(&fixture(name)).expect(name);
        assert_eq!(m, reference, "{name} ({})", info.encoding);
    }
}

#[test]
fn ply_polygons_are_fan_triangulated() {
    let text = "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\n\
                element face 1\nproperty list uchar int vertex_indices\nend_header\n\
                0 0 0\n1 0 0\n2 1 0\n1 2 0\n0 1 0\n5 0 1 2 3 4\n";
    let (m, _, _) = parse_mesh(text.as_bytes(), Format::Ply).expect("pentagon");
    assert_eq!(m.triangles(), &[[0, 1, 2], [0, 2, 3], [0, 3, 4]]);
}

#[test]
fn obj_keeps_the_files_global_vertex_order() {
    let (m, _) = read_mesh(&fixture("small/quad_groups.obj")).expect("obj");
    assert_eq!(m.vertex_count(), 8);
    assert_eq!(m.positions()[3], [0.0, 1.0, 0.0], "the 4th v line is vertex 3");
    assert_eq!(m.positions()[4], [0.0, 0.0, 1.0]);
    assert_eq!(m.triangles(), &[[3, 2, 1], [3, 1, 0], [4, 5, 6], [4, 6, 7], [0, 1, 5]]);
}

/// Counts from fixtures/README.md (the data's own documentation).
#[test]
fn real_meshes_import_with_documented_counts() {
    // (file, vertices, used, triangles, boundary edges, non-manifold edges, components)
    let cases = [
        ("neanderthal_saccopastore1_cranium.ply", 15_416, 15_416, 31_084, 57, 75, 1),
        ("pongo_molar_enamel_surface.ply", 28_461, 15_852, 30_974, 728, 0, 1),
        ("tibia_pcl_avulsion_fracture_fragments.stl", 34_947, 34_947, 69_862, 0, 0, 8),
        ("vhf_left_tibia.stl", 29_730, 29_730, 59_456, 0, 0, 1),
        ("vhm_left_sacrum.stl", 36_796, 36_796, 73_664, 0, 0, 1),
        ("vhf_left_patella.stl", 3_264, 3_264, 6_524, 0, 0, 1),
    ];
    for (name, v, used, t, b, nm, c) in cases {
        let (mesh, _) = read_mesh(&fixture(&format!("real/{name}"))).expect(name);
        let s = stats(&mesh);
        assert_eq!(
            (s.vertices, s.used_vertices, s.triangles, s.boundary_edges, s.non_manifold_edges, s.components),
            (v, used, t, b, nm, c),
            "{name}"
        );
        assert_eq!(s.volume.is_some(), b == 0 && nm == 0, "{name}: volume only when closed");
    }
}

/// Golden result hashes: a change of the canonical encoding or of an importer shows here.
#[test]
fn golden_result_hashes() {
    let cases = [
        ("small/cube_binary.stl", "1813c7f6057b08260d19dd2e934c88df8f12e30a3c68acdc33ae975c6a61f020"),
        ("small/tet_le.ply", "c88778b686c7d54d0097fac60b0c2073db90b45d9cc2c869d4070d29f2aa4a57"),
        ("small/quad_groups.obj", "079fe84510137e35140a1650ab87827a669acf389244b43f6aced4ee37084664"),
    ];
    for (name, hash) in cases {
        let (mesh, _) = read_mesh(&fixture(name)).expect(name);
        assert_eq!(result_hash(&mesh).to_hex(), hash, "{name}");
    }
}

/// Every kind of bad input: exit 2, a message naming the problem, and no `.relic` left behind.
#[test]
fn bad_input_exits_2_and_creates_nothing() {
    let env = TestEnv::new();
    let cube = std::fs::read(fixture("small/cube_binary.stl")).expect("cube");
    let mut nan_stl = cube.clone();
    nan_stl[84 + 12..84 + 16].copy_from_slice(&f32::NAN.to_le_bytes());
    let mut inf_stl = cube.clone();
    inf_stl[84 + 50 * 3 + 20..84 + 50 * 3 + 24].copy_from_slice(&f32::INFINITY.to_le_bytes());
    let ply_head = "ply\nformat binary_little_endian 1.0\nelement vertex 1000000000\nproperty float x\n\
                    property float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
    let mut huge_ply = ply_head.as_bytes().to_vec();
    huge_ply.extend_from_slice(&[0u8; 64]);
    let bad_index_ply = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
                         element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n";
    let short_face_ply = bad_index_ply.replace("3 0 1 7", "2 0 1");
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty.stl", vec![], "empty"),
        ("truncated.stl", cube[..cube.len() - 10].to_vec(), "truncated"),
        ("short.stl", vec![7u8; 40], "at least 84 bytes"),
        ("solid_only.stl", cube[..40].to_vec(), "no triangles"),
        ("nan.stl", nan_stl, "triangle 0: coordinate NaN is not finite"),
        ("inf.stl", inf_stl, "triangle 3: coordinate inf is not finite"),
        ("huge.ply", huge_ply, "count 1000000000 is larger than the file can hold"),
        ("index.ply", bad_index_ply.into(), "vertex index 7 is out of range"),
        ("short_face.ply", short_face_ply.into(), "has 2 vertices; a face needs at least 3"),
        (
            "nan.obj",
            b"v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n".to_vec(),
            "line 3: coordinate NaN is not finite",
        ),
        (
            "index.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 1 2 9\n".to_vec(),
            "line 5: vertex index 9 is out of range",
        ),
        ("short.obj", b"v 0 0 0\nv 1 0 0\nf 1 2\n".to_vec(), "line 3: a face has 2 vertices"),
        ("text.obj", b"v 0 0 zero\n".to_vec(), "line 1: \"zero\" is not a number"),
        ("big.obj", b"v 0 0 1e39\n".to_vec(), "line 1: coordinate 1e39 is beyond the 32-bit float range"),
        (
            "big.ply",
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty double x\nproperty double y\n\
              property double z\nend_header\n0 -2.5e40 0\n"
                .to_vec(),
            "vertex 0: coordinate -2.5e40 is beyond the 32-bit float range",
        ),
        ("none.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n".to_vec(), "no triangles"),
        ("mesh.xyz", b"0 0 0\n".to_vec(), "unknown mesh format"),
        (
            "ascii.stl",
            b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0\n".to_vec(),
            "line 5: vertex needs 3 coordinates",
        ),
    ];
    for (name, bytes, needle) in cases {
        let path = env.path().join(name);
        std::fs::write(&path, &bytes).expect("write");
        let hash = env.run(&["hash", name]);
        hash.fails(2, needle);
        assert!(hash.stderr.contains(name), "{name}: the message names the file: {}", hash.stderr);
        let init = env.run(&["init", name]);
        init.fails(2, needle);
        assert!(!env.path().join(".relic").exists(), "{name}: init left a .relic");
        let leftovers: Vec<_> = std::fs::read_dir(env.path())
            .expect("dir")
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().starts_with(".relic"))
            .collect();
        assert!(leftovers.is_empty(), "{name}: init left {leftovers:?}");
    }
    env.run(&["init", "missing.stl"]).fails(2, "cannot read");
}

/// Hostile files must be refused, never panic.
#[test]
fn parsers_do_not_panic_on_mangled_files() {
    let sources = [
        "small/cube_binary.stl",
        "small/cube_ascii.stl",
        "small/tet_le.ply",
        "small/tet_ascii.ply",
        "small/tet_be_double.ply",
        "small/quad_groups.obj",
    ];
    for name in sources {
        let bytes = std::fs::read(fixture(name)).expect(name);
        let format = Format::from_path(std::path::Path::new(name)).expect("format");
        for cut in 0..bytes.len() {
            let _ = parse_mesh(&bytes[..cut], format);
        }
        for i in 0..bytes.len() {
            for v in [0u8, 0xff, b'9', b'\n'] {
                let mut b = bytes.clone();
                b[i] = v;
                let _ = parse_mesh(&b, format);
            }
        }
    }
}

/// The readers stream: the file's hash covers every byte (trailing ones too), a text line is
/// bounded, and a non-UTF-8 line is named by its number.
#[test]
fn streamed_reads_hash_the_whole_file_and_bound_lines() {
    let env = TestEnv::new();
    let mut ply = std::fs::read(fixture("small/tet_le.ply")).expect("tet");
    ply.extend_from_slice(b"trailing bytes after the last face");
    let path = env.path().join("trailing.ply");
    std::fs::write(&path, &ply).expect("write");
    let (mesh, info) = read_mesh(&path).expect("read");
    assert_eq!(info.file_blake3, blake3::hash(&ply).to_hex().to_string());
    assert_eq!(info.file_bytes, ply.len() as u64);
    let (same, _, _) = parse_mesh(&ply, Format::Ply).expect("parse");
    assert_eq!(bits(&mesh), bits(&same));

    let mut long = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n# ".to_vec();
    long.resize(long.len() + relic::io::MAX_LINE + 10, b'x');
    let err = parse_mesh(&long, Format::Obj).expect_err("an endless line");
    assert!(err.to_string().contains("line 5: the line is longer than"), "{err}");

    let bad = b"v 0 0 0\nv 1 0 0\nv 0 1 \xff\nf 1 2 3\n";
    let err = parse_mesh(bad, Format::Obj).expect_err("not text");
    assert!(err.to_string().contains("line 3: byte 7 of the line is not UTF-8"), "{err}");

    // ASCII STL across the 84-byte boundary the binary check reads first.
    let ascii = std::fs::read(fixture("small/cube_ascii.stl")).expect("cube");
    let (a, enc, _) = parse_mesh(&ascii, Format::Stl).expect("ascii");
    assert_eq!(enc, "ascii");
    let (b, _, _) = parse_mesh(&std::fs::read(fixture("small/cube_binary.stl")).expect("cube"), Format::Stl)
        .expect("binary");
    assert_eq!(bits(&a), bits(&b));
}
