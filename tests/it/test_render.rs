//! `relic render`: exact pixels of a hand-checkable cube, a golden PNG, the same bytes on every
//! run and thread count, the documented tension colours, turntables, and bad options.
//! Regenerate the golden PNG with `RELIC_BLESS=1 cargo test --test it render_golden_png`.

use crate::common::{TestEnv, fixture};
use relic::render::{self, Image, RenderOptions, View};
use relic::store::Axes;

/// Anterior +Z, dorsal +Y, lateral anterior × dorsal = −X: the anterior view looks down −Z with
/// +X to the right and +Y up.
const AXES: Axes = Axes { anterior: [0.0, 0.0, 1.0], dorsal: [0.0, 1.0, 0.0], lateral: [-1.0, 0.0, 0.0] };

fn cube() -> relic::mesh::Mesh {
    relic::io::read_mesh(&fixture("small/cube_ascii.stl")).expect("cube").0
}

/// 64×48 with nothing but the mesh.
fn bare(view: View) -> RenderOptions {
    RenderOptions {
        width: 64,
        height: 48,
        view,
        axes: Some(AXES),
        scale_bar: false,
        legend: None,
        caption: None,
        ..Default::default()
    }
}

fn decode(bytes: &[u8]) -> Image {
    let dec = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = dec.read_info().expect("png header");
    let mut buf = vec![0; reader.output_buffer_size().expect("size")];
    let info = reader.next_frame(&mut buf).expect("png frame");
    assert_eq!((info.color_type, info.bit_depth), (png::ColorType::Rgb, png::BitDepth::Eight));
    let pixels = buf[..info.buffer_size()].chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    Image { width: info.width, height: info.height, pixels }
}

// The unit cube in the 64×48 anterior view, by hand: the drawing area is the picture less a
// 4-pixel margin, 56×40 pixels centred on (32, 24); the cube's 1×1 face fills 95 % of the 40
// rows, 38 pixels per mm, so x ∈ [0, 1] maps to columns 13 … 51 and y ∈ [0, 1] to rows 43 … 5.
// The pixels whose centres lie inside are columns 13–50 and rows 5–42. The front face (+Z)
// faces the viewer; the light is (−1, 1, 2)/√6, so its brightness is 0.3 + 0.7 · 2/√6 =
// 0.871548, and the side faces are edge-on (no pixels).
const LIT: f64 = 0.871_547_606_649_408_2;

#[test]
fn the_cube_from_anterior_fills_the_pixels_computed_by_hand() {
    let img = render::render(&cube(), None, &bare(View::Anterior));
    assert_eq!((img.width, img.height, img.pixels.len()), (64, 48, 64 * 48));
    // Bone (227, 218, 201) × 0.871548 = (197.84, 190.00, 175.18).
    let bone = [198, 190, 175];
    for y in 0..48 {
        for x in 0..64 {
            let inside = (13..=50).contains(&x) && (5..=42).contains(&y);
            let want = if inside { bone } else { render::BACKGROUND };
            assert_eq!(img.get(x, y), want, "pixel ({x}, {y})");
        }
    }
    assert_eq!(render::BONE.map(|c| (f64::from(c) * LIT).round() as u8), bone);
}

#[test]
fn colours_interpolate_across_the_face_and_the_nearer_face_wins() {
    let mesh = cube();
    // Front (z = 1) vertices: red = 255 · x; back (z = 0) vertices: green.
    let colors: Vec<[u8; 3]> = mesh
        .positions()
        .iter()
        .map(|p| if p[2] == 1.0 { [(255.0 * p[0]) as u8, 0, 0] } else { [0, 255, 0] })
        .collect();
    let img = render::render(&mesh, Some(&colors), &bare(View::Anterior));
    // Column c's centre is x = (c + 0.5 − 32) / 38 + 0.5; red = 255 · x · 0.871548.
    for (col, red) in [(13u32, 3u8), (31, 108), (50, 219)] {
        let x = (f64::from(col) + 0.5 - 32.0) / 38.0 + 0.5;
        assert_eq!((255.0 * x * LIT).round() as u8, red);
        for row in [5, 24, 42] {
            assert_eq!(img.get(col, row), [red, 0, 0], "pixel ({col}, {row})");
        }
    }
    // From posterior the green back face is nearer; there x = 1 is on the left.
    let back = render::render(&mesh, Some(&colors), &bare(View::Posterior));
    let green = (255.0 * LIT).round() as u8;
    assert_eq!(back.get(31, 24), [0, green, 0]);
}

