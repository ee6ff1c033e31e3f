//! Hand-written structural checks of an Ogawa archive, run on the whole file before `ogawa-rs`
//! parses it.
//!
//! `ogawa-rs` 0.4 sizes buffers from header fields it has not checked against the file (a data
//! chunk's 64-bit size, a name's or a time sampling's 32-bit count), panics on some malformed
//! headers (a zero sample count, duplicate child names, a child index beyond a group) and
//! follows child links without a cycle check. So everything it will read is checked here
//! first, with the layout it expects:
//!
//! - root group: `[version, file version, root object group, metadata, time samplings,
//!   indexed metadata]`;
//! - object group: `[properties compound, child object groups…, object headers]`;
//! - compound property group: `[property groups…, property headers]`.
//!
//! Every group and data chunk must lie inside the file, every count inside its chunk, every
//! group is visited at most once (no cycles, no exponential sharing), and nesting is bounded.

use std::collections::{HashMap, HashSet};

/// Deepest object or property nesting accepted.
pub const MAX_DEPTH: usize = 256;

/// Most samples one property may declare (samples past the last stored one repeat it, so the
/// count is not bounded by the file's size).
pub const MAX_SAMPLES: u32 = 1 << 20;

const DATA_BIT: u64 = 1 << 63;

/// A structural problem: `what` says where, for the caller's error message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Malformed(pub String);

type R<T> = Result<T, Malformed>;

fn bad<T>(msg: impl Into<String>) -> R<T> {
    Err(Malformed(msg.into()))
}

/// The bytes of an Ogawa file and the group / data accessors every check uses.
#[derive(Clone, Copy)]
pub struct Tree<'a> {
    pub bytes: &'a [u8],
}

impl<'a> Tree<'a> {
    fn u64_at(&self, pos: u64) -> R<u64> {
        let p = usize::try_from(pos).map_err(|_| Malformed(format!("offset {pos} too large")))?;
        match self.bytes.get(p..p.saturating_add(8)) {
            Some(b) if b.len() == 8 => Ok(u64::from_le_bytes(b.try_into().expect("8 bytes"))),
            _ => bad(format!(
                "offset {pos} is beyond the file's {} bytes",
                self.bytes.len()
            )),
        }
    }

    /// The children of the group at `pos` (0: the empty group), checked to lie in the file.
    pub fn group(&self, pos: u64) -> R<Vec<u64>> {
        if pos == 0 {
            return Ok(Vec::new());
        }
        let n = self.u64_at(pos)?;
        let room = (self.bytes.len() as u64).saturating_sub(pos + 8) / 8;
        if n > room {
            return bad(format!(
                "group at byte {pos} declares {n} children, room for {room}"
            ));
        }
        (0..n).map(|i| self.u64_at(pos + 8 + 8 * i)).collect()
    }

    /// The payload of the data chunk a child link names (empty for the empty chunk).
    pub fn data(&self, child: u64) -> R<&'a [u8]> {
        if child & DATA_BIT == 0 {
            return bad("a group where data is expected");
        }
        let pos = child & !DATA_BIT;
        if pos == 0 {
            return Ok(&[]);
        }
        let size = self.u64_at(pos)?;
        let start = pos + 8;
        let end = start
            .checked_add(size)
            .filter(|&e| e <= self.bytes.len() as u64);
        match end {
            Some(e) => Ok(&self.bytes[start as usize..e as usize]),
            None => bad(format!(
                "data chunk at byte {pos} declares {size} bytes, beyond the file's {} bytes",
                self.bytes.len()
            )),
        }
    }
}

/// Whether a child link names a group.
pub fn is_group(child: u64) -> bool {
    child & DATA_BIT == 0
}

