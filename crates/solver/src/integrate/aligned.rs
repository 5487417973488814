//! Scratch buffers whose first element starts a cache line (64 bytes).
//!
//! The step loops read and write their stages in whole vectors: 32 bytes (AVX2) in the scalar
//! integrator, one 64-byte row of 8 lanes (AVX-512) in the batch. A `Vec<f64>` is only as
//! aligned as the allocator makes it (16 bytes here), so where a buffer started decided whether
//! those accesses split across cache lines: 8-lane rows at a 16-byte offset split on every
//! access (the batch ran 3-4 % slower by the median of 24 rounds, docs/performance.md §3b).
//! These buffers over-allocate by 7 elements and start at the first 64-byte boundary, in safe
//! code; `Clone` aligns the copy anew.

use std::ops::{Deref, DerefMut};

/// Cache line size the buffers align to.
const LINE: usize = 64;
/// Elements allocated beyond the length: enough to reach a line from any 8-byte-aligned start.
const SLACK: usize = LINE / std::mem::size_of::<f64>() - 1;

/// The offset (in elements) of the first line boundary in `buf`. `align_offset` may decline to
/// answer (`usize::MAX`), which leaves the buffer unaligned but correct.
fn line_offset(buf: &[f64]) -> usize {
    buf.as_ptr().align_offset(LINE).min(SLACK)
}

/// `len` zeroed `f64`, the first on a cache line. As large as a `Vec` (the length is the
/// allocation's less the slack), so the steppers holding them keep their size.
#[derive(Debug)]
pub(crate) struct LineBuf {
    buf: Box<[f64]>,
    off: usize,
}

impl LineBuf {
    pub(crate) fn zeroed(len: usize) -> Self {
        let buf = vec![0.0; len + SLACK].into_boxed_slice();
        let off = line_offset(&buf);
        LineBuf { buf, off }
    }
}

impl Clone for LineBuf {
    fn clone(&self) -> Self {
        let mut c = LineBuf::zeroed(self.len());
        c.copy_from_slice(self);
        c
    }
}

impl Deref for LineBuf {
    type Target = [f64];
    #[inline(always)]
    fn deref(&self) -> &[f64] {
        &self.buf[self.off..self.off + self.buf.len() - SLACK]
    }
}

impl DerefMut for LineBuf {
    #[inline(always)]
    fn deref_mut(&mut self) -> &mut [f64] {
        let end = self.off + self.buf.len() - SLACK;
        &mut self.buf[self.off..end]
    }
}

/// `rows` zeroed rows of `L` lanes, the first on a cache line (so with `L = 8` every row is
/// one line): a [`LineBuf`] of `rows · L` seen as rows.
#[derive(Debug, Clone)]
pub(crate) struct LineRows<const L: usize>(LineBuf);

impl<const L: usize> LineRows<L> {
    pub(crate) fn zeroed(rows: usize) -> Self {
        LineRows(LineBuf::zeroed(rows * L))
    }
}

impl<const L: usize> Deref for LineRows<L> {
    type Target = [[f64; L]];
    #[inline(always)]
    fn deref(&self) -> &[[f64; L]] {
        self.0.as_chunks::<L>().0
    }
}

impl<const L: usize> DerefMut for LineRows<L> {
    #[inline(always)]
    fn deref_mut(&mut self) -> &mut [[f64; L]] {
        self.0.as_chunks_mut::<L>().0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn on_line(p: *const f64) -> bool {
        (p as usize).is_multiple_of(LINE)
    }

    #[test]
    fn buffers_start_on_a_line_and_hold_their_length() {
        // Other allocations in between, so the allocator hands out varied starts.
        let mut keep = Vec::new();
        for len in 0..40 {
            keep.push(vec![0u8; 8 * (len % 5) + 8]);
            let mut b = LineBuf::zeroed(len);
            assert_eq!(b.len(), len);
            assert!(b.iter().all(|&x| x == 0.0));
            if len > 0 {
                assert!(on_line(b.as_ptr()), "len {len}");
            }
            for (i, x) in b.iter_mut().enumerate() {
                *x = i as f64;
            }
            let c = b.clone();
            assert_eq!(&c[..], &b[..]);
            if len > 0 {
                assert!(on_line(c.as_ptr()), "clone, len {len}");
            }
        }
    }

    #[test]
    fn rows_start_on_a_line_and_clone_exactly() {
        fn check<const L: usize>() {
            let mut keep = Vec::new();
            for rows in 1..30 {
                keep.push(vec![0u8; 8 * (rows % 7) + 8]);
                let mut r = LineRows::<L>::zeroed(rows);
                assert_eq!(r.len(), rows);
                assert!(on_line(r.as_ptr().cast()), "L {L}, rows {rows}");
                for (i, row) in r.iter_mut().enumerate() {
                    *row = std::array::from_fn(|l| (i * L + l) as f64);
                }
                let c = r.clone();
                assert_eq!(&c[..], &r[..]);
                assert!(on_line(c.as_ptr().cast()));
                // Rows are consecutive: row i starts i·L elements after row 0.
                assert_eq!(
                    r[rows - 1].as_ptr() as usize - r[0].as_ptr() as usize,
                    (rows - 1) * L * 8
                );
            }
        }
        check::<4>();
        check::<8>();
        check::<16>();
    }
}
