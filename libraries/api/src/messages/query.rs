use crate::message::Message;
use serde::{Deserialize, Serialize};

/// A natural-language query for the resolver. Version 1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Query {
    /// Caller's id, echoed in the answer.
    pub id: u64,
    pub text: String,
}

impl Message for Query {
    const NAME: &'static str = "core3d.Query";
    const VERSION: u16 = 1;
}

/// The resolver's answer to one query. Version 1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct QueryAnswer {
    pub id: u64,
    pub text: String,
    /// The chosen object, if any.
    pub object_id: Option<u32>,
    pub label: Option<String>,
    pub centroid: Option<[f32; 3]>,
    pub bbox_min: Option<[f32; 3]>,
    pub bbox_max: Option<[f32; 3]>,
    /// What each stage did, as JSON (parse, candidates, checks, orientation, choice).
    pub trace_json: String,
    /// Why there is no answer, when there is none.
    pub error: Option<String>,
}

impl Message for QueryAnswer {
    const NAME: &'static str = "core3d.QueryAnswer";
    const VERSION: u16 = 1;
}
