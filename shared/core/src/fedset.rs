//! Sets of small dense ids (federates, AUVs) as fixed-width bitsets.
//!
//! The clock's wake-up sets, the federates a report names and the AUV
//! partner sets of plans and messages are all sets of ids below
//! [`CAPACITY`]. A set is [`WORDS`] inline words: `Copy`, no allocation on
//! the hot path (the clock builds one per grant and per report), and for a
//! team of up to 60 AUVs every operation touches a handful of words, as the
//! single `u64` of protocol version 1 did. Iteration is lowest id first:
//! results depend on that order.
//!
//! The capacity is the one place a team's size is capped by the
//! representation ([`MAX_AUVS`], the wire's fixed-width set fields in
//! `auvsim-ipc` `wire.rs`, docs/PROTOCOL.md §1); raising [`WORDS`] raises it.

use crate::ids::FedId;
use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use std::cmp::Ordering;

/// Words per set.
pub const WORDS: usize = 4;

/// Ids a set can hold: `0..CAPACITY`.
pub const CAPACITY: usize = WORDS * 64;

/// Largest team the federate sets allow: 4 fixed federates and the AUVs
/// fill the ids `0..CAPACITY` (docs/PROTOCOL.md §1).
pub const MAX_AUVS: usize = CAPACITY - crate::ids::Role::FIXED.len();

/// A set of ids `0..CAPACITY`, lowest first.
#[repr(C)]
#[derive(Clone, Copy, Default, PartialEq, Eq, Hash, ZeroCopySend)]
pub struct Bits {
    words: [u64; WORDS],
}

impl Bits {
    /// The empty set.
    pub const EMPTY: Bits = Bits { words: [0; WORDS] };

    /// The set of `0..n` (`n` at most [`CAPACITY`]).
    pub fn below(n: usize) -> Bits {
        let mut b = Bits::EMPTY;
        for (w, word) in b.words.iter_mut().enumerate() {
            let lo = w * 64;
            *word = match n.saturating_sub(lo) {
                0 => 0,
                k if k >= 64 => u64::MAX,
                k => (1u64 << k) - 1,
            };
        }
        b
    }

    /// The set of `i` alone.
    pub fn one(i: u16) -> Bits {
        let mut b = Bits::EMPTY;
        b.insert(i);
        b
    }

    /// The set of the given ids.
    pub(crate) fn of(ids: impl IntoIterator<Item = u16>) -> Bits {
        let mut b = Bits::EMPTY;
        for i in ids {
            b.insert(i);
        }
        b
    }

    /// Adds `i`; `i` must be below [`CAPACITY`] (callers validate ids first:
    /// a plan, a scenario, a decoded sample).
    #[inline]
    pub fn insert(&mut self, i: u16) {
        self.words[i as usize >> 6] |= 1u64 << (i & 63);
    }

    /// Removes `i` (an id beyond the capacity is never in the set).
    #[inline]
    pub(crate) fn remove(&mut self, i: u16) {
        if let Some(w) = self.words.get_mut(i as usize >> 6) {
            *w &= !(1u64 << (i & 63));
        }
    }

    /// Whether `i` is in the set (an id beyond the capacity never is).
    #[inline]
    pub fn contains(&self, i: u16) -> bool {
        self.words.get(i as usize >> 6).is_some_and(|w| w & (1u64 << (i & 63)) != 0)
    }

    /// Whether the set has no id.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.words.iter().all(|w| *w == 0)
    }

    /// The number of ids in the set.
    pub fn len(&self) -> usize {
        self.words.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// The ids in either set.
    #[inline]
    pub fn union(self, other: Bits) -> Bits {
        Bits { words: std::array::from_fn(|k| self.words[k] | other.words[k]) }
    }

    /// The ids in both sets.
    #[inline]
    pub fn intersection(self, other: Bits) -> Bits {
        Bits { words: std::array::from_fn(|k| self.words[k] & other.words[k]) }
    }

    /// `self` without the ids of `other`.
    #[inline]
    pub fn minus(self, other: Bits) -> Bits {
        Bits { words: std::array::from_fn(|k| self.words[k] & !other.words[k]) }
    }

    /// Whether every id of `self` is in `other`.
    pub fn is_subset(&self, other: &Bits) -> bool {
        self.minus(*other).is_empty()
    }

    /// The ids, lowest first (one step per member plus one per word).
    #[inline]
    pub fn iter(self) -> impl Iterator<Item = u16> {
        let mut w = 0usize;
        let mut cur = self.words[0];
        std::iter::from_fn(move || loop {
            if cur != 0 {
                let i = (w as u16) * 64 + cur.trailing_zeros() as u16;
                cur &= cur - 1;
                return Some(i);
            }
            w += 1;
            cur = *self.words.get(w)?;
        })
    }

    /// The words, least significant (ids 0..64) first: the wire form.
    pub fn words(&self) -> [u64; WORDS] {
        self.words
    }

    /// The set of the wire form (see [`Bits::words`]).
    pub fn from_words(words: [u64; WORDS]) -> Bits {
        Bits { words }
    }
}

/// Ordered as the number whose bit i is id i (as the single `u64` was):
/// plan pairing keys sets by this order.
impl Ord for Bits {
    fn cmp(&self, other: &Self) -> Ordering {
        self.words.iter().rev().cmp(other.words.iter().rev())
    }
}

impl PartialOrd for Bits {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// `{3, 7}`.
impl std::fmt::Debug for Bits {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_set().entries(self.iter()).finish()
    }
}

