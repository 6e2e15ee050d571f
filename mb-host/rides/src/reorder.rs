//! Log-time order without buffering the input.
//!
//! Within one split the box writes records in queue order, which is time order up to small
//! inversions (an IMU sample timestamped in its interrupt can be queued after a CAN frame that
//! came a few ms later). [`Reorder`] holds records in a min-heap until the newest time seen is
//! [`Reorder::window_ns`] past them, so memory is bounded by the window (and by `max_len`), not by
//! the input. A record older than one already released ("late") is released at once with its
//! time clamped to the last released time and counted in [`Reorder::late`]; the original time
//! stays in the record's `mono_us`.
//!
//! Across sessions [`Merge`] is a k-way merge of already ordered streams (memory O(k)).

use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};

/// Default reorder window: inversions seen on the box are a few ms; 2 s is generous.
pub const DEFAULT_WINDOW_NS: u64 = 2_000_000_000;
/// Hard cap on held records, whatever the window (a burst cannot grow memory unboundedly).
pub const DEFAULT_MAX_LEN: usize = 1 << 16;

/// Something with a log time.
pub trait Timestamped {
    fn time_ns(&self) -> u64;
    fn set_time_ns(&mut self, t: u64);
}

struct Held<T> {
    time: u64,
    seq: u64,
    item: T,
}

impl<T> PartialEq for Held<T> {
    fn eq(&self, other: &Self) -> bool {
        (self.time, self.seq) == (other.time, other.seq)
    }
}
impl<T> Eq for Held<T> {}
impl<T> PartialOrd for Held<T> {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl<T> Ord for Held<T> {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        (self.time, self.seq).cmp(&(other.time, other.seq))
    }
}

/// Wraps an iterator of nearly ordered items and yields them ordered by time (stable for equal
/// times).
///
/// Items that arrive in order (the vast majority) wait in a FIFO without being moved again; only
/// the few that arrive earlier than the FIFO's tail go through a min-heap. Release takes the
/// smaller head of the two once the window has passed. The heap orders small keys; the items
/// themselves (records are over 100 bytes) wait in `slots`, so sifting moves only the keys.
pub struct Reorder<I: Iterator> {
    inner: I,
    fifo: VecDeque<Held<I::Item>>,
    heap: BinaryHeap<Reverse<Held<usize>>>,
    /// Items of the heap, by the slot its keys name; `free` lists the empty slots.
    slots: Vec<Option<I::Item>>,
    free: Vec<usize>,
    window_ns: u64,
    max_len: usize,
    newest: u64,
    released: Option<u64>,
    seq: u64,
    done: bool,
    late: u64,
}

impl<I> Reorder<I>
where
    I: Iterator,
    I::Item: Timestamped,
{
    pub fn new(inner: I) -> Self {
        Self::with_window(inner, DEFAULT_WINDOW_NS, DEFAULT_MAX_LEN)
    }

    pub fn with_window(inner: I, window_ns: u64, max_len: usize) -> Self {
        Self {
            inner,
            fifo: VecDeque::new(),
            heap: BinaryHeap::new(),
            slots: Vec::new(),
            free: Vec::new(),
            window_ns,
            max_len: max_len.max(1),
            newest: 0,
            released: None,
            seq: 0,
            done: false,
            late: 0,
        }
    }

    pub fn window_ns(&self) -> u64 {
        self.window_ns
    }

    /// Records that came later than the window and had their time clamped.
    pub fn late(&self) -> u64 {
        self.late
    }

    pub fn inner(&self) -> &I {
        &self.inner
    }

    fn held(&self) -> usize {
        self.fifo.len() + self.heap.len()
    }

    /// (time, seq) of the next item to release and whether it is in the heap.
    fn head(&self) -> Option<(u64, bool)> {
        let f = self.fifo.front().map(|h| (h.time, h.seq));
        let h = self.heap.peek().map(|Reverse(h)| (h.time, h.seq));
        match (f, h) {
            (None, None) => None,
            (Some(f), None) => Some((f.0, false)),
            (None, Some(h)) => Some((h.0, true)),
            (Some(f), Some(h)) => Some(if h < f { (h.0, true) } else { (f.0, false) }),
        }
    }

    fn release(&mut self) -> Option<I::Item> {
        let (_, from_heap) = self.head()?;
        let held = if from_heap {
            let Reverse(key) = self.heap.pop()?;
            self.free.push(key.item);
            let item = self.slots.get_mut(key.item)?.take()?;
            Held {
                time: key.time,
                seq: key.seq,
                item,
            }
        } else {
            self.fifo.pop_front()?
        };
        self.released = Some(held.time);
        Some(held.item)
    }

    fn push_heap(&mut self, held: Held<I::Item>) {
        let slot = match self.free.pop() {
            Some(slot) => slot,
            None => {
                self.slots.push(None);
                self.slots.len() - 1
            }
        };
        if let Some(s) = self.slots.get_mut(slot) {
            *s = Some(held.item);
        }
        self.heap.push(Reverse(Held {
            time: held.time,
            seq: held.seq,
            item: slot,
        }));
    }
}

