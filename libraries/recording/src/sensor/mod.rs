//! Frames from recordings made by other tools (ROS 2 bags, the Foxglove SDK): decoders of
//! their camera, calibration and transform messages, the transform tree, and the assembler
//! that pairs colour with depth and takes the pose at the depth image's time.

pub mod assemble;
pub mod cdr;
pub mod decode;
pub mod images;
pub mod tf;
