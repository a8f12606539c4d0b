//! Reading accessors: every range is checked against the bufferView and the buffer's
//! real length before anything is read, and all decoded data together is held to a
//! budget proportional to the input size.

use super::container::Buffers;
use super::Ctx;
use crate::import::ImportError;
use gltf::json;
use gltf::json::accessor::{ComponentType, Type};
use gltf::json::validation::Checked;
use std::cell::Cell;

/// Decoded bytes allowed per input byte (a u8 component decodes to a 4-byte f32 or u32).
const BUDGET_PER_INPUT_BYTE: usize = 8;
/// Decoded bytes always allowed, so small files with long animations still load.
const BUDGET_FLOOR_BYTES: usize = 128 * 1024 * 1024;

pub struct Reader<'a> {
    pub root: &'a json::Root,
    pub ctx: &'a Ctx<'a>,
    buffers: &'a Buffers<'a>,
    budget_left: Cell<usize>,
}

/// One accessor's components, `count × dims` values, element-major.
pub struct Decoded<T> {
    pub values: Vec<T>,
    pub dims: usize,
    pub count: usize,
}

impl<T> Decoded<T> {
    pub fn element(&self, i: usize) -> &[T] {
        &self.values[i * self.dims..(i + 1) * self.dims]
    }
}

/// How the integer components of an accessor are taken.
#[derive(Clone, Copy, PartialEq)]
pub enum Want {
    /// FLOAT, or normalised integers mapped to [0, 1] / [-1, 1].
    Floats,
    /// FLOAT only.
    FloatsOnly,
    /// Unsigned integers (indices, joint slots).
    Unsigned,
}

fn dims_of(t: Type) -> usize {
    match t {
        Type::Scalar => 1,
        Type::Vec2 => 2,
        Type::Vec3 => 3,
        Type::Vec4 | Type::Mat2 => 4,
        Type::Mat3 => 9,
        Type::Mat4 => 16,
    }
}

fn type_name(t: Type) -> &'static str {
    match t {
        Type::Scalar => "SCALAR",
        Type::Vec2 => "VEC2",
        Type::Vec3 => "VEC3",
        Type::Vec4 => "VEC4",
        Type::Mat2 => "MAT2",
        Type::Mat3 => "MAT3",
        Type::Mat4 => "MAT4",
    }
}

fn size_of(c: ComponentType) -> usize {
    match c {
        ComponentType::I8 | ComponentType::U8 => 1,
        ComponentType::I16 | ComponentType::U16 => 2,
        ComponentType::U32 | ComponentType::F32 => 4,
    }
}

/// One component as f64; `bytes` is exactly `size_of(c)` long.
fn component(bytes: &[u8], c: ComponentType, normalized: bool) -> f64 {
    let mut b = [0u8; 4];
    b[..bytes.len().min(4)].copy_from_slice(&bytes[..bytes.len().min(4)]);
    let v = match c {
        ComponentType::I8 => f64::from(b[0] as i8),
        ComponentType::U8 => f64::from(b[0]),
        ComponentType::I16 => f64::from(i16::from_le_bytes([b[0], b[1]])),
        ComponentType::U16 => f64::from(u16::from_le_bytes([b[0], b[1]])),
        ComponentType::U32 => f64::from(u32::from_le_bytes(b)),
        ComponentType::F32 => return f64::from(f32::from_le_bytes(b)),
    };
    if !normalized {
        return v;
    }
    match c {
        ComponentType::I8 => (v / 127.0).max(-1.0),
        ComponentType::U8 => v / 255.0,
        ComponentType::I16 => (v / 32767.0).max(-1.0),
        ComponentType::U16 => v / 65535.0,
        _ => v,
    }
}

/// A tightly packed or strided run of elements inside one buffer.
struct Run<'b> {
    data: &'b [u8],
    stride: usize,
}

impl<'a> Reader<'a> {
    pub fn new(
        root: &'a json::Root,
        buffers: &'a Buffers<'a>,
        ctx: &'a Ctx<'a>,
        input_bytes: usize,
    ) -> Self {
        let budget = input_bytes
            .saturating_mul(BUDGET_PER_INPUT_BYTE)
            .max(BUDGET_FLOOR_BYTES);
        Reader {
            root,
            ctx,
            buffers,
            budget_left: Cell::new(budget),
        }
    }

