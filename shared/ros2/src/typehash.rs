//! REP-2016 type hashes (`RIHS01_<sha256 hex>`), computed from the definitions in
//! [`crate::definitions`] by the REP's algorithm, as `rosidl_generator_type_description` does:
//!
//! 1. each `.msg` field becomes a `FieldType` (`type_description_interfaces/msg/FieldType`: a type
//!    id, an array capacity, a string capacity and a nested type name);
//! 2. the message and every type it references (transitively, sorted by name, each once) become a
//!    `TypeDescription`; default values are left out;
//! 3. that structure is written as JSON the way Python's `json.dumps(separators=(', ', ': '))`
//!    writes it, and hashed with SHA-256.
//!
//! rmw_zenoh puts the hash in every data key and liveliness token; a subscriber with another hash
//! for the same type name does not match.

use std::collections::BTreeMap;
use std::fmt;

use sha2::{Digest, Sha256};

use crate::definitions::definition;

/// A RIHS01 type hash: SHA-256 of the type description.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TypeHash(pub [u8; 32]);

impl TypeHash {
    /// The 64 lowercase hex digits.
    pub fn hex(&self) -> String {
        self.0.iter().map(|b| format!("{b:02x}")).collect()
    }
}

impl fmt::Display for TypeHash {
    /// `RIHS01_<64 hex>`, the form rmw_zenoh keys and `ros2 topic info -v` show.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "RIHS01_{}", self.hex())
    }
}

/// Why a type hash could not be computed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TypeHashError {
    /// The type (or one it references) has no definition here.
    #[error("no definition for ROS 2 type `{0}`")]
    UnknownType(String),
    /// A line of a definition does not parse.
    #[error("definition of `{ty}`: cannot read line `{line}`: {why}")]
    BadLine {
        /// The type whose definition holds the line.
        ty: String,
        /// The line.
        line: String,
        /// What is wrong with it.
        why: &'static str,
    },
}

/// `type_description_interfaces/msg/FieldType` type ids (REP-2016 and its `FieldType.msg`).
mod field_type_id {
    pub const NESTED_TYPE: u8 = 1;
    pub const INT8: u8 = 2;
    pub const UINT8: u8 = 3;
    pub const INT16: u8 = 4;
    pub const UINT16: u8 = 5;
    pub const INT32: u8 = 6;
    pub const UINT32: u8 = 7;
    pub const INT64: u8 = 8;
    pub const UINT64: u8 = 9;
    pub const FLOAT: u8 = 10;
    pub const DOUBLE: u8 = 11;
    pub const BOOLEAN: u8 = 15;
    pub const BYTE: u8 = 16;
    pub const STRING: u8 = 17;
    pub const WSTRING: u8 = 18;
    pub const BOUNDED_STRING: u8 = 21;
    pub const BOUNDED_WSTRING: u8 = 22;
    /// Added to the element's id for a fixed-size array `T[N]`.
    pub const ARRAY_OFFSET: u8 = 48;
    /// Added for a bounded sequence `T[<=N]`.
    pub const BOUNDED_SEQUENCE_OFFSET: u8 = 96;
    /// Added for an unbounded sequence `T[]`.
    pub const UNBOUNDED_SEQUENCE_OFFSET: u8 = 144;
}

/// One field of a type description.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldDescription {
    /// The field's name.
    pub name: String,
    /// `FieldType.type_id`.
    pub type_id: u8,
    /// Array length or sequence bound (0: none).
    pub capacity: u64,
    /// String bound (0: none).
    pub string_capacity: u64,
    /// `pkg/msg/Type` of a nested type, else empty.
    pub nested_type_name: String,
}

/// The fields of `name`'s definition, as a type description holds them.
pub fn fields_of(name: &str) -> Result<Vec<FieldDescription>, TypeHashError> {
    let def = definition(name).ok_or_else(|| TypeHashError::UnknownType(name.to_owned()))?;
    let package = name.split('/').next().unwrap_or_default();
    def.text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|line| parse_field(name, package, line))
        .collect()
}

