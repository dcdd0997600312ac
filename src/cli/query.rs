//! `core3d query`: one natural-language query over a written map, and the resolver settings
//! (a YAML file plus `--set`) that `eval sr3d` shares.

use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args, Clone, Debug)]
pub struct QueryArgs {
    pub map: PathBuf,
    /// The query, e.g. "the chair closest to the table".
    pub text: String,
    /// Print the answer and the trace as JSON.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub settings: ResolverSettings,
    /// CLIP model folder (clip_text): mine candidates by CLIP similarity on an embedded map.
    #[arg(long, value_name = "DIR")]
    pub model: Option<String>,
}

/// The resolver's settings: the query_resolver params, from a file and `--set`.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct ResolverSettings {
    /// Resolver settings (YAML, the query_resolver params).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Overrides a resolver setting: PARAM=VALUE (e.g. llm.base_url=http://127.0.0.1:8080/v1).
    #[arg(long = "set", value_name = "PARAM=VALUE")]
    pub sets: Vec<String>,
}

pub fn execute(args: &QueryArgs) -> Result<ExitCode> {
    let resolver_config = args.settings.resolve()?;
    // --model, else the config's `model` (as the query_resolver node reads it).
    let model = args
        .model
        .clone()
        .or_else(|| (!resolver_config.model.is_empty()).then(|| resolver_config.model.clone()));
    #[allow(unused_mut)]
    let mut resolver = core3d_query::Resolver::new(resolver_config);
    if let Some(model) = model {
        #[cfg(feature = "models")]
        {
            let embedder = crate::clip_text_embedder::ClipTextEmbedder::open(
                &model,
                &core3d_models::SessionConfig::default(),
            )?;
            resolver = resolver.with_embedder(Box::new(embedder));
        }
        #[cfg(not(feature = "models"))]
        bail!("--model {model}: this core3d was built without the model layer (feature `models`)");
    }
    let map = core3d_operators::map_writer::read_map(&args.map)?;
    let answer = resolver.resolve(&map, &args.text)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&answer)?);
    } else {
        print!("{}", crate::eval::query_text::format_answer(&answer));
    }
    Ok(if answer.object.is_some() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

impl ResolverSettings {
    /// The settings file and the `--set` overrides, checked like params.
    pub fn resolve(&self) -> Result<core3d_query::ResolverConfig> {
        resolver_config(self.config.as_deref(), &self.sets)
    }
}

fn resolver_config(file: Option<&Path>, sets: &[String]) -> Result<core3d_query::ResolverConfig> {
    let mut settings = serde_json::Map::new();
    if let Some(file) = file {
        let text = std::fs::read_to_string(file)
            .with_context(|| format!("cannot read {}", file.display()))?;
        let value: serde_json::Value = serde_saphyr::from_str(&text)
            .with_context(|| format!("{}: malformed YAML", file.display()))?;
        match value {
            serde_json::Value::Object(map) => settings = map,
            serde_json::Value::Null => {}
            _ => bail!(
                "{}: expected a mapping of resolver settings",
                file.display()
            ),
        }
    }
    for text in sets {
        let (key, value) = text
            .split_once('=')
            .with_context(|| format!("--set `{text}`: expected PARAM=VALUE"))?;
        let value: serde_json::Value = serde_saphyr::from_str(value)
            .unwrap_or_else(|_| serde_json::Value::String(value.to_string()));
        let mut slot = &mut settings;
        let mut parts: Vec<&str> = key.split('.').collect();
        let last = parts.pop().unwrap_or_default();
        for part in parts {
            let entry = slot
                .entry(part.to_string())
                .or_insert_with(|| serde_json::Value::Object(Default::default()));
            if !entry.is_object() {
                *entry = serde_json::Value::Object(Default::default());
            }
            let serde_json::Value::Object(inner) = entry else {
                bail!("--set `{text}`: `{part}` is not a group of settings");
            };
            slot = inner;
        }
        slot.insert(last.to_string(), value);
    }
    core3d_api::params::parse_params(&settings).map_err(|problems| {
        let messages: Vec<String> = problems.into_iter().map(|p| p.message).collect();
        anyhow::anyhow!("resolver settings: {}", messages.join("; "))
    })
}
