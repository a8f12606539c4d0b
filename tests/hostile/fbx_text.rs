//! Valid ASCII FBX files written by code, for tests/fbx_import.rs (which checks the joint
//! positions they import to) and tests/hostile/fbx_cases.rs (which breaks them): the same
//! animated two-joint skeleton as FBX 7.4 and as FBX 6.1.

/// KTime ticks per second.
pub const KTIME: i64 = 46_186_158_000;

/// An animated two-joint skeleton as ASCII FBX 7.4 (Y up, centimetres, 30 fps): Hips at
/// (0, 90, 0) cm moving along +X by 100 cm and turning about Z by 90° over one second
/// (linear keys), Spine 40 cm above it.
pub fn ascii_7400_animated() -> String {
    let mut curves = String::new();
    let mut links = String::new();
    for (id, node, channel, value) in [(103, 102, "d|Z", 90), (105, 104, "d|X", 100)] {
        curves.push_str(&format!(
            "\tAnimationCurve: {id}, \"AnimCurve::\", \"\" {{\n\t\tDefault: 0\n\t\tKeyVer: 4008\n\
             \t\tKeyTime: *2 {{\n\t\t\ta: 0,{KTIME}\n\t\t}}\n\t\tKeyValueFloat: *2 {{\n\t\t\ta: 0,{value}\n\t\t}}\n\
             \t\tKeyAttrFlags: *1 {{\n\t\t\ta: 24836\n\t\t}}\n\t\tKeyAttrDataFloat: *4 {{\n\t\t\ta: 0,0,0,0\n\t\t}}\n\
             \t\tKeyAttrRefCount: *1 {{\n\t\t\ta: 2\n\t\t}}\n\t}}\n"
        ));
        links.push_str(&format!("\tC: \"OP\",{id},{node}, \"{channel}\"\n"));
    }
    format!(
        r#"; FBX 7.4.0 project file
FBXHeaderExtension:  {{
	FBXHeaderVersion: 1003
	FBXVersion: 7400
}}
GlobalSettings:  {{
	Version: 1000
	Properties70:  {{
		P: "UpAxis", "int", "Integer", "",1
		P: "UpAxisSign", "int", "Integer", "",1
		P: "FrontAxis", "int", "Integer", "",2
		P: "FrontAxisSign", "int", "Integer", "",1
		P: "CoordAxis", "int", "Integer", "",0
		P: "CoordAxisSign", "int", "Integer", "",1
		P: "UnitScaleFactor", "double", "Number", "",1
		P: "TimeMode", "enum", "", "",6
	}}
}}
Objects:  {{
	NodeAttribute: 10, "NodeAttribute::", "LimbNode" {{
		TypeFlags: "Skeleton"
	}}
	NodeAttribute: 20, "NodeAttribute::", "LimbNode" {{
		TypeFlags: "Skeleton"
	}}
	Model: 1, "Model::Hips", "LimbNode" {{
		Version: 232
		Properties70:  {{
			P: "Lcl Translation", "Lcl Translation", "", "A",0,90,0
		}}
	}}
	Model: 2, "Model::Spine", "LimbNode" {{
		Version: 232
		Properties70:  {{
			P: "Lcl Translation", "Lcl Translation", "", "A",0,40,0
		}}
	}}
	AnimationStack: 100, "AnimStack::Turn", "" {{
		Properties70:  {{
			P: "LocalStart", "KTime", "Time", "",0
			P: "LocalStop", "KTime", "Time", "",{KTIME}
		}}
	}}
	AnimationLayer: 101, "AnimLayer::BaseLayer", "" {{
	}}
	AnimationCurveNode: 102, "AnimCurveNode::R", "" {{
		Properties70:  {{
			P: "d|X", "Number", "", "A",0
			P: "d|Y", "Number", "", "A",0
			P: "d|Z", "Number", "", "A",0
		}}
	}}
	AnimationCurveNode: 104, "AnimCurveNode::T", "" {{
		Properties70:  {{
			P: "d|X", "Number", "", "A",0
			P: "d|Y", "Number", "", "A",90
			P: "d|Z", "Number", "", "A",0
		}}
	}}
{curves}}}
Connections:  {{
	C: "OO",1,0
	C: "OO",2,1
	C: "OO",10,1
	C: "OO",20,2
	C: "OO",101,100
	C: "OO",102,101
	C: "OO",104,101
	C: "OP",102,1, "Lcl Rotation"
	C: "OP",104,1, "Lcl Translation"
{links}}}
"#
    )
}

