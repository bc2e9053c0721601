//! The wgpu device a render runs on: the adapter's capabilities checked and turned into
//! the formats the renderer uses, and wgpu's errors (validation, out of memory, device
//! loss) caught and handed back as drape errors instead of wgpu's default panic.

use std::sync::{Arc, Mutex};

use crate::error::{Error, Result};

/// What the renderer uses, chosen from what the adapter reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Capabilities {
    /// The offscreen colour target: `Rgba32Float` where the adapter can render to it,
    /// else `Rgba32Uint` holding the very same f32 bits (the shaders' `fs_bits` entry
    /// points bitcast them), which every adapter renders: wgpu's GL backend on llvmpipe
    /// has no renderable 32-bit float format. Readback is byte-identical either way.
    pub color_format: wgpu::TextureFormat,
}

impl Capabilities {
    /// The formats and limits `adapter` gives the renderer, or what it lacks, naming the
    /// adapter and its backend.
    pub fn of(adapter: &wgpu::Adapter) -> std::result::Result<Capabilities, String> {
        let info = adapter.get_info();
        let lacks = |what: String| {
            format!(
                "the adapter {} ({:?} backend) cannot render drape's scenes: it lacks {what}",
                info.name, info.backend
            )
        };
        let usages = |f: wgpu::TextureFormat| adapter.get_texture_format_features(f).allowed_usages;
        let renders = |f| usages(f).contains(wgpu::TextureUsages::RENDER_ATTACHMENT);
        let color_format = [wgpu::TextureFormat::Rgba32Float, wgpu::TextureFormat::Rgba32Uint]
            .into_iter()
            .find(|&f| renders(f) && usages(f).contains(wgpu::TextureUsages::COPY_SRC))
            .ok_or_else(|| lacks("a renderable, copyable Rgba32Float or Rgba32Uint format".into()))?;
        if !renders(wgpu::TextureFormat::Depth32Float) {
            return Err(lacks("a Depth32Float depth target".into()));
        }
        for f in [
            wgpu::TextureFormat::R32Float,
            wgpu::TextureFormat::Rg32Float,
            wgpu::TextureFormat::Rgba32Float,
        ] {
            if !usages(f).contains(wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST) {
                return Err(lacks(format!("{f:?} textures")));
            }
        }
        let downlevel = adapter.get_downlevel_capabilities();
        if !downlevel.flags.contains(wgpu::DownlevelFlags::FRAGMENT_STORAGE) {
            return Err(lacks("storage buffers in fragment shaders (the colour tables)".into()));
        }
        let limits = adapter.limits();
        let need = super::MAX_LAYERS as u32 + 3;
        if limits.max_sampled_textures_per_shader_stage < need {
            return Err(lacks(format!(
                "{need} sampled textures in a fragment shader (it allows {})",
                limits.max_sampled_textures_per_shader_stage
            )));
        }
        if limits.max_storage_buffers_per_shader_stage < 1 {
            return Err(lacks("a storage buffer in a fragment shader".into()));
        }
        Ok(Capabilities { color_format })
    }

    /// The fragment entry point that writes [`Self::color_format`]: `fs` for floats,
    /// `fs_bits` for their bits in a `Rgba32Uint` target.
    pub fn fragment_entry(&self) -> &'static str {
        if self.color_format == wgpu::TextureFormat::Rgba32Uint {
            "fs_bits"
        } else {
            "fs"
        }
    }
}

/// A device to render with.
pub struct GpuContext {
    /// The wgpu device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// What the adapter is (name, backend, device type).
    pub info: wgpu::AdapterInfo,
    /// The formats chosen from its capabilities.
    pub caps: Capabilities,
    /// Errors wgpu raised outside an error scope, and a device loss: what
    /// [`GpuContext::checked`] hands back.
    errors: Arc<Mutex<Vec<String>>>,
}

