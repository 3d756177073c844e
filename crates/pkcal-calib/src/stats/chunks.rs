//! Fixed chunks of a long series, mapped on the thread pool with the `rayon` feature and on
//! this thread without it: the same chunks either way, so the results are the same bits.

/// Items per chunk.
pub(super) const CHUNK: usize = 16_384;

/// `f` of each consecutive chunk of `items`, in order. A series of one chunk stays on this
/// thread (waking the pool would cost more than it).
pub(super) fn map_chunks<T: Sync, R: Send>(items: &[T], f: impl Fn(&[T]) -> R + Sync) -> Vec<R> {
    if items.len() <= CHUNK {
        return vec![f(items)];
    }
    #[cfg(feature = "rayon")]
    {
        use rayon::prelude::*;
        items.par_chunks(CHUNK).map(&f).collect()
    }
    #[cfg(not(feature = "rayon"))]
    {
        items.chunks(CHUNK).map(f).collect()
    }
}