    /// Whether accessor `index` exists and has data of its own (a bufferView or sparse
    /// values); a Draco-compressed primitive's accessors have neither.
    pub fn has_data(&self, index: usize) -> bool {
        self.root
            .accessors
            .get(index)
            .is_some_and(|a| a.buffer_view.is_some() || a.sparse.is_some())
    }

    /// Reserves `bytes` of the decode budget, or fails naming `path`.
    pub fn charge(&self, path: &str, bytes: usize) -> Result<(), ImportError> {
        let left = self.budget_left.get();
        if bytes > left {
            return Err(self.ctx.err(
                path,
                format!("decoding needs {bytes} more bytes than this file's {left}-byte allowance (the data is out of proportion to the file size)"),
            ));
        }
        self.budget_left.set(left - bytes);
        Ok(())
    }

    /// Accessor `index` as `T`s, requiring one of the `types` and components `want`.
    pub fn read<T: Copy + Default>(
        &self,
        index: usize,
        types: &[Type],
        want: Want,
        convert: fn(f64) -> T,
    ) -> Result<Decoded<T>, ImportError> {
        let path = format!("/accessors/{index}");
        let acc = self
            .root
            .accessors
            .get(index)
            .ok_or_else(|| self.ctx.err(&path, "the accessor does not exist"))?;
        let (t, c) = self.kind(&path, acc, types, want)?;
        let dims = dims_of(t);
        let count = usize::try_from(acc.count.0).unwrap_or(usize::MAX);
        let total = count
            .checked_mul(dims)
            .ok_or_else(|| self.ctx.err(&path, "count overflows"))?;
        let csize = size_of(c);
        let mut values: Vec<T> = Vec::new();
        if let Some(view) = acc.buffer_view {
            let offset = acc.byte_offset.map_or(0, |o| o.0);
            let run = self.run(&path, view.value(), offset, count, csize * dims, true)?;
            self.charge(&path, total.saturating_mul(std::mem::size_of::<T>()))?;
            values.reserve_exact(total);
            for e in 0..count {
                let base = e * run.stride;
                for k in 0..dims {
                    let at = base + k * csize;
                    values.push(convert(component(
                        &run.data[at..at + csize],
                        c,
                        acc.normalized,
                    )));
                }
            }
        } else {
            // A sparse accessor without a bufferView starts from zeros (within the
            // decode budget, however large its declared count).
            if acc.sparse.is_none() {
                return Err(self.ctx.err(&path, "expected a bufferView or sparse data"));
            }
            self.charge(&path, total.saturating_mul(std::mem::size_of::<T>()))?;
            values = vec![T::default(); total];
        }
        if let Some(sparse) = &acc.sparse {
            self.apply_sparse(
                &path,
                sparse,
                c,
                acc.normalized,
                dims,
                count,
                convert,
                &mut values,
            )?;
        }
        Ok(Decoded {
            values,
            dims,
            count,
        })
    }

    /// The accessor's type and component type, when they are among those wanted.
    fn kind(
        &self,
        path: &str,
        acc: &json::Accessor,
        types: &[Type],
        want: Want,
    ) -> Result<(Type, ComponentType), ImportError> {
        let (Checked::Valid(t), Checked::Valid(ct)) = (acc.type_, acc.component_type) else {
            return Err(self
                .ctx
                .err(path, "expected a valid type and componentType"));
        };
        let c = ct.0;
        if !types.contains(&t) {
            let names: Vec<_> = types.iter().map(|t| type_name(*t)).collect();
            return Err(self.ctx.err(
                path,
                format!(
                    "expected type {}, found {}",
                    names.join(" or "),
                    type_name(t)
                ),
            ));
        }
        let ok = match want {
            Want::FloatsOnly => c == ComponentType::F32,
            Want::Floats => c == ComponentType::F32 || acc.normalized,
            Want::Unsigned => {
                matches!(
                    c,
                    ComponentType::U8 | ComponentType::U16 | ComponentType::U32
                ) && !acc.normalized
            }
        };
        if !ok {
            let expected = match want {
                Want::FloatsOnly => "FLOAT components",
                Want::Floats => "FLOAT or normalised integer components",
                Want::Unsigned => "unsigned integer components that are not normalised",
            };
            return Err(self.ctx.err(
                path,
                format!(
                    "expected {expected}, found {c:?}{}",
                    if acc.normalized { " (normalised)" } else { "" }
                ),
            ));
        }
        Ok((t, c))
    }