/// The same skeleton and animation as an FBX 6.1 ASCII file: objects named rather than
/// numbered, `Properties60`, `Connect:` lines, and the animation in a `Takes` section
/// (nested `Transform` / `T` / `R` channels, `Key:` lists of time, value, `L`inear).
pub fn ascii_6100_animated() -> String {
    let channel = |name: &str, default: i64, key: Option<i64>| {
        match key {
        Some(v) => format!(
            "\t\t\t\t\tChannel: \"{name}\" {{\n\t\t\t\t\t\tDefault: {default}\n\t\t\t\t\t\tKeyVer: 4005\n\
             \t\t\t\t\t\tKeyCount: 2\n\t\t\t\t\t\tKey: 0,{default},L,{KTIME},{v},L\n\t\t\t\t\t\tColor: 1,1,1\n\t\t\t\t\t}}\n"
        ),
        None => format!(
            "\t\t\t\t\tChannel: \"{name}\" {{\n\t\t\t\t\t\tDefault: {default}\n\t\t\t\t\t\tColor: 1,1,1\n\t\t\t\t\t}}\n"
        ),
    }
    };
    let t = [
        channel("X", 0, Some(100)),
        channel("Y", 90, None),
        channel("Z", 0, None),
    ]
    .concat();
    let r = [
        channel("X", 0, None),
        channel("Y", 0, None),
        channel("Z", 0, Some(90)),
    ]
    .concat();
    let model = |name: &str, y: i64| {
        format!(
            r#"	Model: "Model::{name}", "Limb" {{
		Version: 232
		Properties60:  {{
			Property: "Lcl Translation", "Lcl Translation", "A+",0,{y},0
			Property: "Lcl Rotation", "Lcl Rotation", "A+",0,0,0
			Property: "Lcl Scaling", "Lcl Scaling", "A+",1,1,1
		}}
		MultiLayer: 0
		MultiTake: 1
		Shading: Y
		Culling: "CullingOff"
		TypeFlags: "Skeleton"
	}}
"#
        )
    };
    format!(
        r#"; FBX 6.1.0 project file
; ----------------------------------------------------

FBXHeaderExtension:  {{
	FBXHeaderVersion: 1003
	FBXVersion: 6100
}}

Objects:  {{
{hips}{spine}	GlobalSettings:  {{
		Version: 1000
		Properties60:  {{
			Property: "UpAxis", "int", "",1
			Property: "UpAxisSign", "int", "",1
			Property: "FrontAxis", "int", "",2
			Property: "FrontAxisSign", "int", "",1
			Property: "CoordAxis", "int", "",0
			Property: "CoordAxisSign", "int", "",1
			Property: "UnitScaleFactor", "double", "",1
			Property: "TimeMode", "enum", "",6
		}}
	}}
}}

Connections:  {{
	Connect: "OO", "Model::Hips", "Model::Scene"
	Connect: "OO", "Model::Spine", "Model::Hips"
}}

Takes:  {{
	Current: "Turn"
	Take: "Turn" {{
		FileName: "Turn.tak"
		LocalTime: 0,{KTIME}
		ReferenceTime: 0,{KTIME}
		Model: "Model::Hips" {{
			Version: 1.1
			Channel: "Transform" {{
				Channel: "T" {{
{t}				}}
				Channel: "R" {{
{r}				}}
			}}
		}}
	}}
}}
"#,
        hips = model("Hips", 90),
        spine = model("Spine", 40),
    )
}
