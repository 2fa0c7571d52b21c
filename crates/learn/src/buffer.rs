//! Zeroed buffers for large kernel matrices.
//!
//! A kernel matrix of tens of megabytes, written once and read every CG iteration, pays more
//! for the first touch of its pages (one fault per 4 KiB) than for computing its values. Large
//! buffers are therefore anonymous memory maps that ask Linux for transparent huge pages
//! (`madvise(MADV_HUGEPAGE)`, what numpy does for its large arrays), so a 64 MiB matrix costs
//! 32 faults instead of 16 384. Where the system has no huge pages the advice is ignored and
//! the map behaves like ordinary zeroed memory; where a map cannot be made, a `Vec` is used.

use bytemuck::Pod;
use memmap2::{MmapMut, MmapOptions};

/// Buffers at least this large are memory maps.
const MAP_BYTES: usize = 4 << 20;

/// `len` zeroed values of `T`.
pub(crate) enum Buffer<T> {
    Map(MmapMut),
    Vec(Vec<T>),
}

impl<T: Pod> Clone for Buffer<T> {
    fn clone(&self) -> Self {
        let mut copy = Self::zeroed(self.as_slice().len());
        copy.as_mut_slice().copy_from_slice(self.as_slice());
        copy
    }
}

impl<T: Pod> std::fmt::Debug for Buffer<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Buffer({} values)", self.as_slice().len())
    }
}

impl<T: Pod> Buffer<T> {
    pub(crate) fn zeroed(len: usize) -> Self {
        let bytes = len * std::mem::size_of::<T>();
        if bytes >= MAP_BYTES {
            if let Ok(map) = MmapOptions::new().len(bytes).map_anon() {
                #[cfg(target_os = "linux")]
                {
                    // Advice only: without transparent huge pages the map still works.
                    let _ = map.advise(memmap2::Advice::HugePage);
                }
                return Buffer::Map(map);
            }
        }
        Buffer::Vec(vec![T::zeroed(); len])
    }

    pub(crate) fn as_slice(&self) -> &[T] {
        match self {
            // Page-aligned and a whole number of values long, so the cast cannot fail.
            Buffer::Map(map) => bytemuck::cast_slice(&map[..]),
            Buffer::Vec(v) => v,
        }
    }

    pub(crate) fn as_mut_slice(&mut self) -> &mut [T] {
        match self {
            Buffer::Map(map) => bytemuck::cast_slice_mut(&mut map[..]),
            Buffer::Vec(v) => v,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_and_mapped_buffers_are_zeroed_and_writable() {
        for len in [0usize, 10, (MAP_BYTES / 8) + 3] {
            let mut b = Buffer::<f64>::zeroed(len);
            assert!(matches!(b, Buffer::Map(_)) == (len * 8 >= MAP_BYTES));
            assert_eq!(b.as_slice().len(), len);
            assert!(b.as_slice().iter().all(|&v| v == 0.0));
            if let Some(last) = b.as_mut_slice().last_mut() {
                *last = 2.5;
            }
            assert_eq!(b.as_slice().last().copied().unwrap_or(2.5), 2.5);
        }
    }
}
