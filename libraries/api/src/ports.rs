//! Typed port handles for built-in kinds. A kind declares each port once as a constant
//! (`const MASKS: InPort<MaskSet> = InPort::new("masks");`) and uses that constant both in its
//! descriptor (`.input(MASKS.spec("..."))`) and when it reads or sends, so a misspelt port is an
//! unknown constant and a wrong message type a type error: both fail to compile instead of
//! failing at run time. Kinds whose ports come from their params (`external/process`, Python
//! nodes) keep the string-named path of [`Input::get`] and [`Outputs::send_any`], which
//! validation checks when the graph is built.
//!
//! A kind with several inputs names them in an enum with [`inputs!`] and matches on it, so
//! every port is handled and none falls into a `_ =>` arm.

use crate::descriptor::PortSpec;
use crate::error::OperatorError;
use crate::message::Message;
use crate::operator::{Input, Outputs};
use std::marker::PhantomData;
use std::sync::Arc;

/// An input port that carries `T`.
pub struct InPort<T: Message> {
    name: &'static str,
    message: PhantomData<fn() -> T>,
}

impl<T: Message> InPort<T> {
    pub const fn new(name: &'static str) -> Self {
        Self {
            name,
            message: PhantomData,
        }
    }

    pub const fn name(&self) -> &'static str {
        self.name
    }

    /// The port as the descriptor declares it (required; see [`PortSpec::optional`]).
    pub fn spec(&self, doc: &'static str) -> PortSpec {
        PortSpec::of::<T>(self.name, doc)
    }

    /// Whether `input` arrived on this port.
    pub fn is(&self, input: &Input) -> bool {
        input.port == self.name
    }

    /// The message of `input`, which must have arrived on this port.
    pub fn get(&self, input: &Input) -> Result<Arc<T>, OperatorError> {
        if !self.is(input) {
            return Err(OperatorError::NoSuchPort(input.port.to_string()));
        }
        input.get::<T>()
    }
}

/// An output port that carries `T`.
pub struct OutPort<T: Message> {
    name: &'static str,
    message: PhantomData<fn() -> T>,
}

impl<T: Message> OutPort<T> {
    pub const fn new(name: &'static str) -> Self {
        Self {
            name,
            message: PhantomData,
        }
    }

    pub const fn name(&self) -> &'static str {
        self.name
    }

    /// The port as the descriptor declares it.
    pub fn spec(&self, doc: &'static str) -> PortSpec {
        PortSpec::of::<T>(self.name, doc)
    }

    /// Sends `message` on this port, tagged with stream position `seq`.
    pub fn send(
        &self,
        outputs: &mut Outputs<'_>,
        seq: u64,
        message: impl Into<Arc<T>>,
    ) -> Result<(), OperatorError> {
        outputs.send::<T>(self.name, seq, message)
    }
}

/// An enum of a kind's inputs, one variant per [`InPort`], with `read(&Input)` that gives the
/// variant the input arrived on:
///
/// ```
/// use core3d_api::{inputs, InPort, MaskSet, Query};
/// const MASKS: InPort<MaskSet> = InPort::new("masks");
/// const QUERIES: InPort<Query> = InPort::new("queries");
/// inputs! {
///     /// What the node receives.
///     enum Received { Masks(MaskSet) = MASKS, Queries(Query) = QUERIES }
/// }
/// ```
#[macro_export]
macro_rules! inputs {
    ($(#[$meta:meta])* $vis:vis enum $name:ident {
        $($variant:ident($message:ty) = $port:path),+ $(,)?
    }) => {
        $(#[$meta])*
        $vis enum $name {
            $($variant(::std::sync::Arc<$message>)),+
        }

        impl $name {
            /// The message of `input`, by the port it arrived on.
            $vis fn read(input: &$crate::Input) -> Result<Self, $crate::OperatorError> {
                $(
                    if $port.is(input) {
                        return $port.get(input).map(Self::$variant);
                    }
                )+
                Err($crate::OperatorError::NoSuchPort(input.port.to_string()))
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::{MaskSet, Query};
    use crate::operator::{Disconnected, OutputSink};
    use crate::AnyMessage;

    const MASKS: InPort<MaskSet> = InPort::new("masks");
    const QUERIES: InPort<Query> = InPort::new("queries");
    const ECHO: OutPort<Query> = OutPort::new("echo");

    inputs! {
        enum Received { Masks(MaskSet) = MASKS, Queries(Query) = QUERIES }
    }

    fn query(text: &str) -> Query {
        Query {
            id: 1,
            text: text.into(),
        }
    }

    #[test]
    fn a_port_reads_only_what_arrived_on_it() {
        let input = Input {
            port: "queries",
            seq: 3,
            data: Arc::new(query("the chair")),
        };
        assert!(QUERIES.is(&input) && !MASKS.is(&input));
        assert_eq!(QUERIES.get(&input).unwrap().text, "the chair");
        assert!(matches!(
            MASKS.get(&input),
            Err(OperatorError::NoSuchPort(port)) if port == "queries"
        ));
        match Received::read(&input).unwrap() {
            Received::Queries(query) => assert_eq!(query.id, 1),
            Received::Masks(masks) => panic!("read as masks of frame {}", masks.frame.index),
        }
        let stray = Input {
            port: "other",
            seq: 0,
            data: Arc::new(query("x")),
        };
        assert!(Received::read(&stray).is_err());
    }

    struct Sent(Vec<(usize, u64)>);

    impl OutputSink for Sent {
        fn send(&mut self, port: usize, seq: u64, _: AnyMessage) -> Result<(), Disconnected> {
            self.0.push((port, seq));
            Ok(())
        }
    }

    #[test]
    fn a_typed_output_sends_on_its_declared_port() {
        let ports = [MASKS.spec("unused as an output"), ECHO.spec("queries back")];
        let mut sink = Sent(Vec::new());
        let mut outputs = Outputs::new(&ports, &mut sink);
        ECHO.send(&mut outputs, 7, query("q")).unwrap();
        assert_eq!(sink.0, [(1, 7)]);
        assert_eq!(ECHO.spec("d").message.name, "core3d.Query");
    }
}
