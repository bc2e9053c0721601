//! The GPU renderer (wgpu, `shaders/drape.wgsl`): the surface rasterised at the same
//! sample positions as the CPU renderer's, shaded per fragment from the same per-layer
//! maps and heightfield with the same math (docs/design.md §7). Headless: renders to an
//! offscreen float target and reads it back.
//!
//! [`context`] opens the device, [`shared`] holds what Rust shares with the shaders,
//! [`upload`] builds a [`GpuScene`], [`draw`] renders it, [`readback`] reads it back and
//! [`view`] turns the camera into a clip transform.

pub mod context;
pub mod draw;
pub mod readback;
pub mod shared;
pub mod upload;
pub mod view;

pub use context::GpuContext;
pub use draw::{render, render_scene, time_frames};
pub use readback::{offscreen_targets, read_texture};
pub use shared::{GpuParams, LayerInfo, LightGpu, MAX_LAYERS, MAX_LIGHTS};
pub use upload::{GpuScene, SHADER};
pub use view::view_projection;
