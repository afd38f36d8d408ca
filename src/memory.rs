//! The machine's memory: how much is free, so that big renders are split into passes and
//! impossible ones fail up front with a clear message instead of meeting the OOM killer; and
//! huge pages for the big arrays that traversal reads at random.

/// `MemAvailable` from `/proc/meminfo`, in bytes (`None` where there is no such file).
pub fn mem_available() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kb.checked_mul(1024)
}

/// Bytes as GiB with one decimal, for messages.
pub fn gib(bytes: u64) -> String {
    format!("{:.1} GiB", bytes as f64 / (1u64 << 30) as f64)
}

/// Arrays smaller than this keep ordinary pages: a huge page is 2 MiB, and the address
/// translations of a few of them stay cached anyway.
const HUGE_MIN_BYTES: usize = 8 << 20;

/// An empty vector with room for `n` values, its pages advised to be huge (see
/// [`clustray_sys::os::advise_huge_pages`]) before anything is written to them, when it holds at
/// least 8 MiB. Why: a ray reads a BVH of hundreds of MB at random, and with 4 KiB pages almost
/// every node and leaf load also misses the TLB (its reach is a few MB) and walks the page
/// table. Embree asks for huge pages for its own BVH; measured on a 3M-triangle scene with the
/// kernel's `madvise` policy, the BVH's single-ray walk ran 1.51 -> 1.87 Mrays/s (+24%) with them.
pub fn huge_vec<T>(n: usize) -> Vec<T> {
    let v: Vec<T> = Vec::with_capacity(n);
    let bytes = v.capacity().saturating_mul(std::mem::size_of::<T>());
    if bytes >= HUGE_MIN_BYTES {
        clustray_sys::os::advise_huge_pages(v.as_ptr().cast(), bytes);
    }
    v
}

/// `v`'s values moved into a [`huge_vec`] (a copy; `v` is freed), for arrays built by pushing.
pub fn into_huge<T: Copy>(v: Vec<T>) -> Vec<T> {
    if v.len().saturating_mul(std::mem::size_of::<T>()) < HUGE_MIN_BYTES {
        return v;
    }
    let mut h = huge_vec(v.len());
    h.extend_from_slice(&v);
    h
}

/// Gives `v` room for `n` values, on huge pages (as [`huge_vec`]) when it has to grow to
/// 8 MiB or more; its values move along. For buffers sized once per render and refilled.
pub fn reserve_huge<T>(v: &mut Vec<T>, n: usize) {
    if v.capacity() < n {
        let mut h = huge_vec(n);
        h.append(v);
        *v = h;
    }
}

/// Makes `v` `n` long (on huge pages as [`reserve_huge`]), the new values made by `make` on
/// every worker thread at once. Why: the first write to a fresh page costs the kernel's
/// clearing of it, and on the virtual machines measured that runs at under 1 GB/s; a render's
/// ~200 MB of buffers filled by one thread cost ~0.2 s of wall-clock time (BENCHMARKS.md,
/// "first touch"). Shrinking only truncates.
pub fn resize_parallel<T, F>(v: &mut Vec<T>, n: usize, make: F)
where
    T: Send,
    F: Fn() -> T + Sync + Send,
{
    use rayon::prelude::*;
    if v.len() >= n {
        v.truncate(n);
        return;
    }
    reserve_huge(v, n);
    let extra = n - v.len();
    v.par_extend(
        (0..extra)
            .into_par_iter()
            .with_min_len(1 << 14)
            .map(|_| make()),
    );
}

/// The kernel's transparent-huge-page policy: the bracketed word of
/// `/sys/kernel/mm/transparent_hugepage/enabled` (`always`, `madvise` or `never`); `None` where
/// the kernel has no such file. With `never` the arrays clustray advises stay on 4 KiB pages,
/// and big scenes trace ~20% slower (BENCHMARKS.md, "Fifth session on the EPYC").
pub fn huge_page_policy() -> Option<String> {
    let text = std::fs::read_to_string("/sys/kernel/mm/transparent_hugepage/enabled").ok()?;
    bracketed(&text).map(str::to_string)
}

/// The word between `[` and `]` in `text`.
fn bracketed(text: &str) -> Option<&str> {
    let (_, rest) = text.split_once('[')?;
    let (word, _) = rest.split_once(']')?;
    Some(word)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_policy_is_the_bracketed_word() {
        assert_eq!(bracketed("always [madvise] never\n"), Some("madvise"));
        assert_eq!(bracketed("[always] madvise never"), Some("always"));
        assert_eq!(bracketed("always madvise never"), None);
        if let Some(p) = huge_page_policy() {
            assert!(["always", "madvise", "never"].contains(&p.as_str()), "{p}");
        }
    }

    /// The `VmFlags` of the mapping holding `addr`, from `/proc/self/smaps` (`None` where there
    /// is no such file).
    fn vm_flags(addr: usize) -> Option<String> {
        let smaps = std::fs::read_to_string("/proc/self/smaps").ok()?;
        let mut inside = false;
        for line in smaps.lines() {
            let range = line
                .split_whitespace()
                .next()
                .and_then(|r| r.split_once('-'));
            if let Some((a, b)) = range {
                if let (Ok(a), Ok(b)) = (usize::from_str_radix(a, 16), usize::from_str_radix(b, 16))
                {
                    inside = a <= addr && addr < b;
                    continue;
                }
            }
            if inside {
                if let Some(flags) = line.strip_prefix("VmFlags:") {
                    return Some(flags.to_string());
                }
            }
        }
        None
    }

    #[test]
    fn parallel_resizes_fill_grow_and_truncate() {
        let mut v = vec![7u32; 3];
        resize_parallel(&mut v, 100_000, || 9);
        assert_eq!(v.len(), 100_000);
        assert_eq!(&v[..4], &[7, 7, 7, 9]);
        assert!(v[3..].iter().all(|&x| x == 9));
        resize_parallel(&mut v, 2, || 1);
        assert_eq!(v, vec![7, 7]);
    }

    #[test]
    fn big_buffers_are_advised_huge_and_keep_their_values() {
        let mut v: Vec<u64> = (0..1000).collect();
        reserve_huge(&mut v, 4 << 20); // 32 MiB
        assert!(v.capacity() >= 4 << 20);
        assert!(v.iter().copied().eq(0..1000), "values moved along");
        // Where the kernel has transparent huge pages, the mapping carries the advice ("hg").
        if std::path::Path::new("/sys/kernel/mm/transparent_hugepage/enabled").exists() {
            let mid = v.as_ptr() as usize + (16 << 20);
            let flags = vm_flags(mid).expect("smaps lists the buffer's mapping");
            assert!(
                flags.split_whitespace().any(|f| f == "hg"),
                "VmFlags:{flags}"
            );
        }
        let small: Vec<u8> = huge_vec(1 << 20);
        assert!(small.capacity() >= 1 << 20);
        let moved = into_huge((0..3u32).collect());
        assert_eq!(moved, vec![0, 1, 2]);
    }
}