fn parse_field(ty: &str, package: &str, line: &str) -> Result<FieldDescription, TypeHashError> {
    let bad = |why| TypeHashError::BadLine {
        ty: ty.to_owned(),
        line: line.to_owned(),
        why,
    };
    let mut words = line.split_whitespace();
    let (Some(type_word), Some(name)) = (words.next(), words.next()) else {
        return Err(bad("expected `type name`"));
    };
    if name.contains('=') {
        return Err(bad("constants are not kept in these definitions"));
    }
    let (element, array) = split_array(type_word).ok_or_else(|| bad("bad array suffix"))?;
    let (mut type_id, string_capacity, nested_type_name) =
        element_type(package, element).ok_or_else(|| bad("unknown element type"))?;
    let capacity = match array {
        Array::None => 0,
        Array::Fixed(n) => {
            type_id += field_type_id::ARRAY_OFFSET;
            n
        }
        Array::Bounded(n) => {
            type_id += field_type_id::BOUNDED_SEQUENCE_OFFSET;
            n
        }
        Array::Unbounded => {
            type_id += field_type_id::UNBOUNDED_SEQUENCE_OFFSET;
            0
        }
    };
    Ok(FieldDescription {
        name: name.to_owned(),
        type_id,
        capacity,
        string_capacity,
        nested_type_name,
    })
}

enum Array {
    None,
    Fixed(u64),
    Bounded(u64),
    Unbounded,
}

/// `float64[36]` → (`float64`, Fixed(36)); `Pose[]` → Unbounded; `int8[<=4]` → Bounded(4).
fn split_array(word: &str) -> Option<(&str, Array)> {
    let Some(open) = word.find('[') else {
        return Some((word, Array::None));
    };
    let inner = word[open..].strip_prefix('[')?.strip_suffix(']')?;
    let array = if inner.is_empty() {
        Array::Unbounded
    } else if let Some(n) = inner.strip_prefix("<=") {
        Array::Bounded(n.parse().ok()?)
    } else {
        Array::Fixed(inner.parse().ok()?)
    };
    Some((&word[..open], array))
}

/// (type id, string capacity, nested type name) of an element type word.
fn element_type(package: &str, word: &str) -> Option<(u8, u64, String)> {
    use field_type_id as id;
    if let Some(bound) = word.strip_prefix("string<=") {
        return Some((id::BOUNDED_STRING, bound.parse().ok()?, String::new()));
    }
    if let Some(bound) = word.strip_prefix("wstring<=") {
        return Some((id::BOUNDED_WSTRING, bound.parse().ok()?, String::new()));
    }
    let primitive = match word {
        "bool" => id::BOOLEAN,
        "byte" => id::BYTE,
        // ROS 2 maps the .msg `char` to uint8 (rosidl_adapter).
        "char" | "uint8" => id::UINT8,
        "int8" => id::INT8,
        "int16" => id::INT16,
        "uint16" => id::UINT16,
        "int32" => id::INT32,
        "uint32" => id::UINT32,
        "int64" => id::INT64,
        "uint64" => id::UINT64,
        "float32" => id::FLOAT,
        "float64" => id::DOUBLE,
        "string" => id::STRING,
        "wstring" => id::WSTRING,
        _ => 0,
    };
    if primitive != 0 {
        return Some((primitive, 0, String::new()));
    }
    let valid = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    // Message names are PascalCase (rosidl): `int9` is a typo, not a type.
    let ty_ok = |s: &str| valid(s) && s.starts_with(|c: char| c.is_ascii_uppercase());
    let nested = match word.split('/').collect::<Vec<_>>()[..] {
        [ty] if ty_ok(ty) => format!("{package}/msg/{ty}"),
        [pkg, ty] if valid(pkg) && ty_ok(ty) => format!("{pkg}/msg/{ty}"),
        [pkg, "msg", ty] if valid(pkg) && ty_ok(ty) => format!("{pkg}/msg/{ty}"),
        _ => return None,
    };
    Some((id::NESTED_TYPE, 0, nested))
}

