//! The viewport's pipelines and targets. Created once and kept in egui_wgpu's
//! `callback_resources`; each frame a small `ViewportCallback` carries the scene's
//! vertices and camera. `prepare` renders into an offscreen multisampled colour +
//! depth target (egui's own pass has no depth buffer) and `paint` composites the
//! resolved image into egui's pass. The split view draws one callback per pane; each
//! pane has its own uniforms, vertex buffers and targets (all panes' `prepare` run
//! before any `paint`), the pipelines are shared.

use super::scene::{LineVertex, LitVertex, SceneGeometry};
use eframe::egui_wgpu::{self, wgpu};
use glam::{Mat4, Vec3};
use std::sync::Arc;

pub const SAMPLE_COUNT: u32 = 4;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
const SCENE_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
pub const BACKGROUND: wgpu::Color = wgpu::Color {
    r: 0.045,
    g: 0.047,
    b: 0.055,
    a: 1.0,
};

pub const SCENE_WGSL: &str = include_str!("../../../../shaders/scene.wgsl");
pub const COMPOSITE_WGSL: &str = include_str!("../../../../shaders/composite.wgsl");

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct FrameUniform {
    clip_from_world: [[f32; 4]; 4],
    light_dir: [f32; 4],
}

struct Targets {
    size: [u32; 2],
    msaa: wgpu::TextureView,
    depth: wgpu::TextureView,
    resolved: wgpu::TextureView,
    composite_bind: wgpu::BindGroup,
}

/// What one pane of the viewport draws with: its camera's uniforms, its vertices and
/// its offscreen targets.
struct PaneGpu {
    frame_buffer: wgpu::Buffer,
    frame_bind: wgpu::BindGroup,
    lit_vertices: Option<(wgpu::Buffer, u64)>,
    line_vertices: Option<(wgpu::Buffer, u64)>,
    overlay_vertices: Option<(wgpu::Buffer, u64)>,
    lit_count: u32,
    line_count: u32,
    overlay_count: u32,
    targets: Option<Targets>,
}

/// GPU state of the viewport; lives in `callback_resources`.
pub struct ViewportRenderer {
    lit_pipeline: wgpu::RenderPipeline,
    line_pipeline: wgpu::RenderPipeline,
    overlay_pipeline: wgpu::RenderPipeline,
    composite_pipeline: wgpu::RenderPipeline,
    frame_layout: wgpu::BindGroupLayout,
    composite_layout: wgpu::BindGroupLayout,
    composite_params: wgpu::Buffer,
    sampler: wgpu::Sampler,
    panes: Vec<PaneGpu>,
}

fn vertex_layout<'a>(
    stride: usize,
    attributes: &'a [wgpu::VertexAttribute],
) -> wgpu::VertexBufferLayout<'a> {
    wgpu::VertexBufferLayout {
        array_stride: stride as u64,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes,
    }
}

impl ViewportRenderer {
    /// Builds the pipelines for egui's target format and stores them in the render
    /// state's callback resources.
    pub fn install(render_state: &egui_wgpu::RenderState) {
        let renderer = ViewportRenderer::new(&render_state.device, render_state.target_format);
        render_state
            .renderer
            .write()
            .callback_resources
            .insert(renderer);
    }

