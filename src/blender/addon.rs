//! `relic blender addon`: the Blender add-on embedded in relic, as a zip that Blender's
//! "Install add-on" (3.4, legacy `bl_info`) and "Install from Disk" (4.2+, extension manifest)
//! both accept: one folder `relic/` with `__init__.py`, `blender_manifest.toml` and the
//! import script `extract.py`, which the add-on uses to write the Blender layout.

use super::EXTRACT_SCRIPT;

/// The add-on's Python package.
pub const INIT_PY: &str = include_str!("addon/__init__.py");
/// The extension manifest (Blender 4.2+).
pub const MANIFEST: &str = include_str!("addon/blender_manifest.toml");

/// The files of the add-on, by their path in the zip.
pub fn files() -> [(&'static str, &'static str); 3] {
    [
        ("relic/__init__.py", INIT_PY),
        ("relic/blender_manifest.toml", MANIFEST),
        ("relic/extract.py", EXTRACT_SCRIPT),
    ]
}

/// The add-on as a zip archive (stored entries, fixed dates: the same bytes for the same relic).
pub fn zip() -> Vec<u8> {
    zip_of(&files().map(|(n, t)| (n, t.as_bytes())))
}

fn u16le(b: &mut Vec<u8>, v: u16) {
    b.extend(v.to_le_bytes());
}

fn u32le(b: &mut Vec<u8>, v: u32) {
    b.extend(v.to_le_bytes());
}

/// A zip of stored (uncompressed) entries. Times are 1980-01-01 00:00, names UTF-8.
fn zip_of(entries: &[(&str, &[u8])]) -> Vec<u8> {
    const DATE: u16 = (1 << 5) | 1;
    let mut out = Vec::new();
    let mut central = Vec::new();
    for (name, data) in entries {
        let crc = crc32fast::hash(data);
        let offset = out.len() as u32;
        let common = |b: &mut Vec<u8>| {
            u16le(b, 20); // version needed: 2.0
            u16le(b, 0x0800); // UTF-8 names
            u16le(b, 0); // stored
            u16le(b, 0); // time
            u16le(b, DATE);
            u32le(b, crc);
            u32le(b, data.len() as u32);
            u32le(b, data.len() as u32);
            u16le(b, name.len() as u16);
            u16le(b, 0); // extra
        };
        u32le(&mut out, 0x0403_4b50);
        common(&mut out);
        out.extend(name.as_bytes());
        out.extend(*data);
        u32le(&mut central, 0x0201_4b50);
        u16le(&mut central, (3 << 8) | 20); // made by: Unix, 2.0
        common(&mut central);
        u16le(&mut central, 0); // comment
        u16le(&mut central, 0); // disk
        u16le(&mut central, 0); // internal attributes
        u32le(&mut central, 0o100_644 << 16); // a regular file, rw-r--r--
        u32le(&mut central, offset);
        central.extend(name.as_bytes());
    }
    let (cd_offset, cd_len) = (out.len() as u32, central.len() as u32);
    out.extend(central);
    u32le(&mut out, 0x0605_4b50);
    u16le(&mut out, 0);
    u16le(&mut out, 0);
    u16le(&mut out, entries.len() as u16);
    u16le(&mut out, entries.len() as u16);
    u32le(&mut out, cd_len);
    u32le(&mut out, cd_offset);
    u16le(&mut out, 0);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reads the zip back through its central directory.
    fn entries(z: &[u8]) -> Vec<(String, Vec<u8>)> {
        let u16at = |i: usize| u16::from_le_bytes([z[i], z[i + 1]]) as usize;
        let u32at = |i: usize| u32::from_le_bytes([z[i], z[i + 1], z[i + 2], z[i + 3]]) as usize;
        let end = z.len() - 22;
        assert_eq!(u32at(end), 0x0605_4b50);
        let (n, mut at) = (u16at(end + 10), u32at(end + 16));
        let mut out = Vec::new();
        for _ in 0..n {
            assert_eq!(u32at(at), 0x0201_4b50);
            let (crc, size, name_len, local) =
                (u32at(at + 16), u32at(at + 24), u16at(at + 28), u32at(at + 42));
            let name = String::from_utf8(z[at + 46..at + 46 + name_len].to_vec()).expect("utf-8");
            assert_eq!(u32at(local), 0x0403_4b50);
            let data_at = local + 30 + u16at(local + 26) + u16at(local + 28);
            let data = z[data_at..data_at + size].to_vec();
            assert_eq!(crc32fast::hash(&data) as usize, crc, "{name}");
            out.push((name, data));
            at += 46 + name_len;
        }
        out
    }

    #[test]
    fn the_zip_holds_the_package_and_reads_back() {
        let z = zip();
        let e = entries(&z);
        let names: Vec<&str> = e.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["relic/__init__.py", "relic/blender_manifest.toml", "relic/extract.py"]);
        assert_eq!(e[0].1, INIT_PY.as_bytes());
        assert_eq!(e[2].1, EXTRACT_SCRIPT.as_bytes());
        assert_eq!(zip(), z, "deterministic");
    }

    #[test]
    fn legacy_and_extension_metadata_name_module_relic_and_this_version() {
        assert!(MANIFEST.contains("id = \"relic\""));
        assert!(MANIFEST.contains(&format!("version = \"{}\"", crate::VERSION)), "manifest version");
        let v: Vec<&str> = crate::VERSION.split('.').collect();
        assert!(INIT_PY.contains(&format!("\"version\": ({}, {}, {})", v[0], v[1], v[2])), "bl_info version");
        assert!(INIT_PY.contains("bl_info = {") && INIT_PY.contains("\"name\": \"relic\""));
    }
}
