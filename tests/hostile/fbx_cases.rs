//! Hostile FBX inputs (binary and ASCII) for tests/hostile_inputs.rs: a valid animated
//! ASCII file and its binary twin (written here by a small FBX 7.4 binary writer), then
//! every kind of breakage: truncations, lying lengths and offsets, bad array encodings,
//! corrupt zlib, absurd versions, non-finite and extreme transforms, units, frame rates
//! and time spans, cycles, deep nesting and memory bombs. Each must load (`ok_*`), or fail
//! with a message that names the file, without panicking.

use super::{Case, Expect};
use std::fmt::Write as _;

/// KTime ticks per second.
const KTIME: i64 = 46_186_158_000;

/// The valid ASCII base, with `{UNIT}`, `{HIPS_T}`, `{SPINE_T}`, `{SCALE}`, `{ROT}`,
/// `{STOP}`, `{TIMEMODE}`, `{KEYS}` and `{VALUES}` to fill.
const ASCII_TEMPLATE: &str = r#"; FBX 7.4.0 project file
FBXHeaderExtension:  {
	FBXHeaderVersion: 1003
	FBXVersion: 7400
}
GlobalSettings:  {
	Version: 1000
	Properties70:  {
		P: "UpAxis", "int", "Integer", "",1
		P: "UpAxisSign", "int", "Integer", "",1
		P: "FrontAxis", "int", "Integer", "",2
		P: "FrontAxisSign", "int", "Integer", "",1
		P: "CoordAxis", "int", "Integer", "",0
		P: "CoordAxisSign", "int", "Integer", "",1
		P: "UnitScaleFactor", "double", "Number", "",{UNIT}
		P: "TimeMode", "enum", "", "",{TIMEMODE}
	}
}
Objects:  {
	NodeAttribute: 10, "NodeAttribute::", "LimbNode" {
		TypeFlags: "Skeleton"
	}
	NodeAttribute: 20, "NodeAttribute::", "LimbNode" {
		TypeFlags: "Skeleton"
	}
	Model: 1, "Model::mixamorig:Hips", "LimbNode" {
		Version: 232
		Properties70:  {
			P: "Lcl Translation", "Lcl Translation", "", "A",{HIPS_T}
			P: "Lcl Rotation", "Lcl Rotation", "", "A",{ROT}
			P: "Lcl Scaling", "Lcl Scaling", "", "A",{SCALE}
		}
	}
	Model: 2, "Model::mixamorig:Spine", "LimbNode" {
		Version: 232
		Properties70:  {
			P: "Lcl Translation", "Lcl Translation", "", "A",{SPINE_T}
		}
	}
	AnimationStack: 100, "AnimStack::Walk", "" {
		Properties70:  {
			P: "LocalStart", "KTime", "Time", "",0
			P: "LocalStop", "KTime", "Time", "",{STOP}
		}
	}
	AnimationLayer: 101, "AnimLayer::BaseLayer", "" {
	}
	AnimationCurveNode: 102, "AnimCurveNode::R", "" {
		Properties70:  {
			P: "d|X", "Number", "", "A",0
			P: "d|Y", "Number", "", "A",0
			P: "d|Z", "Number", "", "A",0
		}
	}
	AnimationCurve: 103, "AnimCurve::", "" {
		Default: 0
		KeyVer: 4008
		KeyTime: *2 {
			a: {KEYS}
		}
		KeyValueFloat: *2 {
			a: {VALUES}
		}
		KeyAttrFlags: *1 {
			a: 24836
		}
		KeyAttrDataFloat: *4 {
			a: 0,0,0,0
		}
		KeyAttrRefCount: *1 {
			a: 2
		}
	}
}
Connections:  {
	C: "OO",1,0
	C: "OO",2,1
	C: "OO",10,1
	C: "OO",20,2
	C: "OO",101,100
	C: "OO",102,101
	C: "OP",102,1, "Lcl Rotation"
	C: "OP",103,102, "d|X"
}
"#;

fn ascii_with(subs: &[(&str, &str)]) -> Vec<u8> {
    let defaults = [
        ("{UNIT}", "1"),
        ("{HIPS_T}", "0,90,0"),
        ("{SPINE_T}", "0,40,0"),
        ("{SCALE}", "1,1,1"),
        ("{ROT}", "0,0,0"),
        ("{TIMEMODE}", "6"),
    ];
    let stop = KTIME.to_string();
    let keys = format!("0,{KTIME}");
    let mut text = ASCII_TEMPLATE.to_string();
    for (k, v) in subs {
        text = text.replace(k, v);
    }
    for (k, v) in defaults {
        text = text.replace(k, v);
    }
    text = text
        .replace("{STOP}", &stop)
        .replace("{KEYS}", &keys)
        .replace("{VALUES}", "0,90");
    text.into_bytes()
}

pub fn ascii_base() -> Vec<u8> {
    ascii_with(&[])
}

// --- A small FBX 7.4 binary writer -------------------------------------------------------