    pub fn new(device: &wgpu::Device, target_format: wgpu::TextureFormat) -> ViewportRenderer {
        let scene_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("scene.wgsl"),
            source: wgpu::ShaderSource::Wgsl(SCENE_WGSL.into()),
        });
        let composite_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("composite.wgsl"),
            source: wgpu::ShaderSource::Wgsl(COMPOSITE_WGSL.into()),
        });
        let frame_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("viewport frame"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let scene_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("viewport scene"),
            bind_group_layouts: &[Some(&frame_layout)],
            immediate_size: 0,
        });
        let lit_attributes =
            wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x4];
        let line_attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x4];
        let scene_pipeline = |label: &str,
                              vs: &str,
                              fs: &str,
                              layout: wgpu::VertexBufferLayout,
                              topology: wgpu::PrimitiveTopology,
                              x_ray: bool| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&scene_layout),
                vertex: wgpu::VertexState {
                    module: &scene_module,
                    entry_point: Some(vs),
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                    buffers: &[Some(layout)],
                },
                primitive: wgpu::PrimitiveState {
                    topology,
                    cull_mode: None,
                    ..wgpu::PrimitiveState::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(!x_ray),
                    depth_compare: Some(if x_ray {
                        wgpu::CompareFunction::Always
                    } else {
                        wgpu::CompareFunction::LessEqual
                    }),
                    stencil: wgpu::StencilState::default(),
                    bias: wgpu::DepthBiasState::default(),
                }),
                multisample: wgpu::MultisampleState {
                    count: SAMPLE_COUNT,
                    ..wgpu::MultisampleState::default()
                },
                fragment: Some(wgpu::FragmentState {
                    module: &scene_module,
                    entry_point: Some(fs),
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: SCENE_FORMAT,
                        blend: Some(wgpu::BlendState::ALPHA_BLENDING),
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let lit_pipeline = scene_pipeline(
            "viewport lit",
            "vs_lit",
            "fs_lit",
            vertex_layout(std::mem::size_of::<LitVertex>(), &lit_attributes),
            wgpu::PrimitiveTopology::TriangleList,
            false,
        );
        let overlay_pipeline = scene_pipeline(
            "viewport overlay",
            "vs_lit",
            "fs_lit",
            vertex_layout(std::mem::size_of::<LitVertex>(), &lit_attributes),
            wgpu::PrimitiveTopology::TriangleList,
            true,
        );
        let line_pipeline = scene_pipeline(
            "viewport lines",
            "vs_line",
            "fs_line",
            vertex_layout(std::mem::size_of::<LineVertex>(), &line_attributes),
            wgpu::PrimitiveTopology::LineList,
            false,
        );

        let composite_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("viewport composite"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
            ],
        });
        let composite_pipeline_layout =
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("viewport composite"),
                bind_group_layouts: &[Some(&composite_layout)],
                immediate_size: 0,
            });
        let composite_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("viewport composite"),
            layout: Some(&composite_pipeline_layout),
            vertex: wgpu::VertexState {
                module: &composite_module,
                entry_point: Some("vs_main"),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: None,
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &composite_module,
                entry_point: Some("fs_main"),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: target_format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let composite_params = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("viewport composite params"),
            size: 16,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: true,
        });
        let decode = if target_format.is_srgb() { 1.0f32 } else { 0.0 };
        if let Ok(mut range) = composite_params.slice(..).get_mapped_range_mut() {
            range.copy_from_slice(bytemuck::cast_slice(&[decode, 0.0, 0.0, 0.0]));
        }
        composite_params.unmap();
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("viewport composite"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..wgpu::SamplerDescriptor::default()
        });
        ViewportRenderer {
            lit_pipeline,
            line_pipeline,
            overlay_pipeline,
            composite_pipeline,
            frame_layout,
            composite_layout,
            composite_params,
            sampler,
            panes: Vec::new(),
        }
    }

    /// Pane `index`'s buffers, made on its first frame.
    fn pane(&mut self, device: &wgpu::Device, index: usize) -> &mut PaneGpu {
        while self.panes.len() <= index {
            let frame_buffer = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("viewport frame"),
                size: std::mem::size_of::<FrameUniform>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let frame_bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("viewport frame"),
                layout: &self.frame_layout,
                entries: &[wgpu::BindGroupEntry {
                    binding: 0,
                    resource: frame_buffer.as_entire_binding(),
                }],
            });
            self.panes.push(PaneGpu {
                frame_buffer,
                frame_bind,
                lit_vertices: None,
                line_vertices: None,
                overlay_vertices: None,
                lit_count: 0,
                line_count: 0,
                overlay_count: 0,
                targets: None,
            });
        }
        &mut self.panes[index]
    }

    fn ensure_targets(&mut self, device: &wgpu::Device, index: usize, size: [u32; 2]) {
        if self.panes[index]
            .targets
            .as_ref()
            .is_some_and(|t| t.size == size)
        {
            return;
        }
        let texture = |label: &str, format, samples, usage| {
            device
                .create_texture(&wgpu::TextureDescriptor {
                    label: Some(label),
                    size: wgpu::Extent3d {
                        width: size[0],
                        height: size[1],
                        depth_or_array_layers: 1,
                    },
                    mip_level_count: 1,
                    sample_count: samples,
                    dimension: wgpu::TextureDimension::D2,
                    format,
                    usage,
                    view_formats: &[],
                })
                .create_view(&wgpu::TextureViewDescriptor::default())
        };
        let attachment = wgpu::TextureUsages::RENDER_ATTACHMENT;
        let msaa = texture("viewport msaa", SCENE_FORMAT, SAMPLE_COUNT, attachment);
        let depth = texture("viewport depth", DEPTH_FORMAT, SAMPLE_COUNT, attachment);
        let resolved = texture(
            "viewport resolved",
            SCENE_FORMAT,
            1,
            attachment | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        let composite_bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("viewport composite"),
            layout: &self.composite_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(&resolved),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::Sampler(&self.sampler),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: self.composite_params.as_entire_binding(),
                },
            ],
        });
        self.panes[index].targets = Some(Targets {
            size,
            msaa,
            depth,
            resolved,
            composite_bind,
        });
    }

    /// Uploads `data`, growing the buffer (to the next power of two) when it is full.
    fn upload(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        slot: &mut Option<(wgpu::Buffer, u64)>,
        data: &[u8],
        label: &str,
    ) {
        if data.is_empty() {
            return;
        }
        let needed = data.len() as u64;
        if slot.as_ref().is_none_or(|(_, cap)| *cap < needed) {
            let cap = needed.next_power_of_two().max(4096);
            let buffer = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: cap,
                usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            *slot = Some((buffer, cap));
        }
        if let Some((buffer, _)) = slot {
            queue.write_buffer(buffer, 0, data);
        }
    }

    /// Renders one frame's scene into the offscreen target.
    pub fn render(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        view: &ViewportCallback,
    ) {
        let (geometry, clip_from_world, light_dir) =
            (&*view.geometry, view.clip_from_world, view.light_dir);
        let size = [
            view.size_px[0].clamp(1, 8192),
            view.size_px[1].clamp(1, 8192),
        ];
        self.pane(device, view.pane);
        self.ensure_targets(device, view.pane, size);
        let pane = &mut self.panes[view.pane];
        let frame = FrameUniform {
            clip_from_world: clip_from_world.to_cols_array_2d(),
            light_dir: light_dir.extend(0.0).into(),
        };
        queue.write_buffer(&pane.frame_buffer, 0, bytemuck::bytes_of(&frame));
        let lit: &[u8] = bytemuck::cast_slice(&geometry.lit);
        let lines: &[u8] = bytemuck::cast_slice(&geometry.lines);
        Self::upload(device, queue, &mut pane.lit_vertices, lit, "viewport lit");
        Self::upload(
            device,
            queue,
            &mut pane.line_vertices,
            lines,
            "viewport lines",
        );
        let overlay: &[u8] = bytemuck::cast_slice(&geometry.overlay);
        Self::upload(
            device,
            queue,
            &mut pane.overlay_vertices,
            overlay,
            "viewport overlay",
        );
        pane.lit_count = geometry.lit.len() as u32;
        pane.line_count = geometry.lines.len() as u32;
        pane.overlay_count = geometry.overlay.len() as u32;
        let pane = &self.panes[view.pane];
        let Some(targets) = &pane.targets else { return };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("viewport scene"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &targets.msaa,
                depth_slice: None,
                resolve_target: Some(&targets.resolved),
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(BACKGROUND),
                    store: wgpu::StoreOp::Discard,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &targets.depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(0, &pane.frame_bind, &[]);
        if let (Some((buffer, _)), true) = (&pane.line_vertices, pane.line_count > 0) {
            pass.set_pipeline(&self.line_pipeline);
            pass.set_vertex_buffer(0, buffer.slice(..));
            pass.draw(0..pane.line_count, 0..1);
        }
        if let (Some((buffer, _)), true) = (&pane.lit_vertices, pane.lit_count > 0) {
            pass.set_pipeline(&self.lit_pipeline);
            pass.set_vertex_buffer(0, buffer.slice(..));
            pass.draw(0..pane.lit_count, 0..1);
        }
        if let (Some((buffer, _)), true) = (&pane.overlay_vertices, pane.overlay_count > 0) {
            pass.set_pipeline(&self.overlay_pipeline);
            pass.set_vertex_buffer(0, buffer.slice(..));
            pass.draw(0..pane.overlay_count, 0..1);
        }
    }

    fn composite(&self, pane: usize, pass: &mut wgpu::RenderPass<'static>) {
        let Some(targets) = self.panes.get(pane).and_then(|p| p.targets.as_ref()) else {
            return;
        };
        pass.set_pipeline(&self.composite_pipeline);
        pass.set_bind_group(0, &targets.composite_bind, &[]);
        pass.draw(0..3, 0..1);
    }
}

/// One frame's viewport: what to draw and from where.
pub struct ViewportCallback {
    /// Which pane of the viewport (0 for a single view): its own buffers and targets.
    pub pane: usize,
    pub geometry: Arc<SceneGeometry>,
    pub clip_from_world: Mat4,
    pub light_dir: Vec3,
    pub size_px: [u32; 2],
}

impl egui_wgpu::CallbackTrait for ViewportCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen_descriptor: &egui_wgpu::ScreenDescriptor,
        egui_encoder: &mut wgpu::CommandEncoder,
        callback_resources: &mut egui_wgpu::CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        if let Some(renderer) = callback_resources.get_mut::<ViewportRenderer>() {
            renderer.render(device, queue, egui_encoder, self);
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: eframe::egui::PaintCallbackInfo,
        render_pass: &mut wgpu::RenderPass<'static>,
        callback_resources: &egui_wgpu::CallbackResources,
    ) {
        if let Some(renderer) = callback_resources.get::<ViewportRenderer>() {
            renderer.composite(self.pane, render_pass);
        }
    }
}
