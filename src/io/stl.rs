//! STL: binary (detected by `84 + 50·n == file size`) or ASCII; welded on import.

use super::{Input, Location, ReadErrorKind, parse_f32};
use crate::mesh::{Mesh, canonical_zero};
use std::io::{Read, Write};

/// Reads an STL file, welding bit-identical positions in first-occurrence order.
///
/// Binary when the file's size is `84 + 50·n` for the count `n` in its header; ASCII when it
/// starts with `solid` (in any case) and its first 84 bytes are text (a binary header may start
/// with `solid` too, but its count holds a zero byte). ASCII keywords are read in any case.
pub(super) fn read(input: &mut Input<'_>) -> Result<(Mesh, &'static str, Option<u64>), ReadErrorKind> {
    let len = input.remaining();
    let head = input.read_up_to(84)?;
    let count =
        (head.len() == 84).then(|| u64::from(u32::from_le_bytes([head[80], head[81], head[82], head[83]])));
    if let Some(n) = count {
        if 84 + 50 * n == len {
            let (m, c) = read_binary(input, n as usize)?;
            return Ok((m, "binary", Some(c)));
        }
    }
    // After a UTF-8 byte order mark and white space.
    let bom = if head.starts_with(b"\xef\xbb\xbf") { 3 } else { 0 };
    let start = head[bom..].iter().position(|b| !b.is_ascii_whitespace()).map_or(head.len(), |p| bom + p);
    let text = match std::str::from_utf8(&head) {
        Ok(_) => true,
        // A character cut by the 84-byte boundary is still text.
        Err(e) => e.error_len().is_none(),
    };
    let solid = head[start..].get(..5).is_some_and(|w| w.eq_ignore_ascii_case(b"solid"));
    if solid && text && !head.contains(&0) {
        let mut rest = (&head[..]).chain(&mut *input.r);
        let (m, c) = parse_ascii(&mut Input::new(&mut rest, len))?;
        return Ok((m, "ascii", Some(c)));
    }
    match count {
        None => Err(ReadErrorKind::Truncated {
            what: format!(
                "a binary STL needs at least 84 bytes, the file has {len}, and it is not ASCII STL"
            ),
        }),
        Some(n) => Err(ReadErrorKind::Truncated {
            what: format!(
                "binary STL header announces {n} triangles ({} bytes), but the file has {len} bytes{}",
                84 + 50 * n,
                if solid {
                    "; the file starts like ASCII STL (`solid`), but its first 84 bytes are not \
                     plain text (a zero byte or a broken UTF-8 character)"
                } else {
                    ""
                }
            ),
        }),
    }
}

/// Triangles read per block when streaming.
const BLOCK: usize = 4096;

/// Reads the `n` 50-byte triangle records of a binary STL from `r` (the header already read),
/// a block at a time: the file is never held whole.
fn read_binary(r: &mut Input<'_>, n: usize) -> Result<(Mesh, u64), ReadErrorKind> {
    let mut welder = Welder::with_capacity(n / 2 + 16);
    let mut triangles = Vec::with_capacity(n);
    let mut block = vec![0u8; 50 * BLOCK.min(n.max(1))];
    // A block's corners, as canonical bit patterns with their hashes.
    let mut corners: Vec<([u32; 3], u64)> = Vec::with_capacity(3 * BLOCK.min(n.max(1)));
    let mut t = 0;
    while t < n {
        let m = BLOCK.min(n - t);
        let buf = &mut block[..50 * m];
        r.read_exact(buf, &|| format!("triangle {t}"))?;
        corners.clear();
        for (j, rec) in buf.chunks_exact(50).enumerate() {
            for k in 0..3 {
                let mut key = [0u32; 3];
                for (c, slot) in key.iter_mut().enumerate() {
                    let o = 12 + 12 * k + 4 * c;
                    let v = f32::from_le_bytes([rec[o], rec[o + 1], rec[o + 2], rec[o + 3]]);
                    if !v.is_finite() {
                        return Err(ReadErrorKind::NonFinite {
                            at: Location::Element { what: "triangle", index: (t + j) as u64 },
                            value: f64::from(v),
                        });
                    }
                    *slot = canonical_zero(v).to_bits();
                }
                corners.push((key, key_hash(&key)));
            }
        }
        // In file order (the numbering is first occurrence), with the map's slot of a corner
        // a little ahead already on its way from memory.
        for (c, &(key, h)) in corners.iter().enumerate() {
            if let Some(&(ahead, ha)) = corners.get(c + LOOKAHEAD) {
                welder.prefetch(&ahead, ha);
            }
            let i = welder.index_hashed(key, h);
            if c % 3 == 0 {
                triangles.push([i, 0, 0]);
            } else if let Some(tri) = triangles.last_mut() {
                tri[c % 3] = i;
            }
        }
        t += m;
    }
    let Welder { slots, positions, recent, .. } = welder;
    drop((slots, recent));
    let mesh = Mesh::new(positions, triangles)?;
    Ok((mesh, 3 * n as u64))
}