/// A little-endian cursor over one chunk's payload that never reads past it.
pub struct Cursor<'a> {
    b: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    pub fn new(b: &'a [u8]) -> Self {
        Cursor { b, pos: 0 }
    }
    pub fn done(&self) -> bool {
        self.pos >= self.b.len()
    }
    pub fn remaining(&self) -> usize {
        self.b.len() - self.pos
    }
    pub fn take(&mut self, n: usize) -> R<&'a [u8]> {
        if n > self.remaining() {
            return bad(format!(
                "a field of {n} bytes where {} remain",
                self.remaining()
            ));
        }
        let s = &self.b[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    pub fn u8(&mut self) -> R<u8> {
        Ok(self.take(1)?[0])
    }
    pub fn u32(&mut self) -> R<u32> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().expect("4")))
    }
    pub fn f64(&mut self) -> R<f64> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into().expect("8")))
    }
    /// A count of the width a property header's size hint gives (0: u8, 1: u16, 2: u32).
    fn hinted(&mut self, hint: u32) -> R<u32> {
        match hint {
            0 => Ok(self.u8()? as u32),
            1 => Ok(u16::from_le_bytes(self.take(2)?.try_into().expect("2")) as u32),
            2 => self.u32(),
            _ => bad("property header with size hint 3"),
        }
    }
    /// `n` bytes of UTF-8 text.
    fn text(&mut self, n: usize, what: &str) -> R<&'a str> {
        std::str::from_utf8(self.take(n)?).map_err(|_| Malformed(format!("{what} is not UTF-8")))
    }
}

/// A scalar or array property as its header declares it (`ogawa-rs` keeps the data type
/// private and reads the changed-sample range with another default than Alembic's).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PropInfo {
    /// Array (two links per stored sample: data, dimensions) or scalar (one link).
    pub array: bool,
    /// Alembic POD code: 0 bool, 1 u8, 2 i8, 3 u16, 4 i16, 5 u32, 6 i32, 7 u64, 8 i64, 9 f16,
    /// 10 f32, 11 f64, 12 string, 13 wide string.
    pub pod: u8,
    /// Values per element (3 for a point).
    pub extent: u8,
    /// Number of samples.
    pub samples: u32,
    /// Samples `first..=last` are stored after sample 0; the others repeat a neighbour.
    pub first_changed: u32,
    pub last_changed: u32,
    /// Index of the property's time sampling.
    pub time_sampling: usize,
}

impl PropInfo {
    /// Index of the stored sample that holds sample `i` (Alembic's rule).
    pub fn stored(&self, i: u32) -> usize {
        let (f, l) = (self.first_changed, self.last_changed);
        if i < f || (f == 0 && l == 0) {
            0
        } else if i >= l {
            l.saturating_sub(f) as usize + 1
        } else {
            (i - f) as usize + 1
        }
    }
}

/// What the checks learnt: the time sampling count and every scalar / array property, by the
/// byte position of its group.
#[derive(Debug, Default)]
pub struct Layout {
    pub samplings: usize,
    pub props: HashMap<u64, PropInfo>,
}

/// Checks the whole archive (see the module documentation).
pub fn check_archive(bytes: &[u8]) -> R<Layout> {
    if bytes.starts_with(b"\x89HDF") {
        return bad("an HDF5 Alembic archive (the container before Ogawa); only Ogawa archives are read: re-export it with Ogawa");
    }
    if bytes.len() < 16 || &bytes[..5] != b"Ogawa" {
        return bad("not an Ogawa archive (no \"Ogawa\" signature)");
    }
    if bytes[5] != 0xff {
        return bad("the archive was not closed by its writer (Ogawa frozen flag not set)");
    }
    let t = Tree { bytes };
    let root_pos = t.u64_at(8)?;
    if !is_group(root_pos) {
        return bad("the root link is not a group");
    }
    let root = t.group(root_pos)?;
    if root.len() < 6 {
        return bad(format!(
            "root group has {} children, 6 expected",
            root.len()
        ));
    }
    for (i, &c) in root.iter().take(6).enumerate() {
        if is_group(c) != (i == 2) {
            return bad(format!("root child {i} has the wrong kind (group / data)"));
        }
    }
    for i in [0, 1] {
        if t.data(root[i])?.len() != 4 {
            return bad(format!("root child {i} (version) is not 4 bytes"));
        }
    }
    if t.data(root[3])?.is_empty() {
        return bad("archive metadata is empty");
    }
    let samplings = check_time_samplings(t.data(root[4])?)?;
    let indexed = check_indexed_metadata(t.data(root[5])?)?;
    let mut seen = HashSet::new();
    let mut ctx = Ctx {
        t,
        samplings,
        indexed,
        props: HashMap::new(),
    };
    ctx.object(root[2], 0, "/", &mut seen)?;
    Ok(Layout {
        samplings,
        props: ctx.props,
    })
}

