//! Helpers shared by the unit tests.

/// A small deterministic generator for test inputs (a 64-bit LCG; uniform on `[0, 1)` from
/// its top 53 bits).
pub(crate) struct Lcg(pub(crate) u64);

impl Lcg {
    /// The next uniform draw on `[0, 1)`.
    pub(crate) fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}