fn parse_ascii(input: &mut Input<'_>) -> Result<(Mesh, u64), ReadErrorKind> {
    let mut welder = Welder::with_capacity(1024);
    let mut triangles = Vec::new();
    let mut corners: Vec<u32> = Vec::with_capacity(3);
    let mut facet_line = 0;
    let mut in_facet = false;
    let syntax = |line: usize, message: String| ReadErrorKind::Syntax { at: Location::Line(line), message };
    let mut line = String::new();
    while input.line(&mut line)? {
        let lineno = input.line_number();
        let mut toks = line.split_whitespace();
        let Some(word) = toks.next() else { continue };
        let lower = word.to_ascii_lowercase();
        match lower.as_str() {
            "solid" | "endsolid" | "outer" | "endloop" => {}
            "facet" => {
                if in_facet {
                    return Err(syntax(lineno, "facet inside a facet (missing endfacet)".into()));
                }
                in_facet = true;
                facet_line = lineno;
                corners.clear();
            }
            "vertex" => {
                if !in_facet {
                    return Err(syntax(lineno, "vertex outside a facet".into()));
                }
                let mut p = [0f32; 3];
                for v in &mut p {
                    let tok =
                        toks.next().ok_or_else(|| syntax(lineno, "vertex needs 3 coordinates".into()))?;
                    *v = parse_f32(tok, Location::Line(lineno))?;
                }
                corners.push(welder.index(p));
            }
            "endfacet" => {
                if !in_facet {
                    return Err(syntax(lineno, "endfacet without facet".into()));
                }
                in_facet = false;
                if corners.len() < 3 {
                    return Err(ReadErrorKind::ShortFace {
                        at: Location::Line(facet_line),
                        count: corners.len() as u64,
                    });
                }
                super::fan(&corners, &mut triangles);
            }
            _ => {
                return Err(syntax(lineno, format!("unexpected {word:?} in ASCII STL")));
            }
        }
    }
    if in_facet {
        return Err(ReadErrorKind::Truncated {
            what: format!("the facet at line {facet_line} has no endfacet"),
        });
    }
    let corners = triangles.len() as u64 * 3;
    let mesh = Mesh::new(welder.positions, triangles)?;
    Ok((mesh, corners))
}

/// How many corners ahead the reader asks for a map slot.
const LOOKAHEAD: usize = 16;

/// log2 of the recent table's slots: 16,384 × 16 bytes = 256 KiB.
const RECENT_BITS: u32 = 14;

/// An empty slot's index (no mesh has that many vertices: indices are `u32` below the count).
const EMPTY: u32 = u32::MAX;

