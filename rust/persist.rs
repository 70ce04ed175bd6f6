//! The one file format of every saved object: a CMAC, a controller, a simulation.
//!
//! Format version 2, a tagged-section container, all numbers little-endian:
//!
//! ```text
//! offset  size  field
//!      0     8  magic b"\x89NACKPT\n"
//!      8     4  format version (u32) = 2
//!     12     4  kind: what the file holds, 4 ASCII bytes ("CMAC", "CTRL", "SIM ")
//!     16     8  total file length in bytes (u64), checksum included
//!     24     8  number of sections (u64)
//!     32     8  FNV-1a 64 checksum of bytes 0..32, the header (u64)
//!     40        sections, each: tag (4 ASCII bytes), reserved (u32) = 0,
//!               payload length (u64), payload
//!    L-8     8  FNV-1a 64 checksum of every byte before it (u64)
//! ```
//!
//! A reader checks, in this order, the magic, the version (another version's layout may
//! differ), the header's own checksum (so a damaged length field is not taken for a
//! truncation), the stored length against the file's (shorter: truncated; longer:
//! corrupted), the whole file's checksum, the kind, then decodes every section before it touches the object it restores,
//! so a damaged file is an [`Error::Format`] that says which, and never a half-restored
//! object. FNV-1a detects every change of a single byte (each step is a bijection of the
//! hash state), so one flipped bit is always caught. A section's payload is read through a
//! [`Reader`] whose every read is bounds-checked. Unknown sections are ignored, so later
//! versions can add sections without breaking readers of the same version.
//!
//! Files of format version 1 (CMAC files before this container, magic `b"\x89NACMAC\n"`)
//! still load ([`crate::cmac::persist`]).
//!
//! Writes are atomic: a temporary file in the same directory, written, `fsync`ed, renamed over
//! the path, then the directory is synced, so a process killed at any moment leaves either the
//! previous file or the new one, never a mixture.

use crate::error::{Error, Result};
use std::io::Write;
use std::path::Path;

/// The container's first eight bytes.
pub const MAGIC: [u8; 8] = *b"\x89NACKPT\n";
/// The container's format version.
pub const VERSION: u32 = 2;
const HEADER: usize = 40;
const SECTION_HEADER: usize = 16;

/// A four-byte ASCII tag naming a file kind or a section.
pub type Tag = [u8; 4];

/// FNV-1a, 64-bit: `h = 0xcbf29ce484222325; for each byte: h = (h ^ byte) * 0x100000001b3`.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// A tag as text, for messages.
pub fn tag_name(tag: &Tag) -> String {
    String::from_utf8_lossy(tag).trim_end().to_string()
}

/// The human name of a file kind.
fn kind_name(tag: &Tag) -> String {
    match tag {
        b"CMAC" => "a CMAC".into(),
        b"CTRL" => "a MultirateController checkpoint".into(),
        b"SIM " => "a Simulation checkpoint".into(),
        other => format!("an unknown kind {:?}", tag_name(other)),
    }
}

/// Builds one section's payload.
#[derive(Debug, Default)]
pub struct Writer {
    buf: Vec<u8>,
}

impl Writer {
    /// An empty payload.
    pub fn new() -> Self {
        Writer::default()
    }
    /// Appends a `u64`.
    pub fn u64(&mut self, v: u64) -> &mut Self {
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }
    /// Appends a `usize` as `u64`.
    pub fn usize(&mut self, v: usize) -> &mut Self {
        self.u64(v as u64)
    }
    /// Appends a bool as one byte.
    pub fn bool(&mut self, v: bool) -> &mut Self {
        self.buf.push(u8::from(v));
        self
    }
    /// Appends an `f64` (its bits).
    pub fn f64(&mut self, v: f64) -> &mut Self {
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }
    /// Appends each `f64`.
    pub fn f64s(&mut self, v: &[f64]) -> &mut Self {
        for x in v {
            self.f64(*x);
        }
        self
    }
    /// Appends each `u32`.
    pub fn u32s(&mut self, v: &[u32]) -> &mut Self {
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
        self
    }
    /// Appends each `u64`.
    pub fn u64s(&mut self, v: &[u64]) -> &mut Self {
        for x in v {
            self.u64(*x);
        }
        self
    }
    /// Appends a length-prefixed byte string.
    pub fn bytes(&mut self, v: &[u8]) -> &mut Self {
        self.usize(v.len());
        self.buf.extend_from_slice(v);
        self
    }
    /// The payload.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// Reads one section's payload; every read is bounds-checked and names the section.
#[derive(Debug)]
pub struct Reader<'a> {
    b: &'a [u8],
    at: usize,
    tag: Tag,
}