/// Time samplings: `(u32 max sample, f64 time per cycle, u32 n, n × f64)…`, at least one.
fn check_time_samplings(b: &[u8]) -> R<usize> {
    let mut c = Cursor::new(b);
    let mut n = 0;
    while !c.done() {
        c.u32()?;
        let tpc = c.f64()?;
        let k = c.u32()? as usize;
        if k.saturating_mul(8) > c.remaining() {
            return bad(format!(
                "time sampling {n} declares {k} times, room for {}",
                c.remaining() / 8
            ));
        }
        if tpc.is_nan() || tpc <= 0.0 {
            return bad(format!("time sampling {n} has time per cycle {tpc}"));
        }
        for _ in 0..k {
            let t = c.f64()?;
            if !t.is_finite() {
                return bad(format!("time sampling {n} has a non-finite time"));
            }
        }
        n += 1;
    }
    if n == 0 {
        return bad("no time sampling");
    }
    Ok(n)
}

/// Indexed metadata: `(u8 size, text)…`; index 0 is the implicit empty entry.
fn check_indexed_metadata(b: &[u8]) -> R<usize> {
    let mut c = Cursor::new(b);
    let mut n = 1;
    while !c.done() {
        let k = c.u8()? as usize;
        c.text(k, "indexed metadata")?;
        n += 1;
    }
    if b.is_empty() {
        return bad("indexed metadata chunk is empty");
    }
    Ok(n)
}

struct Ctx<'a> {
    t: Tree<'a>,
    samplings: usize,
    indexed: usize,
    props: HashMap<u64, PropInfo>,
}

