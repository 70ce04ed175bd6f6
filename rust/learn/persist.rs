//! A [`Learner`]'s state in a checkpoint (section `"LRNR"` of [`crate::persist`]): the stored
//! integrand samples (support and values), the ring's head and count, and output smoothing's
//! previous cells. Scratch (`step`, `change`, the smoother) is not state.
//!
//! ```text
//! ring slots R, room per slot, outputs k, layers m (u64 each), head, count (u64),
//! has_previous (u8), previous cells (m or 0 u32, as the learner keeps them),
//! then per slot: len (u64), cells (len u32), f (len k f64);
//! with credit assignment only: the visit count of every cell (memory u32)
//! ```

use super::Learner;
use crate::error::Result;
use crate::persist::{Reader, Writer};

impl Learner {
    /// Appends the learner's state to `w`.
    pub fn write_state(&self, w: &mut Writer) {
        let room = self.ring.first().map_or(0, |s| s.cells.len());
        w.usize(self.ring.len())
            .usize(room)
            .usize(self.outputs)
            .usize(self.layers)
            .usize(self.head)
            .usize(self.count)
            .bool(self.has_previous)
            .usize(self.previous.len())
            .u32s(&self.previous);
        for s in &self.ring {
            w.usize(s.len)
                .u32s(&s.cells[..s.len])
                .f64s(&s.f[..s.len * self.outputs]);
        }
        if !self.visits.is_empty() {
            w.u32s(&self.visits);
        }
    }

    /// Restores the state written by [`write_state`](Self::write_state) into this learner,
    /// which must have the same rule, modification and network sizes. On error the learner
    /// may be partly overwritten: restore into a copy.
    pub fn read_state(&mut self, r: &mut Reader<'_>) -> Result<()> {
        let room = self.ring.first().map_or(0, |s| s.cells.len());
        let shape = [self.ring.len(), room, self.outputs, self.layers];
        for (what, want) in ["ring slots", "room", "outputs", "layers"]
            .into_iter()
            .zip(shape)
        {
            let got = r.u64()?;
            if got != want as u64 {
                return Err(r.error(format!("learner {what} = {got}, this learner has {want}")));
            }
        }
        let n = self.ring.len();
        let head = r.usize_max("head", n.saturating_sub(1))?;
        let count = r.usize_max("count", n)?;
        let has_previous = r.bool()?;
        let prev_len = r.u64()?;
        if prev_len != self.previous.len() as u64 {
            return Err(r.error(format!(
                "{prev_len} previous cells, this learner keeps {}",
                self.previous.len()
            )));
        }
        r.u32s_into(&mut self.previous)?;
        let memory = self.memory as u32;
        if self.previous.iter().any(|&c| c >= memory) {
            return Err(r.error("a previous cell beyond the memory"));
        }
        let k = self.outputs;
        for s in &mut self.ring {
            let len = r.usize_max("a sample's length", room)?;
            r.u32s_into(&mut s.cells[..len])?;
            r.f64s_into(&mut s.f[..len * k])?;
            if s.cells[..len].iter().any(|&c| c >= memory) {
                return Err(r.error("a sample's cell beyond the memory"));
            }
            s.len = len;
        }
        if !self.visits.is_empty() {
            r.u32s_into(&mut self.visits)?;
        }
        self.head = head;
        self.count = count;
        self.has_previous = has_previous;
        Ok(())
    }
}