impl GpuContext {
    /// Opens the first adapter wgpu finds (`WGPU_BACKEND=vulkan|gl` picks a backend);
    /// `Err` says why there is none, or what the one found lacks.
    /// Without `WGPU_BACKEND`, the native backends (Vulkan, Metal, DX12) are tried first
    /// and GL only where they find nothing: probing EGL costs time and, without
    /// `XDG_RUNTIME_DIR`, makes Wayland print an error.
    pub fn new() -> std::result::Result<GpuContext, String> {
        let from_env = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        let tries = if std::env::var_os("WGPU_BACKEND").is_some() {
            vec![from_env.backends]
        } else {
            vec![wgpu::Backends::PRIMARY, wgpu::Backends::GL]
        };
        let mut why = String::new();
        for backends in tries {
            let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
                backends,
                ..wgpu::InstanceDescriptor::new_without_display_handle_from_env()
            });
            match pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                ..Default::default()
            })) {
                Ok(adapter) => return Self::open(&adapter, "drape"),
                Err(e) => why = e.to_string(),
            }
        }
        Err(format!("no GPU adapter: {why}"))
    }

    /// Opens a device on `adapter` with the adapter's own limits; `Err` says why not
    /// (a capability it lacks, or the device request's failure).
    pub fn open(adapter: &wgpu::Adapter, label: &str) -> std::result::Result<GpuContext, String> {
        let info = adapter.get_info();
        let caps = Capabilities::of(adapter)?;
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some(label),
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|e| format!("cannot open {}: {e}", info.name))?;
        let errors = Arc::new(Mutex::new(Vec::new()));
        let sink = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut v) = sink.lock() {
                v.push(e.to_string());
            }
        }));
        let sink = errors.clone();
        device.set_device_lost_callback(move |reason, message| {
            if let Ok(mut v) = sink.lock() {
                v.push(format!("the GPU device was lost ({reason:?}): {message}"));
            }
        });
        Ok(GpuContext {
            device,
            queue,
            info,
            caps,
            errors,
        })
    }

    /// One line describing the adapter.
    pub fn describe(&self) -> String {
        format!(
            "{} ({:?}, {:?}{})",
            self.info.name,
            self.info.backend,
            self.info.device_type,
            if self.info.driver.is_empty() {
                String::new()
            } else {
                format!(", {} {}", self.info.driver, self.info.driver_info)
            }
        )
    }

    /// Runs `work` on this device with wgpu's validation, out-of-memory and internal
    /// errors caught: any that it raises, and any raised since the last check outside a
    /// scope (a device loss among them), become [`Error::Device`] naming the adapter.
    pub fn checked<T>(&self, work: impl FnOnce() -> Result<T>) -> Result<T> {
        // a device lost (or an error raised) since the last check stops the work before
        // it starts: some wgpu calls panic on a lost device instead of reporting it
        let _ = self.device.poll(wgpu::PollType::Poll);
        self.failed(Vec::new())?;
        let scopes = [
            self.device.push_error_scope(wgpu::ErrorFilter::Internal),
            self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory),
            self.device.push_error_scope(wgpu::ErrorFilter::Validation),
        ];
        let made = work();
        let mut caught: Vec<String> = Vec::new();
        for scope in scopes.into_iter().rev() {
            if let Some(e) = pollster::block_on(scope.pop()) {
                caught.push(e.to_string());
            }
        }
        self.failed(caught)?;
        made
    }

    /// `Err` naming `caught` and the errors raised outside a scope since the last check
    /// (which it clears), where there are any.
    fn failed(&self, mut caught: Vec<String>) -> Result<()> {
        if let Ok(mut v) = self.errors.lock() {
            caught.append(&mut v);
        }
        if caught.is_empty() {
            return Ok(());
        }
        let what = caught
            .iter()
            .map(|e| e.split_whitespace().collect::<Vec<_>>().join(" "))
            .collect::<Vec<_>>()
            .join("; ");
        Err(Error::Device(format!("the GPU ({}) failed: {what}", self.describe())))
    }
}

/// The shader module `source` (named `name`, a file in `shaders/`) and a pipeline layout
/// with one bind group of `layout`: what every render pipeline here starts from.
pub fn shader_and_layout(
    device: &wgpu::Device,
    name: &str,
    source: &str,
    layout: &wgpu::BindGroupLayout,
) -> (wgpu::ShaderModule, wgpu::PipelineLayout) {
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(name),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(name),
        bind_group_layouts: &[Some(layout)],
        immediate_size: 0,
    });
    (module, pipeline_layout)
}