/// A set of federates by dense id: who is woken, who was sent to, who is lost.
#[repr(C)]
#[derive(Clone, Copy, Default, PartialEq, Eq, Hash, ZeroCopySend)]
pub struct FedSet(Bits);

impl FedSet {
    /// The empty set.
    pub const EMPTY: FedSet = FedSet(Bits::EMPTY);

    /// Federates `0..n` (a team of `n` federates).
    pub fn first(n: usize) -> FedSet {
        FedSet(Bits::below(n))
    }

    /// The set of `id` alone.
    pub fn one(id: FedId) -> FedSet {
        FedSet(Bits::one(id.0))
    }

    /// The set of the given federates.
    pub fn of(ids: impl IntoIterator<Item = FedId>) -> FedSet {
        FedSet(Bits::of(ids.into_iter().map(|id| id.0)))
    }

    /// Adds `id`.
    #[inline]
    pub fn insert(&mut self, id: FedId) {
        self.0.insert(id.0)
    }

    /// Removes `id`.
    #[inline]
    pub fn remove(&mut self, id: FedId) {
        self.0.remove(id.0)
    }

    /// Whether `id` is in the set.
    #[inline]
    pub fn contains(&self, id: FedId) -> bool {
        self.0.contains(id.0)
    }

    /// Whether the set has no federate.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The number of federates in the set.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// The federates in either set.
    #[inline]
    pub fn union(self, other: FedSet) -> FedSet {
        FedSet(self.0.union(other.0))
    }

    /// `self` without the federates of `other`.
    pub fn minus(self, other: FedSet) -> FedSet {
        FedSet(self.0.minus(other.0))
    }

    /// Whether every federate of `self` is in `other`.
    pub(crate) fn is_subset(&self, other: &FedSet) -> bool {
        self.0.is_subset(&other.0)
    }

    /// The federates, lowest id first.
    #[inline]
    pub fn iter(self) -> impl Iterator<Item = FedId> {
        self.0.iter().map(FedId)
    }

    /// The ids as a [`Bits`] set.
    pub fn bits(&self) -> Bits {
        self.0
    }

    /// The federates with the ids of `b`.
    pub fn from_bits(b: Bits) -> FedSet {
        FedSet(b)
    }
}

impl FromIterator<FedId> for FedSet {
    fn from_iter<I: IntoIterator<Item = FedId>>(ids: I) -> FedSet {
        FedSet::of(ids)
    }
}

/// `{auv:1, wifi}`.
impl std::fmt::Debug for FedSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let names: Vec<String> = self.iter().map(|id| id.to_string()).collect();
        write!(f, "{{{}}}", names.join(", "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iterates_lowest_first_across_words() {
        let ids = [255u16, 0, 64, 63, 128, 1, 200];
        let b = Bits::of(ids);
        let mut sorted = ids.to_vec();
        sorted.sort();
        assert_eq!(b.iter().collect::<Vec<_>>(), sorted);
        assert_eq!(b.len(), ids.len());
        assert!(Bits::EMPTY.iter().next().is_none());
        assert!(Bits::EMPTY.is_empty());
    }

    #[test]
    fn insert_remove_contains_and_bounds() {
        let mut b = Bits::EMPTY;
        b.insert(70);
        assert!(b.contains(70) && !b.contains(6) && !b.contains(u16::MAX));
        b.remove(70);
        b.remove(u16::MAX);
        assert!(b.is_empty());
        assert_eq!(Bits::below(0), Bits::EMPTY);
        assert_eq!(Bits::below(65).iter().collect::<Vec<_>>(), (0..65).collect::<Vec<_>>());
        assert_eq!(Bits::below(CAPACITY).len(), CAPACITY);
    }

    #[test]
    fn set_algebra() {
        let a = Bits::of([1, 2, 100]);
        let b = Bits::of([2, 200]);
        assert_eq!(a.union(b), Bits::of([1, 2, 100, 200]));
        assert_eq!(a.intersection(b), Bits::one(2));
        assert_eq!(a.minus(b), Bits::of([1, 100]));
        assert!(Bits::one(100).is_subset(&a) && !b.is_subset(&a));
        assert_eq!(Bits::from_words(a.words()), a);
    }

    #[test]
    fn orders_as_the_number_it_spells() {
        // As u64 masks: {0,1} = 3 < {2} = 4; a high id outweighs any low ones.
        assert!(Bits::of([0, 1]) < Bits::one(2));
        assert!(Bits::of([0, 1, 2, 3, 63]) < Bits::one(64));
        assert!(Bits::one(255) > Bits::of(0..255));
        let mut v: Vec<u64> = vec![5, 3, 9, 1 << 40, 6];
        let mut sets: Vec<Bits> = v.iter().map(|m| Bits::from_words([*m, 0, 0, 0])).collect();
        v.sort();
        sets.sort();
        assert_eq!(sets.iter().map(|s| s.words()[0]).collect::<Vec<_>>(), v);
    }

    #[test]
    fn fed_sets_speak_fed_ids() {
        let mut s = FedSet::of([FedId(3), FedId(250)]);
        s.insert(FedId(0));
        assert_eq!(s.iter().collect::<Vec<_>>(), vec![FedId(0), FedId(3), FedId(250)]);
        assert!(s.is_subset(&FedSet::first(251)) && !s.is_subset(&FedSet::first(250)));
        s.remove(FedId(250));
        assert_eq!(format!("{s:?}"), "{ocean, satellite}");
    }
}