#[test]
fn named_views_follow_the_anatomical_frame() {
    let mesh = cube();
    // Red where x = 1, black where x = 0.
    let colors: Vec<[u8; 3]> = mesh.positions().iter().map(|p| [(255.0 * p[0]) as u8, 0, 0]).collect();
    let red_left_right = |v: View| {
        let img = render::render(&mesh, Some(&colors), &bare(v));
        (img.get(14, 24)[0], img.get(49, 24)[0])
    };
    // Anterior: +X right. Dorsal (looking down −Y, anterior up): right = anterior × dorsal… = −X on
    // the right, so x = 1 on the left. Ventral mirrors it back.
    let (l, r) = red_left_right(View::Anterior);
    assert!(l < 10 && r > 200, "anterior {l} {r}");
    let (l, r) = red_left_right(View::Dorsal);
    assert!(l > 200 && r < 10, "dorsal {l} {r}");
    let (l, r) = red_left_right(View::Ventral);
    assert!(l < 10 && r > 200, "ventral {l} {r}");
    // Lateral looks from −X at the x = 0 face: all black; medial at the x = 1 face: all red.
    let (l, r) = red_left_right(View::Lateral);
    assert!(l == 0 && r == 0, "lateral {l} {r}");
    let (l, r) = red_left_right(View::Medial);
    assert!(l > 200 && r > 200, "medial {l} {r}");
    // AZ,EL 0,0 is the anterior view; 90,0 the lateral one; 0,90 looks from dorsal.
    let a = render::render(&mesh, Some(&colors), &bare(View::Anterior));
    let angles = |az: f64, el: f64| {
        render::render(&mesh, Some(&colors), &bare(View::Angles { azimuth_deg: az, elevation_deg: el }))
    };
    assert_eq!(angles(0.0, 0.0), a);
    assert_eq!(angles(90.0, 0.0), render::render(&mesh, Some(&colors), &bare(View::Lateral)));
    // Elevation 90° orbits over the top: the dorsal view turned by 180° (posterior up).
    let (over, dorsal) = (angles(0.0, 90.0), render::render(&mesh, Some(&colors), &bare(View::Dorsal)));
    for y in 0..48 {
        for x in 0..64 {
            let (p, q) = (over.get(x, y), dorsal.get(63 - x, 47 - y));
            assert!((0..3).all(|c| p[c].abs_diff(q[c]) <= 1), "({x}, {y}): {p:?} vs {q:?}");
        }
    }
}

#[test]
fn render_golden_png() {
    let opts = RenderOptions {
        width: 480,
        height: 360,
        view: View::Iso,
        axes: Some(AXES),
        legend: Some(render::colors::tension_legend()),
        caption: Some("unit cube - iso view".into()),
        ..Default::default()
    };
    let mesh = cube();
    let colors: Vec<[u8; 3]> = mesh
        .positions()
        .iter()
        .map(|p| relic::mesh::tension::tension_color(0.96 + 0.08 * f64::from(p[0])))
        .collect();
    let bytes = render::encode_png(&render::render(&mesh, Some(&colors), &opts));
    let path = fixture("render/cube_iso_tension.png");
    if std::env::var_os("RELIC_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().expect("dir")).expect("mkdir");
        std::fs::write(&path, &bytes).expect("write golden");
    }
    let golden = std::fs::read(&path).expect("fixtures/render/cube_iso_tension.png");
    assert!(
        golden == bytes,
        "the render differs from {}; if on purpose, RELIC_BLESS=1 cargo test --test it render_golden_png",
        path.display()
    );
    // The decoded golden is the rendered image (the PNG is lossless and complete).
    assert_eq!(decode(&golden), render::render(&mesh, Some(&colors), &opts));
}