#[derive(Clone)]
pub enum P {
    I(i32),
    L(i64),
    D(f64),
    S(String),
    /// An array of f32 ('f'), uncompressed.
    Fs(Vec<f32>),
    /// An array of i32 ('i'), uncompressed.
    Is(Vec<i32>),
    /// An array of i64 ('l'), uncompressed.
    Ls(Vec<i64>),
    /// Raw bytes of a property, type code first (for broken ones).
    Raw(Vec<u8>),
}

#[derive(Clone)]
pub struct N {
    pub name: String,
    pub props: Vec<P>,
    pub children: Vec<N>,
}

pub fn n(name: &str, props: Vec<P>, children: Vec<N>) -> N {
    N {
        name: name.into(),
        props,
        children,
    }
}

fn s(v: &str) -> P {
    P::S(v.into())
}

fn prop_bytes(p: &P) -> Vec<u8> {
    let mut out = Vec::new();
    match p {
        P::I(v) => {
            out.push(b'I');
            out.extend(v.to_le_bytes());
        }
        P::L(v) => {
            out.push(b'L');
            out.extend(v.to_le_bytes());
        }
        P::D(v) => {
            out.push(b'D');
            out.extend(v.to_le_bytes());
        }
        P::S(v) => {
            out.push(b'S');
            out.extend((v.len() as u32).to_le_bytes());
            out.extend(v.as_bytes());
        }
        P::Fs(v) => {
            out.push(b'f');
            out.extend((v.len() as u32).to_le_bytes());
            out.extend(0u32.to_le_bytes());
            out.extend(((v.len() * 4) as u32).to_le_bytes());
            for x in v {
                out.extend(x.to_le_bytes());
            }
        }
        P::Is(v) => {
            out.push(b'i');
            out.extend((v.len() as u32).to_le_bytes());
            out.extend(0u32.to_le_bytes());
            out.extend(((v.len() * 4) as u32).to_le_bytes());
            for x in v {
                out.extend(x.to_le_bytes());
            }
        }
        P::Ls(v) => {
            out.push(b'l');
            out.extend((v.len() as u32).to_le_bytes());
            out.extend(0u32.to_le_bytes());
            out.extend(((v.len() * 8) as u32).to_le_bytes());
            for x in v {
                out.extend(x.to_le_bytes());
            }
        }
        P::Raw(b) => out.extend(b),
    }
    out
}

fn write_node(out: &mut Vec<u8>, node: &N) {
    let start = out.len();
    out.extend([0u8; 12]);
    out.push(node.name.len() as u8);
    out.extend(node.name.as_bytes());
    let props_start = out.len();
    for p in &node.props {
        out.extend(prop_bytes(p));
    }
    let props_len = out.len() - props_start;
    for c in &node.children {
        write_node(out, c);
    }
    if !node.children.is_empty() {
        out.extend([0u8; 13]);
    }
    let end = out.len() as u32;
    out[start..start + 4].copy_from_slice(&end.to_le_bytes());
    out[start + 4..start + 8].copy_from_slice(&(node.props.len() as u32).to_le_bytes());
    out[start + 8..start + 12].copy_from_slice(&(props_len as u32).to_le_bytes());
}

pub fn binary(version: u32, nodes: &[N]) -> Vec<u8> {
    let mut out = b"Kaydara FBX Binary  \x00\x1a\x00".to_vec();
    out.extend(version.to_le_bytes());
    for node in nodes {
        write_node(&mut out, node);
    }
    out.extend([0u8; 13]);
    out
}

fn p70(entries: Vec<Vec<P>>) -> N {
    n(
        "Properties70",
        vec![],
        entries
            .into_iter()
            .map(|props| n("P", props, vec![]))
            .collect(),
    )
}

fn model(id: i64, name: &str, t: [f64; 3]) -> N {
    n(
        "Model",
        vec![P::L(id), s(&format!("{name}\x00\x01Model")), s("LimbNode")],
        vec![
            n("Version", vec![P::I(232)], vec![]),
            p70(vec![vec![
                s("Lcl Translation"),
                s("Lcl Translation"),
                s(""),
                s("A"),
                P::D(t[0]),
                P::D(t[1]),
                P::D(t[2]),
            ]]),
        ],
    )
}

fn attribute(id: i64) -> N {
    n(
        "NodeAttribute",
        vec![P::L(id), s("\x00\x01NodeAttribute"), s("LimbNode")],
        vec![n("TypeFlags", vec![s("Skeleton")], vec![])],
    )
}

fn c(kind: &str, a: i64, b: i64) -> N {
    n("C", vec![s(kind), P::L(a), P::L(b)], vec![])
}

fn cp(a: i64, b: i64, prop: &str) -> N {
    n("C", vec![s("OP"), P::L(a), P::L(b), s(prop)], vec![])
}

