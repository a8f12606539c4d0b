//! The one binary buffer of an exported file: each accessor gets its own tightly packed
//! bufferView, aligned to 4 bytes, with a target only for vertex and index data.

use serde_json::{json, Value};

pub const ARRAY_BUFFER: u32 = 34962;
pub const ELEMENT_ARRAY_BUFFER: u32 = 34963;

const FLOAT: u32 = 5126;
const UNSIGNED_SHORT: u32 = 5123;
const UNSIGNED_INT: u32 = 5125;

#[derive(Default)]
pub struct BinBuilder {
    pub bytes: Vec<u8>,
    pub views: Vec<Value>,
    pub accessors: Vec<Value>,
    /// The first accessor given a NaN or infinity (the exporter refuses to finish then).
    pub first_non_finite: Option<usize>,
}

fn type_name(dims: usize) -> &'static str {
    match dims {
        1 => "SCALAR",
        2 => "VEC2",
        3 => "VEC3",
        4 => "VEC4",
        _ => "MAT4",
    }
}

impl BinBuilder {
    fn view(
        &mut self,
        data: impl Iterator<Item = [u8; 4]>,
        len: usize,
        target: Option<u32>,
    ) -> usize {
        self.pad();
        let offset = self.bytes.len();
        self.bytes.reserve(len);
        for chunk in data {
            self.bytes.extend_from_slice(&chunk);
        }
        self.bytes.truncate(offset + len);
        let mut view = json!({ "buffer": 0, "byteOffset": offset, "byteLength": len });
        if let Some(t) = target {
            view["target"] = json!(t);
        }
        self.views.push(view);
        self.views.len() - 1
    }

    /// A bufferView of raw bytes (an embedded image), without a target.
    pub fn raw_view(&mut self, data: &[u8]) -> usize {
        let chunks = data.chunks(4).map(|c| {
            let mut word = [0u8; 4];
            word[..c.len()].copy_from_slice(c);
            word
        });
        self.view(chunks, data.len(), None)
    }

    /// Pads the buffer to a multiple of 4 bytes.
    pub fn pad(&mut self) {
        self.bytes.resize(self.bytes.len().next_multiple_of(4), 0);
    }

    fn accessor(&mut self, view: usize, component_type: u32, count: usize, dims: usize) -> usize {
        self.accessors.push(json!({
            "bufferView": view,
            "componentType": component_type,
            "count": count,
            "type": type_name(dims),
        }));
        self.accessors.len() - 1
    }

    /// FLOAT components, `dims` per element (1, 3, 4 or 16); with per-component min/max
    /// when `bounds`.
    pub fn floats(
        &mut self,
        values: &[f32],
        dims: usize,
        target: Option<u32>,
        bounds: bool,
    ) -> usize {
        let view = self.view(
            values.iter().map(|v| v.to_le_bytes()),
            values.len() * 4,
            target,
        );
        let index = self.accessor(view, FLOAT, values.len() / dims, dims);
        if self.first_non_finite.is_none() && values.iter().any(|v| !v.is_finite()) {
            self.first_non_finite = Some(index);
        }
        if bounds {
            let mut min = vec![f32::INFINITY; dims];
            let mut max = vec![f32::NEG_INFINITY; dims];
            for element in values.chunks_exact(dims) {
                for (k, &v) in element.iter().enumerate() {
                    min[k] = min[k].min(v);
                    max[k] = max[k].max(v);
                }
            }
            self.accessors[index]["min"] = json!(min);
            self.accessors[index]["max"] = json!(max);
        }
        index
    }

    /// UNSIGNED_SHORT components (vertex joints as VEC4, or indices as SCALAR).
    pub fn u16s(&mut self, values: &[u16], dims: usize, target: u32) -> usize {
        let pairs = values.chunks(2).map(|c| {
            let [a, b] = c[0].to_le_bytes();
            let [d, e] = c.get(1).copied().unwrap_or(0).to_le_bytes();
            [a, b, d, e]
        });
        let view = self.view(pairs, values.len() * 2, Some(target));
        self.accessor(view, UNSIGNED_SHORT, values.len() / dims, dims)
    }

    /// UNSIGNED_INT indices.
    pub fn u32_indices(&mut self, values: &[u32]) -> usize {
        let view = self.view(
            values.iter().map(|v| v.to_le_bytes()),
            values.len() * 4,
            Some(ELEMENT_ARRAY_BUFFER),
        );
        self.accessor(view, UNSIGNED_INT, values.len(), 1)
    }
}
