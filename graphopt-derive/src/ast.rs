//! Borrowed views of the derive input.

use proc_macro2::Span;
use syn::spanned::Spanned;
use syn::{Data, DeriveInput, Fields, Ident, Member, Type};

use crate::attr::{self, EdgeAttrs, FieldRole, VertexAttrs};
use crate::valid::Ctxt;

/// One field of the struct.
pub struct Field<'a> {
    /// `self.<member>`.
    pub member: Member,
    /// Its declared type.
    pub ty: &'a Type,
    /// Roles given by `#[edge(...)]` field attributes (empty for vertices).
    pub roles: Vec<(FieldRole, Span)>,
}

/// A struct with `#[derive(Vertex)]`.
pub struct VertexInput<'a> {
    /// The struct.
    pub input: &'a DeriveInput,
    /// Its fields.
    pub fields: Vec<Field<'a>>,
    /// The container attributes.
    pub attrs: VertexAttrs,
}

/// A struct with `#[derive(Edge)]`.
pub struct EdgeInput<'a> {
    /// The struct.
    pub input: &'a DeriveInput,
    /// Its fields.
    pub fields: Vec<Field<'a>>,
    /// The container attributes.
    pub attrs: EdgeAttrs,
}

fn struct_fields<'a>(cx: &Ctxt, input: &'a DeriveInput, derive: &str) -> Option<&'a Fields> {
    match &input.data {
        Data::Struct(s) => Some(&s.fields),
        Data::Enum(e) => {
            cx.error(
                e.enum_token.span(),
                format!("`#[derive({derive})]` supports structs only, not enums"),
            );
            None
        }
        Data::Union(u) => {
            cx.error(
                u.union_token.span(),
                format!("`#[derive({derive})]` supports structs only, not unions"),
            );
            None
        }
    }
}

fn fields<'a>(cx: &Ctxt, fields: &'a Fields, edge: bool) -> Vec<Field<'a>> {
    fields
        .iter()
        .enumerate()
        .map(|(i, f)| Field {
            member: match &f.ident {
                Some(id) => Member::Named(id.clone()),
                None => Member::Unnamed(i.into()),
            },
            ty: &f.ty,
            roles: if edge {
                attr::field_roles(cx, &f.attrs)
            } else {
                Vec::new()
            },
        })
        .collect()
}

impl<'a> VertexInput<'a> {
    /// Reads the input; enums and unions are reported and give `None`.
    pub fn from_ast(cx: &Ctxt, input: &'a DeriveInput) -> Option<Self> {
        let attrs = attr::vertex_attrs(cx, &input.attrs);
        let fs = struct_fields(cx, input, "Vertex")?;
        Some(Self {
            input,
            fields: fields(cx, fs, false),
            attrs,
        })
    }

    /// The struct's name.
    pub fn ident(&self) -> &Ident {
        &self.input.ident
    }
}

impl<'a> EdgeInput<'a> {
    /// Reads the input; enums and unions are reported and give `None`.
    pub fn from_ast(cx: &Ctxt, input: &'a DeriveInput) -> Option<Self> {
        let attrs = attr::edge_attrs(cx, &input.attrs);
        let fs = struct_fields(cx, input, "Edge")?;
        Some(Self {
            input,
            fields: fields(cx, fs, true),
            attrs,
        })
    }
}