impl<I> Iterator for Reorder<I>
where
    I: Iterator,
    I::Item: Timestamped,
{
    type Item = I::Item;

    fn next(&mut self) -> Option<I::Item> {
        loop {
            if let Some((time, _)) = self.head() {
                if self.done
                    || self.held() >= self.max_len
                    || time.saturating_add(self.window_ns) <= self.newest
                {
                    return self.release();
                }
            } else if self.done {
                return None;
            }
            match self.inner.next() {
                None => self.done = true,
                Some(mut item) => {
                    let t = item.time_ns();
                    if let Some(released) = self.released.filter(|&r| t < r) {
                        self.late += 1;
                        item.set_time_ns(released);
                    }
                    let time = item.time_ns();
                    self.newest = self.newest.max(time);
                    self.seq += 1;
                    let held = Held {
                        time,
                        seq: self.seq,
                        item,
                    };
                    match self.fifo.back() {
                        Some(tail) if time < tail.time => self.push_heap(held),
                        _ => self.fifo.push_back(held),
                    }
                }
            }
        }
    }
}

/// k-way merge of ordered streams by time; ties go to the lower stream index.
pub struct Merge<I: Iterator> {
    streams: Vec<I>,
    heads: BinaryHeap<Reverse<(u64, usize)>>,
    pending: Vec<Option<I::Item>>,
}

impl<I> Merge<I>
where
    I: Iterator,
    I::Item: Timestamped,
{
    pub fn new(mut streams: Vec<I>) -> Self {
        let mut heads = BinaryHeap::new();
        let mut pending = Vec::with_capacity(streams.len());
        for (i, s) in streams.iter_mut().enumerate() {
            let item = s.next();
            if let Some(it) = &item {
                heads.push(Reverse((it.time_ns(), i)));
            }
            pending.push(item);
        }
        Self {
            streams,
            heads,
            pending,
        }
    }
}

impl<I> Iterator for Merge<I>
where
    I: Iterator,
    I::Item: Timestamped,
{
    type Item = I::Item;

    fn next(&mut self) -> Option<I::Item> {
        let Reverse((_, i)) = self.heads.pop()?;
        let item = self.pending.get_mut(i)?.take()?;
        if let Some(next) = self.streams.get_mut(i).and_then(|s| s.next()) {
            self.heads.push(Reverse((next.time_ns(), i)));
            if let Some(slot) = self.pending.get_mut(i) {
                *slot = Some(next);
            }
        }
        Some(item)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Clone, PartialEq)]
    struct T(u64, u32);
    impl Timestamped for T {
        fn time_ns(&self) -> u64 {
            self.0
        }
        fn set_time_ns(&mut self, t: u64) {
            self.0 = t;
        }
    }

    #[test]
    fn small_inversions_are_sorted_stably() {
        let input = vec![T(10, 0), T(30, 1), T(20, 2), T(20, 3), T(40, 4), T(35, 5)];
        let out: Vec<_> = Reorder::with_window(input.into_iter(), 100, 1000).collect();
        let times: Vec<_> = out.iter().map(|t| t.0).collect();
        assert_eq!(times, vec![10, 20, 20, 30, 35, 40]);
        assert_eq!(out[1].1, 2);
        assert_eq!(out[2].1, 3);
    }

    #[test]
    fn many_inversions_come_out_as_a_stable_sort() {
        // Jitter up to 50 around a rising time, ties included: the heap and its slots are
        // used and reused heavily; within the window the result is a stable sort.
        let mut x = 99u64;
        let input: Vec<T> = (0..20_000u32)
            .map(|i| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                T(u64::from(i) * 10 + x % 50, i)
            })
            .collect();
        let mut expected = input.clone();
        expected.sort_by_key(|t| t.0);
        let mut r = Reorder::with_window(input.into_iter(), 100, 1000);
        let out: Vec<_> = r.by_ref().collect();
        assert_eq!(out, expected);
        assert_eq!(r.late(), 0);
        assert!(r.slots.len() < 100, "{} slots", r.slots.len());
    }

    #[test]
    fn late_items_are_clamped_and_counted() {
        let input = vec![T(0, 0), T(1000, 1), T(2000, 2), T(5, 3), T(3000, 4)];
        let mut r = Reorder::with_window(input.into_iter(), 100, 1000);
        let out: Vec<_> = r.by_ref().collect();
        let times: Vec<_> = out.iter().map(|t| t.0).collect();
        assert!(times.windows(2).all(|w| w[0] <= w[1]), "{times:?}");
        assert_eq!(r.late(), 1);
        assert_eq!(out.len(), 5);
    }

    #[test]
    fn memory_is_bounded_by_max_len() {
        // All items share one time: the window never releases, the cap must.
        let input = (0..10_000u32).map(|i| T(7, i));
        let mut r = Reorder::with_window(input, u64::MAX, 16);
        let first = r.next().unwrap();
        assert_eq!(first.1, 0);
        assert!(r.held() < 16);
        assert_eq!(r.count(), 9_999);
    }

    #[test]
    fn merge_interleaves_ordered_streams() {
        let a = vec![T(1, 0), T(4, 0), T(9, 0)];
        let b = vec![T(2, 1), T(4, 1), T(5, 1)];
        let out: Vec<_> = Merge::new(vec![a.into_iter(), b.into_iter()]).collect();
        let order: Vec<_> = out.iter().map(|t| (t.0, t.1)).collect();
        assert_eq!(order, vec![(1, 0), (2, 1), (4, 0), (4, 1), (5, 1), (9, 0)]);
    }
}
