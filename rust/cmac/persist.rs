//! Saving and loading a CMAC: its weights with everything that fixes the indexing.
//!
//! Format version 1, all numbers little-endian:
//!
//! ```text
//! offset  size  field
//!      0     8  magic b"\x89NACMAC\n"
//!      8     4  format version (u32) = 1
//!     12     4  reserved (u32) = 0
//!     16     8  inputs n (u64)
//!     24     8  outputs k (u64)
//!     32     8  layers m (u64)
//!     40     8  quantization q (u64)
//!     48     8  memory M (u64)
//!     56     8  hash seed (u64)
//!     64     8  norm (f64)
//!     72    8n  lower bounds (f64)
//!           8n  upper bounds (f64)
//!           8n  displacement vector d (u64)
//!          8Mk  weights, cell-major (f64)
//!            8  FNV-1a 64 checksum of every byte before it (u64)
//! ```
//!
//! Writes are atomic: the file is written to a temporary file in the same directory, synced,
//! then renamed over `path`. A truncated, extended or corrupted file, or an unknown version,
//! is an [`Error::Format`].

use super::{Cmac, CmacConfig};
use crate::error::{Error, Result};
use std::io::Write;
use std::path::Path;

/// The file's first eight bytes.
pub const MAGIC: [u8; 8] = *b"\x89NACMAC\n";
/// The format version written by [`save`].
pub const VERSION: u32 = 1;
const HEADER: usize = 72;

/// FNV-1a, 64-bit: `h = 0xcbf29ce484222325; for each byte: h = (h ^ byte) * 0x100000001b3`.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The file contents of `cmac` in format version 1.
pub fn encode(cmac: &Cmac) -> Vec<u8> {
    let n = cmac.inputs();
    let mut b = Vec::with_capacity(HEADER + 24 * n + 8 * cmac.weights().len() + 8);
    b.extend_from_slice(&MAGIC);
    b.extend_from_slice(&VERSION.to_le_bytes());
    b.extend_from_slice(&0u32.to_le_bytes());
    for v in [
        n,
        cmac.outputs(),
        cmac.layers(),
        cmac.quantization(),
        cmac.memory(),
    ] {
        b.extend_from_slice(&(v as u64).to_le_bytes());
    }
    b.extend_from_slice(&cmac.seed().to_le_bytes());
    b.extend_from_slice(&cmac.norm().to_le_bytes());
    for v in cmac.lower().iter().chain(cmac.upper()) {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for d in cmac.displacement() {
        b.extend_from_slice(&d.to_le_bytes());
    }
    for w in cmac.weights() {
        b.extend_from_slice(&w.to_le_bytes());
    }
    let sum = fnv1a64(&b);
    b.extend_from_slice(&sum.to_le_bytes());
    b
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(a)
}

fn usize_field(b: &[u8], at: usize, name: &str) -> Result<usize> {
    usize::try_from(u64_at(b, at))
        .map_err(|_| Error::Format(format!("CMAC file: {name} out of range")))
}

/// Rebuilds a CMAC from file contents written by [`encode`].
pub fn decode(b: &[u8]) -> Result<Cmac> {
    if b.len() < 8 || b[..8] != MAGIC {
        return Err(Error::Format(
            "not a neuroadaptive CMAC file (bad magic header)".into(),
        ));
    }
    if b.len() < HEADER {
        return Err(Error::Format(format!(
            "CMAC file truncated: {} bytes, the header alone has {HEADER}",
            b.len()
        )));
    }
    let version = u32::from_le_bytes([b[8], b[9], b[10], b[11]]);
    if version != VERSION {
        return Err(Error::Format(format!(
            "CMAC file format version {version} is not supported (expected {VERSION})"
        )));
    }
    let n = usize_field(b, 16, "inputs")?;
    let outputs = usize_field(b, 24, "outputs")?;
    let layers = usize_field(b, 32, "layers")?;
    let quantization = usize_field(b, 40, "quantization")?;
    let memory = usize_field(b, 48, "memory")?;
    let seed = u64_at(b, 56);
    let norm = f64::from_bits(u64_at(b, 64));
    let expected = n
        .checked_mul(24)
        .and_then(|v| memory.checked_mul(outputs)?.checked_mul(8)?.checked_add(v))
        .and_then(|v| v.checked_add(HEADER + 8));
    match expected {
        Some(e) if e == b.len() => {}
        Some(e) if e > b.len() => {
            return Err(Error::Format(format!(
                "CMAC file truncated: {} bytes, expected {e}",
                b.len()
            )))
        }
        Some(e) => {
            return Err(Error::Format(format!(
                "CMAC file corrupted: {} bytes, expected {e}",
                b.len()
            )))
        }
        None => {
            return Err(Error::Format(
                "CMAC file corrupted: sizes in the header overflow".into(),
            ))
        }
    }
    let body = b.len() - 8;
    if fnv1a64(&b[..body]) != u64_at(b, body) {
        return Err(Error::Format(
            "CMAC file corrupted: checksum mismatch".into(),
        ));
    }
    let f64s = |at: usize, count: usize| -> Vec<f64> {
        (0..count)
            .map(|i| f64::from_bits(u64_at(b, at + 8 * i)))
            .collect()
    };
    let lower = f64s(HEADER, n);
    let upper = f64s(HEADER + 8 * n, n);
    let displacement = (0..n).map(|i| u64_at(b, HEADER + 16 * n + 8 * i)).collect();
    let cfg = CmacConfig {
        lower,
        upper,
        outputs,
        layers,
        quantization,
        memory,
        norm,
        seed,
    };
    let mut cmac = Cmac::with_displacement(cfg, displacement)
        .map_err(|e| Error::Format(format!("CMAC file holds an invalid network: {e}")))?;
    let weights = f64s(HEADER + 24 * n, memory * outputs);
    cmac.set_weights(&weights)
        .map_err(|e| Error::Format(format!("CMAC file holds invalid weights: {e}")))?;
    Ok(cmac)
}

/// Writes `cmac` to `path` atomically (temporary file in the same directory, then rename).
pub fn save(cmac: &Cmac, path: &Path) -> Result<()> {
    let bytes = encode(cmac);
    let name = path.file_name().ok_or_else(|| {
        Error::invalid("path", format!("must name a file, got {}", path.display()))
    })?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".tmp{}", std::process::id()));
    let tmp = path.with_file_name(tmp_name);
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(&bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    };
    write().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::Io(format!("cannot write CMAC file {}: {e}", path.display()))
    })
}

