//! `#[derive(ParamDocs)]`: an operator params struct documents its params once, as the fields'
//! doc comments. A field marked `#[serde(flatten)]` contributes the docs of its own type (shared
//! groups such as the model session or the crop settings), so a group is documented where it is
//! defined and nowhere else.

use proc_macro::TokenStream;
use proc_macro2::TokenStream as TokenStream2;
use quote::quote;
use syn::{parse_macro_input, Attribute, Data, DeriveInput, Expr, Fields, Lit, Meta};

#[proc_macro_derive(ParamDocs)]
pub fn derive_param_docs(input: TokenStream) -> TokenStream {
    let input = parse_macro_input!(input as DeriveInput);
    match expand(&input) {
        Ok(tokens) => tokens.into(),
        Err(error) => error.to_compile_error().into(),
    }
}

fn expand(input: &DeriveInput) -> syn::Result<TokenStream2> {
    let name = &input.ident;
    let fields = match &input.data {
        Data::Struct(data) => &data.fields,
        _ => {
            return Err(syn::Error::new_spanned(
                name,
                "ParamDocs needs a struct: params are its fields",
            ))
        }
    };
    let mut pushes = Vec::new();
    if let Fields::Named(named) = fields {
        for field in &named.named {
            let Some(ident) = &field.ident else { continue };
            let serde = SerdeField::read(&field.attrs)?;
            if serde.skip {
                continue;
            }
            if serde.flatten {
                let ty = &field.ty;
                pushes.push(quote! {
                    <#ty as ::core3d_api::params::ParamDocs>::param_docs(docs);
                });
                continue;
            }
            let doc = doc_comment(&field.attrs);
            if doc.is_empty() {
                return Err(syn::Error::new_spanned(
                    ident,
                    format!(
                        "param `{ident}` has no doc comment: `core3d operators` and the docs show it"
                    ),
                ));
            }
            let key = ident.to_string();
            pushes.push(quote! { docs.push((#key, #doc)); });
        }
    } else if !matches!(fields, Fields::Unit) {
        return Err(syn::Error::new_spanned(
            name,
            "ParamDocs needs named fields: a param is known by its name",
        ));
    }
    let (impl_generics, type_generics, where_clause) = input.generics.split_for_impl();
    Ok(quote! {
        impl #impl_generics ::core3d_api::params::ParamDocs for #name #type_generics #where_clause {
            fn param_docs(docs: &mut ::std::vec::Vec<(&'static str, &'static str)>) {
                #(#pushes)*
            }
        }
    })
}

/// The doc comment's lines, trimmed and joined by single spaces (a param doc is one line).
fn doc_comment(attrs: &[Attribute]) -> String {
    let mut lines = Vec::new();
    for attr in attrs {
        if !attr.path().is_ident("doc") {
            continue;
        }
        if let Meta::NameValue(value) = &attr.meta {
            if let Expr::Lit(literal) = &value.value {
                if let Lit::Str(text) = &literal.lit {
                    let line = text.value();
                    let line = line.trim();
                    if !line.is_empty() {
                        lines.push(line.to_string());
                    }
                }
            }
        }
    }
    lines.join(" ")
}

/// What the field's `#[serde(..)]` attributes change about its name.
struct SerdeField {
    flatten: bool,
    skip: bool,
}

impl SerdeField {
    fn read(attrs: &[Attribute]) -> syn::Result<Self> {
        let mut field = SerdeField {
            flatten: false,
            skip: false,
        };
        for attr in attrs {
            if !attr.path().is_ident("serde") {
                continue;
            }
            attr.parse_nested_meta(|meta| {
                if meta.path.is_ident("flatten") {
                    field.flatten = true;
                } else if meta.path.is_ident("skip") {
                    field.skip = true;
                } else if meta.path.is_ident("rename") || meta.path.is_ident("alias") {
                    return Err(
                        meta.error("a param's name is its field's name: rename the field instead")
                    );
                } else if meta.input.peek(syn::Token![=]) {
                    let _: Expr = meta.value()?.parse()?;
                }
                Ok(())
            })?;
        }
        Ok(field)
    }
}