/// A repository of three flat fragments side by side (unit squares at x = 0, 3 and 6, facing
/// +Z): the first scaled by 1.04, the second by 0.96, the third left alone.
fn three_fragments(env: &TestEnv) {
    let mut obj = String::new();
    for (f, x0) in [0.0f32, 3.0, 6.0].iter().enumerate() {
        for (dx, dy) in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)] {
            obj.push_str(&format!("v {} {} 0\n", x0 + dx, dy));
        }
        let b = 4 * f + 1;
        obj.push_str(&format!("f {} {} {}\nf {} {} {}\n", b, b + 1, b + 2, b, b + 2, b + 3));
    }
    std::fs::write(env.path().join("squares.obj"), obj).expect("obj");
    env.run(&["init", "squares.obj", "--name", "three squares"]).ok();
    env.run(&["rig", "add", "a", "--head", "0,0.5,0", "--tail", "1,0.5,0"]).ok();
    env.run(&["rig", "add", "b", "--head", "3,0.5,0", "--tail", "4,0.5,0"]).ok();
    env.run(&["rig", "add", "c", "--head", "6,0.5,0", "--tail", "7,0.5,0"]).ok();
    env.run(&["weights", "auto"]).ok();
    env.run(&["axes", "--anterior", "+Z", "--dorsal", "+Y"]).ok();
    env.run(&["pose", "a", "--scale", "1.04"]).ok();
    env.run(&["pose", "b", "--scale", "0.96"]).ok();
}

#[test]
fn the_tension_map_shows_stretched_yellow_shrunk_blue_unchanged_dark_gray() {
    let env = TestEnv::new();
    three_fragments(&env);
    let out =
        env.run(&["render", "-o", "t.png", "--color", "tension", "--view", "anterior", "--size", "600,300"]);
    out.ok();
    assert!(out.stderr.contains("anatomical frame of `relic axes`"), "{}", out.stderr);
    let img = decode(&std::fs::read(env.path().join("t.png")).expect("t.png"));
    // Faces towards the viewer are lit by 0.871548: full colour at ±5 %, so ±4 % is
    // 255 · 0.8 = 204, which a picture lifts from 0..255 to 96..255 (black, unchanged, to 96):
    // 96 + 204 · 159 / 255 = 223, drawn 223 · 0.871548 = 194; 96 is drawn 84.
    assert_eq!(render::colors::tension_picture_color([204, 204, 0]), [223, 223, 96]);
    assert_eq!(render::colors::tension_picture_color([0, 0, 0]), [96, 96, 96]);
    let (v, f) = ((223.0 * LIT).round() as u8, (96.0 * LIT).round() as u8);
    let (yellow, blue, black) = ([v, v, f], [f, f, v], [f, f, f]);
    // Mean column of each colour: stretched (x ≈ 0.5) left of shrunk (x ≈ 3.5) left of unchanged.
    let mean_col = |c: [u8; 3]| {
        let (mut n, mut s) = (0u64, 0u64);
        for y in 0..img.height {
            for x in 0..img.width {
                if img.get(x, y) == c {
                    n += 1;
                    s += u64::from(x);
                }
            }
        }
        assert!(n > 500, "{c:?}: only {n} pixels");
        s / n
    };
    let (cy, cb, ck) = (mean_col(yellow), mean_col(blue), mean_col(black));
    assert!(cy < cb && cb < ck, "yellow at {cy}, blue at {cb}, unchanged at {ck}");
    // The legend's ramp shows the same colours: its unchanged middle is the lifted gray.
    assert!(!img.pixels.contains(&[0, 0, 0]), "black drawn: unchanged bone must not be a silhouette");
    // The default bone colour appears nowhere: every vertex is coloured.
    assert!(!img.pixels.contains(&[198, 190, 175]));
}