/// The binary twin of the ASCII base; `objects` and `connections` may be edited first.
pub fn binary_nodes() -> Vec<N> {
    let global = n(
        "GlobalSettings",
        vec![],
        vec![
            n("Version", vec![P::I(1000)], vec![]),
            p70(vec![
                vec![s("UpAxis"), s("int"), s("Integer"), s(""), P::I(1)],
                vec![s("FrontAxis"), s("int"), s("Integer"), s(""), P::I(2)],
                vec![
                    s("UnitScaleFactor"),
                    s("double"),
                    s("Number"),
                    s(""),
                    P::D(1.0),
                ],
                vec![s("TimeMode"), s("enum"), s(""), s(""), P::I(6)],
            ]),
        ],
    );
    let objects = n(
        "Objects",
        vec![],
        vec![
            attribute(10),
            attribute(20),
            model(1, "mixamorig:Hips", [0.0, 90.0, 0.0]),
            model(2, "mixamorig:Spine", [0.0, 40.0, 0.0]),
            n(
                "AnimationStack",
                vec![P::L(100), s("Walk\x00\x01AnimStack"), s("")],
                vec![p70(vec![
                    vec![s("LocalStart"), s("KTime"), s("Time"), s(""), P::L(0)],
                    vec![s("LocalStop"), s("KTime"), s("Time"), s(""), P::L(KTIME)],
                ])],
            ),
            n(
                "AnimationLayer",
                vec![P::L(101), s("BaseLayer\x00\x01AnimLayer"), s("")],
                vec![n("Weight", vec![P::D(100.0)], vec![])],
            ),
            n(
                "AnimationCurveNode",
                vec![P::L(102), s("R\x00\x01AnimCurveNode"), s("")],
                vec![p70(vec![
                    vec![s("d|X"), s("Number"), s(""), s("A"), P::D(0.0)],
                    vec![s("d|Y"), s("Number"), s(""), s("A"), P::D(0.0)],
                    vec![s("d|Z"), s("Number"), s(""), s("A"), P::D(0.0)],
                ])],
            ),
            n(
                "AnimationCurve",
                vec![P::L(103), s("\x00\x01AnimCurve"), s("")],
                vec![
                    n("Default", vec![P::D(0.0)], vec![]),
                    n("KeyVer", vec![P::I(4008)], vec![]),
                    n("KeyTime", vec![P::Ls(vec![0, KTIME])], vec![]),
                    n("KeyValueFloat", vec![P::Fs(vec![0.0, 90.0])], vec![]),
                    n("KeyAttrFlags", vec![P::Is(vec![24836])], vec![]),
                    n("KeyAttrDataFloat", vec![P::Fs(vec![0.0; 4])], vec![]),
                    n("KeyAttrRefCount", vec![P::Is(vec![2])], vec![]),
                ],
            ),
        ],
    );
    let connections = n(
        "Connections",
        vec![],
        vec![
            c("OO", 1, 0),
            c("OO", 2, 1),
            c("OO", 10, 1),
            c("OO", 20, 2),
            c("OO", 101, 100),
            c("OO", 102, 101),
            cp(102, 1, "Lcl Rotation"),
            cp(103, 102, "d|X"),
        ],
    );
    let header = n(
        "FBXHeaderExtension",
        vec![],
        vec![
            n("FBXHeaderVersion", vec![P::I(1003)], vec![]),
            n("FBXVersion", vec![P::I(7400)], vec![]),
        ],
    );
    vec![header, global, objects, connections]
}

pub fn binary_base() -> Vec<u8> {
    binary(7400, &binary_nodes())
}

fn binary_edit(f: impl FnOnce(&mut Vec<N>)) -> Vec<u8> {
    let mut nodes = binary_nodes();
    f(&mut nodes);
    binary(7400, &nodes)
}

/// The KeyValueFloat array of the binary base replaced by `raw` property bytes.
fn binary_curve_values(raw: Vec<u8>) -> Vec<u8> {
    binary_edit(|nodes| {
        let curve = nodes[2]
            .children
            .iter_mut()
            .find(|n| n.name == "AnimationCurve")
            .unwrap();
        curve.children[3].props = vec![P::Raw(raw)];
    })
}

/// An array property header: type, count, encoding, byte length, then `data`.
fn array_prop(kind: u8, count: u32, encoding: u32, len: u32, data: &[u8]) -> Vec<u8> {
    let mut out = vec![kind];
    out.extend(count.to_le_bytes());
    out.extend(encoding.to_le_bytes());
    out.extend(len.to_le_bytes());
    out.extend(data);
    out
}

fn zlib(data: &[u8]) -> Vec<u8> {
    // A stored (uncompressed) deflate block in a zlib wrapper: valid zlib without a
    // compression crate. Adler-32 at the end.
    let mut out = vec![0x78, 0x01, 0x01];
    out.extend((data.len() as u16).to_le_bytes());
    out.extend((!(data.len() as u16)).to_le_bytes());
    out.extend(data);
    let (mut a, mut b) = (1u32, 0u32);
    for &x in data {
        a = (a + u32::from(x)) % 65521;
        b = (b + a) % 65521;
    }
    out.extend(((b << 16) | a).to_be_bytes());
    out
}

