//! Typed port handles for built-in kinds. A kind declares each port once as a constant
//! (`const MASKS: InPort<MaskSet> = InPort::new("masks");`) and uses that constant both in its
//! descriptor (`.input(MASKS.spec("..."))`) and when it reads, so a misspelt port is an unknown
//! constant and a wrong message type a type error: both fail to compile instead of failing at
//! run time. To send, a node takes an [`Output`] handle for each output when it is built
//! ([`crate::BuildContext::output`]), which checks the port against the node's descriptor: a
//! node cannot send on a port it did not declare, and finds out when the graph is built. Kinds whose ports come from their params (`external/process`, Python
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

/// A port that carries `T`, in direction `D` ([`In`] or [`Out`]): one declaration serves both.
pub struct Port<T: Message, D> {
    name: &'static str,
    message: PhantomData<fn() -> (T, D)>,
}

/// The direction of an input port.
pub enum In {}
/// The direction of an output port.
pub enum Out {}

/// An input port that carries `T`.
pub type InPort<T> = Port<T, In>;
/// An output port that carries `T`; a node sends through the [`Output`] handle it takes for it.
pub type OutPort<T> = Port<T, Out>;

impl<T: Message, D> Port<T, D> {
    pub const fn new(name: &'static str) -> Self {
        Self {
            name,
            message: PhantomData,
        }
    }

    pub const fn name(&self) -> &'static str {
        self.name
    }

    /// The port as the descriptor declares it (an input is required; see
    /// [`PortSpec::optional`]).
    pub fn spec(&self, doc: &'static str) -> PortSpec {
        PortSpec::of::<T>(self.name, doc)
    }
}

impl<T: Message> Port<T, In> {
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

/// A built node's handle of one of its output ports ([`crate::BuildContext::output`]): the
/// port was found in the node's descriptor with message type `T` when the node was built.
pub struct Output<T: Message> {
    index: usize,
    name: &'static str,
    message: PhantomData<fn() -> T>,
}

impl<T: Message> Output<T> {
    pub(crate) fn new(index: usize, name: &'static str) -> Self {
        Self {
            index,
            name,
            message: PhantomData,
        }
    }

    /// Sends `message` on this port, tagged with stream position `seq`.
    pub fn send(
        &self,
        outputs: &mut Outputs<'_>,
        seq: u64,
        message: impl Into<Arc<T>>,
    ) -> Result<(), OperatorError> {
        outputs.send_at::<T>(self.index, self.name, seq, message)
    }
}

// Handles are plain indices: copying one is as cheap as a reference to it.
impl<T: Message> Clone for Output<T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T: Message> Copy for Output<T> {}

impl<T: Message> std::fmt::Debug for Output<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Output({} #{}: {})", self.name, self.index, T::NAME)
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

    /// A descriptor with outputs MASKS-as-output and ECHO, and a context built from it.
    fn built_context() -> crate::BuildContext {
        use crate::descriptor::{BuildContext, OperatorDescriptor};
        use std::sync::Mutex;
        const MASKS_OUT: OutPort<MaskSet> = OutPort::new("masks");
        #[derive(Default, serde::Serialize, serde::Deserialize, crate::ParamDocs)]
        struct NoParams {}
        impl crate::Params for NoParams {}
        let seen: Arc<Mutex<Option<BuildContext>>> = Arc::default();
        let keep = seen.clone();
        let descriptor =
            OperatorDescriptor::new::<NoParams, _>("test/echo", "echo", move |_, context| {
                *keep.lock().unwrap() = Some(context.clone());
                Err(OperatorError::invalid("not built"))
            })
            .output(MASKS_OUT.spec("masks"))
            .output(ECHO.spec("queries back"));
        let _ = descriptor.build(
            &Default::default(),
            &BuildContext::new("echo", "/tmp", 0, 1),
        );
        let context = seen.lock().unwrap().take().unwrap();
        context
    }

    #[test]
    fn a_handle_sends_on_the_port_it_was_resolved_to() {
        let context = built_context();
        let echo = context.output(ECHO).unwrap();
        let ports = [MASKS.spec("masks"), ECHO.spec("queries back")];
        let mut sink = Sent(Vec::new());
        let mut outputs = Outputs::new(&ports, &mut sink);
        echo.send(&mut outputs, 7, query("q")).unwrap();
        assert_eq!(sink.0, [(1, 7)]);
        assert_eq!(ECHO.spec("d").message.name, "core3d.Query");
    }

    #[test]
    fn a_handle_for_an_undeclared_or_mistyped_port_fails_when_the_node_is_built() {
        let context = built_context();
        const UNDECLARED: OutPort<Query> = OutPort::new("answers");
        let error = context.output(UNDECLARED).unwrap_err().to_string();
        assert!(
            error.contains("it takes output `answers`, which its kind does not declare"),
            "{error}"
        );
        const MISTYPED: OutPort<Query> = OutPort::new("masks");
        let error = context.output(MISTYPED).unwrap_err().to_string();
        assert!(
            error.contains("as core3d.Query but its kind declares it as core3d.MaskSet"),
            "{error}"
        );
    }

    #[test]
    fn a_handle_used_with_other_outputs_falls_back_to_the_name() {
        let echo = built_context().output(ECHO).unwrap();
        // Index 1 there, index 0 here.
        let ports = [ECHO.spec("queries back")];
        let mut sink = Sent(Vec::new());
        let mut outputs = Outputs::new(&ports, &mut sink);
        echo.send(&mut outputs, 2, query("q")).unwrap();
        assert_eq!(sink.0, [(0, 2)]);
    }
}