#[test]
fn the_same_png_bytes_on_every_run_and_thread_count() {
    let env = TestEnv::new();
    env.run(&["demo", "d", "--vertices", "20000"]).ok();
    let d = env.path().join("d");
    let args = ["render", "-o", "r.png", "--color", "provenance", "--view", "-60,70", "--size", "400,300"];
    let mut seen = Vec::new();
    for threads in ["1", "2", "2"] {
        env.run_with(&d, &args, &[("RAYON_NUM_THREADS", threads)]).ok();
        seen.push(std::fs::read(d.join("r.png")).expect("r.png"));
    }
    assert!(seen[0] == seen[1] && seen[1] == seen[2], "the PNG bytes differ between runs or thread counts");
    let img = decode(&seen[0]);
    assert_eq!((img.width, img.height), (400, 300));
    // Something was drawn: the retrodeformed tan, shaded, covers a good part of the picture.
    let drawn = img.pixels.iter().filter(|p| **p != render::BACKGROUND).count();
    assert!(drawn > 3000, "{drawn} pixels drawn");
}

#[test]
fn a_turntable_writes_numbered_pictures_with_one_framing() {
    let env = TestEnv::new();
    env.run(&["init", &fixture("small/cube_ascii.stl").display().to_string()]).ok();
    let out =
        env.run(&["render", "-o", "spin.png", "--turntable", "4", "--view", "anterior", "--size", "120,90"]);
    let listed: Vec<&str> = out.ok().lines().collect();
    assert_eq!(listed.len(), 4);
    let names: Vec<String> = (0..4).map(|i| format!("spin_{i:03}.png")).collect();
    for (line, name) in listed.iter().zip(&names) {
        assert!(line.ends_with(name.as_str()), "{line}");
    }
    assert!(!env.path().join("spin.png").exists());
    let frames: Vec<Image> =
        names.iter().map(|n| decode(&std::fs::read(env.path().join(n)).expect("frame"))).collect();
    // A cube turned by 90° about the vertical axis shows the same square: frames 0 and 2 (0°, 180°)
    // and 1 and 3 (90°, 270°) cover the same pixels.
    let covered = |img: &Image| img.pixels.iter().map(|p| *p != render::BACKGROUND).collect::<Vec<bool>>();
    assert_eq!(covered(&frames[0]), covered(&frames[2]));
    assert_eq!(covered(&frames[1]), covered(&frames[3]));
}

#[test]
fn bad_options_exit_2_and_write_nothing() {
    let env = TestEnv::new();
    three_fragments(&env);
    let before = std::fs::read_dir(env.path()).expect("dir").count();
    let cases: &[(&[&str], &str)] = &[
        (&["render", "-o", "x.png", "--size", "0,100"], "between 1 and"),
        (&["render", "-o", "x.png", "--size", "100x100"], "not a size"),
        (&["render", "-o", "x.png", "--size", "9000,100"], "between 1 and"),
        (&["render", "-o", "x.png", "--view", "upside"], "not a view"),
        (&["render", "-o", "x.png", "--view", "10,91"], "not a view"),
        (&["render", "-o", "x.png", "--view", "nan,0"], "not a view"),
        (&["render", "-o", "x.png", "--color", "rainbow"], "not a colour map"),
        (&["render", "-o", "x.png", "--color", "weights:nope"], "no segment named \"nope\""),
        (&["render", "-o", "x.png", "--color", "diff:nothere"], "unknown revision"),
        (&["render", "-o", "x.png", "--turntable", "0"], "1 to"),
        (&["render", "-o", "x.jpg"], "writes a .png"),
        (&["render", "-o", "missing/x.png"], "its folder does not exist"),
        (&["render", "nothere", "-o", "x.png"], "unknown revision"),
    ];
    for (args, msg) in cases {
        env.run(args).fails(2, msg);
    }
    assert_eq!(std::fs::read_dir(env.path()).expect("dir").count(), before, "a file was written");
    // The same repository renders fine with good options.
    env.run(&["render", "-o", "x.png", "--color", "weights:b", "--size", "200,150"]).ok();
    assert!(env.path().join("x.png").exists());
}

/// The columns of the legend: the last `legend_column_width` of the picture.
fn legend_x(img: &Image) -> u32 {
    img.width - render::legend_column_width(img.width)
}

/// The bounding box (x0, y0, x1, y1) of the pixels that differ from the background, left of
/// `right` and between `top` and `bottom` (exclusive).
fn drawn_box(img: &Image, right: u32, top: u32, bottom: u32) -> Option<(u32, u32, u32, u32)> {
    let mut b: Option<(u32, u32, u32, u32)> = None;
    for y in top..bottom {
        for x in 0..right {
            if img.get(x, y) != render::BACKGROUND {
                b = Some(match b {
                    None => (x, y, x, y),
                    Some((x0, y0, x1, y1)) => (x0.min(x), y0.min(y), x1.max(x), y1.max(y)),
                });
            }
        }
    }
    b
}