fn set_u32(mut bytes: Vec<u8>, at: usize, v: u32) -> Vec<u8> {
    bytes[at..at + 4].copy_from_slice(&v.to_le_bytes());
    bytes
}

fn deep_binary(depth: usize) -> Vec<u8> {
    let mut node = n("Leaf", vec![P::I(1)], vec![]);
    for _ in 0..depth {
        node = n("Nest", vec![], vec![node]);
    }
    let mut nodes = binary_nodes();
    nodes.push(node);
    binary(7400, &nodes)
}

fn ascii_many_models(count: usize) -> Vec<u8> {
    let mut text = String::from(
        "; FBX 7.4.0 project file\nFBXHeaderExtension:  {\n FBXVersion: 7400\n}\nObjects:  {\n",
    );
    for i in 1..=count {
        writeln!(
            text,
            " NodeAttribute: {}, \"NodeAttribute::\", \"LimbNode\" {{\n  TypeFlags: \"Skeleton\"\n }}\n Model: {i}, \"Model::b{i}\", \"LimbNode\" {{\n  Version: 232\n }}",
            i + 10_000_000
        )
        .unwrap();
    }
    text += "}\nConnections:  {\n";
    for i in 1..=count {
        text += &format!(
            " C: \"OO\",{i},{}\n C: \"OO\",{},{i}\n",
            if i == 1 { 0 } else { i - 1 },
            i + 10_000_000
        );
    }
    text += "}\n";
    text.into_bytes()
}

/// The ASCII base with a skinned triangle bound to Hips: `weights` and `indexes` are the
/// cluster's `Weights` and `Indexes` (3 each), `transform` its `Transform` matrix (16
/// numbers), `vertices` the mesh's 9 coordinates.
fn ascii_skinned(vertices: &str, indexes: &str, weights: &str, transform: &str) -> Vec<u8> {
    let objects = format!(
        r#"	Geometry: 30, "Geometry::Tri", "Mesh" {{
		Vertices: *9 {{
			a: {vertices}
		}}
		PolygonVertexIndex: *3 {{
			a: 0,1,-3
		}}
		GeometryVersion: 124
	}}
	Model: 3, "Model::Tri", "Mesh" {{
		Version: 232
	}}
	Deformer: 40, "Deformer::Skin", "Skin" {{
		Version: 101
		Link_DeformAcuracy: 50
	}}
	Deformer: 41, "SubDeformer::Cluster Hips", "Cluster" {{
		Version: 100
		Indexes: *3 {{
			a: {indexes}
		}}
		Weights: *3 {{
			a: {weights}
		}}
		Transform: *16 {{
			a: {transform}
		}}
		TransformLink: *16 {{
			a: 1,0,0,0,0,1,0,0,0,0,1,0,0,90,0,1
		}}
	}}
	AnimationStack: 100"#
    );
    let links = "\tC: \"OO\",3,0\n\tC: \"OO\",30,3\n\tC: \"OO\",40,30\n\tC: \"OO\",41,40\n\tC: \"OO\",1,41\n}\n";
    let text = String::from_utf8(ascii_base()).unwrap();
    let text = text.replacen("\tAnimationStack: 100", &objects, 1);
    let end = text.rfind("}").unwrap();
    format!("{}{links}", &text[..end]).into_bytes()
}

/// `ascii_skinned` with good values but `edit` applied to (vertices, indexes, weights,
/// transform).
pub fn skinned_with(edit: impl FnOnce(&mut [&str; 4])) -> Vec<u8> {
    let mut v = [
        "0,0,0,10,0,0,0,10,0",
        "0,1,2",
        "1,0.5,0.25",
        "1,0,0,0,0,1,0,0,0,0,1,0,0,-90,0,1",
    ];
    edit(&mut v);
    ascii_skinned(v[0], v[1], v[2], v[3])
}

/// The FBX 6.1 file of fbx_text.rs with `from` replaced by `to` (once; it must occur).
fn ascii6_rep(from: &str, to: &str) -> Vec<u8> {
    let text = crate::fbx_text::ascii_6100_animated();
    assert!(text.contains(from), "{from}");
    text.replacen(from, to, 1).into_bytes()
}

