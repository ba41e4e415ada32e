//! The CPU engine's threads: one rayon pool per engine, made once, and the one way work is split
//! over it. Every item (a particle, a block of gravity lanes) is computed alone and written to its
//! own place, so results are the same bits for any thread count and any split.

use crate::engine::EngineError;
use rayon::prelude::*;
use std::sync::Arc;

/// Items per block are at least this many, so a block's work outweighs handing it to a thread.
const MIN_BLOCK: usize = 16;
/// Blocks per thread: a few, so a slow block does not hold the others up.
const BLOCKS_PER_THREAD: usize = 4;

#[derive(Clone)]
pub struct Workers {
    /// None: one thread, the caller's.
    pool: Option<Arc<rayon::ThreadPool>>,
    threads: usize,
}

impl Workers {
    /// A pool of `threads` workers (one thread or a failed pool: the caller's thread alone).
    pub fn new(threads: usize) -> Self {
        let pool = (threads > 1)
            .then(|| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .thread_name(|t| format!("rubblepile-cpu-{t}"))
                    .build()
                    .ok()
            })
            .flatten()
            .map(Arc::new);
        let threads = if pool.is_some() { threads } else { 1 };
        Workers { pool, threads }
    }

    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Run `f` on a worker, so that the parallel regions inside it are cheap joins within the
    /// pool rather than hand-overs from an outside thread.
    pub fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        match &self.pool {
            Some(pool) => pool.install(f),
            None => f(),
        }
    }

    /// `f(item)` for every item, each item a task of its own on the pool (for few large items,
    /// such as whole engines); the results in the items' order.
    pub fn map_apart<A: Send, R: Send>(
        &self,
        items: &mut [A],
        f: impl Fn(&mut A) -> R + Sync,
    ) -> Vec<R> {
        match &self.pool {
            Some(pool) => pool.install(|| items.par_iter_mut().with_max_len(1).map(&f).collect()),
            None => items.iter_mut().map(f).collect(),
        }
    }

    /// `f(i, a_i, r_i)` for every item i, where `a` holds `per` entries per item and `r` one;
    /// in parallel when `parallel` and there is a pool. Returns the error of the lowest item that
    /// failed, as a serial loop would.
    pub fn for_each<A: Send, R: Send>(
        &self,
        parallel: bool,
        a: &mut [A],
        per: usize,
        r: &mut [R],
        f: impl Fn(usize, &mut [A], &mut R) -> Result<(), EngineError> + Sync,
    ) -> Result<(), EngineError> {
        debug_assert_eq!(a.len(), r.len() * per);
        self.for_each_ragged(parallel, a, |i| i * per, r, f)
    }

    /// Like `for_each`, where item i's entries in `a` are `start(i)..start(i + 1)`.
    pub fn for_each_ragged<A: Send, R: Send>(
        &self,
        parallel: bool,
        a: &mut [A],
        start: impl Fn(usize) -> usize + Sync,
        r: &mut [R],
        f: impl Fn(usize, &mut [A], &mut R) -> Result<(), EngineError> + Sync,
    ) -> Result<(), EngineError> {
        self.for_ragged_blocks(parallel, a, &start, r, |first, a, r| {
            let mut failed = None;
            let base = start(first);
            for (k, ri) in r.iter_mut().enumerate() {
                let i = first + k;
                let ai = &mut a[start(i) - base..start(i + 1) - base];
                if let Err(err) = f(i, ai, ri) {
                    failed.get_or_insert((i, err));
                }
            }
            failed
        })
        .map_or(Ok(()), |(_, err)| Err(err))
    }

    /// `f(first, a_block, r_block)` over contiguous blocks of items that cover them all, where
    /// `a` holds `per` entries per item and `r` one; each block returns its lowest failed item
    /// and its error. Returns the lowest of all.
    pub fn for_blocks<A: Send, R: Send>(
        &self,
        parallel: bool,
        a: &mut [A],
        per: usize,
        r: &mut [R],
        f: impl Fn(usize, &mut [A], &mut [R]) -> Option<(usize, EngineError)> + Sync,
    ) -> Option<(usize, EngineError)> {
        debug_assert_eq!(a.len(), r.len() * per);
        self.for_ragged_blocks(parallel, a, |i| i * per, r, f)
    }

    /// Like `for_blocks`, where item i's entries in `a` start at `start(i)` (increasing, with
    /// `start(r.len())` the end of the last).
    pub fn for_ragged_blocks<A: Send, R: Send>(
        &self,
        parallel: bool,
        a: &mut [A],
        start: impl Fn(usize) -> usize,
        r: &mut [R],
        f: impl Fn(usize, &mut [A], &mut [R]) -> Option<(usize, EngineError)> + Sync,
    ) -> Option<(usize, EngineError)> {
        self.for_ragged_split(parallel, a, start, r, f)
    }

    /// Like `for_ragged_blocks`, over any storage that splits into blocks (`Blocks`).
    pub fn for_ragged_split<A: Blocks, R: Send>(
        &self,
        parallel: bool,
        a: A,
        start: impl Fn(usize) -> usize,
        r: &mut [R],
        f: impl Fn(usize, A, &mut [R]) -> Option<(usize, EngineError)> + Sync,
    ) -> Option<(usize, EngineError)> {
        let n = r.len();
        let a = a.range(start(0), start(n));
        match (&self.pool, self.block_len(parallel, n)) {
            (Some(pool), Some(block)) => {
                let blocks: Vec<_> = cut(a, n, block, start)
                    .into_iter()
                    .zip(cut(r, n, block, |i| i))
                    .map(|((first, ab), (_, rb))| (first, ab, rb))
                    .collect();
                pool.install(|| {
                    blocks
                        .into_par_iter()
                        .filter_map(|(first, ab, rb)| f(first, ab, rb))
                        .min_by_key(|(i, _)| *i)
                })
            }
            _ => f(0, a, r),
        }
    }

    /// `f(first, block)` over contiguous blocks of the `n` items of `a`, each holding one entry
    /// per item; the blocks' results in the items' order.
    pub fn map_blocks<A: Blocks, R: Send>(
        &self,
        parallel: bool,
        a: A,
        n: usize,
        f: impl Fn(usize, A) -> R + Sync,
    ) -> Vec<R> {
        match (&self.pool, self.block_len(parallel, n)) {
            (Some(pool), Some(block)) => {
                let blocks = cut(a, n, block, |i| i);
                pool.install(|| {
                    blocks
                        .into_par_iter()
                        .map(|(first, ab)| f(first, ab))
                        .collect()
                })
            }
            _ => vec![f(0, a)],
        }
    }

    /// Items per block when `n` items are to be split (None: one block on the caller's thread).
    fn block_len(&self, parallel: bool, n: usize) -> Option<usize> {
        (self.pool.is_some() && parallel && n >= 2 * MIN_BLOCK)
            .then(|| n.div_ceil(self.threads * BLOCKS_PER_THREAD).max(MIN_BLOCK))
    }
}