#[test]
fn legends_fit_in_the_picture_at_every_size_and_the_framing_does_not_depend_on_the_map() {
    let env = TestEnv::new();
    env.run(&["demo", "d", "--vertices", "3000"]).ok();
    let d = env.path().join("d");
    for (w, h) in [(480u32, 360u32), (800, 600), (1600, 1200), (300, 200)] {
        let size = format!("{w},{h}");
        let mut scales = Vec::new();
        let mut boxes = Vec::new();
        for map in ["tension", "provenance", "blame"] {
            let out = env.run_in(&d, &["render", "-o", "r.png", "--color", map, "--size", &size, "--json"]);
            let j: serde_json::Value = serde_json::from_str(out.ok()).expect("json");
            scales.push(j["pixels_per_mm"].as_f64().expect("pixels_per_mm"));
            let img = decode(&std::fs::read(d.join("r.png")).expect("r.png"));
            assert_eq!((img.width, img.height), (w, h));
            // Nothing reaches the right edge: the legend's text wraps inside its column, with
            // its padding (4 pixels per text scale) left free.
            let k = (w / 480).min(h / 360).max(1);
            for y in 0..h {
                for x in w - 4 * k..w {
                    assert_eq!(
                        img.get(x, y),
                        render::BACKGROUND,
                        "{map} {size}: pixel ({x}, {y}) in the margin"
                    );
                }
            }
            // The legend has text in its column.
            let lx = legend_x(&img);
            assert!(drawn_box(&img, w, 0, h).is_some_and(|b| b.2 >= lx), "{map} {size}: no legend");
            // The mesh, left of the legend and between caption and scale bar.
            let line = (7 + 2) * k;
            boxes.push(drawn_box(&img, lx, 5 * k + line, h - (2 * 4 * k + line + 6 * k)));
        }
        assert!(scales.windows(2).all(|s| s[0] == s[1]), "{size}: pixels per mm {scales:?}");
        assert!(boxes[0].is_some(), "{size}: no mesh");
        assert!(boxes.windows(2).all(|b| b[0] == b[1]), "{size}: the mesh's extent differs: {boxes:?}");
    }
}

#[test]
fn legend_text_wraps_by_words_and_keeps_every_character() {
    let legend = render::Legend {
        title: "a very long title that would never fit in a narrow legend column\nsecond line (12345)".into(),
        body: render::LegendBody::Swatches(vec![(
            [255, 0, 0],
            "a label that is much wider than the column".into(),
        )]),
    };
    for (w, h) in [(480u32, 360u32), (160, 120)] {
        let opts =
            RenderOptions { width: w, height: h, legend: Some(legend.clone()), ..bare(View::Anterior) };
        let img = render::render(&cube(), None, &opts);
        for y in 0..h {
            for x in w - 4..w {
                assert_eq!(img.get(x, y), render::BACKGROUND, "{w}x{h}: pixel ({x}, {y})");
            }
        }
        // The title's lines run down the column: ink below the first two lines of text.
        let lx = legend_x(&img);
        let ink_rows: Vec<u32> = (0..h).filter(|&y| (lx..w).any(|x| img.get(x, y) == render::INK)).collect();
        assert!(ink_rows.last().copied().unwrap_or(0) > 4 + 2 * 9, "{w}x{h}: {ink_rows:?}");
    }
}

