//! The wire structs as bytes, exactly: the bridge moves samples between
//! hosts without decoding them (the receiving host's federates and clock
//! validate them, docs/PROTOCOL.md §5), so a sample arrives as the same
//! bytes it left.

use auvsim_ipc::wire::{DoneHeader, GrantHeader, WireEnvelope, WireGrantEntry, WireReport};

/// A `#[repr(C)]` struct of the wire contract: integers and floats only,
/// with every padding byte an explicit field, so every byte is initialised
/// and every bit pattern is a value.
///
/// # Safety
/// Implement only for such a type (checked by the size tests below against
/// docs/protocol/layout.json's sizes).
pub unsafe trait Plain: Copy + Default {}

// SAFETY: flat #[repr(C)] structs of integers and floats with explicit
// padding fields (auvsim-ipc wire.rs; sizes checked in the tests).
unsafe impl Plain for WireEnvelope {}
// SAFETY: as above.
unsafe impl Plain for WireGrantEntry {}
// SAFETY: as above.
unsafe impl Plain for WireReport {}
// SAFETY: as above.
unsafe impl Plain for GrantHeader {}
// SAFETY: as above.
unsafe impl Plain for DoneHeader {}

/// Appends the bytes of `items` to `out`.
pub fn put<T: Plain>(items: &[T], out: &mut Vec<u8>) {
    // SAFETY: `Plain` types have no uninitialised byte; the slice covers
    // exactly the memory of `items`.
    let bytes = unsafe { std::slice::from_raw_parts(items.as_ptr().cast::<u8>(), std::mem::size_of_val(items)) };
    out.extend_from_slice(bytes);
}

/// The values whose bytes are `bytes`; `None` unless `bytes` is a whole
/// number of values.
pub fn get<T: Plain>(bytes: &[u8]) -> Option<Vec<T>> {
    let size = std::mem::size_of::<T>();
    if size == 0 || !bytes.len().is_multiple_of(size) {
        return None;
    }
    let out = bytes
        .chunks_exact(size)
        .map(|c| {
            let mut v = T::default();
            // SAFETY: `c` holds exactly size_of::<T>() bytes, and every
            // bit pattern is a value of a `Plain` type.
            unsafe { std::ptr::copy_nonoverlapping(c.as_ptr(), (&mut v as *mut T).cast::<u8>(), size) };
            v
        })
        .collect();
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_are_the_contracts() {
        // docs/protocol/layout.json: no implicit padding anywhere.
        assert_eq!(std::mem::size_of::<WireEnvelope>(), 264);
        assert_eq!(std::mem::size_of::<WireGrantEntry>(), 40);
        assert_eq!(std::mem::size_of::<WireReport>(), 64);
        assert_eq!(std::mem::size_of::<GrantHeader>(), 32);
        assert_eq!(std::mem::size_of::<DoneHeader>(), 16);
    }

    #[test]
    fn bytes_round_trip_exactly() {
        let e = WireGrantEntry { at_us: -3, at_micro: 7, slot: 9, kind: 2, until_us: i64::MAX, ..Default::default() };
        let mut b = Vec::new();
        put(&[e, e], &mut b);
        assert_eq!(b.len(), 80);
        assert_eq!(get::<WireGrantEntry>(&b), Some(vec![e, e]));
        assert_eq!(get::<WireGrantEntry>(&b[..79]), None);
        assert_eq!(get::<WireGrantEntry>(&[]), Some(vec![]));
    }
}
