//! The glTF container: the chunks of a GLB file, and the bytes of every buffer (the GLB
//! BIN chunk, an external file beside the .gltf, or a base64 data: URI).

use super::Ctx;
use crate::import::ImportError;
use base64::Engine as _;
use gltf::json;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

const GLB_HEADER_BYTES: usize = 12;
const CHUNK_JSON: u32 = 0x4E4F_534A;
const CHUNK_BIN: u32 = 0x004E_4942;

pub struct Parts<'a> {
    pub json: &'a [u8],
    pub bin: Option<&'a [u8]>,
}

fn u32_at(bytes: &[u8], offset: usize) -> Option<u32> {
    let b: [u8; 4] = bytes.get(offset..offset.checked_add(4)?)?.try_into().ok()?;
    Some(u32::from_le_bytes(b))
}

/// Splits a GLB file into its JSON and BIN chunks; any other input is taken as JSON.
pub fn split<'a>(bytes: &'a [u8], ctx: &Ctx) -> Result<Parts<'a>, ImportError> {
    if !bytes.starts_with(b"glTF") {
        return Ok(Parts {
            json: bytes,
            bin: None,
        });
    }
    let header_err = |m: String| ctx.err("GLB header", m);
    let (Some(version), Some(length)) = (u32_at(bytes, 4), u32_at(bytes, 8)) else {
        return Err(header_err(format!(
            "expected a 12-byte header, the file has {} bytes",
            bytes.len()
        )));
    };
    if version != 2 {
        return Err(header_err(format!(
            "expected GLB version 2, found {version}"
        )));
    }
    let length = length as usize;
    if length < GLB_HEADER_BYTES || length > bytes.len() {
        return Err(header_err(format!(
            "the header declares {length} bytes, but the file has {} (is it truncated?)",
            bytes.len()
        )));
    }
    let body = &bytes[..length];
    let mut chunks = Vec::new();
    let mut offset = GLB_HEADER_BYTES;
    while offset < length {
        let where_ = format!("GLB chunk {} at byte {offset}", chunks.len());
        let (Some(len), Some(kind)) = (u32_at(body, offset), u32_at(body, offset + 4)) else {
            return Err(ctx.err(
                where_,
                "expected an 8-byte chunk header; the file ends first",
            ));
        };
        let start = offset + 8;
        let Some(data) = start
            .checked_add(len as usize)
            .and_then(|end| body.get(start..end))
        else {
            return Err(ctx.err(
                where_,
                format!(
                    "the chunk declares {len} bytes but only {} remain",
                    length - start.min(length)
                ),
            ));
        };
        chunks.push((kind, data));
        offset = start + data.len().next_multiple_of(4);
    }
    match chunks.first() {
        Some(&(CHUNK_JSON, json)) => {
            let bin = chunks.get(1).filter(|c| c.0 == CHUNK_BIN).map(|c| c.1);
            Ok(Parts { json, bin })
        }
        _ => Err(ctx.err("GLB chunk 0", "expected the JSON chunk first")),
    }
}

/// The bytes of every buffer, each exactly its declared `byteLength` long.
pub struct Buffers<'a> {
    bin: Option<&'a [u8]>,
    files: Vec<Vec<u8>>,
    /// Per buffer: where its bytes live, and its declared length.
    slots: Vec<(Source, usize)>,
}

#[derive(Clone, Copy)]
enum Source {
    Bin,
    Owned(usize),
}