impl<'a> Reader<'a> {
    /// A reader over the payload of section `tag`.
    pub fn new(tag: Tag, b: &'a [u8]) -> Self {
        Reader { b, at: 0, tag }
    }

    /// A format error about this section.
    pub fn error(&self, what: impl std::fmt::Display) -> Error {
        Error::Format(format!(
            "checkpoint corrupted: section {:?}: {what}",
            tag_name(&self.tag)
        ))
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        match self.at.checked_add(n) {
            Some(end) if end <= self.b.len() => {
                let s = &self.b[self.at..end];
                self.at = end;
                Ok(s)
            }
            _ => Err(self.error(format!(
                "needs {n} more bytes at offset {}, has {}",
                self.at,
                self.b.len() - self.at
            ))),
        }
    }
    /// A `u64`.
    pub fn u64(&mut self) -> Result<u64> {
        let mut a = [0u8; 8];
        a.copy_from_slice(self.take(8)?);
        Ok(u64::from_le_bytes(a))
    }
    /// A `u64` that must fit a `usize` and be at most `max` (`what` names it).
    pub fn usize_max(&mut self, what: &str, max: usize) -> Result<usize> {
        let v = self.u64()?;
        match usize::try_from(v) {
            Ok(v) if v <= max => Ok(v),
            _ => Err(self.error(format!("{what} = {v} out of range (at most {max})"))),
        }
    }
    /// A bool (one byte, 0 or 1).
    pub fn bool(&mut self) -> Result<bool> {
        match self.take(1)?[0] {
            0 => Ok(false),
            1 => Ok(true),
            v => Err(self.error(format!("a flag is {v}, not 0 or 1"))),
        }
    }
    /// An `f64`.
    pub fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_bits(self.u64()?))
    }
    /// `out.len()` `f64`s into `out`.
    pub fn f64s_into(&mut self, out: &mut [f64]) -> Result<()> {
        let raw = self.take(8 * out.len())?;
        for (o, c) in out.iter_mut().zip(raw.chunks_exact(8)) {
            *o = f64::from_le_bytes(c.try_into().expect("8 bytes"));
        }
        Ok(())
    }
    /// `n` `f64`s.
    pub fn f64s(&mut self, n: usize) -> Result<Vec<f64>> {
        let mut v = vec![0.0; n.min(self.remaining() / 8 + 1)];
        if v.len() < n {
            return Err(self.error(format!("needs {n} floats, has room for fewer")));
        }
        self.f64s_into(&mut v)?;
        Ok(v)
    }
    /// `out.len()` `u32`s into `out`.
    pub fn u32s_into(&mut self, out: &mut [u32]) -> Result<()> {
        let raw = self.take(4 * out.len())?;
        for (o, c) in out.iter_mut().zip(raw.chunks_exact(4)) {
            *o = u32::from_le_bytes(c.try_into().expect("4 bytes"));
        }
        Ok(())
    }
    /// `n` `u64`s.
    pub fn u64s(&mut self, n: usize) -> Result<Vec<u64>> {
        if n > self.remaining() / 8 {
            return Err(self.error(format!("needs {n} integers, has room for fewer")));
        }
        (0..n).map(|_| self.u64()).collect()
    }
    /// A length-prefixed byte string.
    pub fn bytes(&mut self) -> Result<&'a [u8]> {
        let n = self.usize_max("a string's length", self.remaining())?;
        self.take(n)
    }
    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.b.len() - self.at
    }
    /// Checks that the whole payload was read.
    pub fn end(&self) -> Result<()> {
        if self.remaining() == 0 {
            Ok(())
        } else {
            Err(self.error(format!("{} bytes left over", self.remaining())))
        }
    }
}

