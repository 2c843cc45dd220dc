//! `ros2msg` schemas: the text rosbag2 stores with each topic type in an MCAP file, which
//! Foxglove and `mcap-ros2-support` parse to decode CDR. The top-level definition comes first,
//! then every type it uses, each after a line of 80 `=` and `MSG: pkg/Type` (rosbag2's
//! `local_message_definition_source`).

use vantage_ros2::definitions::definition;

/// The separator rosbag2 writes between definitions.
const SEPARATOR: &str =
    "================================================================================";

/// Why no schema can be made.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("no definition of ROS 2 type `{0}` (known: vantage_ros2::definitions)")]
pub struct UnknownType(pub String);

/// The `ros2msg` schema text of `type_name` (`pkg/msg/Type`), dependencies included, each once.
pub fn ros2msg_schema(type_name: &str) -> Result<String, UnknownType> {
    let top = definition(type_name).ok_or_else(|| UnknownType(type_name.to_string()))?;
    let mut text = top.text.to_string();
    let mut done = vec![top.name.to_string()];
    let mut queue = field_types(top.name, top.text);
    while let Some(name) = queue.pop() {
        if done.contains(&name) {
            continue;
        }
        let d = definition(&name).ok_or_else(|| UnknownType(name.clone()))?;
        text.push('\n');
        text.push_str(SEPARATOR);
        text.push_str("\nMSG: ");
        text.push_str(&short_name(d.name));
        text.push('\n');
        text.push_str(d.text);
        queue.extend(field_types(d.name, d.text));
        done.push(name);
    }
    Ok(text)
}

/// `pkg/Type` of `pkg/msg/Type`.
fn short_name(full: &str) -> String {
    full.replacen("/msg/", "/", 1)
}

/// The full names (`pkg/msg/Type`) of the message types `text`'s fields use, in order; a
/// package-less type is in `owner`'s package.
fn field_types(owner: &str, text: &str) -> Vec<String> {
    let package = owner.split('/').next().unwrap_or_default();
    text.lines()
        .filter_map(|line| line.split_whitespace().next())
        .map(|ty| ty.split('[').next().unwrap_or(ty))
        .filter(|ty| ty.chars().next().is_some_and(char::is_uppercase) || ty.contains('/'))
        .map(|ty| match ty.split_once('/') {
            Some((pkg, name)) => format!("{pkg}/msg/{name}"),
            None => format!("{package}/msg/{ty}"),
        })
        .rev()
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_occupancy_grid_schema_holds_each_dependency_once_after_rosbag2s_separator() {
        let s = ros2msg_schema("nav_msgs/msg/OccupancyGrid").expect("known");
        assert!(s.starts_with("std_msgs/Header header\nMapMetaData info\nint8[] data\n"));
        for dep in [
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "nav_msgs/MapMetaData",
            "geometry_msgs/Pose",
            "geometry_msgs/Point",
            "geometry_msgs/Quaternion",
        ] {
            let line = format!("{SEPARATOR}\nMSG: {dep}\n");
            assert_eq!(s.matches(&line).count(), 1, "{dep} once in\n{s}");
        }
        assert_eq!(s.matches("MSG: ").count(), 6);
    }

    #[test]
    fn arrays_of_messages_and_plain_types_are_told_apart() {
        let s = ros2msg_schema("geometry_msgs/msg/PoseArray").expect("known");
        assert!(s.contains("MSG: geometry_msgs/Pose\n"));
        assert!(!s.contains("MSG: float64"));
        let t = ros2msg_schema("std_msgs/msg/String").expect("known");
        assert_eq!(t, "string data");
        assert_eq!(
            ros2msg_schema("foo_msgs/msg/Bar"),
            Err(UnknownType("foo_msgs/msg/Bar".into()))
        );
    }
}
