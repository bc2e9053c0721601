//! The memory budget: what a render would allocate is estimated before it is allocated,
//! and refused with a clear error when it would not fit (docs/design.md §13). The budget
//! is 80 % of the memory the system reports available, or what `--max-memory GB` says.

/// Bytes a DEM cell costs while it is rendered: the decoded f32 (4), the elevation the
/// heightfield keeps (4, the decode buffer moves into it), its gradient (8), the tracer's
/// pyramid (8/3) and slack for decoding (about 1).
pub const BYTES_PER_DEM_CELL: u64 = 20;

/// Bytes a layer texel costs: perturbation (dx, dy) 8, modulation 4, the sampled data 4.
pub const BYTES_PER_LAYER_TEXEL: u64 = 16;

/// Bytes a mesh triangle costs while it is rendered on the CPU: its indices, its share
/// of the vertices and their frames, and the BVH build (measured: a generated sphere of
/// 8.4 M triangles peaks at 2.6 GB).
pub const BYTES_PER_MESH_TRIANGLE: u64 = 320;

/// Bytes a float image pixel costs (linear RGBA f32).
pub const BYTES_PER_PIXEL: u64 = 16;

/// Memory this process may still take, bytes: the least of what the system reports
/// available (`MemAvailable` in /proc/meminfo; 8 GiB where it cannot be read), the room
/// left under its control group's limit (cgroup v2 `memory.max - memory.current`, or
/// v1's `limit_in_bytes - usage_in_bytes`) and under its address-space limit (`ulimit
/// -v`: `Max address space` in /proc/self/limits less `VmSize`). A container or a
/// `ulimit` smaller than the machine is then what the budget sees, and an allocation
/// past it is refused before it is tried (the allocator would abort the process).
pub fn available() -> u64 {
    let system = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| kb_field(&t, "MemAvailable:"))
        .unwrap_or(8 << 30);
    [Some(system), cgroup_room(), address_space_room()]
        .into_iter()
        .flatten()
        .min()
        .unwrap_or(system)
}

/// The `NAME: N kB` field of a /proc text, bytes.
fn kb_field(text: &str, name: &str) -> Option<u64> {
    text.lines()
        .find(|l| l.starts_with(name))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|kb| kb.parse::<u64>().ok())
        .map(|kb| kb * 1024)
}

/// A file holding one number of bytes ("max": none).
fn bytes_in(path: &str) -> Option<u64> {
    std::fs::read_to_string(path).ok()?.trim().parse().ok()
}

/// Room under this process's memory control group's limit, bytes, where it has one.
fn cgroup_room() -> Option<u64> {
    let (limit, used) = match bytes_in("/sys/fs/cgroup/memory.max") {
        Some(l) => (l, bytes_in("/sys/fs/cgroup/memory.current")?),
        None => (
            bytes_in("/sys/fs/cgroup/memory/memory.limit_in_bytes")?,
            bytes_in("/sys/fs/cgroup/memory/memory.usage_in_bytes")?,
        ),
    };
    // v1 reports "no limit" as a page-rounded i64::MAX
    (limit < 1 << 60).then(|| limit.saturating_sub(used))
}

/// Room under this process's address-space limit (`ulimit -v`), bytes, where it has one.
fn address_space_room() -> Option<u64> {
    let limits = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = limits.lines().find(|l| l.starts_with("Max address space"))?;
    let soft: u64 = line.split_whitespace().nth(3)?.parse().ok()?;
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let size = kb_field(&status, "VmSize:")?;
    Some(soft.saturating_sub(size))
}

/// The budget in bytes: `max_gb` GB when given, else 80 % of [`available`].
pub fn budget(max_gb: Option<f64>) -> u64 {
    match max_gb {
        Some(gb) => (gb * 1e9) as u64,
        None => available() / 5 * 4,
    }
}

/// This process's peak resident memory so far, bytes (Linux `VmHWM`; `None` elsewhere).
pub fn peak_resident() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let kb: u64 = s
        .lines()
        .find(|l| l.starts_with("VmHWM:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()?;
    Some(kb * 1024)
}

/// This process's CPU time so far, seconds: user plus system, every thread's
/// (`getrusage(RUSAGE_SELF)`, what `time` reports); `None` where it is not available.
pub fn process_cpu_seconds() -> Option<f64> {
    #[cfg(unix)]
    {
        // SAFETY: getrusage writes the struct it is given and nothing else
        let mut u: libc::rusage = unsafe { std::mem::zeroed() };
        if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } != 0 {
            return None;
        }
        let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
        Some(s(u.ru_utime) + s(u.ru_stime))
    }
    #[cfg(not(unix))]
    {
        None
    }
}

/// A clock of the calling thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`): what a stage
/// cost that thread, without the time it was not running (a busy machine's wall time
/// counted it, and the stages summed past the process's CPU seconds). Wall time where
/// the clock is not available.
pub struct ThreadCpu {
    start: Option<f64>,
    wall: std::time::Instant,
}

impl ThreadCpu {
    /// Starts the clock now.
    pub fn start() -> ThreadCpu {
        ThreadCpu {
            start: thread_cpu_seconds(),
            wall: std::time::Instant::now(),
        }
    }

    /// The calling thread's CPU time since [`ThreadCpu::start`] (call it on the same
    /// thread).
    pub fn elapsed(&self) -> std::time::Duration {
        match (self.start, thread_cpu_seconds()) {
            (Some(a), Some(b)) if b >= a => std::time::Duration::from_secs_f64(b - a),
            _ => self.wall.elapsed(),
        }
    }
}

/// The calling thread's CPU time, seconds; `None` where it is not available.
fn thread_cpu_seconds() -> Option<f64> {
    #[cfg(unix)]
    {
        let mut t: libc::timespec = unsafe { std::mem::zeroed() };
        // SAFETY: clock_gettime writes the struct it is given and nothing else
        if unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) } != 0 {
            return None;
        }
        Some(t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9)
    }
    #[cfg(not(unix))]
    {
        None
    }
}

/// Gigabytes, for messages.
pub fn gb(bytes: u64) -> f64 {
    bytes as f64 / 1e9
}

/// A byte count for messages: GB with three significant digits, MB or kB below 1 GB.
pub fn size_text(bytes: u64) -> String {
    let b = bytes as f64;
    let (v, unit) = if b >= 1e9 {
        (b / 1e9, "GB")
    } else if b >= 1e6 {
        (b / 1e6, "MB")
    } else {
        (b / 1e3, "kB")
    };
    if v >= 100.0 {
        format!("{v:.0} {unit}")
    } else if v >= 10.0 {
        format!("{v:.1} {unit}")
    } else {
        format!("{v:.2} {unit}")
    }
}

/// `Err` (the message to show) when `parts` (what, bytes) add up to more than `budget`
/// (from `--max-memory` when `given`).
pub fn check(parts: &[(&str, u64)], budget: u64, given: bool) -> Result<(), String> {
    let total: u64 = parts.iter().map(|p| p.1).fold(0, u64::saturating_add);
    if total <= budget {
        return Ok(());
    }
    let list: Vec<String> = parts
        .iter()
        .filter(|p| p.1 > 0)
        .map(|(what, b)| format!("{what} {}", size_text(*b)))
        .collect();
    let why = if given {
        "set by --max-memory"
    } else {
        "80 % of the memory available; --max-memory GB sets it"
    };
    Err(format!(
        "needs about {} ({}), more than the {} memory budget ({why})",
        size_text(total),
        list.join(", "),
        size_text(budget)
    ))
}
