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

/// Memory the system reports available (`MemAvailable` in /proc/meminfo), bytes; 8 GiB
/// where it cannot be read.
pub fn available() -> u64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("MemAvailable:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<u64>().ok())
        })
        .map_or(8 << 30, |kb| kb * 1024)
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

/// Gigabytes, for messages.
pub fn gb(bytes: u64) -> f64 {
    bytes as f64 / 1e9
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
        .map(|(what, b)| format!("{what} {:.2} GB", gb(*b)))
        .collect();
    let why = if given {
        "set by --max-memory"
    } else {
        "80 % of the memory available; --max-memory GB sets it"
    };
    Err(format!(
        "needs about {:.2} GB ({}), more than the {:.2} GB memory budget ({why})",
        gb(total),
        list.join(", "),
        gb(budget)
    ))
}
