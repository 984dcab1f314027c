//! The search queue of one lane (planner-spec 6): candidates ordered by their cheap cost (or its
//! lower bound while a lateral or longitudinal profile is pending), as integer keys that order floats as
//! `f64::total_cmp` does.

use super::candidates::{Candidate, Profiles};
use super::CandidateCounts;
use crate::profile::Hyper;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// An integer key that orders floats as [`f64::total_cmp`] does.
#[inline]
pub(super) fn total_order_key(x: f64) -> i64 {
    let bits = x.to_bits() as i64;
    bits ^ ((((bits >> 63) as u64) >> 1) as i64)
}

/// The inverse of [`total_order_key`].
#[inline]
pub(super) fn from_total_order_key(key: i64) -> f64 {
    f64::from_bits((key ^ ((((key >> 63) as u64) >> 1) as i64)) as u64)
}

/// An entry of the search queue: (cheap cost or its lower bound as a [`total_order_key`],
/// candidate index) packed into one integer that orders as the pair does ([`queue_entry`]),
/// reversed so that a max-heap yields the cheapest first. One integer compares without
/// branches, which a pair does not.
pub(super) type QueueEntry = Reverse<u128>;

/// The queue entry of candidate `index` with cheap cost (or bound) `cost`: the key with its
/// sign bit flipped (so that it orders as an unsigned integer), then the index.
#[inline]
pub(super) fn queue_entry(cost: f64, index: u32) -> QueueEntry {
    let key = (total_order_key(cost) as u64) ^ (1 << 63);
    Reverse(((key as u128) << 32) | index as u128)
}

/// The cost and candidate index of a [`queue_entry`].
#[inline]
pub(super) fn entry_parts(entry: QueueEntry) -> (f64, usize) {
    let Reverse(packed) = entry;
    let key = ((packed >> 32) as u64 ^ (1 << 63)) as i64;
    (from_total_order_key(key), (packed as u32) as usize)
}

/// The search queue of one lane: the cheapest [`FIRST_BLOCK`] entries split off the rest
/// (`select_nth_unstable`) and sorted, the rest sorted only when the search gets past them
/// (or at once when the last search of the lane did: [`SearchQueue::new`]), the cheapest last,
/// and the entries put back with a higher cost ([`SearchQueue::put_back`]) in a heap of their
/// own; pops in the order a single heap of all of them would (the entries are unique: they
/// hold the index, so the order is total and no tie is left to the sort). A search mostly
/// either stops within a few pops (`pruned` counts the rest) or pops most of its ~200–420
/// entries (a blocked lane), and a lane's searches stay alike from frame to frame.
#[derive(Debug, Default)]
pub(super) struct SearchQueue {
    /// `entries[..unsorted]`, in no order, all costlier than `entries[unsorted..]`, which are
    /// sorted (the cheapest last) and not empty unless `unsorted` is 0.
    entries: Vec<QueueEntry>,
    unsorted: usize,
    /// Entries popped from `entries`.
    popped: usize,
    back: BinaryHeap<QueueEntry>,
    /// An entry put back that is still the first: popped next without the heap.
    next: Option<QueueEntry>,
}

/// The number of entries of a [`SearchQueue`]'s first sorted block.
const FIRST_BLOCK: usize = 32;

impl SearchQueue {
    /// The queue of `entries` (whose memory it keeps until [`SearchQueue::into_vec`]), sorted
    /// at once if `deep` (the last search of the lane went past the first block,
    /// [`SearchQueue::went_deep`]), else in two blocks. Either way it pops the same entries.
    pub(super) fn new(mut entries: Vec<QueueEntry>, deep: bool) -> Self {
        let n = entries.len();
        let unsorted = if deep || n <= FIRST_BLOCK {
            entries.sort_unstable();
            0
        } else {
            let split = n - FIRST_BLOCK;
            // The entry at `split` is the costliest of the block: sorted in front of the rest.
            let (_, _, cheapest) = entries.select_nth_unstable(split);
            cheapest.sort_unstable();
            split
        };
        SearchQueue {
            entries,
            unsorted,
            popped: 0,
            back: BinaryHeap::new(),
            next: None,
        }
    }

    /// Whether more than [`FIRST_BLOCK`] entries were popped from the sorted ones.
    pub(super) fn went_deep(&self) -> bool {
        self.popped > FIRST_BLOCK
    }

    /// Sorts the rest once the first block is used up.
    #[inline]
    fn sort_rest(&mut self) {
        if self.entries.len() == self.unsorted {
            self.entries.sort_unstable();
            self.unsorted = 0;
        }
    }

    /// The first entry (the cheapest), removed.
    #[inline]
    pub(super) fn pop(&mut self) -> Option<QueueEntry> {
        if let Some(entry) = self.next.take() {
            return Some(entry);
        }
        match (self.entries.last(), self.back.peek()) {
            (Some(first), Some(waiting)) if waiting > first => self.back.pop(),
            (Some(_), _) => {
                self.popped += 1;
                let entry = self.entries.pop();
                self.sort_rest();
                entry
            }
            (None, _) => self.back.pop(),
        }
    }