/// The sections of one file, in order.
#[derive(Debug, Default)]
pub struct Sections {
    items: Vec<(Tag, Vec<u8>)>,
}

impl Sections {
    /// No sections yet.
    pub fn new() -> Self {
        Sections::default()
    }
    /// Appends section `tag`.
    pub fn push(&mut self, tag: Tag, payload: Vec<u8>) {
        self.items.push((tag, payload));
    }
    /// The payload of section `tag`, if present, for changing it (a test damages a section
    /// this way, behind the checksum).
    #[cfg(test)]
    pub fn get_mut(&mut self, tag: &Tag) -> Option<&mut Vec<u8>> {
        self.items
            .iter_mut()
            .find(|(t, _)| t == tag)
            .map(|(_, p)| p)
    }
    /// The payload of section `tag`, if present.
    pub fn get(&self, tag: &Tag) -> Option<&[u8]> {
        self.items
            .iter()
            .find(|(t, _)| t == tag)
            .map(|(_, p)| &p[..])
    }
    /// A reader over section `tag`, or a format error naming the missing section.
    pub fn reader(&self, tag: Tag) -> Result<Reader<'_>> {
        self.get(&tag).map(|p| Reader::new(tag, p)).ok_or_else(|| {
            Error::Format(format!(
                "checkpoint corrupted: section {:?} missing",
                tag_name(&tag)
            ))
        })
    }
}

/// The file contents of `sections` as a file of `kind`.
pub fn encode(kind: Tag, sections: &Sections) -> Vec<u8> {
    let body: usize = sections
        .items
        .iter()
        .map(|(_, p)| SECTION_HEADER + p.len())
        .sum();
    let total = HEADER + body + 8;
    let mut b = Vec::with_capacity(total);
    b.extend_from_slice(&MAGIC);
    b.extend_from_slice(&VERSION.to_le_bytes());
    b.extend_from_slice(&kind);
    b.extend_from_slice(&(total as u64).to_le_bytes());
    b.extend_from_slice(&(sections.items.len() as u64).to_le_bytes());
    let head = fnv1a64(&b);
    b.extend_from_slice(&head.to_le_bytes());
    for (tag, p) in &sections.items {
        b.extend_from_slice(tag);
        b.extend_from_slice(&0u32.to_le_bytes());
        b.extend_from_slice(&(p.len() as u64).to_le_bytes());
        b.extend_from_slice(p);
    }
    let sum = fnv1a64(&b);
    b.extend_from_slice(&sum.to_le_bytes());
    b
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"))
}

/// What a file of `kind` is called in messages.
pub fn label(kind: &Tag) -> &'static str {
    match kind {
        b"CMAC" => "CMAC file",
        b"CTRL" => "controller checkpoint",
        b"SIM " => "simulation checkpoint",
        _ => "checkpoint",
    }
}