impl<'a> Buffers<'a> {
    pub fn load(
        root: &json::Root,
        bin: Option<&'a [u8]>,
        base_dir: Option<&Path>,
        ctx: &Ctx,
    ) -> Result<Self, ImportError> {
        let mut out = Buffers {
            bin,
            files: Vec::new(),
            slots: Vec::new(),
        };
        // Each external file is read once, however many buffers name it.
        let mut file_index: HashMap<PathBuf, usize> = HashMap::new();
        for (i, buffer) in root.buffers.iter().enumerate() {
            let path = format!("/buffers/{i}");
            let declared = usize::try_from(buffer.byte_length.0).unwrap_or(usize::MAX);
            let (source, actual) = match buffer.uri.as_deref() {
                None => {
                    match bin {
                        Some(b) if i == 0 => (Source::Bin, b.len()),
                        _ => return Err(ctx.err(
                            path,
                            "expected a uri: the buffer has none and it is not the GLB BIN chunk",
                        )),
                    }
                }
                Some(uri) if uri.starts_with("data:") => {
                    out.files
                        .push(decode_data_uri(uri).map_err(|m| ctx.err(format!("{path}/uri"), m))?);
                    (
                        Source::Owned(out.files.len() - 1),
                        out.files[out.files.len() - 1].len(),
                    )
                }
                Some(uri) => {
                    let file =
                        resolve(uri, base_dir).map_err(|m| ctx.err(format!("{path}/uri"), m))?;
                    let k = match file_index.get(&file) {
                        Some(&k) => k,
                        None => {
                            let bytes = crate::import::read_bytes(&file)
                                .map_err(|e| ctx.err(format!("{path}/uri"), e.to_string()))?;
                            out.files.push(bytes);
                            file_index.insert(file, out.files.len() - 1);
                            out.files.len() - 1
                        }
                    };
                    (Source::Owned(k), out.files[k].len())
                }
            };
            if actual < declared {
                return Err(ctx.err(
                    path,
                    format!("the buffer declares {declared} bytes but its data has only {actual}"),
                ));
            }
            out.slots.push((source, declared));
        }
        Ok(out)
    }

    /// Buffer `index`, cut to its declared length.
    pub fn get(&self, index: usize) -> Option<&[u8]> {
        let &(source, len) = self.slots.get(index)?;
        let bytes = match source {
            Source::Bin => self.bin?,
            Source::Owned(k) => self.files.get(k)?.as_slice(),
        };
        bytes.get(..len)
    }

    /// How many buffers there are.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Bytes read from beyond the main file (external .bin files).
    pub fn external_bytes(&self) -> usize {
        self.files.iter().map(Vec::len).sum()
    }
}

fn decode_data_uri(uri: &str) -> Result<Vec<u8>, String> {
    let Some((header, payload)) = uri.split_once(',') else {
        return Err("expected a data URI of the form data:...;base64,<data>".into());
    };
    if !header.ends_with(";base64") {
        return Err(format!("expected a base64 data URI, found '{header}'"));
    }
    base64::engine::general_purpose::STANDARD
        .decode(payload.trim())
        .map_err(|e| format!("the data URI is not valid base64: {e}"))
}

/// The bytes of a data: URI, or of a relative file URI beside the glTF file (an image
/// kept by the exporter).
pub fn read_uri(uri: &str, base_dir: Option<&Path>) -> Result<Vec<u8>, String> {
    if uri.starts_with("data:") {
        return decode_data_uri(uri);
    }
    let file = resolve(uri, base_dir)?;
    crate::import::read_bytes(&file).map_err(|e| e.to_string())
}

/// A relative file URI (percent-decoded) beside the glTF file.
fn resolve(uri: &str, base_dir: Option<&Path>) -> Result<PathBuf, String> {
    let has_scheme = uri.split_once(':').is_some_and(|(s, _)| {
        s.len() > 1
            && s.chars()
                .all(|c| c.is_ascii_alphanumeric() || "+.-".contains(c))
    });
    if has_scheme || uri.starts_with('/') {
        return Err(format!(
            "expected a data: URI or a relative file path, found '{uri}'"
        ));
    }
    let Some(dir) = base_dir else {
        return Err(format!(
            "the buffer is the external file '{uri}', but no folder was given to find it in"
        ));
    };
    Ok(dir.join(percent_decode(uri)?))
}

fn percent_decode(uri: &str) -> Result<String, String> {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok());
            let value = hex.and_then(|h| u8::from_str_radix(h, 16).ok());
            let Some(v) = value else {
                return Err(format!("bad percent escape in URI '{uri}'"));
            };
            out.push(v);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| format!("URI '{uri}' does not decode to UTF-8"))
}