/// The REP-2016 JSON of `name`'s type description with the referenced types, default values left
/// out (the text that is hashed).
pub fn hashable_json(name: &str) -> Result<String, TypeHashError> {
    let main = fields_of(name)?;
    let mut referenced = BTreeMap::new();
    collect_referenced(&main, &mut referenced)?;
    let mut json = String::from("{\"type_description\": ");
    write_description(&mut json, name, &main);
    json.push_str(", \"referenced_type_descriptions\": [");
    for (i, (ref_name, fields)) in referenced.iter().enumerate() {
        if i > 0 {
            json.push_str(", ");
        }
        write_description(&mut json, ref_name, fields);
    }
    json.push_str("]}");
    Ok(json)
}

fn collect_referenced(
    fields: &[FieldDescription],
    into: &mut BTreeMap<String, Vec<FieldDescription>>,
) -> Result<(), TypeHashError> {
    for f in fields.iter().filter(|f| !f.nested_type_name.is_empty()) {
        if into.contains_key(&f.nested_type_name) {
            continue;
        }
        let nested = fields_of(&f.nested_type_name)?;
        into.insert(f.nested_type_name.clone(), nested.clone());
        collect_referenced(&nested, into)?;
    }
    Ok(())
}

fn write_description(json: &mut String, name: &str, fields: &[FieldDescription]) {
    json.push_str(&format!("{{\"type_name\": \"{name}\", \"fields\": ["));
    for (i, f) in fields.iter().enumerate() {
        if i > 0 {
            json.push_str(", ");
        }
        json.push_str(&format!(
            "{{\"name\": \"{}\", \"type\": {{\"type_id\": {}, \"capacity\": {}, \
             \"string_capacity\": {}, \"nested_type_name\": \"{}\"}}}}",
            f.name, f.type_id, f.capacity, f.string_capacity, f.nested_type_name
        ));
    }
    json.push_str("]}");
}