pub fn fbx_cases() -> Vec<Case> {
    use Expect::{Either, Err, Ok};
    let ascii = ascii_base();
    let bin = binary_base();
    let cut = |bytes: &[u8], at: usize| bytes[..at.min(bytes.len())].to_vec();
    let rep = |from: &str, to: &str| {
        String::from_utf8(ascii.clone())
            .unwrap()
            .replacen(from, to, 1)
            .into_bytes()
    };
    let doubles: Vec<u8> = [0.0f32, 90.0]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let mut cases = vec![
        Case::new("ok_fbx_ascii", "fbx", Ok, ascii.clone()),
        Case::new("ok_fbx_binary", "fbx", Ok, bin.clone()),
        Case::new(
            "ok_fbx_binary_zlib_array",
            "fbx",
            Ok,
            binary_curve_values(array_prop(
                b'f',
                2,
                1,
                zlib(&doubles).len() as u32,
                &zlib(&doubles),
            )),
        ),
        Case::new("fbx_empty", "fbx", Err(&["empty"]), Vec::new()),
        Case::new("fbx_one_byte", "fbx", Err(&["truncated"]), b";".to_vec()),
        Case::new(
            "fbx_text_not_fbx",
            "fbx",
            Err(&["not an fbx file"]),
            b"hello, I am not an FBX file\n".to_vec(),
        ),
        Case::new(
            "fbx_json_instead",
            "fbx",
            Err(&["not an fbx file"]),
            br#"{"asset": {"version": "2.0"}}"#.to_vec(),
        ),
        Case::new(
            "fbx_magic_only",
            "fbx",
            Err(&["truncated"]),
            b"Kaydara FBX Binary  \x00".to_vec(),
        ),
        Case::new(
            "fbx_binary_header_only",
            "fbx",
            Err(&["empty file"]),
            cut(&bin, 27),
        ),
        Case::new(
            "fbx_binary_version_0",
            "fbx",
            Err(&["expected a skeleton"]),
            set_u32(bin.clone(), 23, 0),
        ),
        Case::new(
            "fbx_binary_version_huge",
            "fbx",
            Err(&["unsupported version"]),
            set_u32(bin.clone(), 23, u32::MAX),
        ),
        Case::new(
            "either_fbx_binary_first_end_offset_huge",
            "fbx",
            Either(&[]),
            set_u32(bin.clone(), 27, u32::MAX),
        ),
        Case::new(
            "either_fbx_binary_first_end_offset_zero",
            "fbx",
            Either(&[]),
            set_u32(bin.clone(), 27, 0),
        ),
        Case::new(
            "either_fbx_binary_first_end_offset_backwards",
            "fbx",
            Either(&[]),
            set_u32(bin.clone(), 27, 10),
        ),
        Case::new(
            "fbx_binary_num_props_huge",
            "fbx",
            Err(&["cannot read the fbx file"]),
            set_u32(bin.clone(), 31, u32::MAX),
        ),
        Case::new(
            "fbx_binary_prop_len_huge",
            "fbx",
            Err(&["truncated"]),
            set_u32(bin.clone(), 35, u32::MAX),
        ),
        Case::new(
            "fbx_binary_array_count_huge",
            "fbx",
            Err(&["memory limit"]),
            binary_curve_values(array_prop(b'f', u32::MAX, 0, 8, &doubles)),
        ),
        Case::new(
            "fbx_binary_array_len_huge",
            "fbx",
            Err(&["cannot read the fbx file"]),
            binary_curve_values(array_prop(b'f', 2, 0, u32::MAX, &doubles)),
        ),
        Case::new(
            "fbx_binary_array_len_short",
            "fbx",
            Err(&["cannot read the fbx file"]),
            binary_curve_values(array_prop(b'f', 2, 0, 4, &doubles)),
        ),
        Case::new(
            "fbx_binary_array_bad_encoding",
            "fbx",
            Err(&["cannot read the fbx file"]),
            binary_curve_values(array_prop(b'f', 2, 7, 8, &doubles)),
        ),
        Case::new(
            "fbx_binary_zlib_garbage",
            "fbx",
            Err(&["bad deflate"]),
            binary_curve_values(array_prop(b'f', 2, 1, 16, &[0xAB; 16])),
        ),
        Case::new(
            "fbx_binary_zlib_bomb_count",
            "fbx",
            Err(&["memory limit"]),
            binary_curve_values(array_prop(
                b'f',
                100_000_000,
                1,
                zlib(&doubles).len() as u32,
                &zlib(&doubles),
            )),
        ),
        Case::new(
            "fbx_binary_unknown_prop_type",
            "fbx",
            Err(&["cannot read the fbx file"]),
            binary_curve_values(vec![b'Q', 1, 2, 3, 4]),
        ),
        Case::new(
            "fbx_binary_string_len_huge",
            "fbx",
            Err(&["cannot read the fbx file"]),
            binary_curve_values({
                let mut v = vec![b'S'];
                v.extend(u32::MAX.to_le_bytes());
                v
            }),
        ),
        Case::new(
            "fbx_binary_no_objects",
            "fbx",
            Err(&["expected a skeleton"]),
            binary_edit(|n| {
                n.remove(2);
            }),
        ),
        Case::new(
            "fbx_binary_no_connections",
            "fbx",
            Err(&["expected a skeleton"]),
            binary_edit(|n| {
                n.pop();
            }),
        ),
        Case::new(
            "fbx_binary_connection_cycle",
            "fbx",
            Err(&["cyclic node hierarchy"]),
            binary_edit(|n| {
                n[3].children[0] = c("OO", 1, 2);
            }),
        ),
        Case::new(
            "fbx_binary_self_parent",
            "fbx",
            Err(&["cyclic node hierarchy"]),
            binary_edit(|n| {
                n[3].children[0] = c("OO", 1, 1);
            }),
        ),
        Case::new(
            "fbx_binary_translation_nan",
            "fbx",
            Err(&["not finite|non-finite"]),
            binary_edit(|n| {
                n[2].children[2] = model(1, "mixamorig:Hips", [f64::NAN, 0.0, 0.0]);
            }),
        ),
        Case::new(
            "fbx_binary_translation_inf",
            "fbx",
            Err(&["not finite|non-finite"]),
            binary_edit(|n| {
                n[2].children[2] = model(1, "mixamorig:Hips", [f64::INFINITY, 0.0, 0.0]);
            }),
        ),
        Case::new(
            "either_fbx_binary_translation_1e300",
            "fbx",
            Either(&[]),
            binary_edit(|n| {
                n[2].children[2] = model(1, "mixamorig:Hips", [1e300, 0.0, 0.0]);
            }),
        ),
        Case::lazy("either_fbx_binary_deep_nesting", "fbx", Either(&[]), || {
            deep_binary(5_000)
        })
        .child(40, 256),
        Case::new(
            "fbx_ascii_unit_nan",
            "fbx",
            Err(&["non-finite"]),
            ascii_with(&[("{UNIT}", "nan")]),
        ),
        Case::new(
            "either_fbx_ascii_unit_zero",
            "fbx",
            Either(&[]),
            ascii_with(&[("{UNIT}", "0")]),
        ),
        Case::new(
            "either_fbx_ascii_unit_negative",
            "fbx",
            Either(&[]),
            ascii_with(&[("{UNIT}", "-100")]),
        ),
        Case::new(
            "either_fbx_ascii_unit_1e308",
            "fbx",
            Either(&[]),
            ascii_with(&[("{UNIT}", "1e308")]),
        ),
        Case::new(
            "fbx_ascii_translation_inf",
            "fbx",
            Err(&["not finite|non-finite"]),
            ascii_with(&[("{HIPS_T}", "1e999,0,0")]),
        ),
        Case::new(
            "either_fbx_ascii_translation_word",
            "fbx",
            Either(&[]),
            ascii_with(&[("{HIPS_T}", "zero,0,0")]),
        ),
        Case::new(
            "fbx_ascii_scale_zero",
            "fbx",
            Err(&["scale"]),
            ascii_with(&[("{SCALE}", "0,0,0")]),
        ),
        Case::new(
            "fbx_ascii_scale_negative",
            "fbx",
            Err(&["scale"]),
            ascii_with(&[("{SCALE}", "-1,-1,-1")]),
        ),
        Case::new(
            "fbx_ascii_scale_nan",
            "fbx",
            Err(&["finite|scale"]),
            ascii_with(&[("{SCALE}", "nan,1,1")]),
        ),
        Case::new(
            "fbx_ascii_rotation_nan",
            "fbx",
            Err(&["finite"]),
            ascii_with(&[("{ROT}", "nan,0,0")]),
        ),
        Case::new(
            "either_fbx_ascii_rotation_1e300",
            "fbx",
            Either(&[]),
            ascii_with(&[("{ROT}", "1e300,0,0")]),
        ),
        Case::new(
            "fbx_ascii_stop_before_start",
            "fbx",
            Err(&["time span", "not usable"]),
            String::from_utf8(ascii.clone())
                .unwrap()
                .replace(&format!("\"\",{KTIME}\n"), "\"\",-46186158000\n")
                .into_bytes(),
        ),
        Case::new(
            "fbx_ascii_stop_in_a_century",
            "fbx",
            Err(&["more than the limit"]),
            String::from_utf8(ascii.clone())
                .unwrap()
                .replace(
                    &format!("\"\",{KTIME}\n"),
                    &format!("\"\",{}\n", KTIME * 150_000_000),
                )
                .into_bytes(),
        ),
        Case::new(
            "fbx_ascii_stop_i64_max",
            "fbx",
            Err(&["more than the limit"]),
            String::from_utf8(ascii.clone())
                .unwrap()
                .replace(&format!("\"\",{KTIME}\n"), &format!("\"\",{}\n", i64::MAX))
                .into_bytes(),
        ),
        Case::new(
            "fbx_ascii_key_value_nan",
            "fbx",
            Err(&["finite"]),
            String::from_utf8(ascii.clone())
                .unwrap()
                .replace("a: 0,90\n", "a: 0,nan\n")
                .into_bytes(),
        ),
        Case::new(
            "fbx_ascii_key_value_inf",
            "fbx",
            Err(&["finite"]),
            String::from_utf8(ascii.clone())
                .unwrap()
                .replace("a: 0,90\n", "a: 0,1e999\n")
                .into_bytes(),
        ),
        Case::new(
            "either_fbx_ascii_keys_backwards",
            "fbx",
            Either(&[]),
            String::from_utf8(ascii.clone())
                .unwrap()
                .replace(&format!("a: 0,{KTIME}\n"), &format!("a: {KTIME},0\n"))
                .into_bytes(),
        ),
        Case::new(
            "either_fbx_ascii_key_count_lies",
            "fbx",
            Either(&[]),
            String::from_utf8(ascii.clone())
                .unwrap()
                .replace("KeyValueFloat: *2", "KeyValueFloat: *2000000000")
                .into_bytes(),
        ),
        Case::new(
            "either_fbx_ascii_timemode_custom_zero",
            "fbx",
            Either(&[]),
            ascii_with(&[("{TIMEMODE}", "14")]),
        ),
        Case::new(
            "either_fbx_ascii_unclosed_brace",
            "fbx",
            Either(&[]),
            cut(&ascii, ascii.len() - 3),
        ),
        Case::new(
            "fbx_ascii_truncated_in_objects",
            "fbx",
            Err(&["cannot read the fbx file"]),
            cut(&ascii, ascii.len() / 2),
        ),
        Case::new(
            "fbx_ascii_truncated_in_header",
            "fbx",
            Err(&["cannot read the fbx file"]),
            cut(&ascii, 60),
        ),
        Case::new(
            "fbx_ascii_no_connections",
            "fbx",
            Err(&["expected a skeleton"]),
            {
                let t = String::from_utf8(ascii.clone()).unwrap();
                let at = t.find("Connections:").unwrap();
                t.as_bytes()[..at].to_vec()
            },
        ),
        Case::new(
            "fbx_ascii_models_only_meshes",
            "fbx",
            Err(&["expected a skeleton"]),
            String::from_utf8(ascii.clone())
                .unwrap()
                .replace("\"LimbNode\" {\n\t\tVersion", "\"Mesh\" {\n\t\tVersion")
                .replace(
                    "\"NodeAttribute::\", \"LimbNode\"",
                    "\"NodeAttribute::\", \"Null\"",
                )
                .into_bytes(),
        ),
        Case::new(
            "fbx_ascii_connection_cycle",
            "fbx",
            Err(&["cyclic node hierarchy"]),
            rep("C: \"OO\",1,0", "C: \"OO\",1,2"),
        ),
        Case::new("either_fbx_ascii_non_utf8_name", "fbx", Either(&[]), {
            let mut v = ascii.clone();
            let at = v.windows(4).position(|w| w == b"Hips").unwrap();
            v[at] = 0xFF;
            v
        }),
        Case::new("fbx_ascii_nul_bytes", "fbx", Err(&["truncated"]), {
            let mut v = ascii.clone();
            let at = v.len() / 3;
            v[at..at + 8].fill(0);
            v
        }),
        Case::new(
            "fbx_ascii_huge_number_token",
            "fbx",
            Err(&["cannot read the fbx file"]),
            rep("0,40,0", &"9".repeat(100_000)),
        ),
        Case::new(
            "either_fbx_ascii_stack_name_missing_anim",
            "fbx",
            Either(&[]),
            rep("AnimStack::Walk", "AnimStack::"),
        ),
        Case::lazy("fbx_ascii_many_joints", "fbx", Err(&["limit"]), || {
            ascii_many_models(5000)
        })
        .both(60, 256),
    ];
    let ascii6 = crate::fbx_text::ascii_6100_animated().into_bytes();
    cases.extend([
        Case::new("ok_fbx_ascii_skinned", "fbx", Ok, skinned_with(|_| {})),
        Case::new(
            "ok_fbx_ascii_skin_weight_huge_repaired",
            "fbx",
            Ok,
            skinned_with(|v| v[2] = "1,1e30,0.25"),
        ),
        Case::new(
            "ok_fbx_ascii_skin_weight_above_one_repaired",
            "fbx",
            Ok,
            skinned_with(|v| v[2] = "1,1.5,0.25"),
        ),
        Case::new(
            "ok_fbx_ascii_skin_weight_negative_repaired",
            "fbx",
            Ok,
            skinned_with(|v| v[2] = "1,-2,0.25"),
        ),
        Case::new(
            "ok_fbx_ascii_skin_weight_nan_repaired",
            "fbx",
            Ok,
            skinned_with(|v| v[2] = "1,nan,0.25"),
        ),
        Case::new(
            "ok_fbx_ascii_skin_weight_inf_repaired",
            "fbx",
            Ok,
            skinned_with(|v| v[2] = "1,1e999,0.25"),
        ),
        Case::new(
            "fbx_ascii_skin_vertex_out_of_range",
            "fbx",
            Err(&["weights vertex 7", "3 vertices"]),
            skinned_with(|v| v[1] = "0,1,7"),
        ),
        Case::new(
            "fbx_ascii_skin_bind_matrix_nan",
            "fbx",
            Err(&["bind matrix", "non-finite"]),
            skinned_with(|v| v[3] = "1,0,0,0,0,nan,0,0,0,0,1,0,0,-90,0,1"),
        ),
        Case::new(
            "fbx_ascii_mesh_vertex_nan",
            "fbx",
            Err(&["mesh 'Tri'", "vertex position 1 is not finite"]),
            skinned_with(|v| v[0] = "0,0,0,nan,0,0,0,10,0"),
        ),
        Case::new(
            "fbx_ascii_frame_rate_huge",
            "fbx",
            Err(&["frame rate", "1 to 1000"]),
            rep(
                "P: \"TimeMode\", \"enum\", \"\", \"\",6",
                "P: \"TimeMode\", \"enum\", \"\", \"\",14\n\t\tP: \"CustomFrameRate\", \"double\", \"Number\", \"\",1e9",
            ),
        ),
        Case::new(
            "fbx_ascii_garbage_after_header",
            "fbx",
            Err(&["cannot read the fbx file"]),
            {
                let mut v = b"; FBX 7.4.0 project file\n".to_vec();
                let mut x = 0x2545_f491_u32;
                for _ in 0..4096 {
                    x ^= x << 13;
                    x ^= x >> 17;
                    x ^= x << 5;
                    v.push((x >> 24) as u8);
                }
                v
            },
        ),
        Case::new(
            "fbx_ascii_braces_only",
            "fbx",
            Err(&["expected a skeleton"]),
            b"; FBX 7.4.0 project file\nObjects: {\n}\nConnections: {\n}\n".to_vec(),
        ),
        Case::new(
            "ok_fbx_ascii_translation_and_rotation_keys",
            "fbx",
            Ok,
            crate::fbx_text::ascii_7400_animated().into_bytes(),
        ),
        Case::new("ok_fbx_ascii_6100", "fbx", Ok, ascii6.clone()),
        Case::new(
            "fbx_ascii_6100_garbage",
            "fbx",
            Err(&["cannot read the fbx file"]),
            b"; FBX 6.1.0 project file\nFBXHeaderExtension:  {\n\tFBXVersion: 6100\n}\nObjects: {{{ ]] \"\"\" ,,, \n".to_vec(),
        ),
        Case::new(
            "fbx_ascii_6100_no_limbs",
            "fbx",
            Err(&["expected a skeleton"]),
            String::from_utf8(ascii6.clone())
                .unwrap()
                .replace("\"Limb\"", "\"Null\"")
                .replace("TypeFlags: \"Skeleton\"", "TypeFlags: \"Null\"")
                .into_bytes(),
        ),
        Case::new(
            "fbx_ascii_6100_key_count_lies",
            "fbx",
            Err(&["cannot read the fbx file"]),
            ascii6_rep("KeyCount: 2", "KeyCount: 5"),
        ),
        Case::new(
            "fbx_ascii_6100_key_count_huge",
            "fbx",
            Err(&["memory limit"]),
            ascii6_rep("KeyCount: 2", "KeyCount: 4000000000"),
        ),
        Case::new(
            "fbx_ascii_6100_key_value_nan",
            "fbx",
            Err(&["animated transform is not finite"]),
            ascii6_rep(",100,L", ",nan,L"),
        ),
        Case::new(
            "fbx_ascii_6100_scale_zero",
            "fbx",
            Err(&["expected a positive scale"]),
            ascii6_rep("\"A+\",1,1,1", "\"A+\",0,0,0"),
        ),
        Case::new(
            "fbx_ascii_6100_translation_nan",
            "fbx",
            Err(&["non-finite|not finite"]),
            ascii6_rep("\"A+\",0,90,0", "\"A+\",nan,90,0"),
        ),
        Case::new(
            "fbx_ascii_6100_connect_cycle",
            "fbx",
            Err(&["cyclic node hierarchy"]),
            ascii6_rep(
                "Connect: \"OO\", \"Model::Hips\", \"Model::Scene\"",
                "Connect: \"OO\", \"Model::Hips\", \"Model::Spine\"",
            ),
        ),
        Case::new(
            "fbx_ascii_6100_take_backwards",
            "fbx",
            Err(&["time span"]),
            ascii6_rep(
                &format!("LocalTime: 0,{KTIME}"),
                &format!("LocalTime: {KTIME},0"),
            ),
        ),
        Case::new(
            "fbx_ascii_6100_truncated_in_takes",
            "fbx",
            Err(&["truncated"]),
            {
                let at = ascii6.windows(6).position(|w| w == b"Takes:").unwrap() + 120;
                cut(&ascii6, at)
            },
        ),
        Case::new(
            "fbx_binary_zlib_truncated",
            "fbx",
            Err(&["bad deflate"]),
            {
                // Cut inside the stored block's data, before its last 4 bytes.
                let z = zlib(&doubles);
                let z = &z[..z.len() - 8];
                binary_curve_values(array_prop(b'f', 2, 1, z.len() as u32, z))
            },
        ),
    ]);
    for (k, at) in [40usize, 100, 200, 300, 400, 500, 700, 900]
        .into_iter()
        .enumerate()
    {
        let name: &'static str =
            Box::leak(format!("fbx_binary_truncated_{k}_at_{at}").into_boxed_str());
        cases.push(Case::new(
            name,
            "fbx",
            Err(&["truncated|empty"]),
            cut(&bin, at),
        ));
    }
    cases
}
