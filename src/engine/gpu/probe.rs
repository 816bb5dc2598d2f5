//! Small kernels that check one twin function at a time on the device (used by the tests): here,
//! the noise generator.

use super::shader::shader_source;
use super::{EngineError, GpuEngine};
use wgpu::util::DeviceExt;

/// The kernel: for each (seed, instance, step, stream) key, the two noise words and the Gaussian pair.
const NOISE_KERNEL: &str = r#"
struct Key { seed: u32, instance_id: u32, step: u32, stream: u32 }
@group(1) @binding(0) var<storage, read> keys: array<Key>;
@group(1) @binding(1) var<storage, read_write> out: array<u32>;

@compute @workgroup_size(64)
fn noise_probe(@builtin(global_invocation_id) gid: vec3<u32>) {
    let n = gid.x;
    if (n >= arrayLength(&keys)) {
        return;
    }
    let k = keys[n];
    let w = noise_words(k.seed, k.instance_id, k.step, k.stream);
    let g = gauss_pair(k.seed, k.instance_id, k.step, k.stream);
    out[4u * n] = w.x;
    out[4u * n + 1u] = w.y;
    out[4u * n + 2u] = bitcast<u32>(g.x);
    out[4u * n + 3u] = bitcast<u32>(g.y);
}
"#;

/// What the device computed for one key: the two words and the Gaussian pair.
pub struct NoiseSample {
    pub words: (u32, u32),
    pub gauss: (f32, f32),
}

impl GpuEngine {
    /// Runs the noise generator of `shaders/sensors.wgsl` on the device for each key.
    pub fn noise_on_device(&self, keys: &[[u32; 4]]) -> Result<Vec<NoiseSample>, EngineError> {
        let dev = &self.device;
        let mut src = shader_source();
        src.push_str(NOISE_KERNEL);
        let scope = dev.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("noise probe"),
            source: wgpu::ShaderSource::Wgsl(src.into()),
        });
        let pipeline = dev.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("noise probe"),
            layout: None,
            module: &module,
            entry_point: Some("noise_probe"),
            compilation_options: Default::default(),
            cache: None,
        });
        let flat: Vec<u32> = keys.iter().flatten().copied().collect();
        let key_buf = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("keys"),
            contents: bytemuck::cast_slice(&flat),
            usage: wgpu::BufferUsages::STORAGE,
        });
        let size = (keys.len() * 16) as u64;
        let out = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("noise out"),
            size,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let read = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("noise readback"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind = dev.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("noise probe"),
            layout: &pipeline.get_bind_group_layout(1),
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: key_buf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: out.as_entire_binding() },
            ],
        });
        let mut enc = dev.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(&pipeline);
            pass.set_bind_group(1, &bind, &[]);
            pass.dispatch_workgroups((keys.len() as u32).div_ceil(64), 1, 1);
        }
        enc.copy_buffer_to_buffer(&out, 0, &read, 0, size);
        self.queue.submit([enc.finish()]);
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(EngineError::Gpu { during: "noise probe".into(), message: e.to_string() });
        }
        let words: Vec<u32> = bytemuck::pod_collect_to_vec(&self.read_buffer(&read, "noise")?);
        Ok(words
            .chunks(4)
            .map(|w| NoiseSample { words: (w[0], w[1]), gauss: (f32::from_bits(w[2]), f32::from_bits(w[3])) })
            .collect())
    }
}