#[test]
fn the_tension_map_of_an_unchanged_mesh_shows_its_shading() {
    let env = TestEnv::new();
    env.run(&["init", &fixture("small/cube_ascii.stl").display().to_string()]).ok();
    env.run(&["render", "-o", "t.png", "--color", "tension", "--view", "iso", "--size", "480,360"]).ok();
    let img = decode(&std::fs::read(env.path().join("t.png")).expect("t.png"));
    let lx = legend_x(&img);
    // Inside the silhouette (left of the legend, below the caption, above the scale bar): the
    // cube's three visible faces in three grays, none of them black.
    let mut grays: Vec<[u8; 3]> = Vec::new();
    for y in 20..320 {
        for x in 0..lx {
            let p = img.get(x, y);
            if p != render::BACKGROUND && p != render::INK {
                assert!(p[0] > 20 && p[0] == p[1] && p[1] == p[2], "({x}, {y}): {p:?} is not a lit gray");
                if !grays.contains(&p) {
                    grays.push(p);
                }
            }
        }
    }
    assert!(grays.len() >= 3, "the faces are not shaded apart: {grays:?}");
    // The retroanimation's frames draw the map as pictures do: the same lit grays.
    env.run(&[
        "animate", "-o", "a.glb", "--frames", "f", "--color", "tension", "--fps", "1", "--size", "480,360",
    ])
    .ok();
    let frame = decode(&std::fs::read(env.path().join("f/frame-00000.png")).expect("frame"));
    let mut frame_grays = 0;
    for p in &frame.pixels {
        if *p != render::BACKGROUND && *p != render::INK {
            assert!(p[0] > 20 && p[0] == p[1] && p[1] == p[2], "frame: {p:?} is not a lit gray");
            frame_grays += 1;
        }
    }
    assert!(frame_grays > 1000, "the frame shows no cube");
}

/// Closing the molar's open base adds triangles between original vertices only: the provenance
/// picture still shows them gray, as reconstructed bone, seen from below.
#[test]
fn an_infill_between_original_vertices_is_gray_in_the_provenance_picture() {
    let env = TestEnv::new();
    env.run(&["init", &fixture("real/pongo_molar_enamel_surface.ply").display().to_string()]).ok();
    env.run(&["fill-holes", "--max-edges", "728"]).ok();
    let show: serde_json::Value = serde_json::from_str(env.run(&["show", "--json"]).ok()).expect("json");
    assert_eq!(show["provenance"]["reconstructed"], 0, "no vertex is new or displaced");
    env.run(&["render", "-o", "p.png", "--color", "provenance", "--view", "ventral", "--size", "400,300"])
        .ok();
    let img = decode(&std::fs::read(env.path().join("p.png")).expect("p.png"));
    // Neutral gray, shaded, in the drawing (left of the legend column): the infill.
    let legend_x = img.width - render::legend_column_width(img.width);
    let (mut gray, mut drawn) = (0usize, 0usize);
    for y in 0..img.height {
        for x in 0..legend_x {
            let p = img.get(x, y);
            if p != render::BACKGROUND && p != [0, 0, 0] {
                drawn += 1;
                if p[0] == p[1] && p[1] == p[2] {
                    gray += 1;
                }
            }
        }
    }
    assert!(drawn > 10_000, "{drawn} pixels drawn");
    assert!(
        gray * 2 > drawn,
        "{gray} of {drawn} drawn pixels gray: the infill is not shown as reconstructed"
    );
    // The PLY export gives every face a colour: the 726 new triangles gray, and the mesh (and
    // so its hash) is the result's.
    env.run(&["export", "-o", "p.ply", "--color", "provenance"]).ok();
    assert_eq!(
        env.run(&["hash", "p.ply"]).ok().split_whitespace().next(),
        show["result"].as_str(),
        "the coloured PLY is the result"
    );
    let ply = std::fs::read(env.path().join("p.ply")).expect("p.ply");
    let end = ply.windows(11).position(|w| w == b"end_header\n").expect("header") + 11;
    let header = std::str::from_utf8(&ply[..end]).expect("ascii header");
    assert!(
        header.contains("vertex_indices\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n")
    );
    let count = |el: &str| -> usize {
        let line = header.lines().find(|l| l.starts_with(&format!("element {el} "))).expect("element");
        line.rsplit(' ').next().expect("count").parse().expect("number")
    };
    let (nv, nf) = (count("vertex"), count("face"));
    let faces = &ply[end + nv * 15..];
    assert_eq!(faces.len(), nf * 16);
    let gray_faces = faces.chunks(16).filter(|f| f[13..16] == [128, 128, 128]).count();
    assert_eq!(gray_faces, 726);
}