    /// Floats of one accessor, which must all be finite.
    pub fn floats(
        &self,
        index: usize,
        types: &[Type],
        want: Want,
    ) -> Result<Decoded<f32>, ImportError> {
        let d = self.read(index, types, want, |v| v as f32)?;
        if let Some(i) = d.values.iter().position(|v| !v.is_finite()) {
            return Err(self.ctx.err(
                format!("/accessors/{index}"),
                format!("element {} has a non-finite value", i / d.dims),
            ));
        }
        Ok(d)
    }

    /// Unsigned integers of one scalar or vector accessor.
    pub fn unsigned(&self, index: usize, types: &[Type]) -> Result<Decoded<u32>, ImportError> {
        self.read(index, types, Want::Unsigned, |v| v as u32)
    }

    /// Checks `count` elements of `elem` bytes at `offset` in bufferView `view` (strided
    /// when `strided`) and returns them.
    fn run(
        &self,
        path: &str,
        view: usize,
        offset: u64,
        count: usize,
        elem: usize,
        strided: bool,
    ) -> Result<Run<'a>, ImportError> {
        let vpath = format!("/bufferViews/{view}");
        let v = self.root.buffer_views.get(view).ok_or_else(|| {
            self.ctx
                .err(path, format!("bufferView {view} does not exist"))
        })?;
        let buffer = v.buffer.value();
        let data = self.buffers.get(buffer).ok_or_else(|| {
            self.ctx
                .err(&vpath, format!("buffer {buffer} does not exist"))
        })?;
        let start = v.byte_offset.map_or(0, |o| o.0);
        let len = v.byte_length.0;
        let end = start.checked_add(len).filter(|&e| e <= data.len() as u64).ok_or_else(|| {
            self.ctx.err(&vpath, format!("bytes {start}..{start}+{len} lie outside buffer {buffer}, which has {} bytes", data.len()))
        })?;
        let view_data = &data[start as usize..end as usize];
        let stride = match v.byte_stride {
            Some(s) if strided && s.0 > 0 => s.0,
            _ => elem,
        };
        if stride < elem {
            return Err(self.ctx.err(
                &vpath,
                format!("byteStride {stride} is smaller than the {elem}-byte elements of {path}"),
            ));
        }
        let needed = match count {
            0 => Some(0),
            n => (n as u64 - 1)
                .checked_mul(stride as u64)
                .and_then(|b| b.checked_add(elem as u64))
                .and_then(|b| b.checked_add(offset)),
        };
        match needed {
            Some(n) if n <= len => Ok(Run {
                data: &view_data[offset.min(len) as usize..],
                stride,
            }),
            _ => Err(self.ctx.err(
                path,
                format!("{count} elements of {elem} bytes (stride {stride}) from byte {offset} do not fit in bufferView {view}, which has {len} bytes"),
            )),
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn apply_sparse<T: Copy>(
        &self,
        path: &str,
        sparse: &json::accessor::sparse::Sparse,
        c: ComponentType,
        normalized: bool,
        dims: usize,
        count: usize,
        convert: fn(f64) -> T,
        values: &mut [T],
    ) -> Result<(), ImportError> {
        let spath = format!("{path}/sparse");
        let n = usize::try_from(sparse.count.0).unwrap_or(usize::MAX);
        if n > count {
            return Err(self.ctx.err(
                &spath,
                format!("{n} sparse values for an accessor of {count} elements"),
            ));
        }
        let Checked::Valid(ic) = sparse.indices.component_type else {
            return Err(self.ctx.err(
                format!("{spath}/indices"),
                "expected an unsigned componentType",
            ));
        };
        let isize = size_of(ic.0);
        let indices = self.run(
            &spath,
            sparse.indices.buffer_view.value(),
            sparse.indices.byte_offset.0,
            n,
            isize,
            false,
        )?;
        let csize = size_of(c);
        let vals = self.run(
            &spath,
            sparse.values.buffer_view.value(),
            sparse.values.byte_offset.0,
            n,
            csize * dims,
            false,
        )?;
        for k in 0..n {
            let target = component(&indices.data[k * isize..(k + 1) * isize], ic.0, false) as usize;
            if target >= count {
                return Err(self.ctx.err(
                    format!("{spath}/indices"),
                    format!("index {target} is beyond the accessor's {count} elements"),
                ));
            }
            for d in 0..dims {
                let at = k * vals.stride + d * csize;
                values[target * dims + d] =
                    convert(component(&vals.data[at..at + csize], c, normalized));
            }
        }
        Ok(())
    }
}
