//! How much memory an input may take: the budget an image load is checked against
//! ([`eyeforge_imageio::LoadOptions::memory`]), so an image too large for the machine is refused
//! with a message instead of aborting the process on an allocation.

/// Bytes per image pixel that a segmentation and build need at their peak: `eyeforge bench
/// segment` measures 26.2 (a 4096 × 4096 slice, five structures; the resident peak of the whole
/// process over its size), rounded up for the figures of a build.
pub const BYTES_PER_PIXEL: u64 = 32;

/// The memory budget of an image load ([`eyeforge_imageio::LoadOptions::memory`]):
/// [`available_memory`] at [`BYTES_PER_PIXEL`]; `None` where it cannot be told.
pub fn memory_budget() -> Option<eyeforge_imageio::MemoryBudget> {
    available_memory().map(|available_bytes| eyeforge_imageio::MemoryBudget {
        available_bytes,
        bytes_per_pixel: BYTES_PER_PIXEL,
    })
}

/// Bytes this process can still allocate, as far as Linux tells: the least of the system's
/// `MemAvailable` (`/proc/meminfo`), the cgroup v2 limit less its current usage
/// (`/sys/fs/cgroup/memory.max`, `memory.current`) and the address-space limit (`ulimit -v`,
/// `/proc/self/limits`) less the process's current `VmSize`. `None` when none can be read
/// (another system).
pub fn available_memory() -> Option<u64> {
    let read = |p: &str| std::fs::read_to_string(p).ok();
    // "Key:   123 kB" lines of /proc files.
    let kb = |text: &str, key: &str| -> Option<u64> {
        let line = text.lines().find(|l| l.starts_with(key))?;
        let v: u64 = line[key.len()..].split_whitespace().next()?.parse().ok()?;
        Some(v.saturating_mul(1024))
    };
    let mut limits = Vec::new();
    if let Some(m) = read("/proc/meminfo").and_then(|t| kb(&t, "MemAvailable:")) {
        limits.push(m);
    }
    if let (Some(max), Some(cur)) = (
        read("/sys/fs/cgroup/memory.max").and_then(|t| t.trim().parse::<u64>().ok()),
        read("/sys/fs/cgroup/memory.current").and_then(|t| t.trim().parse::<u64>().ok()),
    ) {
        limits.push(max.saturating_sub(cur));
    }
    let address_space = read("/proc/self/limits").and_then(|t| {
        let line = t.lines().find(|l| l.starts_with("Max address space"))?;
        line["Max address space".len()..]
            .split_whitespace()
            .next()?
            .parse::<u64>()
            .ok()
    });
    if let (Some(lim), Some(size)) = (
        address_space,
        read("/proc/self/status").and_then(|t| kb(&t, "VmSize:")),
    ) {
        limits.push(lim.saturating_sub(size));
    }
    limits.into_iter().min()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On Linux the available memory is read, and it is positive and below the machine's total.
    #[cfg(target_os = "linux")]
    #[test]
    fn available_memory_is_read_on_linux() {
        let a = available_memory().expect("readable on Linux");
        let total: u64 = std::fs::read_to_string("/proc/meminfo")
            .unwrap()
            .lines()
            .find(|l| l.starts_with("MemTotal:"))
            .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
            .unwrap();
        assert!(a > 0 && a <= total * 1024, "{a} of {total} kB");
    }
}