/// Reads a CMAC written by [`save`].
pub fn load(path: &Path) -> Result<Cmac> {
    let bytes = std::fs::read(path)
        .map_err(|e| Error::Io(format!("cannot read CMAC file {}: {e}", path.display())))?;
    decode(&bytes)
}

impl Cmac {
    /// Writes this network to `path` (see [`persist`](self) for the format); atomic.
    pub fn save(&self, path: &Path) -> Result<()> {
        save(self, path)
    }

    /// Reads a network written by [`Cmac::save`]; its outputs equal the saved one's bit for bit.
    pub fn load(path: &Path) -> Result<Cmac> {
        load(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> Cmac {
        let cfg = CmacConfig {
            lower: vec![-1.0, 0.0],
            upper: vec![1.0, 2.0],
            outputs: 2,
            layers: 8,
            quantization: 4,
            memory: 64,
            norm: 0.1,
            seed: 9,
        };
        let mut c = Cmac::new(cfg).unwrap();
        let w: Vec<f64> = (0..128).map(|i| (i as f64 * 0.37).sin()).collect();
        c.set_weights(&w).unwrap();
        c
    }

    #[test]
    fn fnv1a_reference_values() {
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn round_trip_is_bit_exact() {
        let mut c = small();
        let bytes = encode(&c);
        let mut d = decode(&bytes).unwrap();
        assert_eq!(c.weights(), d.weights());
        for x in [[0.3, 1.7], [-0.99, 0.01], [0.0, 1.0]] {
            let (a, b) = (c.evaluate(&x).unwrap(), d.evaluate(&x).unwrap());
            assert_eq!(
                a.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                b.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            );
        }
    }

    #[test]
    fn truncation_and_corruption_are_format_errors() {
        let bytes = encode(&small());
        for cut in [0, 5, 40, bytes.len() - 1] {
            assert!(
                matches!(decode(&bytes[..cut]), Err(Error::Format(_))),
                "cut {cut}"
            );
        }
        for at in [3, 9, 20, 80, bytes.len() / 2, bytes.len() - 3] {
            let mut bad = bytes.clone();
            bad[at] ^= 0x10;
            assert!(matches!(decode(&bad), Err(Error::Format(_))), "flip {at}");
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(matches!(decode(&longer), Err(Error::Format(_))));
    }
}