/// The RIHS01 hash of `name` (`pkg/msg/Type`).
pub fn type_hash(name: &str) -> Result<TypeHash, TypeHashError> {
    let digest = Sha256::digest(hashable_json(name)?.as_bytes());
    Ok(TypeHash(digest.into()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::definitions::DEFINITIONS;

    /// The Jazzy values the issue gives (from `ros2 topic info -v` on Jazzy), and for the other
    /// types the values `rosbags` 0.11.9 (`Stores.ROS2_JAZZY`, `hash_rihs01`) computes: an
    /// independent implementation that agrees with the five Jazzy values.
    const JAZZY: &[(&str, &str)] = &[
        (
            "sensor_msgs/msg/LaserScan",
            "64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828",
        ),
        (
            "nav_msgs/msg/Odometry",
            "3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
        ),
        (
            "geometry_msgs/msg/Twist",
            "9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
        ),
        (
            "geometry_msgs/msg/TwistStamped",
            "5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64",
        ),
        (
            "nav_msgs/msg/OccupancyGrid",
            "8d348150c12913a31ee0ec170fbf25089e4745d17035792a1ba94d6f0bc0cfc7",
        ),
        (
            "nav_msgs/msg/Path",
            "1957a5bb3cee5da65c4e52e52b65a93df227efce4c20f8458b36e73066ca334b",
        ),
        (
            "geometry_msgs/msg/PoseArray",
            "af0cc36d190e104d546d168d6b39df04fa4b4ccecf59cb4c9ed328d3d5004aa0",
        ),
        (
            "geometry_msgs/msg/PoseStamped",
            "10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
        ),
        (
            "tf2_msgs/msg/TFMessage",
            "e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
        ),
        (
            "std_msgs/msg/String",
            "df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
        ),
        (
            "nav_msgs/msg/MapMetaData",
            "2772d4b2000ef2b35dbaeb80fd3946c1369f817fb4f75677d916d27c17d763c8",
        ),
        (
            "geometry_msgs/msg/TransformStamped",
            "0a241f87d04668d94099cbb5ba11691d5ad32c2f29682e4eb5653424bd275206",
        ),
        (
            "std_msgs/msg/Header",
            "f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
        ),
        (
            "builtin_interfaces/msg/Time",
            "b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197",
        ),
    ];

    #[test]
    fn the_hashes_computed_from_the_definitions_equal_jazzys() {
        for (name, want) in JAZZY {
            assert_eq!(type_hash(name).unwrap().hex(), *want, "{name}");
        }
    }

    #[test]
    fn every_definition_parses_and_references_only_known_types() {
        for d in DEFINITIONS {
            type_hash(d.name).unwrap_or_else(|e| panic!("{}: {e}", d.name));
        }
    }

    #[test]
    fn the_json_follows_pythons_layout_and_leaves_defaults_out() {
        let json = hashable_json("geometry_msgs/msg/Quaternion").unwrap();
        assert_eq!(
            json,
            "{\"type_description\": {\"type_name\": \"geometry_msgs/msg/Quaternion\", \"fields\": [\
             {\"name\": \"x\", \"type\": {\"type_id\": 11, \"capacity\": 0, \"string_capacity\": 0, \"nested_type_name\": \"\"}}, \
             {\"name\": \"y\", \"type\": {\"type_id\": 11, \"capacity\": 0, \"string_capacity\": 0, \"nested_type_name\": \"\"}}, \
             {\"name\": \"z\", \"type\": {\"type_id\": 11, \"capacity\": 0, \"string_capacity\": 0, \"nested_type_name\": \"\"}}, \
             {\"name\": \"w\", \"type\": {\"type_id\": 11, \"capacity\": 0, \"string_capacity\": 0, \"nested_type_name\": \"\"}}]}, \
             \"referenced_type_descriptions\": []}"
        );
        // serde_json reads it back: it is JSON, and the references are sorted and unique.
        let v: serde_json::Value =
            serde_json::from_str(&hashable_json("nav_msgs/msg/Odometry").unwrap()).unwrap();
        let names: Vec<&str> = v["referenced_type_descriptions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|d| d["type_name"].as_str().unwrap())
            .collect();
        let mut sorted = names.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(names, sorted);
        assert!(names.contains(&"geometry_msgs/msg/Quaternion"));
        assert!(names.contains(&"builtin_interfaces/msg/Time"));
    }

    #[test]
    fn arrays_sequences_and_bounded_strings_get_their_ids() {
        let f = |line| parse_field("t/msg/T", "t", line).unwrap();
        assert_eq!(
            (f("float64[36] c").type_id, f("float64[36] c").capacity),
            (59, 36)
        );
        assert_eq!(
            (f("float32[] r").type_id, f("float32[] r").capacity),
            (154, 0)
        );
        assert_eq!(
            (f("int8[<=4] d").type_id, f("int8[<=4] d").capacity),
            (98, 4)
        );
        assert_eq!(
            (f("string<=8 s").type_id, f("string<=8 s").string_capacity),
            (21, 8)
        );
        assert_eq!(f("Pose[] p").nested_type_name, "t/msg/Pose");
        assert_eq!(
            f("geometry_msgs/Pose p").nested_type_name,
            "geometry_msgs/msg/Pose"
        );
        assert_eq!(f("char c").type_id, 3);
        assert_eq!(f("byte b").type_id, 16);
        for bad in [
            "float64",
            "float64[x] a",
            "float64[3 a",
            "int9 a",
            "a/b/c/d x",
            "int32 X=3",
        ] {
            assert!(parse_field("t/msg/T", "t", bad).is_err(), "{bad}");
        }
        assert_eq!(
            type_hash("nope/msg/Nope"),
            Err(TypeHashError::UnknownType("nope/msg/Nope".into()))
        );
    }
}