impl Ctx<'_> {
    fn visit(&self, pos: u64, seen: &mut HashSet<u64>) -> R<()> {
        if pos != 0 && !seen.insert(pos) {
            return bad(format!(
                "group at byte {pos} is linked twice (a cycle or shared group)"
            ));
        }
        Ok(())
    }

    fn object(&mut self, pos: u64, depth: usize, path: &str, seen: &mut HashSet<u64>) -> R<()> {
        if depth > MAX_DEPTH {
            return bad(format!("objects nested deeper than {MAX_DEPTH} at {path}"));
        }
        self.visit(pos, seen)?;
        let ch = self.t.group(pos)?;
        let Some(&last) = ch.last() else {
            return Ok(());
        };
        let mut names: Vec<String> = Vec::new();
        let mut unique: HashSet<String> = HashSet::new();
        if !is_group(last) {
            let b = self.t.data(last)?;
            if b.len() > 32 {
                let mut c = Cursor::new(&b[..b.len() - 32]);
                while !c.done() {
                    let k = c.u32()? as usize;
                    let name = c.text(k, "object name")?.to_string();
                    let m = c.u8()? as usize;
                    if m == 0xff {
                        let k = c.u32()? as usize;
                        c.text(k, "object metadata")?;
                    } else if m >= self.indexed {
                        return bad(format!(
                            "object {path}{name}: metadata index {m} out of range"
                        ));
                    }
                    if !unique.insert(name.clone()) {
                        return bad(format!("object {path} has two children named {name:?}"));
                    }
                    names.push(name);
                }
            }
            // [properties, children…, headers]
            if names.len() + 2 > ch.len() {
                return bad(format!(
                    "object {path} names {} children in a group of {} links",
                    names.len(),
                    ch.len()
                ));
            }
        }
        if is_group(ch[0]) {
            self.compound(ch[0], depth + 1, path, seen)?;
        }
        for (i, name) in names.iter().enumerate() {
            let link = ch[i + 1];
            if !is_group(link) {
                return bad(format!("object {path}{name} is data, not a group"));
            }
            self.object(link, depth + 1, &format!("{path}{name}/"), seen)?;
        }
        Ok(())
    }

    fn compound(&mut self, pos: u64, depth: usize, path: &str, seen: &mut HashSet<u64>) -> R<()> {
        if depth > MAX_DEPTH {
            return bad(format!(
                "properties nested deeper than {MAX_DEPTH} at {path}"
            ));
        }
        self.visit(pos, seen)?;
        let ch = self.t.group(pos)?;
        let Some(&last) = ch.last() else {
            return Ok(());
        };
        if is_group(last) {
            return Ok(());
        }
        let b = self.t.data(last)?;
        let mut c = Cursor::new(b);
        let mut k = 0usize;
        while !c.done() {
            let info = c.u32()?;
            let kind = info & 3;
            let hint = (info >> 2) & 3;
            if hint == 3 {
                return bad(format!("property {k} of {path}: size hint 3"));
            }
            let mut prop = None;
            if kind != 0 {
                let pod = (info >> 4) & 0xf;
                if pod > 13 {
                    return bad(format!("property {k} of {path}: unknown data type {pod}"));
                }
                let next = c.hinted(hint)?;
                if next > MAX_SAMPLES {
                    return bad(format!(
                        "property {k} of {path} declares {next} samples, more than the limit of {MAX_SAMPLES}"
                    ));
                }
                let (first, last) = if info & 0x200 != 0 {
                    let first = c.hinted(hint)?;
                    let last = c.hinted(hint)?;
                    if first > last || last >= next.max(1) {
                        return bad(format!(
                            "property {k} of {path}: changed samples {first}..{last} of {next}"
                        ));
                    }
                    (first, last)
                } else if info & 0x800 != 0 {
                    (0, 0)
                } else if next == 0 {
                    return bad(format!("property {k} of {path} has no samples"));
                } else {
                    (1, next - 1)
                };
                let ts = if info & 0x100 != 0 {
                    let ts = c.hinted(hint)? as usize;
                    if ts >= self.samplings {
                        return bad(format!(
                            "property {k} of {path}: time sampling {ts} of {}",
                            self.samplings
                        ));
                    }
                    ts
                } else {
                    0
                };
                prop = Some(PropInfo {
                    array: kind != 1,
                    pod: pod as u8,
                    extent: ((info >> 12) & 0xff) as u8,
                    samples: next,
                    first_changed: first,
                    last_changed: last,
                    time_sampling: ts,
                });
            }
            let n = c.hinted(hint)? as usize;
            let name = c.text(n, "property name")?.to_string();
            let m = ((info >> 20) & 0xff) as usize;
            if m == 0xff {
                let n = c.hinted(hint)? as usize;
                if !c.done() {
                    c.text(n, "property metadata")?;
                }
            } else if m >= self.indexed {
                return bad(format!(
                    "property {name:?} of {path}: metadata index {m} out of range"
                ));
            }
            if k + 1 >= ch.len() {
                return bad(format!(
                    "compound {path} declares more properties than its group holds"
                ));
            }
            if !is_group(ch[k]) {
                return bad(format!("property {name:?} of {path} is data, not a group"));
            }
            let sub = format!("{path}{name}/");
            if kind == 0 {
                self.compound(ch[k], depth + 1, &sub, seen)?;
            } else {
                self.visit(ch[k], seen)?;
                self.t.group(ch[k])?;
                if let Some(p) = prop {
                    self.props.insert(ch[k], p);
                }
            }
            k += 1;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_short_and_unfrozen() {
        assert!(check_archive(b"Ogawa").is_err());
        let mut b = b"Ogawa\x00\x01\x00".to_vec();
        b.extend_from_slice(&16u64.to_le_bytes());
        assert!(check_archive(&b).unwrap_err().0.contains("not closed"));
    }

    #[test]
    fn data_chunk_beyond_file_is_refused() {
        let mut b = vec![0u8; 16];
        b.extend_from_slice(&(1u64 << 40).to_le_bytes());
        let t = Tree { bytes: &b };
        assert!(t.data(DATA_BIT | 16).is_err());
        assert!(t.group(16).is_err());
    }
}