    /// Puts back an entry popped, with its cost raised (a bound replaced by the cost).
    pub(super) fn put_back(&mut self, entry: QueueEntry) {
        if let Some(held) = self.next.take() {
            self.back.push(held);
        }
        let first = |top: Option<&QueueEntry>| top.is_none_or(|top| entry > *top);
        if first(self.entries.last()) && first(self.back.peek()) {
            self.next = Some(entry);
        } else {
            self.back.push(entry);
        }
    }

    /// How many entries are left.
    pub(super) fn len(&self) -> usize {
        self.entries.len() + self.back.len() + usize::from(self.next.is_some())
    }

    /// The entries' memory, emptied, to be reused.
    pub(super) fn into_vec(self) -> Vec<QueueEntry> {
        let mut v = self.entries;
        v.clear();
        v
    }
}

/// Kinematic feasibility (Frenet only) and cheap costs: fills `queue` with the [`queue_entry`]
/// (cheap cost, index) of every candidate not known to be infeasible, and `exact` (per
/// candidate) with whether that key is its cheap cost or, while its lateral or longitudinal
/// profile is pending, a lower bound of it. Returns the counts so far (generated, too fast, too much
/// acceleration).
#[inline]
pub(super) fn queue_by_cheap_cost(
    cands: &[Candidate],
    lats: &Profiles,
    lons: &Profiles,
    h: &Hyper,
    queue: &mut Vec<QueueEntry>,
    exact: &mut Vec<bool>,
) -> CandidateCounts {
    let mut counts = CandidateCounts {
        generated: cands.len() as u32,
        ..Default::default()
    };
    exact.clear();
    for (i, c) in cands.iter().enumerate() {
        let lon = lons.costs[c.lon];
        let known = !lats.is_pending(c.lat) && !lons.is_pending(c.lon);
        exact.push(known);
        if known && !lon.ok_speed {
            counts.too_fast += 1;
            continue;
        }
        if known && !lon.ok_accel {
            counts.too_much_accel += 1;
            continue;
        }
        queue.push(queue_entry(cheap_cost(h, lats, lons, c), i as u32));
    }
    counts
}

/// The cheap cost of candidate `c` (a lower bound while one of its profiles is pending).
#[inline]
pub(super) fn cheap_cost(h: &Hyper, lats: &Profiles, lons: &Profiles, c: &Candidate) -> f64 {
    h.klat * lats.costs[c.lat].cost + h.klon * lons.costs[c.lon].cost
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Floats of every kind: infinities, signed zeros, a subnormal-scale value, both NaNs.
    const VALUES: [f64; 9] = [
        f64::NEG_INFINITY,
        -1.5,
        -0.0,
        0.0,
        1e-300,
        2.5,
        f64::INFINITY,
        f64::NAN,
        -f64::NAN,
    ];

    #[test]
    fn sort_keys_invert() {
        for x in VALUES {
            assert_eq!(from_total_order_key(total_order_key(x)).to_bits(), x.to_bits());
        }
    }

    #[test]
    fn queue_entries_order_as_cost_then_index_issue15() {
        let indexes = [0u32, 1, 7, 419, u32::MAX];
        for a in VALUES {
            for b in VALUES {
                for i in indexes {
                    for j in indexes {
                        let (ea, eb) = (queue_entry(a, i), queue_entry(b, j));
                        let pair = Reverse((total_order_key(a), i)).cmp(&Reverse((total_order_key(b), j)));
                        assert_eq!(ea.cmp(&eb), pair, "({a}, {i}) vs ({b}, {j})");
                        let (cost, index) = entry_parts(ea);
                        assert_eq!((cost.to_bits(), index), (a.to_bits(), i as usize));
                    }
                }
            }
        }
    }

    /// Pops, and puts back some of what it pops with a higher cost, as the search does: the
    /// same order as one binary heap of every entry, whether sorted at once (`deep`) or in two
    /// blocks (queues of up to 500 entries: most pass the first block of 32).
    #[test]
    fn search_queue_pops_as_one_heap_issue15() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut random = move |m: u64| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state % m
        };
        for round in 0..200 {
            let n = random(500) as u32;
            // Costs on a coarse grid, so that many tie and the index decides.
            let entries: Vec<QueueEntry> = (0..n).map(|i| queue_entry(random(40) as f64 * 0.5, i)).collect();
            let mut put_back = vec![false; n as usize];
            let (mut fast, mut heap) = (
                SearchQueue::new(entries.clone(), round % 2 == 0),
                BinaryHeap::from(entries),
            );
            loop {
                let (a, b) = (fast.pop(), heap.pop());
                assert_eq!(a, b, "round {round}");
                assert_eq!(fast.len(), heap.len());
                let Some(entry) = a else { break };
                let (cost, i) = entry_parts(entry);
                if !put_back[i] && random(3) == 0 {
                    put_back[i] = true;
                    let raised = queue_entry(cost + random(4) as f64 * 0.5, i as u32);
                    fast.put_back(raised);
                    heap.push(raised);
                }
            }
        }
    }

    #[test]
    fn sort_keys_order_floats_as_total_cmp() {
        for a in VALUES {
            for b in VALUES {
                assert_eq!(
                    total_order_key(a).cmp(&total_order_key(b)),
                    a.total_cmp(&b),
                    "{a} vs {b}"
                );
            }
        }
    }
}