/// The 64-bit hash of a position's bit pattern (its top bits pick the slots).
fn key_hash(key: &[u32; 3]) -> u64 {
    (u64::from(key[0]).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ u64::from(key[1]).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ u64::from(key[2]).wrapping_mul(0x1656_67B1_9E37_79F9))
    .wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// The size of a transparent huge page (x86-64, and aarch64 with 4 KiB base pages).
const HUGE_PAGE: usize = 2 << 20;

/// `n` copies of `fill`, in memory the kernel is asked to back with 2 MiB pages.
fn table<T: Copy>(n: usize, fill: T) -> Vec<T> {
    let mut v = Vec::with_capacity(n);
    advise_huge_pages(v.spare_capacity_mut());
    v.resize(n, fill);
    v
}

/// Asks the kernel to back the untouched memory `buf` with transparent huge pages (Linux,
/// where they are enabled "always" or "madvise"); elsewhere, or if it declines, nothing changes.
///
/// The weld map of a mesh of millions of vertices spans hundreds of MiB, read at random: with
/// 4 KiB pages nearly every lookup also misses the processor's address translation cache, so a
/// lookup cost more the larger the mesh (1.4× per vertex from 1 to 10 million vertices); 2 MiB
/// pages keep the whole map's translations cached, and a table is faulted in 512 times less
/// often. The memory is the same: every slot is written.
fn advise_huge_pages<T>(buf: &mut [std::mem::MaybeUninit<T>]) {
    #[cfg(target_os = "linux")]
    {
        let start = buf.as_mut_ptr() as usize;
        let (first, end) =
            (start.next_multiple_of(HUGE_PAGE), (start + size_of_val(buf)) / HUGE_PAGE * HUGE_PAGE);
        if end > first {
            #[allow(unsafe_code)]
            // SAFETY: [first, end) lies inside `buf`, memory this process allocated and owns;
            // MADV_HUGEPAGE only changes how the kernel backs the pages, never their contents
            // or whether they are mapped. The result is advice: a refusal changes nothing.
            unsafe {
                libc::madvise(first as *mut libc::c_void, end - first, libc::MADV_HUGEPAGE);
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = buf;
}

/// Asks the processor to bring the cache line at `p` closer; it changes no result and never
/// faults, whatever the address.
#[inline(always)]
fn prefetch<T>(p: &T) {
    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    // SAFETY: SSE is part of the x86_64 baseline, and a prefetch of a valid reference reads
    // nothing the program sees.
    unsafe {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        _mm_prefetch::<_MM_HINT_T0>(std::ptr::from_ref(p).cast());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// Merges bit-identical positions (after `-0.0` → `+0.0`), numbering them in first-occurrence order.
///
/// Each vertex is a corner of about six triangles, and a mesh file lists neighbouring triangles
/// near each other, so most lookups are of a position seen a few hundred corners before: a
/// small direct-mapped table of the latest positions, which stays in the processor's cache,
/// answers those. The others go to an open-addressing map (linear probing, at most 3/4 full),
/// whose slots are scattered over memory far larger than the cache once meshes grow: the binary
/// reader asks for a slot [`LOOKAHEAD`] corners before it needs it, so those fetches from
/// memory overlap instead of each waiting for the last (without that, welding cost more per
/// vertex the larger the mesh). The numbering is the same whichever path answers.
struct Welder {
    /// `(key, index)`, or `index == EMPTY`.
    slots: Vec<([u32; 3], u32)>,
    /// log2 of `slots.len()`.
    bits: u32,
    positions: Vec<[f32; 3]>,
    /// `(key, index)` of a recently seen position per slot, or `index == EMPTY`.
    recent: Vec<([u32; 3], u32)>,
}

impl Welder {
    fn with_capacity(n: usize) -> Self {
        let bits = (n.saturating_mul(3) / 2).max(1024).next_power_of_two().trailing_zeros();
        Welder {
            slots: table(1 << bits, ([0; 3], EMPTY)),
            bits,
            positions: Vec::with_capacity(n),
            recent: vec![([0; 3], EMPTY); 1 << RECENT_BITS],
        }
    }

    fn home(&self, h: u64) -> usize {
        (h >> (64 - self.bits)) as usize
    }

    /// Starts fetching the map slot of `key` unless the recent table knows it.
    fn prefetch(&self, key: &[u32; 3], h: u64) {
        let r = &self.recent[(h >> (64 - RECENT_BITS)) as usize];
        if r.1 == EMPTY || r.0 != *key {
            prefetch(&self.slots[self.home(h)]);
        }
    }

    fn index(&mut self, p: [f32; 3]) -> u32 {
        let key = p.map(|v| canonical_zero(v).to_bits());
        self.index_hashed(key, key_hash(&key))
    }

    /// The index of the position with bit pattern `key` (hash `h`), numbered now if it is new.
    fn index_hashed(&mut self, key: [u32; 3], h: u64) -> u32 {
        let r = (h >> (64 - RECENT_BITS)) as usize;
        if self.recent[r].1 != EMPTY && self.recent[r].0 == key {
            return self.recent[r].1;
        }
        let mask = self.slots.len() - 1;
        let mut s = self.home(h);
        let i = loop {
            let slot = &mut self.slots[s];
            if slot.1 == EMPTY {
                let next = self.positions.len() as u32;
                *slot = (key, next);
                self.positions.push(key.map(f32::from_bits));
                if self.positions.len() > self.slots.len() / 4 * 3 {
                    self.grow();
                }
                break next;
            }
            if slot.0 == key {
                break slot.1;
            }
            s = (s + 1) & mask;
        };
        self.recent[r] = (key, i);
        i
    }

    /// Doubles the map (a mesh with more distinct positions than its triangles suggested).
    fn grow(&mut self) {
        self.bits += 1;
        let old = std::mem::replace(&mut self.slots, table(1 << self.bits, ([0; 3], EMPTY)));
        let mask = self.slots.len() - 1;
        for (key, i) in old.into_iter().filter(|s| s.1 != EMPTY) {
            let mut s = self.home(key_hash(&key));
            while self.slots[s].1 != EMPTY {
                s = (s + 1) & mask;
            }
            self.slots[s] = (key, i);
        }
    }
}

/// Writes a binary STL: an 80-byte header, the count, and per triangle its unit normal and corners.
pub(super) fn write(out: &mut dyn Write, mesh: &Mesh) -> std::io::Result<()> {
    let mut header = [b' '; 80];
    let label = format!("relic {} binary STL", crate::VERSION);
    header[..label.len()].copy_from_slice(label.as_bytes());
    out.write_all(&header)?;
    out.write_all(&(mesh.triangle_count() as u32).to_le_bytes())?;
    let pos = mesh.positions();
    let mut rec = [0u8; 50];
    for t in mesh.triangles() {
        let [a, b, c] = t.map(|i| pos[i as usize]);
        let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let mut n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
        let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        if l > 0.0 {
            n = n.map(|x| x / l);
        }
        for (k, val) in n.iter().chain(a.iter()).chain(b.iter()).chain(c.iter()).enumerate() {
            rec[4 * k..4 * k + 4].copy_from_slice(&val.to_le_bytes());
        }
        out.write_all(&rec)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    /// A binary STL of `tris` (corner positions), normals zero.
    fn binary(tris: &[[[f32; 3]; 3]]) -> Vec<u8> {
        let mut b = vec![0u8; 80];
        b.extend_from_slice(&(tris.len() as u32).to_le_bytes());
        for t in tris {
            b.extend_from_slice(&[0u8; 12]);
            for p in t {
                for c in p {
                    b.extend_from_slice(&c.to_le_bytes());
                }
            }
            b.extend_from_slice(&[0, 0]);
        }
        b
    }

    /// Welding by a plain ordered map, in first-occurrence order.
    fn reference(tris: &[[[f32; 3]; 3]]) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
        let mut index: BTreeMap<[u32; 3], u32> = BTreeMap::new();
        let mut positions = Vec::new();
        let triangles = tris
            .iter()
            .map(|t| {
                t.map(|p| {
                    let p = p.map(canonical_zero);
                    *index.entry(p.map(f32::to_bits)).or_insert_with(|| {
                        positions.push(p);
                        (positions.len() - 1) as u32
                    })
                })
            })
            .collect();
        (positions, triangles)
    }

    /// Far more distinct positions than the triangle count suggests (the map grows), repeats
    /// near and far apart (beyond the recent table), and `-0.0` welding with `+0.0`.
    #[test]
    fn welding_matches_a_plain_map_in_first_occurrence_order() {
        let mut state = 7u64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 33) as u32
        };
        let pool: Vec<[f32; 3]> = (0..40_000)
            .map(|i| if i == 5 { [-0.0, 1.0, 0.0] } else { [(next() % 1000) as f32, i as f32, 0.5] })
            .collect();
        let mut tris = Vec::new();
        for k in 0..30_000usize {
            // Mostly new positions, some from anywhere before, one with +0.0 for pool[5]'s -0.0.
            let pick = |n: u32, k: usize| if n % 3 == 0 { pool[(n as usize) % (k + 1)] } else { pool[k] };
            let a = pick(next(), k);
            let b = if k == 9 { [0.0, 1.0, 0.0] } else { pick(next(), (k * 7) % 40_000) };
            let c = pool[(k + 13) % 40_000];
            tris.push([a, b, c]);
        }
        let (mesh, kind, _) = crate::io::parse_mesh(&binary(&tris), crate::io::Format::Stl).expect("reads");
        assert_eq!(kind, "binary");
        let (positions, triangles) = reference(&tris);
        assert!(positions.len() > 30_000 / 2 + 16, "the map had to grow: {}", positions.len());
        assert_eq!(mesh.positions(), &positions[..]);
        assert_eq!(mesh.triangles(), &triangles[..]);
        assert_eq!(mesh.positions().iter().filter(|p| **p == [0.0, 1.0, 0.0]).count(), 1);
    }
}