/// `a`'s `n` items in blocks of `block` (item i's entries from `start(i)`), with each block's
/// first item.
fn cut<A: Blocks>(
    mut a: A,
    n: usize,
    block: usize,
    start: impl Fn(usize) -> usize,
) -> Vec<(usize, A)> {
    let mut blocks = Vec::with_capacity(n.div_ceil(block));
    for first in (0..n).step_by(block) {
        let end = (first + block).min(n);
        let (ab, rest) = a.split_at(start(end) - start(first));
        blocks.push((first, ab));
        a = rest;
    }
    blocks
}

/// Storage that the workers split into disjoint blocks: a slice, or two slices split alike.
pub trait Blocks: Send + Sized {
    /// Whether it holds no entries.
    fn is_empty(&self) -> bool;
    /// Entries `start..end`.
    fn range(self, start: usize, end: usize) -> Self;
    /// The first `mid` entries and the rest.
    fn split_at(self, mid: usize) -> (Self, Self);
}

impl<T: Send> Blocks for &mut [T] {
    fn is_empty(&self) -> bool {
        <[T]>::is_empty(self)
    }
    fn range(self, start: usize, end: usize) -> Self {
        &mut self[start..end]
    }
    fn split_at(self, mid: usize) -> (Self, Self) {
        self.split_at_mut(mid)
    }
}

/// Two slices with entries at the same places; the second may be empty (not kept), and then
/// every block's is.
impl<A: Blocks, B: Blocks> Blocks for (A, B) {
    fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
    fn range(self, start: usize, end: usize) -> Self {
        let b = if self.1.is_empty() {
            self.1
        } else {
            self.1.range(start, end)
        };
        (self.0.range(start, end), b)
    }
    fn split_at(self, mid: usize) -> (Self, Self) {
        let kept = !self.1.is_empty();
        let (a0, a1) = self.0.split_at(mid);
        let (b0, b1) = self.1.split_at(if kept { mid } else { 0 });
        ((a0, b0), (a1, b1))
    }
}