/// Checks the magic, version, length and checksum of `b` (named `label` in messages);
/// returns its kind.
pub fn check(b: &[u8], label: &str) -> Result<Tag> {
    let n = b.len();
    if n < MAGIC.len() {
        return Err(
            if MAGIC.starts_with(b) || crate::cmac::persist::MAGIC.starts_with(b) {
                Error::Format(format!("{label} truncated: {n} bytes"))
            } else {
                Error::Format("not a neuroadaptive file (bad magic header)".into())
            },
        );
    }
    if b[..8] != MAGIC {
        return Err(Error::Format(format!(
            "{label}: not a neuroadaptive file (bad magic header)"
        )));
    }
    if n < 12 {
        return Err(Error::Format(format!(
            "{label} truncated: {n} bytes, the header alone has {HEADER}"
        )));
    }
    let version = u32::from_le_bytes(b[8..12].try_into().expect("4 bytes"));
    if version != VERSION {
        return Err(Error::Format(format!(
            "{label}: format version {version} is not supported (this library reads \
             version {VERSION}, and version 1 CMAC files)"
        )));
    }
    if n < HEADER + 8 {
        return Err(Error::Format(format!(
            "{label} truncated: {n} bytes, the header alone has {HEADER}"
        )));
    }
    if fnv1a64(&b[..32]) != u64_at(b, 32) {
        return Err(Error::Format(format!(
            "{label} corrupted: header checksum mismatch"
        )));
    }
    let total = u64_at(b, 16);
    if total > n as u64 {
        return Err(Error::Format(format!(
            "{label} truncated: {n} bytes, the header says {total}"
        )));
    }
    if total < n as u64 {
        return Err(Error::Format(format!(
            "{label} corrupted: {n} bytes, the header says {total}"
        )));
    }
    if fnv1a64(&b[..n - 8]) != u64_at(b, n - 8) {
        return Err(Error::Format(format!(
            "{label} corrupted: checksum mismatch"
        )));
    }
    Ok(b[12..16].try_into().expect("4 bytes"))
}

/// Decodes a file of kind `kind` (see the module docs for the checks).
pub fn decode(b: &[u8], kind: Tag) -> Result<Sections> {
    let found = check(b, label(&kind))?;
    if found != kind {
        return Err(Error::Format(format!(
            "wrong kind of file: it holds {}, not {}",
            kind_name(&found),
            kind_name(&kind)
        )));
    }
    let end = b.len() - 8;
    let count = u64_at(b, 24);
    let mut at = HEADER;
    let mut out = Sections::new();
    for i in 0..count {
        if end - at < SECTION_HEADER {
            return Err(Error::Format(format!(
                "checkpoint corrupted: section {i} of {count} runs past the end"
            )));
        }
        let tag: Tag = b[at..at + 4].try_into().expect("4 bytes");
        let len = u64_at(b, at + 8);
        at += SECTION_HEADER;
        if len > (end - at) as u64 {
            return Err(Error::Format(format!(
                "checkpoint corrupted: section {:?} runs past the end",
                tag_name(&tag)
            )));
        }
        let len = len as usize;
        out.push(tag, b[at..at + len].to_vec());
        at += len;
    }
    if at != end {
        return Err(Error::Format(format!(
            "checkpoint corrupted: {} bytes after the last section",
            end - at
        )));
    }
    Ok(out)
}

/// Writes `bytes` to `path` atomically: a temporary file in the same directory, written and
/// synced, renamed over `path`, then the directory synced. `what` names the file in errors.
pub fn write_atomic(path: &Path, bytes: &[u8], what: &str) -> Result<()> {
    let name = path.file_name().ok_or_else(|| {
        Error::invalid("path", format!("must name a file, got {}", path.display()))
    })?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".tmp{}", std::process::id()));
    let tmp = path.with_file_name(tmp_name);
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)?;
        #[cfg(unix)]
        {
            let dir = match path.parent() {
                Some(p) if !p.as_os_str().is_empty() => p,
                _ => Path::new("."),
            };
            std::fs::File::open(dir)?.sync_all()?;
        }
        Ok(())
    };
    write().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::Io(format!("cannot write {what} {}: {e}", path.display()))
    })
}

/// Reads the whole file at `path`; `what` names it in errors.
pub fn read(path: &Path, what: &str) -> Result<Vec<u8>> {
    std::fs::read(path)
        .map_err(|e| Error::Io(format!("cannot read {what} {}: {e}", path.display())))
}

