//! The core3d operator API: what an operator sees of the framework.
//!
//! An operator is a params struct, typed input and output ports, and a processing function over
//! [`Input`]s that writes to [`Outputs`]. It never sees threads, channels or transports; the
//! runtime (in `core3d-framework`) drives it. Messages are plain data with a name and a version
//! ([`Message`]) and one binary codec ([`codec`]) that other languages can read.

// The derives name `::core3d_api::..`, which must resolve inside this crate too.
extern crate self as core3d_api;

pub mod buffers;
pub mod codec;
pub mod descriptor;
pub mod error;
pub mod labels;
pub mod message;
pub mod messages;
pub mod operator;
pub mod palette;
pub mod params;
pub mod ports;

pub use buffers::{F32Array, I32Array};
pub use core3d_api_derive::ParamDocs;
pub use descriptor::{
    BuildContext, BuildError, MessageTypes, OperatorDescriptor, ParamLink, PortSpec, Process,
};
pub use error::{CodecError, OperatorError};
pub use message::{AnyMessage, Message, MessageType};
pub use messages::*;
pub use operator::{
    Disconnected, Input, NodeInstance, Operator, OutputSink, Outputs, Source, SourceStatus,
};
pub use params::{
    require_at_least_one, require_non_negative, require_positive, ParamDoc, ParamDocs,
    ParamProblem, Params,
};
pub use ports::{InPort, OutPort, Output};
