//! core3d over Zenoh: the byte-level transport for graphs that span several processes or
//! machines. It knows nothing of operators or message types: a remote edge carries opaque
//! payloads (core3d codec bytes) tagged with their stream position and frame `seq`.
//!
//! - [`wire`]: the framing of data, end-of-stream and credit samples (documented in
//!   `docs/distributed.md` for peers in other languages); decoding never panics.
//! - [`keys`]: the key expressions, derived from graph, node, port and machine names.
//! - [`peer`]: one Zenoh session per process, its liveliness token, who else is alive, and
//!   the status (failed / stopped / finished) every machine publishes.
//! - [`stream`]: [`RemoteSender`] and [`RemoteReceiver`], a bounded, lossless, ordered channel
//!   across the link with credit-based flow control.

pub mod config;
pub mod error;
pub mod keys;
pub mod peer;
pub mod raw;
pub mod stream;
pub use core3d_wire as wire;

pub use config::NetworkOptions;
pub use error::TransportError;
pub use peer::{Peer, PeerStatus, RemoteFailure};
pub use stream::{Received, RemoteReceiver, RemoteSender};
