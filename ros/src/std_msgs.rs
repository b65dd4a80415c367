//! Serde mirrors of the standard ROS 2 messages the nodes publish, so that a mission can be
//! followed with the stock tools (no Argus interface package needed).

use serde::{Deserialize, Serialize};

/// `std_msgs/msg/MultiArrayDimension`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    /// Label of the dimension.
    pub label: String,
    /// Its size.
    pub size: u32,
    /// Its stride.
    pub stride: u32,
}

/// `std_msgs/msg/MultiArrayLayout`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    /// The dimensions.
    pub dim: Vec<MultiArrayDimension>,
    /// Padding elements at the front of `data`.
    pub data_offset: u32,
}

/// `std_msgs/msg/Float64MultiArray`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64MultiArray {
    /// The layout.
    pub layout: MultiArrayLayout,
    /// The values.
    pub data: Vec<f64>,
}

impl ros2_client::Message for Float64MultiArray {}

impl Float64MultiArray {
    /// The ROS 2 type name.
    pub fn type_name() -> ros2_client::MessageTypeName {
        ros2_client::MessageTypeName::new("std_msgs", "Float64MultiArray")
    }

    /// A one-dimensional array whose entries are named by `labels` (the dimension's label is
    /// the names joined by `,`).
    pub fn labelled(labels: &[&str], data: Vec<f64>) -> Self {
        Self {
            layout: MultiArrayLayout {
                dim: vec![MultiArrayDimension {
                    label: labels.join(","),
                    size: data.len() as u32,
                    stride: data.len() as u32,
                }],
                data_offset: 0,
            },
            data,
        }
    }
}