/// The first difference between two configuration fingerprints, for a message: a few
/// characters of context around it in each.
pub fn first_difference(saved: &str, current: &str) -> String {
    let at = saved
        .bytes()
        .zip(current.bytes())
        .position(|(a, b)| a != b)
        .unwrap_or(saved.len().min(current.len()));
    let snippet = |s: &str| {
        let mut lo = at.saturating_sub(40);
        while !s.is_char_boundary(lo) {
            lo -= 1;
        }
        let mut hi = (at + 40).min(s.len());
        while !s.is_char_boundary(hi) {
            hi += 1;
        }
        s[lo..hi].to_string()
    };
    format!(
        "the file's `...{}...` against this one's `...{}...`",
        snippet(saved),
        snippet(current)
    )
}

/// Checks that the fingerprint stored in section `CONF` equals `current`.
pub fn check_config(sections: &Sections, current: &str, what: &str) -> Result<()> {
    let mut r = sections.reader(*b"CONF")?;
    let saved = std::str::from_utf8(r.bytes()?)
        .map_err(|_| r.error("the configuration is not UTF-8"))?
        .to_string();
    r.end()?;
    if saved != current {
        return Err(Error::Format(format!(
            "wrong configuration: the checkpoint was made for another {what} configuration ({})",
            first_difference(&saved, current)
        )));
    }
    Ok(())
}

/// The `CONF` section holding the configuration fingerprint `text`.
pub fn config_section(sections: &mut Sections, text: &str) {
    let mut w = Writer::new();
    w.bytes(text.as_bytes());
    sections.push(*b"CONF", w.finish());
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Vec<u8> {
        let mut s = Sections::new();
        let mut w = Writer::new();
        w.u64(7).f64(1.5).bool(true).bytes(b"hello");
        s.push(*b"ABCD", w.finish());
        s.push(*b"EMPT", vec![]);
        encode(*b"CTRL", &s)
    }

    #[test]
    fn fnv1a_reference_values() {
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn sections_round_trip() {
        let b = sample();
        let s = decode(&b, *b"CTRL").unwrap();
        let mut r = s.reader(*b"ABCD").unwrap();
        assert_eq!(r.u64().unwrap(), 7);
        assert_eq!(r.f64().unwrap(), 1.5);
        assert!(r.bool().unwrap());
        assert_eq!(r.bytes().unwrap(), b"hello");
        r.end().unwrap();
        assert_eq!(s.get(b"EMPT").unwrap(), b"");
        assert!(s.reader(*b"NONE").is_err());
        assert!(r.u64().is_err(), "reading past the end is an error");
    }

    fn message(r: Result<Sections>) -> String {
        match r {
            Err(Error::Format(m)) => m,
            other => panic!("expected a format error, got {other:?}"),
        }
    }

    #[test]
    fn every_damage_is_a_format_error_that_says_which() {
        let b = sample();
        for cut in 0..b.len() {
            let m = message(decode(&b[..cut], *b"CTRL"));
            assert!(m.contains("truncated"), "cut {cut}: {m}");
        }
        for at in 0..b.len() {
            for bit in [0, 3, 7] {
                let mut bad = b.clone();
                bad[at] ^= 1 << bit;
                let m = message(decode(&bad, *b"CTRL"));
                assert!(
                    m.contains("corrupted")
                        || m.contains("magic")
                        || m.contains("version")
                        || m.contains("truncated")
                        || m.contains("kind"),
                    "flip {at}.{bit}: {m}"
                );
            }
        }
        let mut v3 = b.clone();
        v3[8] = 3;
        assert!(message(decode(&v3, *b"CTRL")).contains("version 3 is not supported"));
        let mut longer = b.clone();
        longer.push(0);
        assert!(message(decode(&longer, *b"CTRL")).contains("corrupted"));
        assert!(message(decode(&b, *b"CMAC")).contains("MultirateController checkpoint"));
    }

    #[test]
    fn atomic_write_replaces_the_file_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("na-persist-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("x.ckpt");
        write_atomic(&p, b"one", "test file").unwrap();
        write_atomic(&p, b"two", "test file").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
